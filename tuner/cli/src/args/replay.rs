//! `tuner replay RUN_DIR|FILE.mcap`.

use clap::Args;
use contract::inputs::COMMAND_LINE;
use contract::{ConfigError, LawKind, SchedulerKind};
use flags::{gains_from_flags, SchedulerArgs};
use std::path::PathBuf;
use tuner_core::replay::{ReplacementGains, ReplayRequest};

#[derive(Debug, Args)]
pub struct ReplayArgs {
    /// A run folder of `supervisor run` (its run.mcap), or an MCAP file.
    pub run: PathBuf,
    /// Replace the recorded law (sc, sc-discrete, pi, smc); the recorded gains stay unless
    /// --gains, --gains-file or --fuzzy replace them too.
    #[arg(long)]
    pub law: Option<LawKind>,
    /// Replace the recorded gains with one set k1,k2,t1,t2 for every cycle.
    #[arg(long, conflicts_with = "gains_file", allow_hyphen_values = true)]
    pub gains: Option<String>,
    /// Replace the recorded gains with a gain file's set (TOML with k1, k2, t1, t2).
    #[arg(long)]
    pub gains_file: Option<PathBuf>,
    #[command(flatten)]
    pub scheduler: SchedulerArgs,
    /// The largest |Δτ| (N·m) that still counts as the same torque; 0 asks for bit for bit.
    #[arg(long, default_value_t = 0.0, allow_negative_numbers = true)]
    pub tolerance: f64,
    /// Write replay.json and replay.png (recorded against replayed torques) into this folder.
    #[arg(long)]
    pub out: Option<PathBuf>,
    /// Print replay.json's object instead of the summary.
    #[arg(long)]
    pub json: bool,
}

impl ReplayArgs {
    /// The flags on their own; the gains' check against the recorded law and period waits for
    /// the recording.
    pub fn resolve(&self) -> Result<ReplayRequest, ConfigError> {
        if !(self.tolerance.is_finite() && self.tolerance >= 0.0) {
            return Err(ConfigError::new(
                COMMAND_LINE,
                "--tolerance",
                format!(
                    "is {}; it must be a finite number of N·m >= 0",
                    self.tolerance
                ),
            ));
        }
        let gains = gains_from_flags(self.gains.as_deref(), self.gains_file.as_deref())?
            .map(|(gains, _, file)| ReplacementGains { gains, file });
        Ok(ReplayRequest {
            run: self.run.clone(),
            law: self.law,
            gains,
            scheduler: self.scheduler.choice(SchedulerKind::Fixed)?,
            tolerance: self.tolerance,
            out: self.out.clone(),
            json: self.json,
        })
    }
}
