//! The slip-control neural network of the thesis (4.4, Figure 8; trained as in 6.5.1).
//!
//! A 5-10-2 back-propagation network. Inputs: phiError (heading error to the carrot, rad),
//! slipMag (|sigma| over the slip-dt window, m), slipYaw (slip direction relative to the
//! heading, rad), uL(t-1), uR(t-1) (last wheel commands, m/s), each scaled to about [-1, 1].
//! Outputs: uL(t), uR(t) in [-1, 1], times the rover's top speed. Hidden and output units are
//! tanh. Training is plain online back-propagation with learning rate eta = 0.2 and SNNS's
//! d_max = 0.1 (an output error smaller than d_max counts as none), on half the samples (the
//! other half is the test set), each training sample joined by four Monte Carlo copies whose
//! inputs are varied by up to +/-4%.
#![allow(
    clippy::needless_range_loop,
    reason = "index loops follow the maths (weights, axes)"
)]

use std::path::Path;

use rand::{Rng, SeedableRng};
use rand_chacha::ChaCha8Rng;
use serde::{Deserialize, Serialize};

/// Inputs.
pub const N_IN: usize = 5;
/// Hidden units.
pub const N_HID: usize = 10;
/// Outputs.
pub const N_OUT: usize = 2;

/// phiError of 1.0 at the input, rad: what the carrot followers see in a run (|phi| is
/// mostly under 0.3 rad); larger errors saturate at 3.
pub const PHI_SCALE_RAD: f32 = 0.3;

/// A trained network and the scaling of its inputs and outputs.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Net {
    /// Hidden weights, `[hidden][input]`.
    pub w1: Vec<[f32; N_IN]>,
    /// Hidden biases.
    pub b1: Vec<f32>,
    /// Output weights, `[output][hidden]`.
    pub w2: Vec<[f32; N_HID]>,
    /// Output biases.
    pub b2: Vec<f32>,
    /// Input scale factors (input x scale ~ [-1, 1]).
    pub input_scale: [f32; N_IN],
    /// Output 1.0 is this wheel speed, m/s.
    pub top_speed_mps: f32,
    /// What it was trained on (`controller,terrain,path` of each log).
    pub trained_on: Vec<String>,
    /// The median forward wheel command of its training runs, m/s: a drive starts the
    /// network's uL(t-1), uR(t-1) here (the thesis's runs began once the rover was moving;
    /// from a speed its training never saw the network extrapolates). 0 in older files.
    #[serde(default)]
    pub start_speed_mps: f32,
    /// The range of wheel commands in its training runs, m/s: [`Net::control`] keeps its
    /// outputs inside it, so a network trained on forward driving does not extrapolate into
    /// reversing (seen on an unseen path: it backed into the yard's edge from the start). Absent
    /// in older files: no limit beyond the top speed.
    #[serde(default)]
    pub cmd_range_mps: Option<[f32; 2]>,
}

/// One training sample in physical units.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Sample {
    /// phiError, slipMag, slipYaw, uL(t-1), uR(t-1).
    pub x: [f32; N_IN],
    /// uL(t), uR(t), m/s.
    pub y: [f32; N_OUT],
}

/// Training settings (thesis 6.5.1).
#[derive(Clone, Copy, Debug, Serialize, Deserialize)]
pub struct TrainParams {
    /// Learning rate (thesis: 0.2).
    pub eta: f32,
    /// SNNS d_max: output errors below it are not propagated (thesis: 0.1).
    pub d_max: f32,
    /// Passes over the training set.
    pub epochs: usize,
    /// Monte Carlo copies per training sample (thesis: 4).
    pub augment: usize,
    /// Input variation of the copies (thesis: 4%).
    pub augment_frac: f32,
    /// Variation of the copies' previous-command inputs uL(t-1), uR(t-1), as a fraction of top
    /// speed. Not in the thesis: see [`train`].
    pub augment_cmd_frac: f32,
    /// Add each sample's mirror image (left and right swapped). Not in the thesis: see
    /// [`train`].
    pub mirror: bool,
    /// Seed of the weights, the shuffles and the copies.
    pub seed: u64,
}

impl Default for TrainParams {
    fn default() -> Self {
        Self {
            eta: 0.2,
            d_max: 0.1,
            epochs: 200,
            augment: 4,
            augment_frac: 0.04,
            augment_cmd_frac: 0.15,
            mirror: true,
            seed: 1,
        }
    }
}

/// RMS output error (in output units, [-1, 1]) per epoch on both sets.
#[derive(Clone, Copy, Debug, Serialize)]
pub struct EpochError {
    /// Epoch (0: before training).
    pub epoch: usize,
    /// Training-set RMS error.
    pub train: f32,
    /// Test-set RMS error.
    pub test: f32,
}

