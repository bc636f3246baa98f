//! Teleoperation (thesis 5.2.3.1): a human drives the rover's wheels with a joystick while
//! watching the world-frame view. The trigger (or a key) enables driving; stick forward and back
//! give equal wheel speeds, left and right opposite speeds, and combinations curve.
//!
//! Inputs: a gamepad (gilrs, feature `gamepad`), the keyboard (the terminal through crossterm,
//! or the driver's-view window's keys), or a script of timed stick states (what a gamepad
//! reports), so teleoperation can be tested without a person.

use std::path::Path;
use std::sync::mpsc;
use std::time::{Duration, Instant};

use super::key::{Key, KeySink};

/// What the driver's hand is doing.
#[derive(Clone, Copy, Debug, Default, PartialEq)]
pub struct Stick {
    /// The trigger (or enable key) is held: driving is enabled.
    pub enabled: bool,
    /// Left (-1) to right (+1).
    pub x: f64,
    /// Back (-1) to forward (+1).
    pub y: f64,
}

/// Wheel speeds (left, right, m/s) for a stick (thesis 5.2.3.1): forward/back moves both
/// wheels alike, left/right turns them opposite ways (right: left wheel forward), a diagonal
/// curves. Disabled: stand still.
pub fn wheel_speeds(s: &Stick, max_mps: f64) -> (f64, f64) {
    if !s.enabled {
        return (0.0, 0.0);
    }
    let (x, y) = (s.x.clamp(-1.0, 1.0), s.y.clamp(-1.0, 1.0));
    // Scale so a full diagonal saturates one wheel rather than both.
    let (l, r) = (y + x, y - x);
    let m = l.abs().max(r.abs()).max(1.0);
    (max_mps * l / m, max_mps * r / m)
}

/// One reading from an input device.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Reading {
    /// The stick now.
    Stick(Stick),
    /// The driver ended the run (Esc / q / the gamepad's Start, or the end of a script).
    Quit,
}

/// A human input device.
pub trait HumanInput {
    /// The stick at `t_s` seconds into the run.
    fn read(&mut self, t_s: f64) -> Reading;
    /// Name for the log.
    fn name(&self) -> String;
}

/// A person driving through an input device: each cycle the stick's wheel speeds
/// ([`wheel_speeds`]); standing still once the device quits or the follower's stop rule says
/// the rover is at the goal.
pub struct HumanControl {
    input: Box<dyn HumanInput>,
    max_wheel_mps: f64,
    enabled: bool,
    last: [f64; 2],
}

impl HumanControl {
    /// Drive from `input`, a full stick giving `max_wheel_mps`.
    pub fn new(input: Box<dyn HumanInput>, max_wheel_mps: f64) -> Self {
        Self {
            input,
            max_wheel_mps,
            enabled: false,
            last: [0.0; 2],
        }
    }
}

impl super::Controller for HumanControl {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Human
    }

    fn decide(&mut self, obs: &super::Observation) -> super::Decision {
        let mut quit = false;
        match self.input.read(obs.t_s) {
            Reading::Quit => quit = true,
            Reading::Stick(s) => {
                self.enabled = s.enabled;
                let (l, r) = wheel_speeds(&s, self.max_wheel_mps);
                self.last = [l, r];
            }
        }
        if quit || obs.arrived {
            self.last = [0.0; 2];
        }
        super::Decision {
            wheels_mps: self.last,
            enabled: self.enabled,
            quit,
        }
    }

    fn last_wheels_mps(&self) -> [f64; 2] {
        self.last
    }
}

/// An input device as opened, with where the view window's keys go (the keyboard's).
pub struct Opened {
    /// The device.
    pub input: Box<dyn HumanInput>,
    /// Where the driver's-view window's keys go.
    pub keys: Option<KeySink>,
    /// What to tell the driver (which keys do what).
    pub note: Option<&'static str>,
}

