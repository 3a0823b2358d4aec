//! Lines drawn over one another. Overlays of several runs often hold runs that are the same
//! (GWO tuned on three criteria lands on one gain set), and the last one drawn hides the others
//! completely, so a legend of eight entries shows five lines. At the figure's resolution, runs
//! whose lines paint the same pixels in every panel are one line, drawn once under a combined
//! label; a run whose line is mostly under later runs' lines says how much of it is hidden.
//!
//! Pure: the lines come in as pixel paths, one per series, in the order they are drawn.

use std::collections::{BTreeMap, HashSet};

/// A run whose line is at least this share under later lines says so in its label.
pub(super) const HIDDEN_NOTE_SHARE: f64 = 0.5;
/// How far from a line's centre its stroke reaches (px): a 2 px line covers its neighbours.
const STROKE_REACH: i64 = 1;

/// One drawn series: whose (a legend entry), where, in pixels of its panel, and whether it is
/// dashed (a dashed line hides only another dashed one: a solid line shows through its gaps).
#[derive(Clone)]
pub(super) struct Trace {
    pub(super) panel: usize,
    pub(super) entry: usize,
    pub(super) pixels: Vec<(f64, f64)>,
    pub(super) dashed: bool,
}

/// What the legend says after looking at the overlaps.
#[derive(Debug, Clone, PartialEq)]
pub(super) struct Overlaps {
    /// Per entry, the first entry of its group of identical lines (itself when alone).
    pub(super) drawn_as: Vec<usize>,
    /// Per entry, its label: combined for a group's first entry, noted when mostly hidden.
    pub(super) labels: Vec<String>,
    /// Some label says it is mostly hidden.
    pub(super) hidden_noted: bool,
}

/// What a combined label means, for the legend's notes.
pub(super) const IDENTICAL_NOTE: &str =
    "“A = B”: runs whose lines are the same at this resolution, drawn once.";
/// What a hidden share means, for the legend's notes.
pub(super) const HIDDEN_NOTE: &str =
    "“n % under B”: that share of the run's line lies under B's line, drawn after it.";

impl Overlaps {
    /// Entries left in the legend: every group's first.
    pub(super) fn shown(&self, entry: usize) -> bool {
        self.drawn_as.get(entry) == Some(&entry)
    }

    /// The notes that explain the labels, if any label needs one.
    pub(super) fn notes(&self) -> Vec<String> {
        let merged = self.drawn_as.iter().enumerate().any(|(i, d)| *d != i);
        [(merged, IDENTICAL_NOTE), (self.hidden_noted, HIDDEN_NOTE)]
            .into_iter()
            .filter(|(needed, _)| *needed)
            .map(|(_, note)| note.to_string())
            .collect()
    }
}

/// The pixels a polyline's centre passes through, sorted.
fn centre_pixels(path: &[(f64, f64)]) -> Vec<(i64, i64)> {
    let round = |p: (f64, f64)| (p.0.round() as i64, p.1.round() as i64);
    let mut out: Vec<(i64, i64)> = path.first().map(|p| vec![round(*p)]).unwrap_or_default();
    for w in path.windows(2) {
        let (a, b) = (w[0], w[1]);
        // One step per pixel along the longer side; the inputs are clipped to the panel.
        let steps = (b.0 - a.0).abs().max((b.1 - a.1).abs()).ceil().max(1.0) as usize;
        for k in 1..=steps {
            let f = k as f64 / steps as f64;
            out.push(round((a.0 + f * (b.0 - a.0), a.1 + f * (b.1 - a.1))));
        }
    }
    out.sort_unstable();
    out.dedup();
    out
}

/// The pixels a stroke along `centre` covers.
fn stroke(centre: &[(i64, i64)]) -> HashSet<(i64, i64)> {
    let reach = || -STROKE_REACH..=STROKE_REACH;
    let mut out = HashSet::with_capacity(centre.len() * 9);
    for &(x, y) in centre {
        for dx in reach() {
            out.extend(reach().map(|dy| (x + dx, y + dy)));
        }
    }
    out
}

