//! The yard's comparison tables (thesis Tables 4-8) from runs' metrics: absolute figures per
//! run (Table 4), adaptive carrot relative to carrot on the same terrain and path (Table 5),
//! and each neural network against the runs it was trained on, on the same or an unseen path
//! (Tables 6-8).

use crate::control::ControllerKind;
use crate::yard::record::metrics::Metrics;

/// Table 4/5 layout: absolute metrics per run, then adaptive relative to carrot for each
/// terrain x path both ran.
pub fn tables(runs: &[Metrics]) -> String {
    use std::fmt::Write;
    let mut s = String::new();
    let _ = writeln!(
        s,
        "{:<28} {:>8} {:>10} {:>10} {:>9} {:>8}",
        "controller,terrain,path", "v_avg", "delta_avg", "sigma_avg", "time s", "reached"
    );
    for m in runs {
        let _ = writeln!(
            s,
            "{:<28} {:>8.3} {:>10.4} {:>10.4} {:>9.1} {:>8}",
            format!("{:?},{},{}", m.controller, m.terrain, m.path),
            m.v_avg,
            m.delta_avg,
            m.sigma_avg,
            m.time_s,
            m.reached
        );
    }
    let has_pair = runs.iter().any(|a| {
        a.controller == ControllerKind::Adaptive
            && runs.iter().any(|c| {
                c.controller == ControllerKind::Carrot && c.terrain == a.terrain && c.path == a.path
            })
    });
    if has_pair {
        let _ = writeln!(
            s,
            "\nadaptive vs carrot (relative change; + speed and - error, - slip are better):"
        );
        let _ = writeln!(
            s,
            "{:<22} {:>10} {:>11} {:>11}",
            "terrain,path", "v_avg", "delta_avg", "sigma_avg"
        );
    }
    for a in runs
        .iter()
        .filter(|m| m.controller == ControllerKind::Adaptive)
    {
        if let Some(c) = runs.iter().find(|m| {
            m.controller == ControllerKind::Carrot && m.terrain == a.terrain && m.path == a.path
        }) {
            let rel = |x: f64, y: f64| 100.0 * (x - y) / y.abs().max(1e-9);
            let _ = writeln!(
                s,
                "{:<22} {:>9.1}% {:>10.1}% {:>10.1}%",
                format!("{},{}", a.terrain, a.path),
                rel(a.v_avg, c.v_avg),
                rel(a.delta_avg, c.delta_avg),
                rel(a.sigma_avg, c.sigma_avg)
            );
        }
    }
    let neural: Vec<&Metrics> = runs
        .iter()
        .filter(|m| m.controller == ControllerKind::Neural)
        .collect();
    if !neural.is_empty() {
        let _ = writeln!(
            s,
            "\nneural networks vs their training sets (thesis Tables 6-8: absolute, then relative to the set's mean):"
        );
        let _ = writeln!(
            s,
            "{:<28} {:<22} {:<7} {:>20} {:>24} {:>22}",
            "training set (runs)",
            "neural run",
            "path",
            "v_avg m/s",
            "delta_avg m",
            "sigma_avg m/s"
        );
        for n in neural {
            let set: Vec<&Metrics> = runs
                .iter()
                .filter(|m| {
                    m.controller != ControllerKind::Neural
                        && n.trained_on
                            .contains(&format!("{:?},{},{}", m.controller, m.terrain, m.path))
                })
                .collect();
            if set.is_empty() {
                continue;
            }
            let mean =
                |f: fn(&Metrics) -> f64| set.iter().map(|m| f(m)).sum::<f64>() / set.len() as f64;
            let rel = |x: f64, y: f64| 100.0 * (x - y) / y.abs().max(1e-9);
            let seen = set.iter().any(|m| m.path == n.path);
            let cell =
                |d: f64, x: f64, prec: usize| format!("{d:.prec$}->{x:.prec$} {:+.0}%", rel(x, d));
            let _ = writeln!(
                s,
                "{:<28} {:<22} {:<7} {:>20} {:>24} {:>22}",
                format!("{} ({})", n.trained_on.join("+"), set.len()),
                format!("N,{},{}", n.terrain, n.path),
                if seen { "same" } else { "unseen" },
                cell(mean(|m| m.v_avg), n.v_avg, 3),
                cell(mean(|m| m.delta_avg), n.delta_avg, 4),
                cell(mean(|m| m.sigma_avg), n.sigma_avg, 4),
            );
        }
    }
    s
}
