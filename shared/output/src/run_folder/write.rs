//! A run folder written: report.json, trace.csv and the PNG plots.

use super::{REPORT_FILE, TRACE_FILE};
use anyhow::Context;
use contract::{Report, TraceRow};
use std::path::{Path, PathBuf};

/// Which of the optional outputs to write.
#[derive(Debug, Clone, Copy)]
pub struct OutputOptions {
    pub trace: bool,
    pub plots: bool,
}

/// Paths written by [`write_run`].
#[derive(Debug, Clone, Default)]
pub struct RunFiles {
    pub dir: PathBuf,
    pub report: PathBuf,
    pub trace: Option<PathBuf>,
    pub plots: Vec<PathBuf>,
}

/// A fresh folder under `runs/` named after what ran and when, unless the user gave one.
pub fn run_directory(out: Option<&Path>, label: &str) -> anyhow::Result<PathBuf> {
    let dir = match out {
        Some(dir) => dir.to_path_buf(),
        None => {
            let now = time::OffsetDateTime::now_utc();
            let stamp = now
                .format(time::macros::format_description!(
                    "[year][month][day]-[hour][minute][second]"
                ))
                .unwrap_or_else(|_| now.unix_timestamp().to_string());
            PathBuf::from("runs").join(format!("{label}-{stamp}-{}", std::process::id()))
        }
    };
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    Ok(dir)
}

/// Writes the report, then the trace, then the plots: the report is the part nobody may lose.
pub fn write_run(
    dir: &Path,
    report: &Report,
    rows: &[TraceRow],
    options: OutputOptions,
) -> anyhow::Result<RunFiles> {
    let mut files = RunFiles {
        dir: dir.to_path_buf(),
        report: dir.join(REPORT_FILE),
        ..Default::default()
    };
    report
        .write(&files.report)
        .with_context(|| format!("cannot write {}", files.report.display()))?;
    if options.trace {
        let path = dir.join(TRACE_FILE);
        contract::trace::write_trace(&path, rows)
            .with_context(|| format!("cannot write {}", path.display()))?;
        files.trace = Some(path);
    }
    if options.plots && !rows.is_empty() {
        let title = format!(
            "{} / {} ({})",
            report.scenario, report.law, report.scheduler
        );
        files.plots = crate::plots::write_run_plots(dir, rows, &title)
            .with_context(|| format!("cannot write plots into {}", dir.display()))?;
    }
    Ok(files)
}