impl Net {
    fn new(rng: &mut ChaCha8Rng, input_scale: [f32; N_IN], top_speed_mps: f32) -> Self {
        let mut r = |k: f32| rng.random_range(-k..k);
        Self {
            w1: (0..N_HID)
                .map(|_| std::array::from_fn(|_| r(0.5)))
                .collect(),
            b1: (0..N_HID).map(|_| r(0.1)).collect(),
            w2: (0..N_OUT)
                .map(|_| std::array::from_fn(|_| r(0.5)))
                .collect(),
            b2: vec![0.0; N_OUT],
            input_scale,
            top_speed_mps,
            trained_on: Vec::new(),
            start_speed_mps: 0.0,
            cmd_range_mps: None,
        }
    }

    fn scaled(&self, x: &[f32; N_IN]) -> [f32; N_IN] {
        std::array::from_fn(|i| (x[i] * self.input_scale[i]).clamp(-3.0, 3.0))
    }

    fn forward(&self, xs: &[f32; N_IN]) -> ([f32; N_HID], [f32; N_OUT]) {
        let h: [f32; N_HID] = std::array::from_fn(|j| {
            (self.b1[j] + (0..N_IN).map(|i| self.w1[j][i] * xs[i]).sum::<f32>()).tanh()
        });
        let o: [f32; N_OUT] = std::array::from_fn(|k| {
            (self.b2[k] + (0..N_HID).map(|j| self.w2[k][j] * h[j]).sum::<f32>()).tanh()
        });
        (h, o)
    }

    /// Wheel speeds (m/s) for physical inputs.
    pub fn control(&self, x: &[f32; N_IN]) -> (f32, f32) {
        let (_, o) = self.forward(&self.scaled(x));
        let (l, r) = (o[0] * self.top_speed_mps, o[1] * self.top_speed_mps);
        match self.cmd_range_mps {
            Some([lo, hi]) => (l.clamp(lo, hi), r.clamp(lo, hi)),
            None => (l, r),
        }
    }

    fn rms(&self, set: &[Sample]) -> f32 {
        if set.is_empty() {
            return 0.0;
        }
        let mut s = 0.0;
        for smp in set {
            let (_, o) = self.forward(&self.scaled(&smp.x));
            for k in 0..N_OUT {
                s += (smp.y[k] / self.top_speed_mps - o[k]).powi(2);
            }
        }
        (s / (set.len() * N_OUT) as f32).sqrt()
    }

    /// Load a network saved as JSON.
    pub fn load(path: &Path) -> Result<Self, crate::terrain::InputError> {
        let text = crate::io::read_text(path)?;
        let n: Net = crate::io::parse_json(path, &text)?;
        if n.w1.len() != N_HID || n.b1.len() != N_HID || n.w2.len() != N_OUT || n.b2.len() != N_OUT
        {
            return Err(crate::terrain::InputError::format(
                path,
                "expected a 5-10-2 network",
            ));
        }
        Ok(n)
    }
}

impl Sample {
    /// The same moment seen in a mirror along the heading: the rover is symmetric, so a heading
    /// error to the left with the slip to the left and the wheels' commands swapped is as
    /// valid a sample as the original.
    pub fn mirrored(&self) -> Self {
        let x = &self.x;
        Self {
            x: [-x[0], x[1], -x[2], x[4], x[3]],
            y: [self.y[1], self.y[0]],
        }
    }
}

/// Train a network; returns it and the error curves.
///
/// Three choices beyond the thesis's recipe, all needed for the closed loop (measured in the
/// simulated yard):
/// - phiError is scaled by [`PHI_SCALE_RAD`] rather than pi, so the steering signal is not
///   buried under the previous commands at the input (without this and the next, the network
///   learnt uL(t) = uL(t-1) and drifted off the path);
/// - the Monte Carlo copies vary each input by +/-`augment_frac` of its full scale (not of its
///   value, which is ~0 for a heading error near zero), and the previous-command inputs by
///   +/-`augment_cmd_frac` of top speed (default 15%) while keeping the target: the copies show
///   the network what the expert would command from a slightly wrong previous command, so its
///   map u(t-1) -> u(t) contracts towards the expert's command instead of copying its input
///   (the idea of noise injection in imitation learning, Laskey et al. 2017, "DART");
/// - with `mirror` each sample joins its mirror image ([`Sample::mirrored`]), in the same set:
///   a run along a clockwise curve shows heading errors of mostly one sign, and a network
///   trained on it alone extrapolates on a counter-clockwise one (it stalled on curvy-ccw in
///   about one training in eight; the other cause, the final approach's low speeds in the
///   samples, is left out by [`crate::yard::record::log::training_samples`]).
pub fn train(samples: &[Sample], top_speed_mps: f32, tp: &TrainParams) -> (Net, Vec<EpochError>) {
    train_with_progress(samples, top_speed_mps, tp, &mut |_, _| {})
}

