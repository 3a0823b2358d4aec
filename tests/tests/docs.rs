//! The docs name only what exists: README.md, ARCHITECTURE.md, BENCHMARKS.md and docs/*.md, each
//! repository path they give (in a code span or as a link) and each Rust item path in a code
//! span that starts with one of the workspace's library crates (`ipc::RunId`,
//! `plant::Plant::step`).
//!
//! What counts as a repository path: a link's target (relative to the doc, as a viewer follows
//! it), or a word of a code span whose first component is a top-level folder of the repository,
//! or a bare `NAME.md`. Left out: URLs, absolute paths, what a run makes (`runs/...`,
//! `target/...`), globs and placeholders (`<run_id>`, `...`, `…`, `{a,b}`, `$VAR`). Fenced code
//! blocks are commands and their output, not references, and are left out too.

use crate::common::workspace;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};

/// A reference that does not resolve: where, what, and why.
#[derive(Debug)]
struct Broken {
    doc: String,
    line: usize,
    reference: String,
    reason: String,
}

impl std::fmt::Display for Broken {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(
            f,
            "{}:{}: `{}`: {}",
            self.doc, self.line, self.reference, self.reason
        )
    }
}

#[test]
fn the_docs_name_only_files_and_items_that_exist() {
    let root = workspace();
    let broken = broken_references(&root);
    assert!(
        broken.is_empty(),
        "{} broken references in the docs:\n{}",
        broken.len(),
        broken
            .iter()
            .map(ToString::to_string)
            .collect::<Vec<_>>()
            .join("\n")
    );
}

/// A fenced block that names a file (```` ```toml file=docs/examples/faults.toml ````) shows
/// that file as it is, so the doc's example is the one the commands run.
#[test]
fn a_block_that_names_its_file_holds_that_file() {
    let root = workspace();
    let mut checked = 0;
    for doc in docs(&root) {
        let text = std::fs::read_to_string(root.join(&doc)).expect("doc readable");
        let mut lines = text.lines().enumerate();
        while let Some((i, line)) = lines.next() {
            let Some(file) = line.trim().strip_prefix("```").and_then(|info| {
                info.split_whitespace()
                    .find_map(|word| word.strip_prefix("file="))
            }) else {
                continue;
            };
            let block: String = lines
                .by_ref()
                .take_while(|(_, l)| !l.trim().starts_with("```"))
                .map(|(_, l)| format!("{l}\n"))
                .collect();
            let on_disk = std::fs::read_to_string(root.join(file))
                .unwrap_or_else(|e| panic!("{}:{}: {file}: {e}", doc.display(), i + 1));
            assert!(
                block == on_disk,
                "{}:{}: the block differs from {file}",
                doc.display(),
                i + 1
            );
            checked += 1;
        }
    }
    assert!(checked >= 2, "the docs show their example files: {checked}");
}

/// The docs this test reads, relative to the workspace root: the three top-level ones (which
/// must exist) and every docs/*.md.
pub(crate) fn docs(root: &Path) -> Vec<PathBuf> {
    let mut docs: Vec<PathBuf> = ["README.md", "ARCHITECTURE.md", "BENCHMARKS.md"]
        .iter()
        .map(PathBuf::from)
        .collect();
    for doc in &docs {
        assert!(root.join(doc).is_file(), "{} is missing", doc.display());
    }
    let mut more: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .map(|e| e.expect("docs/ entry").path())
        .filter(|p| p.extension().is_some_and(|x| x == "md"))
        .map(|p| p.strip_prefix(root).unwrap().to_path_buf())
        .collect();
    more.sort();
    docs.extend(more);
    docs
}

