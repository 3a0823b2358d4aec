//! Every fenced `sh` command of README.md and docs/*.md, run as written, exits as its doc says:
//! with 0, or with the code that an `exit N` in its trailing comment names. A command whose
//! trailing comment says `skip: REASON` is not run (it takes minutes, needs a second terminal,
//! a cluster or another host), and the test prints it with its reason.
//!
//! What "as written" allows:
//! - `cargo run --release -p NAME --` is the binary NAME that this `cargo test` built (`bin`):
//!   the same program, and cargo is not run inside its own test. `.ci/run` checks that the
//!   `cargo run` lines compile nothing after the workspace build.
//! - The commands run in document order, README.md first, then docs/*.md by name, in a folder
//!   of their own that links every top-level entry of the repository but `runs/`. So they read
//!   the repository's files by the same relative paths, and what they write stays there.
//! - A path with `...` in it names what an earlier command made: the newest entry of its folder
//!   that starts and ends as the path does (`runs/run-slalom-disturbed-...`).
//! - A block's `NAME=value` lines are set for the block's later commands.

use crate::common::*;
use std::path::{Path, PathBuf};
use std::process::{Command, Stdio};
use std::time::{Duration, Instant};

/// Longer than any command the docs do not mark `skip:`.
const TIMEOUT: Duration = Duration::from_secs(120);

/// One command of a doc's fenced `sh` block.
#[derive(Debug, Clone, PartialEq)]
struct DocCommand {
    doc: String,
    line: usize,
    /// The command without its trailing comment, continuation lines joined.
    text: String,
    /// The block's `NAME=value` lines above it.
    assignments: Vec<String>,
    /// The exit code the doc promises.
    exit: i32,
    /// Why the test does not run it.
    skip: Option<String>,
}

impl std::fmt::Display for DocCommand {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        write!(f, "{}:{}: {}", self.doc, self.line, self.text)
    }
}

/// The commands of every fenced `sh` block of `markdown`, in order.
fn doc_commands(doc: &str, markdown: &str) -> Vec<DocCommand> {
    let mut out = Vec::new();
    let mut in_sh = false;
    let mut assignments = Vec::new();
    // A command continued with `\` on the next lines: its first line and its text so far.
    let mut pending: Option<(usize, String)> = None;
    for (i, line) in markdown.lines().enumerate() {
        let trimmed = line.trim();
        if trimmed.starts_with("```") {
            in_sh = !in_sh && trimmed == "```sh";
            assignments.clear();
            continue;
        }
        if !in_sh {
            continue;
        }
        let (first, mut text) = pending.take().unwrap_or((i + 1, String::new()));
        text.push_str(trimmed);
        if let Some(continued) = text.strip_suffix('\\') {
            pending = Some((first, format!("{} ", continued.trim_end())));
            continue;
        }
        let (command, comment) = split_comment(&text);
        if command.is_empty() {
            continue;
        }
        if is_assignment(command) {
            assignments.push(command.to_string());
            continue;
        }
        out.push(DocCommand {
            doc: doc.to_string(),
            line: first,
            text: command.to_string(),
            assignments: assignments.clone(),
            exit: promised_exit(comment),
            skip: comment
                .split_once("skip:")
                .map(|(_, reason)| reason.trim().to_string()),
        });
    }
    out
}

/// The command and its trailing comment: from the first `#` outside quotes that starts a word.
fn split_comment(line: &str) -> (&str, &str) {
    let mut quote = None;
    let mut previous = ' ';
    for (at, c) in line.char_indices() {
        match (quote, c) {
            (None, '"' | '\'') => quote = Some(c),
            (Some(q), c) if c == q => quote = None,
            (None, '#') if previous.is_whitespace() => {
                return (line[..at].trim(), line[at + 1..].trim());
            }
            _ => {}
        }
        previous = c;
    }
    (line.trim(), "")
}

/// `NAME=value` alone on its line (a shell variable for the commands below it).
fn is_assignment(command: &str) -> bool {
    command.split_once('=').is_some_and(|(name, _)| {
        !name.is_empty() && name.chars().all(|c| c.is_ascii_uppercase() || c == '_')
    })
}