/// [`train`], telling `progress(epoch, epochs)` after each epoch.
pub fn train_with_progress(
    samples: &[Sample],
    top_speed_mps: f32,
    tp: &TrainParams,
    progress: &mut dyn FnMut(usize, usize),
) -> (Net, Vec<EpochError>) {
    let mut rng = ChaCha8Rng::seed_from_u64(tp.seed);
    let input_scale = [
        1.0 / PHI_SCALE_RAD,
        1.0 / 0.05,
        1.0 / std::f32::consts::PI,
        1.0 / top_speed_mps,
        1.0 / top_speed_mps,
    ];
    let mut net = Net::new(&mut rng, input_scale, top_speed_mps);
    let mut forward: Vec<f32> = samples
        .iter()
        .map(|s| 0.5 * (s.y[0] + s.y[1]))
        .filter(|v| *v > 0.05 * top_speed_mps)
        .collect();
    forward.sort_by(f32::total_cmp);
    net.start_speed_mps = forward.get(forward.len() / 2).copied().unwrap_or(0.0);
    let (lo, hi) = samples
        .iter()
        .flat_map(|s| s.y)
        .fold((f32::INFINITY, f32::NEG_INFINITY), |(a, b), v| {
            (a.min(v), b.max(v))
        });
    net.cmd_range_mps = (lo <= hi).then_some([lo, hi]);
    // Even samples train, odd ones test; a mirror image goes with its original.
    let with_mirror = |s: &Sample| {
        let m = tp.mirror.then(|| s.mirrored());
        std::iter::once(*s).chain(m)
    };
    let test: Vec<Sample> = samples
        .iter()
        .skip(1)
        .step_by(2)
        .flat_map(with_mirror)
        .collect();
    let mut train: Vec<Sample> = Vec::new();
    for s in samples.iter().step_by(2).flat_map(with_mirror) {
        let s = &s;
        train.push(*s);
        for _ in 0..tp.augment {
            // +/-augment_frac of each input's full scale (1 / input_scale).
            let x = std::array::from_fn(|i| {
                let f = if i >= 3 {
                    tp.augment_cmd_frac
                } else {
                    tp.augment_frac
                };
                s.x[i] + rng.random_range(-f..=f) / input_scale[i]
            });
            train.push(Sample { x, y: s.y });
        }
    }
    let mut curve = Vec::with_capacity(tp.epochs + 1);
    curve.push(EpochError {
        epoch: 0,
        train: net.rms(&train),
        test: net.rms(&test),
    });
    let mut order: Vec<usize> = (0..train.len()).collect();
    for epoch in 1..=tp.epochs {
        for k in (1..order.len()).rev() {
            order.swap(k, rng.random_range(0..=k));
        }
        for &k in &order {
            let s = &train[k];
            let xs = net.scaled(&s.x);
            let (h, o) = net.forward(&xs);
            let mut d_out = [0.0f32; N_OUT];
            for j in 0..N_OUT {
                let mut e = s.y[j] / top_speed_mps - o[j];
                if e.abs() < tp.d_max {
                    e = 0.0;
                }
                d_out[j] = e * (1.0 - o[j] * o[j]);
            }
            let mut d_hid = [0.0f32; N_HID];
            for j in 0..N_HID {
                let back: f32 = (0..N_OUT).map(|k| d_out[k] * net.w2[k][j]).sum();
                d_hid[j] = back * (1.0 - h[j] * h[j]);
            }
            for k in 0..N_OUT {
                for j in 0..N_HID {
                    net.w2[k][j] += tp.eta * d_out[k] * h[j];
                }
                net.b2[k] += tp.eta * d_out[k];
            }
            for j in 0..N_HID {
                for i in 0..N_IN {
                    net.w1[j][i] += tp.eta * d_hid[j] * xs[i];
                }
                net.b1[j] += tp.eta * d_hid[j];
            }
        }
        curve.push(EpochError {
            epoch,
            train: net.rms(&train),
            test: net.rms(&test),
        });
        progress(epoch, tp.epochs);
    }
    (net, curve)
}

/// The network driving: its inputs each cycle are the follower's heading error to the
/// carrot, the slip and its own previous command (thesis Figure 8); at the goal (the
/// follower's stop rule) it stops.
#[derive(Clone, Debug)]
pub struct NeuralControl {
    net: Net,
    max_wheel_mps: f64,
    last: [f64; 2],
}

