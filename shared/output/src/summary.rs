//! The short summary both binaries print after a run: the metrics table, the faults.

use contract::report::FaultRecord;
use contract::Report;

/// One line per fault of the run: when it struck, was detected and recovered.
pub fn print_faults(faults: &[FaultRecord]) {
    let ms = |v: Option<f64>| {
        v.map(|v| format!("{v:.1} ms"))
            .unwrap_or_else(|| "—".into())
    };
    for f in faults {
        println!(
            "fault {:<18} at {:>7.3} s: detected after {:>10}, recovered after {:>10}",
            f.kind,
            f.at_s,
            ms(f.detected_after_ms),
            ms(f.recovered_after_ms)
        );
    }
}

/// The short table printed after every run.
pub fn print_summary(report: &Report) {
    let m = &report.metrics;
    println!(
        "{} | law {} | {} | gains {} | outcome {} after {} periods ({:.3} s)",
        report.scenario,
        report.law,
        report.scheduler,
        report.initial_gains,
        report.outcome.status.name(),
        report.cycles,
        report.outcome.t_s
    );
    println!(
        "{:<8} {:>11} {:>11} {:>11} {:>11} {:>11} {:>11} {:>9} {:>9}",
        "channel", "mean|e|", "max|e|", "ISE", "ITSE", "IAE", "ITAE", "rise s", "settle s"
    );
    for (name, c) in [("v", &m.v), ("psi_dot", &m.psi_dot)] {
        let [mean, max, ise, itse, iae, itae] = c.error_measures();
        println!(
            "{:<8} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>11.4e} {:>9} {:>9}",
            name,
            mean,
            max,
            ise,
            itse,
            iae,
            itae,
            optional_seconds(c.rise_time_s),
            optional_seconds(c.settling_time_s)
        );
    }
    println!(
        "torque peak [{:.4e}, {:.4e}] N·m, total variation [{:.4e}, {:.4e}] N·m/s, Lyapunov {:.3e} -> {:.3e}",
        m.torque.peak[0],
        m.torque.peak[1],
        m.torque.total_variation_per_s[0],
        m.torque.total_variation_per_s[1],
        m.lyapunov.initial,
        m.lyapunov.final_value
    );
}

/// A timing figure in µs as the summary prints it, and the latency plot's legend quotes it.
pub fn micros(us: f64) -> String {
    format!("{us:.1}")
}

pub fn optional_seconds(t: Option<f64>) -> String {
    t.map(|t| format!("{t:.3}"))
        .unwrap_or_else(|| "-".to_string())
}
