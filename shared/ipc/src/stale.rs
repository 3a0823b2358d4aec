//! Cleanup of what killed processes of other runs left behind (module docs, *Stale resources*):
//! their dead nodes, through iceoryx2, and their orphaned management segments in /dev/shm; and
//! of what a run that ended cleanly would otherwise leave: its own management segment.

use std::path::{Path, PathBuf};
use std::time::Duration;

use iceoryx2::prelude::*;
use nix::sys::mman::shm_unlink;

use super::services::{config_for_prefix, RunId, Svc, PREFIX_ROOT};

/// What [`cleanup_stale_runs`] removed.
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq)]
pub struct StaleCleanup {
    /// Dead nodes whose resources were removed.
    pub dead_nodes: u64,
    /// Dead nodes that could not be removed (permissions, another process cleaning).
    pub failed: u64,
    /// Orphaned per-prefix management segments removed from /dev/shm.
    pub segments: u64,
}

/// How old the last files of a run without nodes must be before another run removes them: a
/// run that is just starting (its management segment created, its first node not yet listed) is
/// never touched. [`STALE_AGE_ENV`] overrides it (seconds), e.g. for a test.
pub const STALE_RUN_AGE: Duration = Duration::from_secs(60);

/// Environment variable that overrides [`STALE_RUN_AGE`], in seconds (`CLMR_STALE_AGE_S=0`).
pub const STALE_AGE_ENV: &str = "CLMR_STALE_AGE_S";

/// [`STALE_RUN_AGE`], or what [`STALE_AGE_ENV`] says if it is a number of seconds >= 0.
pub fn stale_run_age() -> Duration {
    stale_age_from(std::env::var(STALE_AGE_ENV).ok().as_deref())
}

/// The stale age a value of [`STALE_AGE_ENV`] sets; [`STALE_RUN_AGE`] for none or a bad one.
fn stale_age_from(seconds: Option<&str>) -> Duration {
    seconds
        .and_then(|s| s.trim().parse::<f64>().ok())
        .and_then(|s| Duration::try_from_secs_f64(s).ok())
        .unwrap_or(STALE_RUN_AGE)
}

/// Where POSIX shared memory lives on Linux.
const SHM_DIR: &str = "/dev/shm";

/// The iceoryx2 directory of node files (under its root, /tmp/iceoryx2 by default).
fn node_dir() -> PathBuf {
    let node_dir = Config::default().global.node_dir();
    PathBuf::from(node_dir.as_string().to_string())
}

/// Removes what killed processes of *other* runs left behind (their prefix differs, so iceoryx2's
/// own cleanup at node creation never sees them): dead nodes of every `clmr_` prefix found in
/// the iceoryx2 node directory, through iceoryx2's `Node::list` / `DeadNodeView`, and then the
/// segments in /dev/shm (the persistent `global_mgmt` one, and anything else iceoryx2 could not
/// remove) of prefixes that have no node left and whose every segment is older than
/// [`stale_run_age`] (so a run that is just starting is never touched).
///
/// Best effort and Linux-specific (/dev/shm); never fails, returns what it did.
pub fn cleanup_stale_runs(own: Option<&RunId>) -> StaleCleanup {
    let mut out = StaleCleanup::default();
    let own_prefix = own.map(RunId::prefix);
    let node_dir = node_dir();
    let stale_age = stale_run_age();

    let mut prefixes_with_nodes = std::collections::BTreeSet::new();
    if let Ok(entries) = std::fs::read_dir(&node_dir) {
        for entry in entries.flatten() {
            let name = entry.file_name();
            let name = name.to_string_lossy();
            if let Some(prefix) = run_prefix_of(&name) {
                prefixes_with_nodes.insert(prefix.to_owned());
            }
        }
    }
    for prefix in &prefixes_with_nodes {
        if Some(prefix) == own_prefix.as_ref() {
            continue;
        }
        let Ok(cfg) = config_for_prefix(prefix) else {
            continue;
        };
        let _ = Node::<Svc>::list(&cfg, |state| {
            if let NodeState::Dead(view) = state {
                match view.try_remove_stale_resources() {
                    Ok(()) => out.dead_nodes += 1,
                    Err(_) => out.failed += 1,
                }
            }
            CallbackProgression::Continue
        });
    }

    // Per-prefix management segments: remove those of runs that have nothing else left.
    let Ok(entries) = std::fs::read_dir(SHM_DIR) else {
        return out;
    };
    let mut segments: std::collections::BTreeMap<String, Vec<(String, bool)>> = Default::default();
    for entry in entries.flatten() {
        let name = entry.file_name().to_string_lossy().into_owned();
        if let Some(prefix) = run_prefix_of(&name) {
            let old = entry
                .metadata()
                .and_then(|m| m.modified())
                .ok()
                .and_then(|t| t.elapsed().ok())
                .is_some_and(|age| age >= stale_age);
            segments
                .entry(prefix.to_owned())
                .or_default()
                .push((name, old));
        }
    }
    let still_has_nodes = |prefix: &str| {
        std::fs::read_dir(&node_dir).is_ok_and(|mut it| {
            it.any(|e| e.is_ok_and(|e| e.file_name().to_string_lossy().starts_with(prefix)))
        })
    };
    for (prefix, files) in segments {
        if Some(&prefix) == own_prefix.as_ref() || still_has_nodes(&prefix) {
            continue;
        }
        if files.iter().all(|(_, old)| *old) {
            for (name, _) in &files {
                if shm_unlink(format!("/{name}").as_str()).is_ok() {
                    out.segments += 1;
                }
            }
        }
    }
    out
}

