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
        None => PathBuf::from("runs").join(default_name(label)),
    };
    std::fs::create_dir_all(&dir)
        .with_context(|| format!("cannot create output folder {}", dir.display()))?;
    Ok(dir)
}

/// `<label>-<time>-<pid>` (the docs' form): the UTC start to the second, and the process id so
/// that two runs started in the same second do not share a folder.
fn default_name(label: &str) -> String {
    let now = time::OffsetDateTime::now_utc();
    let stamp = now
        .format(time::macros::format_description!(
            "[year][month][day]-[hour][minute][second]"
        ))
        .unwrap_or_else(|_| now.unix_timestamp().to_string());
    format!("{label}-{stamp}-{}", std::process::id())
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

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_default_folder_is_named_label_time_pid() {
        let name = default_name("run-slalom");
        let pid = format!("-{}", std::process::id());
        let stamp = name
            .strip_prefix("run-slalom-")
            .and_then(|rest| rest.strip_suffix(&pid))
            .unwrap_or_else(|| panic!("{name}"));
        let (day, time) = stamp.split_once('-').unwrap_or_else(|| panic!("{name}"));
        assert_eq!((day.len(), time.len()), (8, 6), "{name}");
        assert!(
            (day.to_owned() + time).chars().all(|c| c.is_ascii_digit()),
            "{name}"
        );
    }
}