/// The `exit N` a comment promises, else 0.
fn promised_exit(comment: &str) -> i32 {
    let words: Vec<&str> = comment
        .split(|c: char| !c.is_alphanumeric())
        .filter(|w| !w.is_empty())
        .collect();
    words
        .windows(2)
        .find_map(|w| (w[0] == "exit").then(|| w[1].parse().ok()).flatten())
        .unwrap_or(0)
}

/// `cargo run --release -p NAME --` replaced by the binary NAME in `bin_dir`.
fn with_built_binaries(command: &str, bin_dir: &Path) -> String {
    let mut out = command.to_string();
    for name in ["supervisor", "tuner"] {
        let binary = bin_dir.join(name);
        out = out.replace(
            &format!("cargo run --release -p {name} --"),
            binary.to_str().expect("a UTF-8 path"),
        );
    }
    out
}

/// Every word with `...` in it replaced by the newest entry of its folder (under `cwd`) that
/// starts and ends as it does; `None` if a word matches nothing.
fn with_placeholders_filled(command: &str, cwd: &Path) -> Result<String, String> {
    let mut words = Vec::new();
    for word in command.split(' ') {
        let Some((head, tail)) = word.split_once("...") else {
            words.push(word.to_string());
            continue;
        };
        let (folder, prefix) = head.rsplit_once('/').unwrap_or((".", head));
        let (entry_tail, rest) = tail.split_once('/').unwrap_or((tail, ""));
        let newest = std::fs::read_dir(cwd.join(folder))
            .into_iter()
            .flatten()
            .flatten()
            .filter(|e| {
                let name = e.file_name().to_string_lossy().into_owned();
                name.starts_with(prefix) && name.ends_with(entry_tail)
            })
            .max_by_key(|e| e.metadata().and_then(|m| m.modified()).ok())
            .ok_or_else(|| format!("`{word}` names nothing that an earlier command made"))?;
        let mut filled = format!("{folder}/{}", newest.file_name().to_string_lossy());
        if !rest.is_empty() {
            filled = format!("{filled}/{rest}");
        }
        words.push(filled);
    }
    Ok(words.join(" "))
}

/// A folder that links every top-level entry of `root` but `runs/` and `.git`.
fn sandbox(root: &Path) -> tempfile::TempDir {
    let dir = tempfile::Builder::new()
        .prefix("doc-commands")
        .tempdir_in(env!("CARGO_TARGET_TMPDIR"))
        .expect("tempdir");
    for entry in std::fs::read_dir(root).expect("the workspace").flatten() {
        let name = entry.file_name();
        if name == "runs" || name == ".git" {
            continue;
        }
        std::os::unix::fs::symlink(entry.path(), dir.path().join(&name)).expect("symlink");
    }
    dir
}

/// Runs `command` with `sh` in `cwd`: its exit code and the end of its stderr, or why there is
/// no exit code.
fn run_in(cwd: &Path, command: &DocCommand, bin_dir: &Path) -> Result<(i32, String), String> {
    let text = with_placeholders_filled(&with_built_binaries(&command.text, bin_dir), cwd)?;
    let script = [command.assignments.clone(), vec![text]]
        .concat()
        .join("\n");
    // A file, not a pipe: a command that writes much would fill a pipe nobody reads yet.
    let stderr_path = cwd.join("doc-command.stderr");
    let stderr = std::fs::File::create(&stderr_path).map_err(|e| e.to_string())?;
    let mut child = Command::new("sh")
        .arg("-c")
        .arg(&script)
        .current_dir(cwd)
        .env("CLMR_LOG", "warn")
        .stdin(Stdio::null())
        .stdout(Stdio::null())
        .stderr(stderr)
        .spawn()
        .map_err(|e| format!("sh did not start: {e}"))?;
    let start = Instant::now();
    let status = loop {
        if let Some(status) = child.try_wait().map_err(|e| e.to_string())? {
            break status;
        }
        if start.elapsed() > TIMEOUT {
            let _ = child.kill();
            let _ = child.wait();
            return Err(format!("still running after {TIMEOUT:?}: mark it `skip:`"));
        }
        std::thread::sleep(Duration::from_millis(20));
    };
    let stderr = std::fs::read_to_string(&stderr_path).unwrap_or_default();
    let lines: Vec<&str> = stderr.lines().collect();
    let tail = lines[lines.len().saturating_sub(5)..].join("\n");
    match status.code() {
        Some(code) => Ok((code, tail)),
        None => Err(format!("killed: {status}\n{tail}")),
    }
}

