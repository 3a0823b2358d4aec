//! `supervisor gains`: its flags, resolved into a [`GainsRequest`].

use clap::Args;
use contract::{ConfigError, GainFile, GainSet, COMMAND_LINE};
use flags::whole;
use ipc::RunId;
use output::run_folder::{report_json, REPORT_FILE};
use std::path::{Path, PathBuf};
use std::time::Duration;
use supervisor_core::handover::GainsRequest;
use supervisor_core::run::read_run_info;

#[derive(Debug, Clone, Args)]
pub struct GainsArgs {
    /// The run folder printed by `supervisor run`, or its run id.
    #[arg(long)]
    pub run: String,
    /// k1,k2,t1,t2
    #[arg(long, conflicts_with = "gains_file", allow_hyphen_values = true)]
    pub gains: Option<String>,
    /// A gain file (e.g. from `tuner gwo`).
    #[arg(long)]
    pub gains_file: Option<PathBuf>,
    /// Apply as is, without re-initialising the integral (σ may jump).
    #[arg(long)]
    pub no_bumpless: bool,
    /// Send without checking here first (to exercise the controller's own refusal).
    #[arg(long, hide = true)]
    pub unchecked: bool,
    /// How long to wait for the controller's answer (ms).
    #[arg(long, default_value_t = 3000, value_parser = whole::<u64>, allow_negative_numbers = true)]
    pub timeout_ms: u64,
}

impl GainsArgs {
    /// The gain set first, then the run: a bad set is refused before any run is looked up.
    pub fn request(&self) -> anyhow::Result<GainsRequest> {
        let gains = self.gain_list()?;
        let run_id = run_id_of(&self.run)?;
        Ok(GainsRequest {
            run_id,
            gains,
            bumpless: !self.no_bumpless,
            timeout: Duration::from_millis(self.timeout_ms),
        })
    }

    fn gain_list(&self) -> Result<[f64; 4], ConfigError> {
        match (&self.gains, &self.gains_file) {
            (Some(list), _) if self.unchecked => raw_list(list),
            (Some(list), _) => GainSet::parse_list(list)
                .map(|g| g.to_array())
                .map_err(|e| {
                    ConfigError::new(COMMAND_LINE, format!("--gains {}", e.field), e.reason)
                }),
            (None, Some(path)) => GainFile::load(path).map(|f| f.gains().to_array()),
            (None, None) => Err(ConfigError::new(
                COMMAND_LINE,
                "--gains",
                "give --gains k1,k2,t1,t2 or --gains-file FILE",
            )),
        }
    }
}

/// `--gains` with `--unchecked`: four numbers, whatever their values.
fn raw_list(text: &str) -> Result<[f64; 4], ConfigError> {
    let parts: Vec<&str> = text.split(',').map(str::trim).collect();
    if parts.len() != 4 {
        return Err(ConfigError::new(
            COMMAND_LINE,
            "--gains",
            "expected k1,k2,t1,t2",
        ));
    }
    let mut out = [0.0; 4];
    for (i, p) in parts.iter().enumerate() {
        out[i] = p.parse().map_err(|_| {
            ConfigError::new(
                COMMAND_LINE,
                format!("--gains {}", ["k1", "k2", "t1", "t2"][i]),
                format!("`{p}` is not a number"),
            )
        })?;
    }
    Ok(out)
}

/// `--run`: a run folder (its run.json names the run) or a run id. A folder whose run has ended
/// is refused at once, without a visit to the run's shared memory.
fn run_id_of(run: &str) -> anyhow::Result<RunId> {
    let path = Path::new(run);
    if path.is_dir() {
        refuse_a_finished_run(path)?;
        let info = read_run_info(path)?;
        return Ok(RunId::new(&info.run_id)?);
    }
    RunId::new(run).map_err(|e| {
        ConfigError::new(
            COMMAND_LINE,
            "--run",
            format!("`{run}` is neither a run folder nor a run id: {e}"),
        )
        .into()
    })
}

/// The supervisor writes report.json when the run has ended, and only then.
fn refuse_a_finished_run(dir: &Path) -> Result<(), ConfigError> {
    if !dir.join(REPORT_FILE).exists() {
        return Ok(());
    }
    let says = match report_json(dir) {
        Ok(report) => {
            let outcome = &report["outcome"];
            format!(
                "its {REPORT_FILE} says it ended `{}` at {} s",
                outcome["status"].as_str().unwrap_or("?"),
                outcome["t_s"]
            )
        }
        Err(err) => format!("it has a {REPORT_FILE}, written when a run ends ({err})"),
    };
    Err(ConfigError::new(
        COMMAND_LINE,
        "--run",
        format!(
            "{} is a run that has finished: {says}; a gain set goes to a run that is still going",
            dir.display()
        ),
    ))
}

#[cfg(test)]
mod tests {
    use super::*;
    use clap::Parser;

    #[derive(Debug, Parser)]
    struct Gains {
        #[command(flatten)]
        args: GainsArgs,
    }

    fn request(args: &[&str]) -> anyhow::Result<GainsRequest> {
        let argv = ["gains", "--run", "r1"]
            .into_iter()
            .chain(args.iter().copied());
        Gains::try_parse_from(argv).unwrap().args.request()
    }

    #[test]
    fn the_request_carries_the_set_the_run_and_the_options() {
        let sent = request(&["--gains", "455,497,0.004,0.003"]).unwrap();
        assert_eq!(sent.run_id.to_string(), "r1");
        assert_eq!(sent.gains, [455.0, 497.0, 0.004, 0.003]);
        assert!(sent.bumpless);
        assert_eq!(sent.timeout, Duration::from_millis(3000));
        let raw = request(&[
            "--gains",
            "1,2,-3,0",
            "--unchecked",
            "--no-bumpless",
            "--timeout-ms",
            "50",
        ])
        .unwrap();
        assert_eq!(raw.gains, [1.0, 2.0, -3.0, 0.0]);
        assert!(!raw.bumpless);
        assert_eq!(raw.timeout, Duration::from_millis(50));
    }

    #[test]
    fn a_finished_run_is_refused_by_its_report_before_any_ipc() {
        let dir = tempfile::tempdir().unwrap();
        let run = dir.path().to_str().unwrap();
        std::fs::write(
            dir.path().join("report.json"),
            r#"{"outcome": {"status": "completed", "message": "completed 2000 periods", "t_s": 2.0}}"#,
        )
        .unwrap();
        let args = ["gains", "--run", run, "--gains", "455,497,0.004,0.003"];
        let err = Gains::try_parse_from(args)
            .unwrap()
            .args
            .request()
            .unwrap_err();
        let err = err
            .downcast_ref::<ConfigError>()
            .expect("bad input, exit 2");
        assert_eq!(
            err.to_string(),
            format!(
                "command line: field `--run`: {run} is a run that has finished: its report.json \
                 says it ended `completed` at 2.0 s; a gain set goes to a run that is still going"
            )
        );
        std::fs::write(dir.path().join("report.json"), "{").unwrap();
        let err = Gains::try_parse_from(args)
            .unwrap()
            .args
            .request()
            .unwrap_err();
        assert!(
            err.to_string()
                .contains("is a run that has finished: it has a report.json"),
            "{err}"
        );
    }

    #[test]
    fn a_set_the_laws_refuse_is_refused_here_naming_the_flag() {
        let err = request(&["--gains", "1,2,-3,0"]).unwrap_err();
        let err = err.downcast_ref::<ConfigError>().unwrap();
        assert!(err.field.starts_with("--gains"), "{err}");
    }
}
