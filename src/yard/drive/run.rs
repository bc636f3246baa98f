//! The yard control loop (thesis 4.1-4.2, 5.2-5.3): at the camera rate, read the pose, measure
//! the path error and its direction and the slip vector over the slip-dt window (eq. 4), let the
//! controller pick wheel speeds, command the robot and log the cycle.

use std::io::Write;
use std::path::Path;
use std::sync::atomic::{AtomicBool, Ordering};
use std::time::Duration;

use crate::control::key::{Key, KeySink};
use crate::control::{Controller, ControllerKind};
use crate::pose::Pose2;
use crate::yard::drive::config::DriveConfig;
use crate::yard::drive::cycle::{CycleState, Pacer};
use crate::yard::drive::error::DriveError;
use crate::yard::drive::learner::{LearnReport, LearnSetup, Learner};
use crate::yard::drive::pose_source::{CameraReport, PoseSource};
use crate::yard::drive::viewer::{ViewFrame, Viewer};
use crate::yard::error::YardError;
use crate::yard::record::log::{LOG_HEADER, LogRow};
use crate::yard::record::metrics::Metrics;
use crate::yard::robot::Robot;

mod measured;

/// One run: the path (yard frame, evenly spaced at the follower's spacing, as the rollouts
/// resample a candidate), its labels, the settings and where the log goes.
#[derive(Clone, Copy, Debug)]
pub struct Run<'a> {
    /// The path.
    pub path: &'a [[f64; 2]],
    /// Its name (for the metrics).
    pub path_name: &'a str,
    /// What it is driven on (e.g. sand, wood).
    pub terrain_label: &'a str,
    /// Loop and follower settings.
    pub cfg: &'a DriveConfig,
    /// The drive log (CSV, [`crate::yard::record::log`]); the metrics JSON goes beside it (`run.csv` ->
    /// `run.json`).
    pub log_path: &'a Path,
    /// Also log the run as MCAP here (poses, commands, slip, carrot, fixes; see
    /// [`crate::yard::record::mcap_log`]).
    pub mcap_path: Option<&'a Path>,
    /// What the plan's rollouts predicted for this path, stored with the metrics.
    pub predicted: Option<crate::plan_file::Prediction>,
}

/// What only some drives have beside the robot, the pose source and the controller, handed
/// to the drive by whoever built those parts (the CLI knows which it built).
#[derive(Default)]
pub struct Extras<'a> {
    /// What shows the run as it goes (the driver's view window, the status line).
    pub viewer: Option<&'a mut dyn Viewer>,
    /// Where the view's keys go: the human's keyboard
    /// ([`crate::control::human::Keyboard::window_keys`]). The Quit key ends any run.
    pub keys: Option<KeySink>,
    /// How the camera pose source did, for the metrics
    /// ([`crate::yard::drive::camera::CameraPose::report`]).
    pub camera: Option<Box<dyn CameraReport + 'a>>,
    /// The runs the neural controller's network learnt from (its model file's `trained_on`),
    /// for the metrics.
    pub trained_on: Vec<String>,
    /// Learn the ground while driving (`drive --learn`): the soil filter's setup.
    pub learn: Option<LearnSetup>,
    /// The yard's extent `[x0, y0, x1, y1]` (m, yard frame), outlined in the view.
    pub yard_m: Option<[f64; 4]>,
    /// The file the path came from (`drive --plan` or `--path`), which the metrics refer to.
    pub path_file: Option<String>,
}

/// What a cycle told the loop.
enum Flow {
    Next,
    Done,
}

/// The loop's parts for one run.
struct Loop<'a> {
    robot: &'a mut dyn Robot,
    pose_src: &'a mut dyn PoseSource,
    ctl: &'a mut dyn Controller,
    extras: Extras<'a>,
    run: &'a Run<'a>,
    st: CycleState,
    log: std::io::BufWriter<std::fs::File>,
    mcap: Option<crate::yard::record::mcap_log::McapLog>,
    enabled: bool,
    /// The soil filter beside the loop, and what it reported.
    learner: Option<Learner>,
    learnt: Learnt,
    /// The soil estimate as the view shows it (class, parameters with their uncertainty), one
    /// line each; empty until the learner reports.
    soil_lines: Vec<String>,
    /// The same for the drive log's `soil` column ([`crate::learn::SoilEstimate::compact`]).
    soil_compact: String,
    /// The path being followed: the run's, until a re-ranking switches it.
    path: Vec<[f64; 2]>,
    /// A switch proposed to the person (`--replan ask`): the path and its predicted saving, J
    /// and share.
    proposal: Option<(Vec<[f64; 2]>, f64, f64)>,
}