/// The input `spec` names (`keyboard`, `gamepad` or `script:FILE`); `view`: the driver's-view
/// window is open and can take keys. The keyboard reads the terminal when there is one, else
/// the window's keys only.
pub fn open(spec: &str, view: bool) -> Result<Opened, String> {
    let plain = |input: Box<dyn HumanInput>| Opened {
        input,
        keys: None,
        note: None,
    };
    if let Some(f) = spec.strip_prefix("script:") {
        return Ok(plain(Box::new(Script::load(Path::new(f))?)));
    }
    match spec {
        "keyboard" => {
            use std::io::IsTerminal;
            let (kb, note) = if std::io::stdin().is_terminal() {
                let kb = Keyboard::terminal()
                    .map_err(|e| format!("keyboard: cannot put the terminal in raw mode: {e}"))?;
                let note =
                    "keyboard: arrows or WASD drive, space enables/disables, Esc or q ends the run";
                (kb, note)
            } else if view {
                let note = "keyboard: no terminal; keys come from the driver's view window";
                (Keyboard::window_only(), note)
            } else {
                return Err("--input keyboard without a terminal needs --view (the keys then come from the view window)".into());
            };
            Ok(Opened {
                keys: Some(kb.window_keys()),
                input: Box::new(kb),
                note: Some(note),
            })
        }
        #[cfg(feature = "gamepad")]
        "gamepad" => Ok(plain(Box::new(Gamepad::first()?))),
        #[cfg(not(feature = "gamepad"))]
        "gamepad" => Err("--input gamepad needs the `gamepad` feature: `bash scripts/setup-system.sh --gamepad`, then build with `--features gamepad`".into()),
        other => Err(format!("--input: expected keyboard, gamepad or script:FILE, got `{other}`")),
    }
}

/// Keyboard teleoperation. Terminals and windows report presses (and auto-repeat), not
/// releases, so a direction key holds its axis for `hold` after the last press: hold a key to
/// keep going, let go and the rover stops turning (or stops) within `hold`. The driver's-view
/// window's keys come in through [`Keyboard::window_keys`].
pub struct Keyboard {
    window: (KeySink, mpsc::Receiver<(Key, Instant)>),
    enabled: bool,
    x_until: Option<(f64, Instant)>,
    y_until: Option<(f64, Instant)>,
    quit: bool,
    /// How long one press holds its axis.
    pub hold: Duration,
    terminal: bool,
    raw: bool,
}

impl Keyboard {
    /// Keys from the driver's-view window only.
    pub fn window_only() -> Self {
        Self {
            window: KeySink::channel(),
            enabled: false,
            x_until: None,
            y_until: None,
            quit: false,
            hold: Duration::from_millis(350),
            terminal: false,
            raw: false,
        }
    }

    /// Keys from the terminal and the view window. The terminal goes into raw mode at the
    /// first read (the drive's first cycle), so what is printed before the run prints
    /// normally, and back on drop, before the run's summary; raw mode is tried here once so
    /// a terminal that refuses it is an error now.
    pub fn terminal() -> std::io::Result<Self> {
        crossterm::terminal::enable_raw_mode()?;
        crossterm::terminal::disable_raw_mode()?;
        let mut k = Self::window_only();
        k.terminal = true;
        Ok(k)
    }

    /// Where the driver's-view window sends its keys (they count from when they were pressed).
    pub fn window_keys(&self) -> KeySink {
        self.window.0.clone()
    }

    /// Apply one key.
    pub fn press(&mut self, k: Key) {
        self.press_at(k, Instant::now());
    }

    /// Apply one key pressed `at`.
    fn press_at(&mut self, k: Key, at: Instant) {
        let until = at + self.hold;
        match k {
            Key::Forward => self.y_until = Some((1.0, until)),
            Key::Back => self.y_until = Some((-1.0, until)),
            Key::Left => self.x_until = Some((-1.0, until)),
            Key::Right => self.x_until = Some((1.0, until)),
            Key::Enable => self.enabled = !self.enabled,
            Key::Quit => self.quit = true,
            // A path switch is the re-planner's to take or refuse, not the teleoperation's.
            Key::AcceptSwitch | Key::RefuseSwitch => {}
        }
    }