/// README.md, then docs/*.md by name.
fn docs_with_commands(root: &Path) -> Vec<PathBuf> {
    let mut docs: Vec<PathBuf> = std::fs::read_dir(root.join("docs"))
        .expect("docs/")
        .flatten()
        .map(|e| e.path())
        .filter(|p| p.extension().is_some_and(|e| e == "md"))
        .collect();
    docs.sort();
    docs.insert(0, root.join("README.md"));
    docs
}

#[test]
fn every_command_of_the_docs_exits_as_its_doc_says() {
    let _machine = shared_machine();
    let root = workspace();
    let bin_dir = bin("tuner").parent().unwrap().to_path_buf();
    let cwd = sandbox(&root);
    let mut failures = Vec::new();
    let (mut ran, mut skipped) = (0, 0);
    for doc in docs_with_commands(&root) {
        let name = doc.strip_prefix(&root).unwrap().display().to_string();
        let markdown = std::fs::read_to_string(&doc).unwrap();
        for command in doc_commands(&name, &markdown) {
            if let Some(reason) = &command.skip {
                println!("skipped: {command} ({reason})");
                skipped += 1;
                continue;
            }
            ran += 1;
            let start = Instant::now();
            let result = run_in(cwd.path(), &command, &bin_dir);
            println!("{:6.1} s  {command}", start.elapsed().as_secs_f64());
            match result {
                Ok((code, _)) if code == command.exit => {}
                Ok((code, stderr)) => failures.push(format!(
                    "{command}: exit {code}, the doc says {}\n{stderr}",
                    command.exit
                )),
                Err(why) => failures.push(format!("{command}: {why}")),
            }
        }
    }
    println!("{ran} commands run, {skipped} skipped");
    assert!(ran >= 20, "the docs have commands: {ran} run");
    assert!(
        failures.is_empty(),
        "{} of {ran} doc commands did not exit as documented:\n{}",
        failures.len(),
        failures.join("\n")
    );
}

#[test]
fn a_block_gives_its_commands_with_their_line_promised_exit_and_skip() {
    let markdown = "text\n```sh\n# a comment\nPY=\"a b # c\"\ncargo run --release -p tuner -- sim \\\n  --duration 2   # ends `singular`, exit 3\nsupervisor soak   # one per run; skip: 5 min\n```\n```toml\nx = 1\n```\n";
    let commands = doc_commands("D.md", markdown);
    assert_eq!(commands.len(), 2, "{commands:#?}");
    assert_eq!(
        commands[0],
        DocCommand {
            doc: "D.md".into(),
            line: 5,
            text: "cargo run --release -p tuner -- sim --duration 2".into(),
            assignments: vec!["PY=\"a b # c\"".into()],
            exit: 3,
            skip: None,
        }
    );
    assert_eq!(commands[1].skip.as_deref(), Some("5 min"));
    assert_eq!(commands[1].exit, 0);
}

#[test]
fn a_placeholder_names_the_newest_entry_that_matches_it() {
    let dir = tempfile::tempdir().unwrap();
    let runs = dir.path().join("runs");
    for name in ["run-slalom-1", "run-paper-2", "run-slalom-3"] {
        std::fs::create_dir_all(runs.join(name)).unwrap();
        std::thread::sleep(Duration::from_millis(20));
    }
    let filled = with_placeholders_filled("replay runs/run-slalom-.../run.mcap -x", dir.path());
    assert_eq!(filled.unwrap(), "replay runs/run-slalom-3/run.mcap -x");
    let filled = with_placeholders_filled("replay runs/run-...", dir.path());
    assert_eq!(filled.unwrap(), "replay runs/run-slalom-3");
    assert!(with_placeholders_filled("replay runs/sweep-...", dir.path()).is_err());
}