/// Every broken reference of every doc, in doc and line order.
fn broken_references(root: &Path) -> Vec<Broken> {
    let crates = library_crates(root);
    let top_level = top_level_folders(root);
    let mut broken = Vec::new();
    for doc in docs(root) {
        let text = std::fs::read_to_string(root.join(&doc)).expect("doc readable");
        let first = broken.len();
        let doc_dir = root.join(doc.parent().unwrap());
        let mut report = |line: usize, reference: &str, reason: String| {
            broken.push(Broken {
                doc: doc.display().to_string(),
                line,
                reference: reference.to_string(),
                reason,
            })
        };
        let prose = without_fenced_blocks(&text);
        let (spans, rest) = code_spans(&prose);
        for (line, span) in &spans {
            for word in span.split_whitespace() {
                if let Some(path) = repo_path(word, &top_level) {
                    let found = root.join(path).exists()
                        || (!path.contains('/') && doc_dir.join(path).exists());
                    if !found {
                        report(*line, path, "no such file or folder".into());
                    }
                }
            }
            for (item, segments) in item_paths(span, &crates) {
                if let Err(reason) = resolve_item(&crates[segments[0]], &segments[1..]) {
                    let root_prefix = format!("{}/", root.display());
                    report(*line, item, reason.replace(&root_prefix, ""));
                }
            }
        }
        for (line, target) in link_targets(&rest) {
            if let Some(path) = link_path(target) {
                if !doc_dir.join(path).exists() {
                    report(line, target, "the link leads nowhere".into());
                }
            }
        }
        broken[first..].sort_by_key(|b| b.line);
    }
    broken
}

/// The workspace's library crates: each member's lib name (its package name, hyphens as
/// underscores, unless `[lib] name` says otherwise) and the file its crate root is.
fn library_crates(root: &Path) -> BTreeMap<String, PathBuf> {
    let manifest = |dir: &Path| -> toml::Table {
        let path = dir.join("Cargo.toml");
        let text = std::fs::read_to_string(&path).unwrap_or_else(|e| panic!("{path:?}: {e}"));
        toml::from_str(&text).unwrap_or_else(|e| panic!("{path:?}: {e}"))
    };
    let workspace = manifest(root);
    let members = workspace["workspace"]["members"]
        .as_array()
        .expect("workspace.members");
    let mut crates = BTreeMap::new();
    for member in members {
        let dir = root.join(member.as_str().expect("a member is a path"));
        let package = manifest(&dir);
        let lib = package.get("lib");
        let field = |key: &str| lib.and_then(|l| l.get(key)).and_then(|v| v.as_str());
        let name = field("name").map(str::to_owned).unwrap_or_else(|| {
            let name = package["package"]["name"].as_str().expect("package.name");
            name.replace('-', "_")
        });
        let crate_root = dir.join(field("path").unwrap_or("src/lib.rs"));
        if crate_root.is_file() {
            crates.insert(name, crate_root);
        }
    }
    crates
}

/// The repository's top-level folders, but for git's and the build's.
fn top_level_folders(root: &Path) -> Vec<String> {
    std::fs::read_dir(root)
        .expect("workspace root")
        .map(|e| e.expect("root entry"))
        .filter(|e| e.file_type().is_ok_and(|t| t.is_dir()))
        .map(|e| e.file_name().to_string_lossy().into_owned())
        .filter(|name| name != ".git" && name != "target")
        .collect()
}

/// `text` with the lines of its fenced code blocks (``` or ~~~) blanked, so that line numbers
/// stay those of the file.
pub(crate) fn without_fenced_blocks(text: &str) -> String {
    let mut fence: Option<&str> = None;
    let mut out = String::with_capacity(text.len());
    for line in text.lines() {
        let trimmed = line.trim_start();
        let marker = ["```", "~~~"].into_iter().find(|m| trimmed.starts_with(m));
        match (fence, marker) {
            (None, Some(m)) => fence = Some(m),
            (Some(open), Some(m)) if open == m => fence = None,
            (None, None) => out.push_str(line),
            _ => {}
        }
        out.push('\n');
    }
    out
}

/// The inline code spans of `text` with the line each starts on, and `text` with them blanked
/// (newlines kept). A span opens with a run of backticks and closes with a run of as many; one
/// that never closes is literal text.
pub(crate) fn code_spans(text: &str) -> (Vec<(usize, String)>, String) {
    let chars: Vec<char> = text.chars().collect();
    let run_at = |i: usize| chars[i..].iter().take_while(|&&c| c == '`').count();
    let mut spans = Vec::new();
    let mut rest: Vec<char> = chars.clone();
    let (mut i, mut line) = (0, 1);
    while i < chars.len() {
        if chars[i] != '`' {
            line += usize::from(chars[i] == '\n');
            i += 1;
            continue;
        }
        let open = run_at(i);
        let start = i + open;
        let mut j = start;
        let close = loop {
            match chars[j..].iter().position(|&c| c == '`') {
                None => break None,
                Some(k) => {
                    let run = run_at(j + k);
                    if run == open {
                        break Some(j + k);
                    }
                    j += k + run;
                }
            }
        };
        let Some(end) = close else {
            i = start;
            continue;
        };
        let span: String = chars[start..end].iter().collect();
        spans.push((line, span.replace('\n', " ").trim().to_string()));
        for c in &mut rest[i..end + open] {
            if *c != '\n' {
                *c = ' ';
            }
        }
        line += span.matches('\n').count();
        i = end + open;
    }
    (spans, rest.into_iter().collect())
}

