//! trace.csv (docs/DESIGN.md §7): one row per control period, the same for offline and process runs.

use crate::control::ControlOutput;
use std::io::{self, Write};

/// The header, exactly as the contract gives it.
pub const TRACE_HEADER: &str =
    "t,x,y,theta,psi,v,psi_dot,v_d,psi_dot_d,e_v,e_psi_dot,tau1,tau2,sigma1,sigma2,k1,k2,t1,t2,d1,d2";

/// One period: the state at t, the reference, the torque computed from that state, the macro
/// variables and gains that produced it, and the disturbance acting at t.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TraceRow {
    pub t: f64,
    /// x, y, θ, ψ.
    pub pose: [f64; 4],
    pub v: [f64; 2],
    pub v_d: [f64; 2],
    pub e: [f64; 2],
    pub tau: [f64; 2],
    pub sigma: [f64; 2],
    pub gains: [f64; 4],
    pub d: [f64; 2],
}

impl TraceRow {
    /// The row of one cycle: the plant's state at t_k (pose q, velocities V, disturbance d) and
    /// the controller's answer to it. The offline loop and the supervisor both build their rows
    /// here, which is what makes a lockstep trace equal an offline one.
    #[inline]
    pub fn of_cycle(t: f64, q: &[f64; 5], v: [f64; 2], d: [f64; 2], out: &ControlOutput) -> Self {
        TraceRow {
            t,
            pose: [q[0], q[1], q[2], q[3]],
            v,
            v_d: out.v_d,
            e: out.e,
            tau: out.tau,
            sigma: out.sigma,
            gains: out.gains.to_array(),
            d,
        }
    }

    pub fn values(&self) -> [f64; 21] {
        let p = &self.pose;
        let g = &self.gains;
        [
            self.t,
            p[0],
            p[1],
            p[2],
            p[3],
            self.v[0],
            self.v[1],
            self.v_d[0],
            self.v_d[1],
            self.e[0],
            self.e[1],
            self.tau[0],
            self.tau[1],
            self.sigma[0],
            self.sigma[1],
            g[0],
            g[1],
            g[2],
            g[3],
            self.d[0],
            self.d[1],
        ]
    }

    /// True when every value is finite: rows that are not never reach a file.
    pub fn is_finite(&self) -> bool {
        self.values().iter().all(|v| v.is_finite())
    }
}

/// Writes rows with the shortest representation that reads back to the same f64, so two runs
/// compare equal as text exactly when they are equal as numbers.
pub struct TraceWriter<W: Write> {
    out: W,
    line: String,
}

impl<W: Write> TraceWriter<W> {
    pub fn new(mut out: W) -> io::Result<Self> {
        writeln!(out, "{TRACE_HEADER}")?;
        Ok(Self {
            out,
            line: String::with_capacity(512),
        })
    }

    pub fn write(&mut self, row: &TraceRow) -> io::Result<()> {
        use std::fmt::Write as _;
        self.line.clear();
        for (i, v) in row.values().iter().enumerate() {
            if i > 0 {
                self.line.push(',');
            }
            // A non-finite value is a bug upstream; refuse it rather than write it.
            if !v.is_finite() {
                return Err(io::Error::new(
                    io::ErrorKind::InvalidData,
                    format!(
                        "trace row at t = {} has a non-finite value in column {i}",
                        row.t
                    ),
                ));
            }
            let _ = write!(self.line, "{v}");
        }
        self.line.push('\n');
        self.out.write_all(self.line.as_bytes())
    }

    pub fn finish(mut self) -> io::Result<W> {
        self.out.flush()?;
        Ok(self.out)
    }
}

/// Writes a whole trace to `path`.
pub fn write_trace(path: &std::path::Path, rows: &[TraceRow]) -> io::Result<()> {
    let file = std::fs::File::create(path)?;
    let mut writer = TraceWriter::new(io::BufWriter::new(file))?;
    for row in rows {
        writer.write(row)?;
    }
    writer.finish()?;
    Ok(())
}

/// Reads a trace back (used by tests and comparisons).
pub fn read_trace(text: &str) -> Result<Vec<[f64; 21]>, String> {
    let mut lines = text.lines();
    match lines.next() {
        Some(h) if h == TRACE_HEADER => {}
        other => return Err(format!("unexpected header {other:?}")),
    }
    lines
        .enumerate()
        .map(|(i, line)| {
            let mut row = [0.0; 21];
            let mut n = 0;
            for (j, field) in line.split(',').enumerate() {
                if j >= 21 {
                    return Err(format!("line {}: more than 21 columns", i + 2));
                }
                row[j] = field.parse().map_err(|_| {
                    format!("line {}: column {j}: `{field}` is not a number", i + 2)
                })?;
                n = j + 1;
            }
            if n != 21 {
                return Err(format!("line {}: {n} columns, expected 21", i + 2));
            }
            Ok(row)
        })
        .collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn header_has_21_columns_and_rows_round_trip() {
        assert_eq!(TRACE_HEADER.split(',').count(), 21);
        let row = TraceRow {
            t: 0.001,
            pose: [0.1, 1.0 / 3.0, 2.0, -0.5],
            v: [1e-300, 2.5],
            ..Default::default()
        };
        let mut writer = TraceWriter::new(Vec::new()).unwrap();
        writer.write(&row).unwrap();
        let text = String::from_utf8(writer.finish().unwrap()).unwrap();
        assert_eq!(read_trace(&text).unwrap(), vec![row.values()]);
    }

    #[test]
    fn non_finite_values_are_refused() {
        let row = TraceRow {
            tau: [f64::NAN, 0.0],
            ..Default::default()
        };
        let mut writer = TraceWriter::new(Vec::new()).unwrap();
        assert!(writer.write(&row).is_err());
        assert!(!row.is_finite());
    }
}