impl NeuralControl {
    /// Drive with `net`, wheel speeds limited to `max_wheel_mps`. Its uL(t-1), uR(t-1) start
    /// at its training runs' speed ([`Net::start_speed_mps`]; `cruise_mps` for older files),
    /// as in the thesis's runs, which begin once the rover is commanded forward.
    pub fn new(net: Net, cruise_mps: f64, max_wheel_mps: f64) -> Self {
        let start = if net.start_speed_mps > 0.0 {
            net.start_speed_mps as f64
        } else {
            cruise_mps
        };
        Self {
            net,
            max_wheel_mps,
            last: [start; 2],
        }
    }
}

impl super::Controller for NeuralControl {
    fn kind(&self) -> super::ControllerKind {
        super::ControllerKind::Neural
    }

    fn decide(&mut self, obs: &super::Observation) -> super::Decision {
        let lim = self.max_wheel_mps;
        self.last = if obs.arrived {
            [0.0; 2]
        } else {
            let (l, r) = self.net.control(&[
                obs.phi_rad as f32,
                obs.slip_mag_m as f32,
                obs.slip_yaw_rad as f32,
                self.last[0] as f32,
                self.last[1] as f32,
            ]);
            [(l as f64).clamp(-lim, lim), (r as f64).clamp(-lim, lim)]
        };
        super::Decision {
            wheels_mps: self.last,
            enabled: true,
            quit: false,
        }
    }

    fn last_wheels_mps(&self) -> [f64; 2] {
        self.last
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn learns_a_steering_law_reproducibly() {
        // A carrot-like law: forward 0.3 m/s, turn with the heading error.
        let samples: Vec<Sample> = (0..400)
            .map(|k| {
                let phi = ((k as f32) * 0.37).sin() * 0.8;
                let l = 0.3 - 0.4 * phi;
                let r = 0.3 + 0.4 * phi;
                Sample {
                    x: [phi, 0.01, 0.0, l, r],
                    y: [l, r],
                }
            })
            .collect();
        let tp = TrainParams {
            epochs: 60,
            ..Default::default()
        };
        let (net, curve) = train(&samples, 0.7, &tp);
        let mut heard = Vec::new();
        let (net2, _) = train_with_progress(&samples, 0.7, &tp, &mut |e, n| heard.push((e, n)));
        assert_eq!(
            net, net2,
            "seeded training is reproducible, progress or not"
        );
        assert_eq!(heard, (1..=60).map(|e| (e, 60)).collect::<Vec<_>>());
        assert!(curve.last().unwrap().test < curve[0].test, "{curve:?}");
        assert!(curve.last().unwrap().test < 0.12, "{:?}", curve.last());
        let (l, r) = net.control(&[0.5, 0.01, 0.0, 0.1, 0.5]);
        assert!(r > l, "turns left for a target on the left: {l} {r}");
        // The training commands spanned 0.3 -/+ 0.32 m/s: far outside its inputs the network
        // still commands inside that range (never a reverse it never saw).
        let [lo, hi] = net.cmd_range_mps.unwrap();
        assert!(
            (lo - (0.3 - 0.32)).abs() < 0.01 && (hi - 0.62).abs() < 0.01,
            "{lo} {hi}"
        );
        for x in [[3.0, 0.5, 3.0, -0.7, -0.7], [-3.0, 0.0, -3.0, 0.7, -0.7]] {
            let (l, r) = net.control(&x);
            assert!((lo..=hi).contains(&l) && (lo..=hi).contains(&r), "{l} {r}");
        }
    }

    #[test]
    fn a_network_trained_on_right_turns_with_mirrors_turns_left_too() {
        // Only right turns (negative heading errors) in the data, as on a clockwise curve.
        let samples: Vec<Sample> = (0..400)
            .map(|k| {
                let phi = -(((k as f32) * 0.37).sin().abs()) * 0.6;
                let l = 0.3 - 0.4 * phi;
                let r = 0.3 + 0.4 * phi;
                Sample {
                    x: [phi, 0.01, -0.5, l, r],
                    y: [l, r],
                }
            })
            .collect();
        let m = samples[7].mirrored();
        assert_eq!(m.x[0], -samples[7].x[0]);
        assert_eq!([m.x[3], m.x[4]], [samples[7].x[4], samples[7].x[3]]);
        assert_eq!(m.mirrored(), samples[7], "mirroring twice is the identity");
        let tp = TrainParams {
            epochs: 60,
            ..Default::default()
        };
        let (net, _) = train(&samples, 0.7, &tp);
        // A left turn it never saw: the law says l = 0.3 - 0.4 * 0.4, r = 0.3 + 0.4 * 0.4.
        let (l, r) = net.control(&[0.4, 0.01, 0.5, 0.14, 0.46]);
        assert!(
            (l - 0.14).abs() < 0.08 && (r - 0.46).abs() < 0.08,
            "left turn: {l} {r}"
        );
    }
}