/// The targets of the inline links and images of `text` (`[text](target "title")`), with
/// their lines.
fn link_targets(text: &str) -> Vec<(usize, &str)> {
    let mut targets = Vec::new();
    for (n, line) in text.lines().enumerate() {
        let mut rest = line;
        while let Some(at) = rest.find("](") {
            let after = &rest[at + 2..];
            let Some(end) = after.find(')') else { break };
            let target = after[..end].split_whitespace().next().unwrap_or("");
            targets.push((n + 1, target.trim_matches(['<', '>'])));
            rest = &after[end..];
        }
    }
    targets
}

/// A link's target as a path to check (relative to the doc), or `None` for a URL, an anchor in
/// the same page, or what [`repo_path`] leaves out.
fn link_path(target: &str) -> Option<&str> {
    let path = target.split('#').next().unwrap_or("");
    let is_url = path.contains("://") || path.starts_with("mailto:");
    (!path.is_empty() && !is_url && !is_placeholder(path)).then_some(path)
}

/// Whether `word` is a glob, a placeholder, or something a run or a build makes rather than a
/// file of the repository.
fn is_placeholder(word: &str) -> bool {
    let made = ["runs/", "target/", "/"]
        .iter()
        .any(|p| word.starts_with(p));
    let pattern = ['*', '?', '<', '>', '{', '}', '$', '[', ']']
        .iter()
        .any(|c| word.contains(*c));
    made || pattern || word.contains("...") || word.contains('…') || word.contains("://")
}

/// A word of a code span as a repository path to check, or `None` if it does not look like one:
/// its first component must be a top-level folder, or it is a bare `NAME.md` (upper case, as the
/// repository names its docs). Quotes and trailing punctuation are not part of it, nor is a
/// `:line` or `#anchor` after it.
fn repo_path<'a>(word: &'a str, top_level: &[String]) -> Option<&'a str> {
    let word = word.trim_matches(['"', '\'', '(', ')', ',', ';']);
    let word = word.trim_end_matches(['.', ':']);
    let word = word.split('#').next().unwrap_or("");
    let word = match word.split_once(':') {
        Some((path, line)) if line.chars().all(|c| c.is_ascii_digit()) => path,
        _ => word,
    };
    if word.is_empty() || is_placeholder(word) {
        return None;
    }
    let first = word.split('/').next().unwrap();
    let in_folder = word.contains('/') && top_level.iter().any(|t| t == first);
    let doc_name = word.strip_suffix(".md").is_some_and(|stem| {
        !stem.is_empty() && stem.chars().all(|c| c.is_ascii_uppercase() || c == '_')
    });
    (in_folder || doc_name).then_some(word)
}

/// The Rust paths in a code span whose first segment is one of `crates` and that have at least
/// one more: each as written, and split into segments.
fn item_paths<'a>(
    span: &'a str,
    crates: &BTreeMap<String, PathBuf>,
) -> Vec<(&'a str, Vec<&'a str>)> {
    let is_ident = |c: char| c.is_ascii_alphanumeric() || c == '_';
    let mut found = Vec::new();
    let mut i = 0;
    while i < span.len() {
        let rest = &span[i..];
        let starts_path = rest.starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
            && !span[..i].ends_with(|c: char| is_ident(c) || c == ':');
        if !starts_path {
            i += rest.chars().next().unwrap().len_utf8();
            continue;
        }
        // The longest run of `ident(::ident)*` from here.
        let mut end = rest.find(|c: char| !is_ident(c)).unwrap_or(rest.len());
        while rest[end..].starts_with("::")
            && rest[end + 2..].starts_with(|c: char| c.is_ascii_alphabetic() || c == '_')
        {
            let after = &rest[end + 2..];
            end += 2 + after.find(|c: char| !is_ident(c)).unwrap_or(after.len());
        }
        let path = &rest[..end];
        let segments: Vec<&str> = path.split("::").collect();
        if segments.len() > 1 && crates.contains_key(segments[0]) {
            found.push((path, segments));
        }
        i += end;
    }
    found
}

