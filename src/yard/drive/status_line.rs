//! A live status line on the terminal while a person drives: enabled or not, the wheel
//! commands, the speed, the distance to the goal and the slip, rewritten in place (carriage
//! return, clear to the end of the line) a few times a second. It wraps the driver's-view
//! window when there is one, so both show the same cycle.

use std::io::Write;
use std::time::{Duration, Instant};

use crate::control::key::Key;
use crate::yard::drive::viewer::{ViewFrame, Viewer};

/// The status line, optionally in front of another viewer.
pub struct StatusLine<W: Write> {
    out: W,
    inner: Option<Box<dyn Viewer>>,
    last: Option<Instant>,
    every: Duration,
    shown: bool,
}

impl<W: Write> StatusLine<W> {
    /// A status line on `out` (stderr for a person), in front of `inner`.
    pub fn new(out: W, inner: Option<Box<dyn Viewer>>) -> Self {
        Self {
            out,
            inner,
            last: None,
            every: Duration::from_millis(200),
            shown: false,
        }
    }

    /// The text of one cycle's line.
    pub fn line(f: &ViewFrame) -> String {
        let state = if f.enabled { "ENABLED " } else { "disabled" };
        let goal = f
            .to_goal_m()
            .map_or("no fix".to_string(), |d| format!("goal {d:5.2} m"));
        let [l, r] = f.wheels_cmd_mps;
        let slip = f.state.slip_m[0].hypot(f.state.slip_m[1]);
        format!(
            "t {:6.1} s | {state} | cmd L {l:+.2} R {r:+.2} m/s | speed {:+.2} m/s | {goal} | slip {slip:.3} m | space: enable, q: quit",
            f.t_s, f.speed_mps
        )
    }

    /// End the line (a newline after the last status), so what follows starts on its own.
    pub fn end(&mut self) {
        if self.shown {
            let _ = write!(self.out, "\r\n");
            let _ = self.out.flush();
            self.shown = false;
        }
    }
}

impl<W: Write> Viewer for StatusLine<W> {
    fn show(&mut self, frame: &ViewFrame) -> Vec<Key> {
        let now = Instant::now();
        if self.last.is_none_or(|t| now - t >= self.every) {
            self.last = Some(now);
            // `\r` and erase-to-end-of-line work in raw mode and in a normal terminal alike.
            let _ = write!(self.out, "\r{}\x1b[K", Self::line(frame));
            let _ = self.out.flush();
            self.shown = true;
        }
        match &mut self.inner {
            Some(v) => v.show(frame),
            None => Vec::new(),
        }
    }
}

impl<W: Write> Drop for StatusLine<W> {
    fn drop(&mut self) {
        self.end();
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::control::ControllerKind;
    use crate::pose::Pose2;
    use crate::viz::driver_view::ViewState;

    fn frame<'a>(path: &'a [[f64; 2]], pose: Option<Pose2>, enabled: bool) -> ViewFrame<'a> {
        ViewFrame {
            state: ViewState {
                pose,
                carrot_r_m: 0.4,
                slip_m: [0.03, 0.04],
                ..ViewState::of_path(path)
            },
            t_s: 12.34,
            rate_hz: 10.0,
            controller: ControllerKind::Human,
            enabled,
            wheels_cmd_mps: [0.3, -0.25],
            speed_mps: 0.021,
        }
    }

    #[test]
    fn the_line_shows_state_commands_speed_goal_and_slip() {
        let path = [[0.0, 0.0], [4.0, 3.0]];
        let l = StatusLine::<Vec<u8>>::line(&frame(
            &path,
            Some(Pose2::from_array([1.0, -1.0, 0.0])),
            true,
        ));
        // Goal 5 m away from (1, -1): (3, 4) -> 5.00; slip |(0.03, 0.04)| = 0.050.
        for part in [
            "t   12.3 s",
            "ENABLED",
            "L +0.30 R -0.25",
            "speed +0.02",
            "goal  5.00 m",
            "slip 0.050 m",
        ] {
            assert!(l.contains(part), "`{part}` not in `{l}`");
        }
        let l = StatusLine::<Vec<u8>>::line(&frame(&path, None, false));
        assert!(l.contains("disabled") && l.contains("no fix"), "{l}");
    }

    #[test]
    fn it_rewrites_in_place_and_ends_with_a_newline() {
        let path = [[0.0, 0.0], [1.0, 0.0]];
        let mut out = Vec::new();
        {
            let mut s = StatusLine::new(&mut out, None);
            s.every = Duration::ZERO;
            s.show(&frame(
                &path,
                Some(Pose2::from_array([0.0, 0.0, 0.0])),
                true,
            ));
            s.show(&frame(
                &path,
                Some(Pose2::from_array([0.5, 0.0, 0.0])),
                true,
            ));
        }
        let text = String::from_utf8(out).unwrap();
        assert_eq!(text.matches('\r').count(), 3, "{text:?}");
        assert_eq!(text.matches("\x1b[K").count(), 2);
        assert!(text.ends_with("\r\n") && !text[..text.len() - 2].contains('\n'));
    }
}