    fn poll_terminal(&mut self) {
        use crossterm::event::{self, Event, KeyCode, KeyEventKind};
        while let Ok(true) = event::poll(Duration::ZERO) {
            let Ok(Event::Key(k)) = event::read() else {
                continue;
            };
            if k.kind == KeyEventKind::Release {
                continue;
            }
            let key = match k.code {
                KeyCode::Up | KeyCode::Char('w') => Some(Key::Forward),
                KeyCode::Down | KeyCode::Char('s') => Some(Key::Back),
                KeyCode::Left | KeyCode::Char('a') => Some(Key::Left),
                KeyCode::Right | KeyCode::Char('d') => Some(Key::Right),
                KeyCode::Char(' ') => Some(Key::Enable),
                KeyCode::Esc | KeyCode::Char('q') => Some(Key::Quit),
                KeyCode::Char('c') if k.modifiers.contains(event::KeyModifiers::CONTROL) => {
                    Some(Key::Quit)
                }
                _ => None,
            };
            if let Some(key) = key {
                self.press(key);
            }
        }
    }
}

impl Drop for Keyboard {
    fn drop(&mut self) {
        if self.raw {
            let _ = crossterm::terminal::disable_raw_mode();
        }
    }
}

impl HumanInput for Keyboard {
    fn read(&mut self, _t_s: f64) -> Reading {
        while let Ok((k, at)) = self.window.1.try_recv() {
            self.press_at(k, at);
        }
        if self.terminal && !self.raw {
            self.raw = crossterm::terminal::enable_raw_mode().is_ok();
        }
        if self.raw {
            self.poll_terminal();
        }
        if self.quit {
            return Reading::Quit;
        }
        let now = Instant::now();
        let axis =
            |a: Option<(f64, Instant)>| a.filter(|(_, u)| *u > now).map(|(v, _)| v).unwrap_or(0.0);
        Reading::Stick(Stick {
            enabled: self.enabled,
            x: axis(self.x_until),
            y: axis(self.y_until),
        })
    }

    fn name(&self) -> String {
        "keyboard".into()
    }
}

/// A script of stick states, CSV `t_s,enable,x,y` (enable 0/1), each held until the next; the
/// run ends after the last line. Lines are in time order.
#[derive(Debug)]
pub struct Script {
    steps: Vec<(f64, Stick)>,
    name: String,
}

impl Script {
    /// Parse a script; errors name the file and line.
    pub fn load(path: &Path) -> Result<Self, String> {
        let text = std::fs::read_to_string(path).map_err(|e| format!("{}: {e}", path.display()))?;
        let mut steps: Vec<(f64, Stick)> = Vec::new();
        for (n, line) in text.lines().enumerate() {
            let line = line.split('#').next().unwrap_or("").trim();
            if line.is_empty() || line.starts_with("t_s") {
                continue;
            }
            let bad = || {
                format!(
                    "{}: line {}: expected t_s,enable,x,y with enable 0 or 1 and x, y in -1..1, got `{line}`",
                    path.display(),
                    n + 1
                )
            };
            let f: Vec<f64> = line
                .split(',')
                .map(|v| v.trim().parse::<f64>())
                .collect::<Result<_, _>>()
                .map_err(|_| bad())?;
            if f.len() != 4
                || !f.iter().all(|v| v.is_finite())
                || (f[1] != 0.0 && f[1] != 1.0)
                || f[2].abs() > 1.0
                || f[3].abs() > 1.0
            {
                return Err(bad());
            }
            if steps.last().is_some_and(|(t, _)| f[0] < *t) {
                return Err(format!(
                    "{}: line {}: time goes backwards",
                    path.display(),
                    n + 1
                ));
            }
            steps.push((
                f[0],
                Stick {
                    enabled: f[1] == 1.0,
                    x: f[2],
                    y: f[3],
                },
            ));
        }
        if steps.is_empty() {
            return Err(format!("{}: no stick states", path.display()));
        }
        Ok(Self {
            steps,
            name: format!("script:{}", path.display()),
        })
    }
}

impl HumanInput for Script {
    fn read(&mut self, t_s: f64) -> Reading {
        let last = self.steps[self.steps.len() - 1].0;
        if t_s > last {
            return Reading::Quit;
        }
        let i = self.steps.partition_point(|(t, _)| *t <= t_s);
        Reading::Stick(if i == 0 {
            Stick::default()
        } else {
            self.steps[i - 1].1
        })
    }

    fn name(&self) -> String {
        self.name.clone()
    }
}