/// Whether `path`, the segments after a crate's name, names a module or an item of the library
/// crate whose root file is `crate_root` (its lib.rs). Each segment but the last is a module
/// declared in its parent (`mod a;` in a file `a.rs` or `a/mod.rs` beside the parent's, or an
/// inline `mod a { ... }`); the last is declared in the module (`fn`, `struct`, `enum`, `trait`,
/// `type`, `const`, `static`, `union`, `mod` or `macro_rules!`) or re-exported by a `pub use`
/// of it. `Type::method` resolves too: Type an item of the module, and `fn method` (or an
/// associated `const` or `type`) in a file that declares Type or implements it.
fn resolve_item(crate_root: &Path, path: &[&str]) -> Result<(), String> {
    let mut file = crate_root.to_path_buf();
    for (i, &segment) in path.iter().enumerate() {
        let text = source(&file)?;
        let rest = &path[i + 1..];
        let names_it = declares_item(&text, segment) || re_exports(&text, segment);
        if rest.is_empty() {
            return if names_it {
                Ok(())
            } else {
                Err(format!("no `{segment}` in {}", file.display()))
            };
        }
        if declares(&text, "mod", segment) {
            if let Some(sub) = module_file(&file, segment) {
                file = sub;
            } else if !declares_inline_mod(&text, segment) {
                return Err(format!("`mod {segment}` in {} has no file", file.display()));
            }
            continue;
        }
        if let ([method], true) = (rest, names_it) {
            let src = crate_root.parent().unwrap();
            return if rust_files(src).iter().any(|f| {
                source(f).is_ok_and(|t| defines_type(&t, segment) && declares_member(&t, method))
            }) {
                Ok(())
            } else {
                Err(format!(
                    "no `fn {method}` in a file that declares or implements `{segment}`"
                ))
            };
        }
        return Err(format!("no module `{segment}` in {}", file.display()));
    }
    Ok(())
}

/// A source file with its `//` comments removed (doc comments included: prose is no
/// declaration).
fn source(file: &Path) -> Result<String, String> {
    let text = std::fs::read_to_string(file).map_err(|e| format!("{}: {e}", file.display()))?;
    Ok(text
        .lines()
        .map(|l| l.split("//").next().unwrap())
        .collect::<Vec<_>>()
        .join("\n"))
}

/// The file of module `name` declared in `parent`: beside a lib.rs or mod.rs, else in the
/// folder named after the parent's file.
fn module_file(parent: &Path, name: &str) -> Option<PathBuf> {
    let stem = parent.file_stem().unwrap();
    let dir = if stem == "lib" || stem == "mod" || stem == "main" {
        parent.parent().unwrap().to_path_buf()
    } else {
        parent.with_extension("")
    };
    [
        dir.join(format!("{name}.rs")),
        dir.join(name).join("mod.rs"),
    ]
    .into_iter()
    .find(|f| f.is_file())
}

/// Every .rs file under `dir`.
fn rust_files(dir: &Path) -> Vec<PathBuf> {
    let mut files = Vec::new();
    let mut dirs = vec![dir.to_path_buf()];
    while let Some(d) = dirs.pop() {
        for entry in std::fs::read_dir(&d).into_iter().flatten().flatten() {
            let path = entry.path();
            if path.is_dir() {
                dirs.push(path);
            } else if path.extension().is_some_and(|x| x == "rs") {
                files.push(path);
            }
        }
    }
    files
}

fn is_ident_char(c: char) -> bool {
    c.is_ascii_alphanumeric() || c == '_'
}

/// The positions just after each whole-word `word` in `text`.
fn after_words<'a>(text: &'a str, word: &'a str) -> impl Iterator<Item = &'a str> + 'a {
    text.match_indices(word).filter_map(move |(at, _)| {
        let before = text[..at].chars().next_back();
        let after = &text[at + word.len()..];
        let whole =
            !before.is_some_and(is_ident_char) && !after.starts_with(|c: char| is_ident_char(c));
        whole.then_some(after)
    })
}

