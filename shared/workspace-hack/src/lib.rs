//! Holds no code. Its Cargo.toml, which `cargo hakari generate` writes, names every shared
//! dependency with the union of the features the workspace uses of it; every member depends on
//! this crate, so each dependency is built once with those features whichever package is built.