/// Per (panel, entry), the centre pixels of all its series there.
fn painted(traces: &[Trace]) -> BTreeMap<(usize, usize), Vec<(i64, i64)>> {
    let mut by_run: BTreeMap<(usize, usize), Vec<(i64, i64)>> = BTreeMap::new();
    for t in traces {
        by_run
            .entry((t.panel, t.entry))
            .or_default()
            .extend(centre_pixels(&t.pixels));
    }
    for pixels in by_run.values_mut() {
        pixels.sort_unstable();
        pixels.dedup();
    }
    by_run.retain(|_, p| !p.is_empty());
    by_run
}

/// Groups of entries that paint the same pixels in every panel, each in entry order.
fn identical_groups(entries: usize, traces: &[Trace]) -> Vec<usize> {
    let painted = painted(traces);
    let panels: Vec<usize> = {
        let mut p: Vec<usize> = traces.iter().map(|t| t.panel).collect();
        p.sort_unstable();
        p.dedup();
        p
    };
    let same = |a: usize, b: usize| {
        let mut both_drawn = false;
        for p in &panels {
            match (painted.get(&(*p, a)), painted.get(&(*p, b))) {
                (Some(x), Some(y)) if x == y => both_drawn = true,
                (None, None) => {}
                _ => return false,
            }
        }
        both_drawn
    };
    let mut drawn_as: Vec<usize> = (0..entries).collect();
    for b in 0..entries {
        if let Some(a) = (0..b).find(|&a| drawn_as[a] == a && same(a, b)) {
            drawn_as[b] = a;
        }
    }
    drawn_as
}

/// "GWO ITSE", "GWO IAE", "GWO ITAE" → "GWO ITSE = IAE = ITAE": the words all labels start
/// with, said once.
pub(super) fn combined_label(labels: &[&str]) -> String {
    let words: Vec<Vec<&str>> = labels.iter().map(|l| l.split(' ').collect()).collect();
    let shortest = words.iter().map(Vec::len).min().unwrap_or(0);
    // Keep at least one word of each label's own, or "a" and "a b" would lose the "a".
    let common = (0..shortest.saturating_sub(1))
        .take_while(|&i| words.iter().all(|w| w[i] == words[0][i]))
        .count();
    let rests: Vec<String> = words.iter().map(|w| w[common..].join(" ")).collect();
    let prefix = words
        .first()
        .map(|w| w[..common].join(" "))
        .unwrap_or_default();
    let joined = rests.join(" = ");
    if prefix.is_empty() {
        joined
    } else {
        format!("{prefix} {joined}")
    }
}

/// How much of an entry's line lies under later lines, and whose.
#[derive(Debug, Clone, PartialEq)]
struct Hidden {
    share: f64,
    /// The entries on top, those hiding at least a third of what is hidden, most first.
    under: Vec<usize>,
}

/// Per entry, the share of its line's centre that lies under the strokes of other entries'
/// series drawn after it (each hidden pixel counted for the topmost of them); `None` for an
/// entry with nothing drawn.
fn hidden(entries: usize, traces: &[Trace]) -> Vec<Option<Hidden>> {
    let centres: Vec<Vec<(i64, i64)>> = traces.iter().map(|t| centre_pixels(&t.pixels)).collect();
    let strokes: Vec<HashSet<(i64, i64)>> = centres.iter().map(|c| stroke(c)).collect();
    let mut drawn = vec![0usize; entries];
    let mut under = vec![vec![0usize; entries]; entries];
    for (i, t) in traces.iter().enumerate() {
        if t.entry >= entries {
            continue;
        }
        drawn[t.entry] += centres[i].len();
        for p in &centres[i] {
            let top = (i + 1..traces.len()).rev().find(|&j| {
                traces[j].panel == t.panel
                    && traces[j].entry != t.entry
                    && (t.dashed || !traces[j].dashed)
                    && traces[j].entry < entries
                    && strokes[j].contains(p)
            });
            if let Some(j) = top {
                under[t.entry][traces[j].entry] += 1;
            }
        }
    }
    (0..entries)
        .map(|e| {
            let total: usize = under[e].iter().sum();
            let mut by: Vec<(usize, usize)> = (0..entries)
                .map(|o| (o, under[e][o]))
                .filter(|&(_, n)| n > 0 && 3 * n >= total)
                .collect();
            by.sort_by(|a, b| b.1.cmp(&a.1).then(a.0.cmp(&b.0)));
            (drawn[e] > 0).then(|| Hidden {
                share: total as f64 / drawn[e] as f64,
                under: by.into_iter().map(|(o, _)| o).collect(),
            })
        })
        .collect()
}