/// Whether `text` has `keyword name` (whitespace between, `name` a whole word).
fn declares(text: &str, keyword: &str, name: &str) -> bool {
    after_words(text, keyword).any(|after| {
        let after = after.trim_start();
        after.starts_with(name) && !after[name.len()..].starts_with(|c: char| is_ident_char(c))
    })
}

/// Whether `text` declares `name` as an item of any kind.
fn declares_item(text: &str, name: &str) -> bool {
    let kinds = [
        "fn", "struct", "enum", "trait", "type", "const", "static", "union", "mod",
    ];
    kinds.iter().any(|k| declares(text, k, name)) || declares(text, "macro_rules!", name)
}

/// Whether `text` has `mod name {`.
fn declares_inline_mod(text: &str, name: &str) -> bool {
    after_words(text, "mod").any(|after| {
        let after = after.trim_start();
        after.starts_with(name) && after[name.len()..].trim_start().starts_with('{')
    })
}

/// Whether `text` declares a type `name` or implements one (`impl ... name`).
fn defines_type(text: &str, name: &str) -> bool {
    let kinds = ["struct", "enum", "trait", "type", "union"];
    kinds.iter().any(|k| declares(text, k, name))
        || text.lines().any(|l| {
            let l = l.trim_start();
            l.starts_with("impl") && after_words(l, name).next().is_some()
        })
}

/// Whether `text` has a method or associated item `name`.
fn declares_member(text: &str, name: &str) -> bool {
    ["fn", "const", "type"]
        .iter()
        .any(|k| declares(text, k, name))
}

/// Whether a `pub use` of `text` exports `name`: a leaf of its use tree (`a::name`,
/// `a::{b, name}`) or what one is renamed to (`a::b as name`). A glob names nothing.
fn re_exports(text: &str, name: &str) -> bool {
    let trees = after_words(text, "use").filter_map(|after| {
        let at = text.len() - after.len() - "use".len();
        // `pub use`, or `pub(crate) use` and the like.
        let before = text[..at].trim_end();
        let before = match before.strip_suffix(')') {
            Some(scoped) => scoped.rsplit_once("pub(")?.0,
            None => before.strip_suffix("pub")?,
        };
        if before.ends_with(is_ident_char) {
            return None;
        }
        Some(&after[..after.find(';')?])
    });
    trees.into_iter().any(|tree| {
        tree.split([',', '{', '}']).any(|part| {
            let exported = match part.split_once(" as ") {
                Some((_, alias)) => alias,
                None => part.rsplit("::").next().unwrap(),
            };
            exported.trim() == name
        })
    })
}

/// A small crate in a temporary folder: `files` as (path under src/, text).
#[cfg(test)]
fn temp_crate(files: &[(&str, &str)]) -> (tempfile::TempDir, PathBuf) {
    let tmp = tempfile::tempdir().expect("tempdir");
    for (path, text) in files {
        let path = tmp.path().join("src").join(path);
        std::fs::create_dir_all(path.parent().unwrap()).unwrap();
        std::fs::write(path, text).unwrap();
    }
    let lib = tmp.path().join("src/lib.rs");
    (tmp, lib)
}

#[cfg(test)]
const CRATE: &[(&str, &str)] = &[
    (
        "lib.rs",
        "//! A crate.\npub mod model;\npub mod sim;\nmod inline {\n    pub fn helper() {}\n}\n\
         pub use model::{Plant, RobotState as State};\npub use sim::run as simulate;\n\
         pub use model::lanes::Rows;\n\
         macro_rules! stamp { () => {} }\n",
    ),
    (
        "model.rs",
        "pub mod lanes;\n/// A plant; fn not_this is prose.\npub struct Plant;\n\
         pub struct RobotState;\nimpl Plant {\n    pub fn step(&mut self) {}\n    \
         pub const RATE: f64 = 1.0;\n}\n",
    ),
    (
        "model/lanes.rs",
        "pub struct Rows;\npub fn torque_for_lanes() {}\n",
    ),
    (
        "sim/mod.rs",
        "pub fn run() {}\npub(crate) static STEPS: u64 = 0;\n",
    ),
    (
        "sim/step.rs",
        "impl crate::Plant {\n    pub fn complete_step() {}\n}\n",
    ),
];

