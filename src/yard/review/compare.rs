//! Prediction beside execution: what the plan's rollouts said a path would cost and what the
//! drive measured, quantity by quantity, and the rank correlation over several drives.

use crate::plan_file::Prediction;

use crate::yard::record::metrics::Metrics;

/// One quantity, predicted and executed.
#[derive(Clone, Debug, PartialEq, serde::Serialize)]
pub struct Row {
    /// What it is, with its unit.
    pub what: &'static str,
    /// The rollouts' value.
    pub predicted: f64,
    /// The drive's value, where it was measured.
    pub executed: Option<f64>,
}

impl Row {
    /// Executed relative to predicted, `executed / predicted - 1`.
    pub fn relative(&self) -> Option<f64> {
        self.executed
            .filter(|_| self.predicted.abs() > 1e-9)
            .map(|e| e / self.predicted - 1.0)
    }
}

/// The rows of a drive against its prediction: time, path error (eq. 1-2), distance lost to
/// slip, wheel energy (eq. 3, where the robot reports it).
pub fn rows(p: &Prediction, m: &Metrics) -> Vec<Row> {
    vec![
        Row {
            what: "time s",
            predicted: p.time_s as f64,
            executed: Some(m.time_s),
        },
        Row {
            what: "path error m*s",
            predicted: p.path_error_ms as f64,
            executed: Some(m.path_error_ms),
        },
        Row {
            what: "slip distance m",
            predicted: p.slip_dist_m as f64,
            executed: Some(m.total_slip_m),
        },
        Row {
            what: "wheel energy J",
            predicted: p.energy_j as f64,
            executed: m.energy_j,
        },
    ]
}

/// The outcome a drive had, in the rollouts' words.
pub fn executed_outcome(m: &Metrics) -> &'static str {
    if m.reached { "reached" } else { "not reached" }
}

/// The comparison as a text table.
pub fn table(p: &Prediction, m: &Metrics) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<18} {:>11} {:>11} {:>9}",
        "", "predicted", "executed", "diff"
    );
    for r in rows(p, m) {
        let ex = r
            .executed
            .map(|e| format!("{e:.3}"))
            .unwrap_or_else(|| "n/a".into());
        let d = r
            .relative()
            .map(|d| format!("{:+.1}%", 100.0 * d))
            .unwrap_or_default();
        let _ = writeln!(
            s,
            "{:<18} {:>11.3} {:>11} {:>9}",
            r.what, r.predicted, ex, d
        );
    }
    let _ = writeln!(
        s,
        "{:<18} {:>11} {:>11}",
        "outcome",
        p.outcome.name(),
        executed_outcome(m)
    );
    s
}

/// A drive's summary for people: its metrics, the camera's statistics and the prediction
/// beside the execution, one line each (the table for the prediction).
pub fn summary(m: &Metrics) -> String {
    let mut out = format!(
        "{:?} on {} / {}: v_avg {:.3} m/s, delta_avg {:.4} m, sigma_avg {:.4} m/s, path error {:.2} m*s, slip {:.3} m, {:.1} s, {} cycles\n",
        m.controller,
        m.terrain,
        m.path,
        m.v_avg,
        m.delta_avg,
        m.sigma_avg,
        m.path_error_ms,
        m.total_slip_m,
        m.time_s,
        m.cycles
    );
    if let Some(c) = &m.camera {
        out += &format!("{}\n", c.line());
    }
    if let Some(p) = &m.predicted {
        out += "prediction (plan's rollouts) beside execution:\n";
        out += &table(p, m);
    }
    if let Some(l) = &m.learning {
        out += &learning(l);
    }
    out
}

