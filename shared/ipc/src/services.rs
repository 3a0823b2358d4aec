//! Run isolation and naming (module docs, *Services*): the run id, the four topics and their
//! service names, and the iceoryx2 config of a run.

use iceoryx2::prelude::*;

use super::error::{iox, IpcError};
use contract::codes::variant_array;
use strum::{EnumCount, VariantArray};

/// The iceoryx2 service variant used by every process: inter-process, single-threaded ports.
pub type Svc = iceoryx2::service::ipc::Service;

/// A node of the stack, so processes need not name iceoryx2 types.
pub type StackNode = Node<Svc>;

/// Environment variable that sets the iceoryx2 log level (`trace`, `debug`, `info`, `warn`,
/// `error`, `fatal`). Default: `error`, because iceoryx2 warns on harmless conditions (no config
/// file, ...) and the processes' own logs are the ones to read.
pub const LOG_ENV: &str = "CLMR_IOX2_LOG";

/// First component of every service name.
pub const SERVICE_ROOT: &str = "clmr";

/// Start of every iceoryx2 file prefix; the full prefix is `clmr_<run_id>_`.
pub const PREFIX_ROOT: &str = "clmr_";

/// Longest accepted run id (iceoryx2 port names, prefixes and file names stay well in bounds).
pub const MAX_RUN_ID_LEN: usize = 48;

/// The id of one run of the stack; it scopes every service name and iceoryx2 file.
#[derive(Debug, Clone, PartialEq, Eq, Hash)]
pub struct RunId(String);

impl RunId {
    /// Accepts 1 to [`MAX_RUN_ID_LEN`] ASCII letters, digits and `-`. No `_` (it delimits the
    /// run id in file prefixes, so leftovers can be attributed to their run), no `/`.
    pub fn new(id: &str) -> Result<Self, IpcError> {
        let bad = |reason| IpcError::InvalidRunId {
            id: id.to_owned(),
            reason,
        };
        if id.is_empty() {
            return Err(bad("empty"));
        }
        if id.len() > MAX_RUN_ID_LEN {
            return Err(bad("longer than 48 characters"));
        }
        if !id.bytes().all(|b| b.is_ascii_alphanumeric() || b == b'-') {
            return Err(bad("only ASCII letters, digits and '-' are allowed"));
        }
        Ok(Self(id.to_owned()))
    }

    /// A fresh id, unique on this machine: wall-clock seconds (hex) and the pid.
    pub fn generate() -> Self {
        let secs = std::time::SystemTime::now()
            .duration_since(std::time::UNIX_EPOCH)
            .map(|d| d.as_secs())
            .unwrap_or(0);
        Self(format!("{secs:x}-{}", std::process::id()))
    }

    /// The id.
    pub fn as_str(&self) -> &str {
        &self.0
    }

    /// The iceoryx2 file prefix of this run: `clmr_<run_id>_`.
    pub fn prefix(&self) -> String {
        format!("{PREFIX_ROOT}{}_", self.0)
    }
}

impl std::fmt::Display for RunId {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(&self.0)
    }
}

impl std::str::FromStr for RunId {
    type Err = IpcError;

    fn from_str(s: &str) -> Result<Self, Self::Err> {
        Self::new(s)
    }
}

/// The four topics of the stack; the lower-case name is the last component of the service
/// name.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    strum::VariantArray,
    strum::EnumCount,
    strum::IntoStaticStr,
)]
#[strum(serialize_all = "lowercase")]
pub enum Topic {
    /// Plant state samples.
    State,
    /// Controller torque samples.
    Torque,
    /// Gain-set handovers.
    Gains,
    /// Lifecycle, fault and refusal events.
    Events,
}

impl Topic {
    /// Every topic.
    pub const ALL: [Topic; Topic::COUNT] = variant_array(Topic::VARIANTS);

    /// Last component of the service name.
    pub fn as_str(self) -> &'static str {
        self.into()
    }
}

/// The service name of `topic` in `run`: `clmr/<run_id>/<topic>` (pub-sub and event service).
pub fn service_name(run: &RunId, topic: Topic) -> String {
    format!("{SERVICE_ROOT}/{}/{}", run.as_str(), topic.as_str())
}

/// Sets the iceoryx2 log level from [`LOG_ENV`] (default `error`). Call once, first thing.
pub fn init_logging() {
    let level = match std::env::var(LOG_ENV)
        .map(|s| s.to_ascii_lowercase())
        .as_deref()
    {
        Ok("trace") => LogLevel::Trace,
        Ok("debug") => LogLevel::Debug,
        Ok("info") => LogLevel::Info,
        Ok("warn") | Ok("warning") => LogLevel::Warn,
        Ok("fatal") => LogLevel::Fatal,
        _ => LogLevel::Error,
    };
    set_log_level(level);
}

/// The iceoryx2 config of `run`: defaults (not a config file found on the machine, so every
/// process and CI behave alike) with the run's prefix and dead-node cleanup switched on.
pub fn config(run: &RunId) -> Result<Config, IpcError> {
    config_for_prefix(&run.prefix())
}

pub(super) fn config_for_prefix(prefix: &str) -> Result<Config, IpcError> {
    let mut cfg = Config::default();
    cfg.global.prefix = FileName::new(prefix.as_bytes())
        .map_err(iox(format!("prefix {prefix:?} is not a valid file name")))?;
    cfg.global.node.cleanup_dead_nodes_on_creation = true;
    cfg.global.node.cleanup_dead_nodes_on_destruction = true;
    cfg.global.service.cleanup_dead_nodes_on_open = true;
    Ok(cfg)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn run_ids() {
        assert!(RunId::new("abc-123").is_ok());
        assert!(RunId::new("").is_err());
        assert!(RunId::new("a_b").is_err());
        assert!(RunId::new("a/b").is_err());
        assert!(RunId::new(&"x".repeat(49)).is_err());
        let g = RunId::generate();
        assert!(RunId::new(g.as_str()).is_ok());
        assert_eq!(RunId::new("r1").unwrap().prefix(), "clmr_r1_");
        assert_eq!(
            service_name(&RunId::new("r1").unwrap(), Topic::Torque),
            "clmr/r1/torque"
        );
        assert_eq!(
            Topic::ALL.map(Topic::as_str),
            ["state", "torque", "gains", "events"]
        );
    }
}
