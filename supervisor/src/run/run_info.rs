//! run.json: what the run folder says of the running stack, so that `supervisor gains --run DIR`
//! finds it.

use anyhow::Context;
use std::path::Path;

/// What `run.json` in the run folder says, so `supervisor gains --run DIR` finds the stack.
#[derive(Debug, Clone, serde::Serialize, serde::Deserialize)]
pub struct RunInfo {
    pub run_id: String,
    pub supervisor_pid: u32,
    pub plant_pid: u32,
    pub controller_pid: u32,
    pub scenario: String,
    pub mode: String,
    pub law: String,
    /// `--controller-cmd`, when a user's controller runs in ours' place.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub controller_cmd: Option<String>,
}

impl RunInfo {
    /// Written whole or not at all (a sibling file renamed over it): tools and tests wait for
    /// run.json to appear and read it at once, and a restart rewrites it mid-run.
    pub fn write(&self, path: &Path) -> anyhow::Result<()> {
        let partial = path.with_extension("json.partial");
        std::fs::write(&partial, serde_json::to_string_pretty(self)? + "\n")?;
        std::fs::rename(&partial, path).with_context(|| format!("cannot write {}", path.display()))
    }
}

/// The run.json of the run folder `dir`.
pub fn read_run_info(dir: &Path) -> anyhow::Result<RunInfo> {
    let path = dir.join("run.json");
    let text = std::fs::read_to_string(&path)
        .with_context(|| format!("cannot read {}", path.display()))?;
    serde_json::from_str(&text).with_context(|| format!("{} is not a run.json", path.display()))
}