/// A gamepad through gilrs: the right trigger (or South/A) enables, the left stick drives,
/// Start ends the run.
#[cfg(feature = "gamepad")]
pub struct Gamepad {
    gilrs: gilrs::Gilrs,
    id: gilrs::GamepadId,
}

#[cfg(feature = "gamepad")]
impl Gamepad {
    /// The first connected gamepad.
    pub fn first() -> Result<Self, String> {
        let gilrs = gilrs::Gilrs::new().map_err(|e| format!("gamepad: {e}"))?;
        let id = gilrs
            .gamepads()
            .next()
            .map(|(id, _)| id)
            .ok_or("gamepad: none connected")?;
        Ok(Self { gilrs, id })
    }
}

#[cfg(feature = "gamepad")]
impl HumanInput for Gamepad {
    fn read(&mut self, _t_s: f64) -> Reading {
        use gilrs::{Axis, Button};
        while self.gilrs.next_event().is_some() {}
        let g = self.gilrs.gamepad(self.id);
        if g.is_pressed(Button::Start) {
            return Reading::Quit;
        }
        let dead = |v: f32| if v.abs() < 0.08 { 0.0 } else { v as f64 };
        Reading::Stick(Stick {
            enabled: g.is_pressed(Button::RightTrigger2)
                || g.is_pressed(Button::RightTrigger)
                || g.is_pressed(Button::South),
            x: dead(g.value(Axis::LeftStickX)),
            y: dead(g.value(Axis::LeftStickY)),
        })
    }

    fn name(&self) -> String {
        format!("gamepad:{}", self.gilrs.gamepad(self.id).name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn stick_maps_to_wheels_as_in_the_thesis() {
        let on = |x, y| Stick {
            enabled: true,
            x,
            y,
        };
        assert_eq!(wheel_speeds(&on(0.0, 1.0), 0.7), (0.7, 0.7));
        assert_eq!(wheel_speeds(&on(0.0, -0.5), 0.7), (-0.35, -0.35));
        let (l, r) = wheel_speeds(&on(1.0, 0.0), 0.7);
        assert!(l > 0.0 && (l + r).abs() < 1e-12, "turn right in place");
        let (l, r) = wheel_speeds(&on(-0.5, 1.0), 0.7);
        assert!(r > l && l > 0.0 && r <= 0.7, "curve left");
        assert_eq!(
            wheel_speeds(
                &Stick {
                    enabled: false,
                    x: 0.0,
                    y: 1.0
                },
                0.7
            ),
            (0.0, 0.0)
        );
    }

    #[test]
    fn scripts_hold_each_state_and_end() {
        let dir = tempfile::tempdir().unwrap();
        let p = dir.path().join("s.csv");
        std::fs::write(&p, "t_s,enable,x,y\n0.5,1,0,1\n2.0,1,0.3,1\n3.0,0,0,0\n").unwrap();
        let mut s = Script::load(&p).unwrap();
        assert_eq!(s.read(0.1), Reading::Stick(Stick::default()));
        assert_eq!(
            s.read(1.0),
            Reading::Stick(Stick {
                enabled: true,
                x: 0.0,
                y: 1.0
            })
        );
        assert_eq!(
            s.read(2.5),
            Reading::Stick(Stick {
                enabled: true,
                x: 0.3,
                y: 1.0
            })
        );
        assert_eq!(s.read(3.5), Reading::Quit);
        std::fs::write(&p, "0,1,0,2\n").unwrap();
        assert!(Script::load(&p).unwrap_err().contains("line 1"));
    }

    #[test]
    fn a_key_press_holds_its_axis_briefly() {
        let mut k = Keyboard::window_only();
        k.hold = Duration::from_millis(50);
        k.press(Key::Enable);
        k.press(Key::Forward);
        assert_eq!(
            k.read(0.0),
            Reading::Stick(Stick {
                enabled: true,
                x: 0.0,
                y: 1.0
            })
        );
        std::thread::sleep(Duration::from_millis(80));
        assert_eq!(
            k.read(0.0),
            Reading::Stick(Stick {
                enabled: true,
                x: 0.0,
                y: 0.0
            })
        );
        k.press(Key::Quit);
        assert_eq!(k.read(0.0), Reading::Quit);
    }
}
