//! What shows a run as it goes (the driver's view window, the status line): the frame each
//! cycle hands it and the keys it hands back.

use crate::control::ControllerKind;

/// What a view of the run shows each cycle (the driver's view, thesis Figure 7).
#[derive(Clone, Copy, Debug)]
pub struct ViewFrame<'a> {
    /// The world-frame picture's content.
    pub state: crate::viz::driver_view::ViewState<'a>,
    /// Run time, s.
    pub t_s: f64,
    /// Control-loop update rate, Hz.
    pub rate_hz: f64,
    /// Controller.
    pub controller: ControllerKind,
    /// Driving enabled (the human's trigger; always true for the autonomous controllers).
    pub enabled: bool,
    /// The wheel speeds commanded this cycle (left, right), m/s.
    pub wheels_cmd_mps: [f64; 2],
    /// The robot's speed from its wheel speeds, m/s.
    pub speed_mps: f64,
}

impl ViewFrame<'_> {
    /// Straight-line distance from the pose to the path's last point, m.
    pub fn to_goal_m(&self) -> Option<f64> {
        let (p, g) = (self.state.pose?, self.state.path.last()?);
        Some((g[0] - p.x_m).hypot(g[1] - p.y_m))
    }
}

/// Something that shows the run as it goes (a window) and may hand back the keys pressed in it.
pub trait Viewer {
    /// Show one cycle; returns the teleoperation keys pressed since the last call.
    fn show(&mut self, frame: &ViewFrame) -> Vec<crate::control::key::Key>;
}