/// Removes what a run that has ended leaves of itself: the dead nodes of its prefix (a killed
/// controller whose replacement never came) and the per-prefix management segment iceoryx2
/// keeps in /dev/shm even after every node of the prefix is gone (its node counter). Returns
/// what is still there afterwards: the paths of every file and shared-memory segment of the
/// prefix (none, after a clean run).
///
/// # When to call
/// Once every process of the run has dropped its node (the supervisor, after its children
/// have exited and its own node is gone): iceoryx2 reads the segment only when it creates a node.
pub fn remove_run_leftovers(run: &RunId) -> Vec<PathBuf> {
    let prefix = run.prefix();
    if let Ok(cfg) = config_for_prefix(&prefix) {
        let _ = Node::<Svc>::list(&cfg, |state| {
            if let NodeState::Dead(view) = state {
                let _ = view.try_remove_stale_resources();
            }
            CallbackProgression::Continue
        });
    }
    for path in files_of_prefix(Path::new(SHM_DIR), &prefix) {
        let name = path.file_name().map(|n| n.to_string_lossy().into_owned());
        if let Some(name) = name.filter(|n| n.ends_with(".global_mgmt")) {
            let _ = shm_unlink(format!("/{name}").as_str());
        }
    }
    run_files(run)
}

/// Whether a process of `run` other than dead ones still has a node: one that is alive, or one
/// this process cannot tell (another user's, or half made).
pub fn run_has_live_nodes(run: &RunId) -> bool {
    let Ok(cfg) = config_for_prefix(&run.prefix()) else {
        return false;
    };
    let mut live = false;
    let _ = Node::<Svc>::list(&cfg, |state| {
        live |= !matches!(state, NodeState::Dead(_));
        CallbackProgression::Continue
    });
    live
}

/// [`remove_run_leftovers`] for a run nobody is in any more: a visitor of a run that has ended
/// (`supervisor gains` on a finished run) must not leave the segment its node re-created, and
/// must not take the one of a run still going. Returns whether the run had no live node, and
/// what is still there of it.
pub fn remove_leftovers_if_ended(run: &RunId) -> (bool, Vec<PathBuf>) {
    if run_has_live_nodes(run) {
        return (false, run_files(run));
    }
    (true, remove_run_leftovers(run))
}

