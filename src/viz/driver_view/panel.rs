//! The readout beside the driver's view: what the run is doing against what the plan's
//! rollouts predicted, the soil estimate, and a proposed path switch with the keys that take
//! or refuse it. This module holds the data and words it as lines; [`super::DriverView`] draws
//! them.

use crate::control::key::{ACCEPT_SWITCH, REFUSE_SWITCH};

/// The numbers of one frame's readout.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Readout {
    /// Speed from the wheel speeds, m/s.
    pub speed_mps: f64,
    /// Length of the slip vector of the last slip-dt window (eq. 4), m.
    pub slip_m: f64,
    /// What is left of the path from the point nearest the rover to its end, m
    /// ([`crate::path::remaining_m`]); `None` without a fix.
    pub to_goal_m: Option<f64>,
    /// Run time so far, s.
    pub time_s: f64,
    /// Wheel energy spent so far, J, where the robot reports it (hfta's simulated Pioneer).
    pub energy_j: Option<f64>,
    /// The time the plan's rollouts predicted for the path, s.
    pub predicted_time_s: Option<f64>,
    /// The wheel energy they predicted, J.
    pub predicted_energy_j: Option<f64>,
    /// The soil estimate, worded by whoever estimates it (class, parameters with their
    /// uncertainty); empty when there is none.
    pub soil_lines: Vec<String>,
}

/// A path switch the re-planner proposes, for the driver to accept or refuse.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Proposal<'a> {
    /// The proposed path, yard frame, m.
    pub path: &'a [[f64; 2]],
    /// Predicted wheel energy saved by switching, J.
    pub saving_j: f64,
    /// The same as a share of the current path's predicted energy, %.
    pub saving_pct: f64,
}

/// What a line of the panel is, for its colour.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum LineKind {
    /// A number of the readout.
    Value,
    /// A heading.
    Heading,
    /// The proposal.
    Proposal,
}

/// Shown where a number is not known.
pub const UNKNOWN: &str = "\u{2014}";

/// The readout as lines, top to bottom.
pub fn readout_lines(r: &Readout) -> Vec<(LineKind, String)> {
    let against = |now: String, pred: Option<f64>, unit: &str, prec: usize| match pred {
        Some(p) => format!("{now} / {p:.prec$} {unit} predicted"),
        None => now,
    };
    let energy = match r.energy_j {
        Some(e) => format!("energy {e:.0} J"),
        None => format!("energy {UNKNOWN}"),
    };
    let goal = match r.to_goal_m {
        Some(d) => format!("to goal {d:.2} m along the path"),
        None => format!("to goal {UNKNOWN} (no fix)"),
    };
    let mut out = vec![
        (LineKind::Value, format!("speed {:.2} m/s", r.speed_mps)),
        (
            LineKind::Value,
            format!("slip {:.3} m (last window)", r.slip_m),
        ),
        (LineKind::Value, goal),
        (
            LineKind::Value,
            against(
                format!("time {:.1} s", r.time_s),
                r.predicted_time_s,
                "s",
                1,
            ),
        ),
        (
            LineKind::Value,
            against(energy, r.predicted_energy_j, "J", 0),
        ),
    ];
    if !r.soil_lines.is_empty() {
        out.push((LineKind::Heading, "soil".into()));
        out.extend(r.soil_lines.iter().map(|l| (LineKind::Value, l.clone())));
    }
    out
}

/// The proposal's label: its saving and the keys that take or refuse it.
pub fn proposal_lines(p: &Proposal) -> [(LineKind, String); 2] {
    [
        (
            LineKind::Proposal,
            format!("switch: saves {:.0} J ({:.0}%)", p.saving_j, p.saving_pct),
        ),
        (
            LineKind::Proposal,
            format!("{ACCEPT_SWITCH}: accept   {REFUSE_SWITCH}: refuse"),
        ),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_readout_says_what_it_knows_and_a_dash_for_the_rest() {
        let mut r = Readout {
            speed_mps: 0.214,
            slip_m: 0.0344,
            to_goal_m: Some(1.234),
            time_s: 12.34,
            energy_j: Some(45.2),
            predicted_time_s: Some(20.06),
            predicted_energy_j: Some(80.4),
            soil_lines: vec!["sand (p 0.8)".into()],
        };
        let text =
            |r: &Readout| -> Vec<String> { readout_lines(r).into_iter().map(|(_, l)| l).collect() };
        assert_eq!(
            text(&r),
            [
                "speed 0.21 m/s",
                "slip 0.034 m (last window)",
                "to goal 1.23 m along the path",
                "time 12.3 s / 20.1 s predicted",
                "energy 45 J / 80 J predicted",
                "soil",
                "sand (p 0.8)",
            ]
        );
        r.energy_j = None;
        r.predicted_time_s = None;
        r.to_goal_m = None;
        r.soil_lines.clear();
        let t = text(&r);
        assert_eq!(t[3], "time 12.3 s");
        assert_eq!(t[4], "energy \u{2014} / 80 J predicted");
        assert_eq!(t[2], "to goal \u{2014} (no fix)");
        assert_eq!(t.len(), 5);
        let p = Proposal {
            path: &[],
            saving_j: 12.2,
            saving_pct: 15.4,
        };
        let l = proposal_lines(&p);
        assert_eq!(l[0].1, "switch: saves 12 J (15%)");
        assert_eq!(l[1].1, "y: accept   n: refuse");
    }
}
