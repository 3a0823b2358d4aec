// Without a build script cargo ignores the build-dependencies of Cargo.toml, which unify the
// features of the crates that build scripts and proc macros use.
fn main() {}