/// Every file and shared-memory segment of `run`'s prefix: in /dev/shm and anywhere under the
/// iceoryx2 root (node directories are named by node id, their files by prefix).
pub fn run_files(run: &RunId) -> Vec<PathBuf> {
    let prefix = run.prefix();
    let root = node_dir()
        .parent()
        .map(Path::to_owned)
        .unwrap_or_else(|| PathBuf::from("/tmp/iceoryx2"));
    let mut found = files_of_prefix(Path::new(SHM_DIR), &prefix);
    let mut dirs = vec![root];
    while let Some(dir) = dirs.pop() {
        let Ok(entries) = std::fs::read_dir(&dir) else {
            continue;
        };
        for entry in entries.flatten() {
            let path = entry.path();
            if entry.file_type().is_ok_and(|t| t.is_dir()) {
                dirs.push(path);
            } else if entry.file_name().to_string_lossy().starts_with(&prefix) {
                found.push(path);
            }
        }
    }
    found.sort();
    found
}

/// Entries of `dir` (not recursive) whose name starts with `prefix`.
fn files_of_prefix(dir: &Path, prefix: &str) -> Vec<PathBuf> {
    std::fs::read_dir(dir)
        .map(|entries| {
            entries
                .flatten()
                .filter(|e| e.file_name().to_string_lossy().starts_with(prefix))
                .map(|e| e.path())
                .collect()
        })
        .unwrap_or_default()
}

/// Makes `run`'s management segment user-only. iceoryx2 0.10 creates it with global access
/// (`enable_global_access(true)` in node/global_management_segment.rs, then fchmod 0666, which
/// no umask narrows); every other file of a run is already user-only (0600 or 0400).
pub fn restrict_management_segment(run: &RunId) {
    use std::os::unix::fs::{MetadataExt, PermissionsExt};
    for path in files_of_prefix(Path::new(SHM_DIR), &run.prefix()) {
        let is_mgmt = path.to_string_lossy().ends_with(".global_mgmt");
        let open_to_others = std::fs::metadata(&path).is_ok_and(|m| m.mode() & 0o077 != 0);
        if is_mgmt && open_to_others {
            let _ = std::fs::set_permissions(&path, std::fs::Permissions::from_mode(0o600));
        }
    }
}

/// `clmr_<run>_` if `file_name` starts with a run prefix.
fn run_prefix_of(file_name: &str) -> Option<&str> {
    let rest = file_name.strip_prefix(PREFIX_ROOT)?;
    let end = rest.find('_')?;
    RunId::new(&rest[..end]).ok()?;
    Some(&file_name[..PREFIX_ROOT.len() + end + 1])
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_stale_age_is_the_constant_unless_the_environment_says_otherwise() {
        assert_eq!(stale_age_from(None), STALE_RUN_AGE);
        assert_eq!(stale_age_from(Some("0.5")), Duration::from_millis(500));
        assert_eq!(stale_age_from(Some(" 0 ")), Duration::ZERO);
        assert_eq!(stale_age_from(Some("-1")), STALE_RUN_AGE);
        assert_eq!(stale_age_from(Some("soon")), STALE_RUN_AGE);
    }

    #[test]
    fn a_run_s_files_go_only_once_its_last_node_has() {
        let run = RunId::new(&format!("stale-test-{}", std::process::id())).unwrap();
        let node = crate::create_node(&run, wire::Role::Supervisor).unwrap();
        assert!(run_has_live_nodes(&run));
        let (ended, left) = remove_leftovers_if_ended(&run);
        assert!(!ended, "a live node keeps its run");
        assert!(
            left.iter()
                .any(|f| f.to_string_lossy().ends_with(".global_mgmt")),
            "{left:?}"
        );
        drop(node);
        assert!(!run_has_live_nodes(&run));
        assert_eq!(remove_leftovers_if_ended(&run), (true, Vec::new()));
    }

    #[test]
    fn prefix_parsing() {
        assert_eq!(run_prefix_of("clmr_r1_123.node_monitor"), Some("clmr_r1_"));
        assert_eq!(run_prefix_of("clmr_a-b_x.global_mgmt"), Some("clmr_a-b_"));
        assert_eq!(run_prefix_of("iox2_123"), None);
        assert_eq!(run_prefix_of("clmr_noend"), None);
    }
}