/// What the drive learnt: the estimate per class, and the rest of the drive as predicted from
/// where the rover stood (learned and map soil) beside what it then did.
pub fn learning(l: &crate::yard::record::metrics::Learning) -> String {
    let e = &l.estimate;
    let mut out = format!(
        "learnt the ground ({} windows used, {} skipped; update median {:.1} ms, max {:.1} ms):\n",
        e.windows_used,
        e.windows_skipped,
        1e3 * l.update_median_s,
        1e3 * l.update_max_s
    );
    for c in &e.classes {
        out += &format!("  {}\n", c.line());
    }
    if let Some(r) = &l.rest {
        let p = &r.predicted;
        let pct = |g: Option<f64>| g.map_or("-".into(), |g| format!("{:.1}%", 100.0 * g));
        out += &format!(
            "the rest after {:.1} m ({:.1} s): executed {:.1} s {} J; learned soil {:.1} s {:.1} J \
             (off {} / {}; at its mean {}); map soil {:.1} s {:.1} J (off {} / {})\n",
            p.at_travel_m,
            p.at_t_s,
            r.time_s,
            r.energy_j.map_or("-".into(), |e| format!("{e:.1}")),
            p.learned.time_s,
            p.learned.energy_j,
            pct(Some(r.learned_time_gap)),
            pct(r.learned_energy_gap),
            p.learned_at_mean.map_or("-".into(), |m| format!(
                "{:.1} J, off {}",
                m.energy_j,
                pct(r.mean_energy_gap)
            )),
            p.on_map.time_s,
            p.on_map.energy_j,
            pct(Some(r.map_time_gap)),
            pct(r.map_energy_gap),
        );
    }
    out
}

/// Spearman's rank correlation of two equally long samples (average ranks for ties; Spearman
/// 1904). `None` for fewer than two pairs or a constant sample.
pub fn spearman(a: &[f64], b: &[f64]) -> Option<f64> {
    assert_eq!(a.len(), b.len());
    if a.len() < 2 {
        return None;
    }
    let (ra, rb) = (ranks(a), ranks(b));
    let mean = (a.len() as f64 + 1.0) / 2.0;
    let (mut sab, mut saa, mut sbb) = (0.0, 0.0, 0.0);
    for (x, y) in ra.iter().zip(&rb) {
        sab += (x - mean) * (y - mean);
        saa += (x - mean) * (x - mean);
        sbb += (y - mean) * (y - mean);
    }
    (saa > 0.0 && sbb > 0.0).then(|| sab / (saa * sbb).sqrt())
}

/// 1-based ranks, ties sharing their average rank.
fn ranks(v: &[f64]) -> Vec<f64> {
    let mut idx: Vec<usize> = (0..v.len()).collect();
    idx.sort_by(|&i, &j| v[i].total_cmp(&v[j]));
    let mut r = vec![0.0; v.len()];
    let mut k = 0;
    while k < idx.len() {
        let mut e = k;
        while e + 1 < idx.len() && v[idx[e + 1]] == v[idx[k]] {
            e += 1;
        }
        let avg = (k + e) as f64 / 2.0 + 1.0;
        for &i in &idx[k..=e] {
            r[i] = avg;
        }
        k = e + 1;
    }
    r
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn spearman_matches_the_textbook_formula_without_ties() {
        // rho = 1 - 6 sum d^2 / (n (n^2 - 1)).
        let a = [1.0, 2.5, 3.0, 4.0, 7.0, 6.0];
        let b = [2.0, 1.0, 4.0, 3.0, 6.0, 5.0];
        let (ra, rb) = (
            [1.0, 2.0, 3.0, 4.0, 6.0, 5.0],
            [2.0, 1.0, 4.0, 3.0, 6.0, 5.0],
        );
        let d2: f64 = ra
            .iter()
            .zip(&rb)
            .map(|(x, y): (&f64, &f64)| (x - y).powi(2))
            .sum();
        let n = 6.0;
        let want = 1.0 - 6.0 * d2 / (n * (n * n - 1.0));
        assert!((spearman(&a, &b).unwrap() - want).abs() < 1e-12);
        assert_eq!(spearman(&a, &a), Some(1.0));
        let rev: Vec<f64> = a.iter().map(|x| -x).collect();
        assert!((spearman(&a, &rev).unwrap() + 1.0).abs() < 1e-12);
        assert_eq!(spearman(&[1.0, 1.0], &[1.0, 2.0]), None);
        assert_eq!(ranks(&[3.0, 1.0, 3.0]), [2.5, 1.0, 2.5]);
    }
}