/// What the learner reported during a run.
#[derive(Default)]
struct Learnt {
    last: Option<LearnReport>,
    rest: Option<crate::learn::rest::RestPrediction>,
    took_s: Vec<f64>,
    decisions: Vec<crate::replan::Decision>,
    switches: u32,
}

impl Loop<'_> {
    fn log_err(&self, e: std::io::Error) -> DriveError {
        DriveError::Log {
            path: self.run.log_path.display().to_string(),
            source: e,
        }
    }

    /// Command side wheel speeds as the body velocity they make (VEL and RVEL, see
    /// [`crate::yard::arcos::client::Pioneer::velocity`] over ARCOS).
    fn send_wheels(&self, w: [f64; 2]) -> Result<(), YardError> {
        let half = self.run.cfg.rover.half_track_m() as f64;
        self.robot
            .command_velocity(0.5 * (w[0] + w[1]), (w[1] - w[0]) / (2.0 * half))
    }

    /// Show one cycle in the view, if there is one, handing its keys to the controller; true
    /// when the Quit key (Esc/q) was pressed, which ends any run. The view's readout: the speed
    /// from the wheel speeds, the last window's slip, what is left of the path, the run time
    /// and the robot's energy (where it reports it) against the plan's prediction, and the
    /// soil estimate's lines.
    fn show(
        &mut self,
        t_s: f64,
        rate_hz: f64,
        pose: Option<Pose2>,
        carrot_r_m: f64,
        wheels_mps: [f64; 2],
    ) -> bool {
        let Some(v) = self.extras.viewer.as_deref_mut() else {
            return false;
        };
        let speed_mps = 0.5 * (wheels_mps[0] + wheels_mps[1]);
        let slip = self.st.window.slip_m;
        let predicted = self.run.predicted;
        let readout = crate::viz::driver_view::Readout {
            speed_mps,
            slip_m: slip[0].hypot(slip[1]),
            to_goal_m: pose.map(|p| crate::path::remaining_m(&self.path, [p.x_m, p.y_m])),
            time_s: t_s,
            energy_j: self.robot.last_state().and_then(|s| s.energy_j),
            predicted_time_s: predicted.map(|p| p.time_s as f64),
            predicted_energy_j: predicted.map(|p| p.energy_j as f64),
            soil_lines: self.soil_lines.clone(),
        };
        let frame = ViewFrame {
            state: crate::viz::driver_view::ViewState {
                path: &self.path,
                pose,
                carrot_r_m,
                slip_m: slip,
                breadcrumbs: &self.st.window.breadcrumbs,
                readout: Some(&readout),
                proposal: self.proposal.as_ref().map(|(path, saving_j, saving_pct)| {
                    crate::viz::driver_view::Proposal {
                        path,
                        saving_j: *saving_j,
                        saving_pct: *saving_pct,
                    }
                }),
                yard_m: self.extras.yard_m,
            },
            t_s,
            rate_hz,
            controller: self.ctl.kind(),
            enabled: self.enabled,
            wheels_cmd_mps: self.ctl.last_wheels_mps(),
            speed_mps,
        };
        let keys = v.show(&frame);
        let quit = keys.contains(&Key::Quit);
        // The person's answer to a proposed switch.
        if let Some(p) = self.proposal.take() {
            if keys.contains(&Key::AcceptSwitch) {
                self.switch_to(t_s, p.0, "accepted by the person");
            } else if keys.contains(&Key::RefuseSwitch) {
                if let Some(l) = &self.learner {
                    l.refused(t_s);
                }
                self.decided(t_s, "refused by the person");
            } else {
                self.proposal = Some(p);
            }
        }
        if let Some(sink) = &self.extras.keys {
            keys.into_iter().for_each(|k| sink.press(k));
        }
        quit
    }

    /// Follow `path` from run time `t_s` on (a re-ranking's switch, `why`).
    fn switch_to(&mut self, t_s: f64, path: Vec<[f64; 2]>, why: &str) {
        self.st.follow(self.run.cfg.gains(), &path);
        if let Some(l) = &self.learner {
            l.switched(t_s, path.clone());
        }
        self.path = path;
        self.learnt.switches += 1;
        self.decided(t_s, why);
    }

    /// Note what became of the last decision (kept with it in the metrics).
    fn decided(&mut self, t_s: f64, what: &str) {
        if let Some(d) = self.learnt.decisions.last_mut() {
            d.why = format!("{}; at {t_s:.1} s: {what}", d.why);
        }
    }

    /// Keep a report of the learner and log its estimate.
    fn learnt_report(&mut self, r: LearnReport) -> Result<(), DriveError> {
        if let Some(m) = &mut self.mcap {
            let what = match &r.update {
                crate::learn::Update::Updated { class, ess, .. } => {
                    let name = r
                        .estimate
                        .classes
                        .get(*class)
                        .map_or("?", |c| c.class.as_str());
                    format!("updated {name} (ess {ess:.1})")
                }
                crate::learn::Update::Skipped(why) => format!("skipped: {why}"),
            };
            m.soil_estimate(r.t_s, &r.estimate, &what)?;
        }
        if let Some(p) = &r.rest {
            self.learnt.rest = Some(p.clone());
        }
        self.learnt.took_s.push(r.took_s);
        if let Some(d) = r.decision.clone() {
            use crate::replan::Action;
            let action = d.action;
            let saving = match (&d.remainder, &d.best) {
                (Some(a), Some(b)) => {
                    let j = (a.energy_j - b.energy_j) as f64;
                    (j, 100.0 * j / (a.energy_j as f64).max(1e-9))
                }
                _ => (0.0, 0.0),
            };
            self.learnt.decisions.push(d);
            match (action, r.new_path.clone()) {
                (Action::Switch, Some(p)) => self.switch_to(r.t_s, p, "switched"),
                (Action::Propose, Some(p)) => self.proposal = Some((p, saving.0, saving.1)),
                _ => {}
            }
        }
        self.soil_lines = r
            .estimate
            .classes
            .iter()
            .flat_map(|c| c.view_lines())
            .collect();
        self.soil_compact = r.estimate.compact();
        self.learnt.last = Some(r);
        Ok(())
    }

    /// One cycle at run time `t`: status, pose, controller, command, log, view.
    fn cycle(&mut self, t: f64) -> Result<Flow, DriveError> {
        let rate_hz = self.run.cfg.rate_hz();
        let state = self.robot.state()?;
        let Some(pose) = self.pose_src.pose(&*self.robot)? else {
            // No reliable fix: hold the last command for one cycle, then slow down by half each
            // cycle, and stand still after a second without a fix; never steer on a bad fix.
            // The view still updates (showing "no fix") and its keys still count.
            let f = self.st.no_fix(rate_hz);
            let c = self.ctl.last_wheels_mps();
            self.send_wheels([c[0] * f, c[1] * f])?;
            let r = self.st.carrot_radius_m();
            if let Some(m) = &mut self.mcap {
                m.no_fix(t)?;
            }
            let w = state.wheels_mps;
            return Ok(if self.show(t, rate_hz, None, r, w) {
                Flow::Done
            } else {
                Flow::Next
            });
        };
        if self.st.cycles == 0 {
            check_start(pose, self.run.path)?;
        }
        // The follower, as the rollouts ran it: carrot (eq. 5) or adaptive carrot (eq. 6)
        // with the measured speed, the speed schedule and the stop rule; then the controller.
        let s = self.st.sense(t, state.wheels_mps, pose);
        let d = self.ctl.decide(&s.observation());
        self.enabled = d.enabled;
        self.send_wheels(d.wheels_mps)?;
        let tr = &s.tracked;
        let row = LogRow {
            t_s: t,
            pose,
            v_cmd_mps: tr.v_cmd_mps,
            w_cmd_rps: tr.w_cmd_rps,
            cmd_mps: d.wheels_mps,
            wheels_mps: state.wheels_mps,
            slip_m: s.slip_m,
            slip_mag_m: s.slip_mag_m,
            slip_yaw_rad: s.slip_yaw_rad,
            path_err_m: tr.err_m,
            path_err_dir_rad: tr.err_dir_rad,
            phi_err_rad: tr.phi_rad,
            carrot_r_m: tr.carrot_r_m,
            controller: format!("{:?}", self.ctl.kind()),
            soil: self.soil_compact.clone(),
        };
        // Flushed every cycle: a run killed in any way keeps every cycle it ran.
        writeln!(self.log, "{}", row.to_csv())
            .and_then(|_| self.log.flush())
            .map_err(|e| self.log_err(e))?;
        if let Some(m) = &mut self.mcap {
            m.cycle(&row)?;
        }
        if let Some(l) = &self.learner {
            l.observe(crate::learn::Sample {
                t_s: t,
                pose,
                wheels_mps: state.wheels_mps,
                energy_j: state.energy_j,
                stalled: state.stalled[0] || state.stalled[1],
            });
        }
        let reports = self
            .learner
            .as_ref()
            .map(|l| l.reports())
            .unwrap_or_default();
        for r in reports {
            self.learnt_report(r)?;
        }
        self.st.logged(t, pose);
        let shown_rate = if s.dt_s > 0.0 { 1.0 / s.dt_s } else { rate_hz };
        let w = state.wheels_mps;
        let quit = self.show(t, shown_rate, Some(pose), tr.carrot_r_m, w) | d.quit;
        Ok(if tr.arrived || quit {
            Flow::Done
        } else {
            Flow::Next
        })
    }
}