/// Which entries are drawn as one line and what each label says. `traces` are the series in
/// the order they are drawn, `labels` the entries' own.
pub(super) fn overlaps(labels: &[String], traces: &[Trace]) -> Overlaps {
    let n = labels.len();
    let drawn_as = identical_groups(n, traces);
    // The group's other members are not drawn, so they hide nothing.
    let kept: Vec<Trace> = traces
        .iter()
        .filter(|t| drawn_as.get(t.entry) == Some(&t.entry))
        .cloned()
        .collect();
    let combined: Vec<String> = (0..n)
        .map(|i| {
            let members: Vec<&str> = (0..n)
                .filter(|&j| drawn_as[j] == i)
                .map(|j| labels[j].as_str())
                .collect();
            if members.len() > 1 {
                combined_label(&members)
            } else {
                labels[i].clone()
            }
        })
        .collect();
    let hidden = hidden(n, &kept);
    let noted = |i: usize| {
        hidden[i]
            .as_ref()
            .filter(|h| drawn_as[i] == i && h.share >= HIDDEN_NOTE_SHARE)
    };
    let labels = (0..n)
        .map(|i| match noted(i) {
            Some(h) => {
                let by: Vec<&str> = h.under.iter().map(|&o| combined[o].as_str()).collect();
                format!(
                    "{} ({:.0} % under {})",
                    combined[i],
                    100.0 * h.share,
                    by.join(", ")
                )
            }
            None => combined[i].clone(),
        })
        .collect();
    let hidden_noted = (0..n).any(|i| noted(i).is_some());
    Overlaps {
        drawn_as,
        labels,
        hidden_noted,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn line(y: f64) -> Vec<(f64, f64)> {
        (0..=100).map(|x| (f64::from(x), y)).collect()
    }

    fn trace(panel: usize, entry: usize, pixels: &[(f64, f64)]) -> Trace {
        Trace {
            panel,
            entry,
            pixels: pixels.to_vec(),
            dashed: false,
        }
    }

    fn labels(names: &[&str]) -> Vec<String> {
        names.iter().map(|s| s.to_string()).collect()
    }

    #[test]
    fn identical_runs_are_one_entry_with_a_combined_label() {
        let (a, b) = (line(10.0), line(40.0));
        // Within half a pixel is the same pixel.
        let b_again: Vec<(f64, f64)> = b.iter().map(|p| (p.0, p.1 + 0.3)).collect();
        let names = labels(&["manual 1", "GWO ITSE", "GWO IAE", "GWO ITAE"]);
        let traces = [
            trace(0, 0, &a),
            trace(0, 1, &b),
            trace(0, 2, &b_again),
            trace(0, 3, &b),
            trace(1, 0, &a),
            trace(1, 1, &a),
            trace(1, 2, &a),
            trace(1, 3, &a),
        ];
        let o = overlaps(&names, &traces);
        assert_eq!(o.drawn_as, [0, 1, 1, 1]);
        assert_eq!(
            (0..4).filter(|&i| o.shown(i)).count(),
            2,
            "one legend entry for the three identical runs"
        );
        assert_eq!(o.labels[1], "GWO ITSE = IAE = ITAE");
        // manual 1 lies under the group's line in panel 1: half of its pixels.
        assert_eq!(o.labels[0], "manual 1 (50 % under GWO ITSE = IAE = ITAE)");
        assert_eq!(o.notes(), [IDENTICAL_NOTE, HIDDEN_NOTE]);
    }

    #[test]
    fn runs_that_differ_in_one_panel_stay_apart() {
        let (a, b) = (line(10.0), line(40.0));
        let names = labels(&["x", "y"]);
        let traces = [
            trace(0, 0, &a),
            trace(0, 1, &a),
            trace(1, 0, &a),
            trace(1, 1, &b),
        ];
        let o = overlaps(&names, &traces);
        assert_eq!(o.drawn_as, [0, 1]);
        assert_eq!(o.labels, ["x (50 % under y)", "y"]);
        assert_eq!(o.notes(), [HIDDEN_NOTE]);
        // Two runs with nothing drawn are not "the same line".
        let o = overlaps(&names, &[]);
        assert_eq!(o.drawn_as, [0, 1]);
        assert!(o.notes().is_empty());
    }

    #[test]
    fn a_line_one_pixel_off_is_hidden_but_not_identical() {
        let (a, b, c) = (line(10.0), line(11.0), line(30.0));
        let names = labels(&["under", "over", "apart"]);
        let traces = [trace(0, 0, &a), trace(0, 1, &b), trace(0, 2, &c)];
        let o = overlaps(&names, &traces);
        assert_eq!(o.drawn_as, [0, 1, 2]);
        assert_eq!(o.labels, ["under (100 % under over)", "over", "apart"]);
    }

    #[test]
    fn a_line_under_two_names_both_and_the_topmost_counts() {
        let (a, b, c) = (line(10.0), line(11.0), line(9.0));
        let names = labels(&["low", "mid", "high", "short"]);
        let traces = [
            trace(0, 0, &a),
            trace(0, 1, &b),
            trace(0, 2, &a[..61]),
            trace(0, 3, &c[..20]),
        ];
        let o = overlaps(&names, &traces);
        // A stroke reaches a pixel past its ends. Of low's 101 pixels, "short" (on top) covers
        // 21, "high" the next 41 and "mid" the last 39: "short" hides less than a third of
        // them, so it goes unnamed.
        assert_eq!(o.labels[0], "low (100 % under high, mid)");
        // mid (y = 11) is under high's stroke for 62 of its 101 pixels, not under short's.
        assert_eq!(o.labels[1], "mid (61 % under high)");
        // high is under short for 21 of its 61 pixels: too few to note.
        assert_eq!(o.labels[2..], ["high", "short"]);
    }

    #[test]
    fn a_dashed_line_hides_only_dashed_lines() {
        // A pixel apart, each line lies under the next one's stroke.
        let (a, b, c) = (line(10.0), line(11.0), line(12.0));
        let names = labels(&["solid", "dashed", "dashed on top"]);
        let dashed = |entry, pixels| Trace {
            dashed: true,
            ..trace(0, entry, pixels)
        };
        let traces = [trace(0, 0, &a), dashed(1, &b), dashed(2, &c)];
        let o = overlaps(&names, &traces);
        assert_eq!(o.drawn_as, [0, 1, 2]);
        assert_eq!(
            o.labels,
            [
                "solid",
                "dashed (100 % under dashed on top)",
                "dashed on top"
            ]
        );
    }

    #[test]
    fn combined_labels_say_the_common_words_once() {
        assert_eq!(combined_label(&["GWO ITSE", "GWO IAE"]), "GWO ITSE = IAE");
        assert_eq!(combined_label(&["manual 1", "fuzzy"]), "manual 1 = fuzzy");
        assert_eq!(combined_label(&["run", "run 2"]), "run = run 2");
        assert_eq!(combined_label(&["a b c", "a b d"]), "a b c = d");
    }
}