#[test]
fn modules_items_re_exports_and_methods_resolve() {
    let (_tmp, lib) = temp_crate(CRATE);
    for path in [
        "model",
        "model::Plant",
        "model::lanes",
        "model::lanes::Rows",
        "model::lanes::torque_for_lanes",
        "sim::run",
        "sim::STEPS",
        "inline::helper",
        "Plant",
        "State",
        "Rows",
        "simulate",
        "stamp",
        "Plant::step",
        "Plant::RATE",
        "model::Plant::step",
        // Implemented in another file than the one that declares it.
        "Plant::complete_step",
    ] {
        let segments: Vec<&str> = path.split("::").collect();
        assert_eq!(resolve_item(&lib, &segments), Ok(()), "{path}");
    }
}

#[test]
fn what_the_crate_does_not_have_does_not_resolve() {
    let (_tmp, lib) = temp_crate(CRATE);
    for path in [
        "Missing",
        "model::Missing",
        "missing::Plant",
        "model::lanes::Cols",
        // A middle segment of a use path is not what it exports.
        "lanes",
        "RobotState",
        "Plant::fly",
        // Named in a doc comment only.
        "model::not_this",
        "Plant::not_this",
    ] {
        let segments: Vec<&str> = path.split("::").collect();
        assert!(resolve_item(&lib, &segments).is_err(), "{path} resolved");
    }
}

#[test]
fn a_removed_file_breaks_the_paths_that_lead_through_it() {
    let (tmp, lib) = temp_crate(CRATE);
    let path = ["model", "lanes", "Rows"];
    assert_eq!(resolve_item(&lib, &path), Ok(()));
    std::fs::remove_file(tmp.path().join("src/model/lanes.rs")).unwrap();
    let err = resolve_item(&lib, &path).unwrap_err();
    assert!(
        err.contains("`mod lanes`") && err.contains("has no file"),
        "{err}"
    );
    // And a moved item: gone from where the path looks.
    std::fs::write(tmp.path().join("src/sim/mod.rs"), "pub fn start() {}\n").unwrap();
    assert!(resolve_item(&lib, &["sim", "run"]).is_err());
}

#[test]
fn repo_paths_links_and_item_paths_are_picked_from_prose_not_from_fenced_blocks() {
    let top_level = vec!["shared".to_string(), "docs".to_string(), ".ci".to_string()];
    let crates: BTreeMap<String, PathBuf> = [("shared".to_string(), PathBuf::new())].into();
    let text = "See `shared/src/ipc/qos.rs:53`, `.ci/run` and\n`python3 shared/x.py 3`, \
                [the wire](docs/WIRE.md#qos) and [site](https://x.org/a/b).\n\
                ```sh\ncat `shared/in/a/fence.rs`\n```\n\
                Not `runs/run-<scenario>/`, `target/release/tuner`, `/dev/shm`, `wire/events.rs`, \
                `shared/*.rs` or `clmr/<run_id>/state`; but `WIRE.md` and \
                ``shared::ipc::RunId::new(`x`)`` and `clmr::wire::StateSample` and \
                `plant::Plant`.\n";
    let prose = without_fenced_blocks(text);
    let (spans, rest) = code_spans(&prose);
    let paths: Vec<(usize, &str)> = spans
        .iter()
        .flat_map(|(line, span)| {
            span.split_whitespace()
                .filter_map(|w| repo_path(w, &top_level))
                .map(move |p| (*line, p))
        })
        .collect();
    assert_eq!(
        paths,
        [
            (1, "shared/src/ipc/qos.rs"),
            (1, ".ci/run"),
            (2, "shared/x.py"),
            (6, "WIRE.md")
        ]
    );
    let links: Vec<_> = link_targets(&rest)
        .into_iter()
        .filter_map(|(line, t)| link_path(t).map(|p| (line, p)))
        .collect();
    assert_eq!(links, [(2, "docs/WIRE.md")]);
    let items: Vec<&str> = spans
        .iter()
        .flat_map(|(_, span)| item_paths(span, &crates))
        .map(|(path, _)| path)
        .collect();
    assert_eq!(items, ["shared::ipc::RunId::new"]);
}