/// Drive `run.path` to its end with `ctl`, at the follower's loop rate, paced on measured time.
/// Writes one CSV row per cycle to the log (flushed each cycle), and however the run ends
/// (arrival, the controller or the view quitting, an ending signal through `interrupted`
/// ([`crate::stop_signals`]), the time budget, a link or pose error) stops the robot and writes the
/// metrics JSON beside the log with how it ended and why. Returns the metrics of a run that
/// ended well (reached, or quit), else the error.
pub fn drive<'a>(
    robot: &'a mut dyn Robot,
    pose_src: &'a mut dyn PoseSource,
    ctl: &'a mut dyn Controller,
    run: &'a Run<'a>,
    interrupted: &AtomicBool,
    viewer: Option<&'a mut dyn Viewer>,
) -> Result<Metrics, DriveError> {
    let extras = Extras {
        viewer,
        ..Extras::default()
    };
    drive_with(robot, pose_src, ctl, run, interrupted, extras)
}

/// [`drive`] with what only some drives have: a view, where its keys go, the camera's report,
/// the network's provenance.
pub fn drive_with<'a>(
    robot: &'a mut dyn Robot,
    pose_src: &'a mut dyn PoseSource,
    ctl: &'a mut dyn Controller,
    run: &'a Run<'a>,
    interrupted: &AtomicBool,
    extras: Extras<'a>,
) -> Result<Metrics, DriveError> {
    let driven = drive_measured(robot, pose_src, ctl, run, interrupted, extras)?;
    match driven.failure {
        None => Ok(driven.metrics),
        Some(e) => Err(e),
    }
}

/// How a drive that started ended: what it measured (the metrics it wrote beside its log, or
/// tried to) and, when it ended badly, why.
#[derive(Debug)]
pub struct Driven {
    /// The run's metrics, also for a drive that failed on the way (how far it got, its
    /// learning).
    pub metrics: Metrics,
    /// Why it ended badly (stuck until its time ran out, the link lost, the metrics not
    /// written); `None` when it reached the goal or was quit.
    pub failure: Option<DriveError>,
}

/// [`drive_with`] for callers that report a failed drive's metrics beside its error
/// (`hfta validate`). An error is a drive that could not start (a bad path or controller,
/// a log that cannot be created), with no metrics.
pub fn drive_measured<'a>(
    robot: &'a mut dyn Robot,
    pose_src: &'a mut dyn PoseSource,
    ctl: &'a mut dyn Controller,
    run: &'a Run<'a>,
    interrupted: &AtomicBool,
    extras: Extras<'a>,
) -> Result<Driven, DriveError> {
    let cfg = run.cfg;
    if run.path.len() < 2 {
        return Err(DriveError::Setup(
            "the path needs two points or more".into(),
        ));
    }
    if ctl.kind() != cfg.controller {
        return Err(DriveError::Setup(format!(
            "the settings are for the {:?} controller, the controller is {:?}",
            cfg.controller,
            ctl.kind()
        )));
    }
    let log_err = |e| DriveError::Log {
        path: run.log_path.display().to_string(),
        source: e,
    };
    let mut log = std::io::BufWriter::new(std::fs::File::create(run.log_path).map_err(log_err)?);
    writeln!(log, "{LOG_HEADER}")
        .and_then(|_| log.flush())
        .map_err(log_err)?;
    let human = ctl.kind() == ControllerKind::Human;
    let budget = cfg.time_budget_s(crate::path::length(run.path));
    let mcap = match run.mcap_path {
        Some(p) => Some(crate::yard::record::mcap_log::McapLog::create(
            p,
            run.path_name,
            run.path,
            pose_src.name(),
        )?),
        None => None,
    };
    if let Some(l) = &extras.learn
        && l.replan.mode == crate::replan::ReplanMode::Ask
        && extras.viewer.is_none()
    {
        return Err(DriveError::Setup(
            "--replan ask shows each proposed switch in the driver's view: give --view".into(),
        ));
    }
    let learner = match &extras.learn {
        Some(setup) => Some(
            Learner::start(setup.clone(), run.path)
                .map_err(|e| DriveError::Setup(format!("--learn: {e}")))?,
        ),
        None => None,
    };
    let mut lp = Loop {
        path: run.path.to_vec(),
        proposal: None,
        learner,
        learnt: Learnt::default(),
        enabled: !human,
        mcap,
        robot,
        pose_src,
        ctl,
        extras,
        run,
        st: CycleState::new(cfg.gains(), run.path, cfg.slip_dt_s),
        log,
        soil_lines: Vec::new(),
        soil_compact: String::new(),
    };
    let mut pacer = Pacer::new(cfg.rate_hz());
    let result = loop {
        if interrupted.load(Ordering::SeqCst) {
            break Err(DriveError::Interrupted);
        }
        let t = pacer.wait();
        if t > budget {
            break Err(DriveError::Timeout(budget));
        }
        match lp.cycle(t) {
            Ok(Flow::Next) => {}
            Ok(Flow::Done) => break Ok(()),
            Err(e) => break Err(e),
        }
    };
    // A simulator reports the energy its plant spent (a real robot does not answer).
    if result.is_ok()
        && lp.robot.last_state().is_none_or(|s| s.energy_j.is_none())
        && let Some(sim) = lp.robot.simulator()
    {
        let _ = sim.true_pose(Duration::from_millis(200));
    }
    lp.robot.stop();
    // The learner's last reports (it finishes the window it has).
    let last = lp.learner.take().map(Learner::finish).unwrap_or_default();
    let mut result = result.and(lp.log.flush().map_err(log_err));
    for r in last {
        if let Err(e) = lp.learnt_report(r) {
            result = result.and(Err(e));
        }
    }
    // The metrics first, then the MCAP (an optional copy of the log): on a full disk its
    // index must not take the room the metrics need.
    let json = run.log_path.with_extension("json");
    let m = lp.metrics(&result);
    let written = m.write(&json);
    let mcap_end = lp.mcap.take().map_or(Ok(()), |m| m.finish());
    let (metrics, result) = match (written, mcap_end) {
        (Err(e), _) => {
            let failure = DriveError::Log {
                path: json.display().to_string(),
                source: std::io::Error::new(
                    e.kind(),
                    format!(
                        "{e}; the drive itself: {}",
                        m.why.as_deref().unwrap_or("ended well")
                    ),
                ),
            };
            (m, Err(failure))
        }
        (Ok(()), Ok(())) => (m, result),
        (Ok(()), Err(e)) => {
            // The metrics again with the MCAP's failure; should that write fail, the first
            // ones stay (the write is atomic).
            let result = result.and(Err(DriveError::from(e)));
            let m = lp.metrics(&result);
            let _ = m.write(&json);
            (m, result)
        }
    };
    Ok(Driven {
        metrics,
        failure: result.err(),
    })
}

/// How far from the path's first point the robot's first pose may be, m: the follower picks
/// a path up from within a carrot radius or two; a robot farther away (at the goal, or placed
/// by a wrong `--yard-offset`) would be scored on a path it never drove.
pub const START_TOLERANCE_M: f64 = 1.0;

/// The robot's first pose `at` against `path`'s start.
fn check_start(at: Pose2, path: &[[f64; 2]]) -> Result<(), DriveError> {
    let start = path[0];
    let d = (at.x_m - start[0]).hypot(at.y_m - start[1]);
    if d <= START_TOLERANCE_M {
        return Ok(());
    }
    Err(DriveError::OffStart {
        at_m: [at.x_m, at.y_m],
        start_m: start,
        distance_m: d,
        tolerance_m: START_TOLERANCE_M,
    })
}
