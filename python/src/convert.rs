//! Conversions between Python values and the library's types: errors, the keywords every
//! rollout takes, points and paths, and the ranking table.

use numpy::{AllowTypeChange, PyArray1, PyArrayLike2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use std::sync::Mutex;

use hfta::control::follower::Law;
use hfta::path::NamedPath;
use hfta::rollout::backend::{Backend, BackendChoice};
use hfta::rollout::cost::{CostWeights, RankBy, Score};
use hfta::rollout::{BatchSpec, Rover};

use crate::wheel::PyRover;

/// A `ValueError` saying what the CLI would say after `hfta: error: `.
pub fn value_error(e: impl Into<anyhow::Error>) -> PyErr {
    let e: anyhow::Error = e.into();
    PyValueError::new_err(hfta::io::error_message(e.as_ref()))
}

/// Any library result as a Python one.
pub fn py<T, E: Into<anyhow::Error>>(r: Result<T, E>) -> PyResult<T> {
    r.map_err(value_error)
}

/// A keyword spelled as the CLI's flag value (`law="adaptive"`, `rank_by="cvar"`).
pub fn choice<T: clap::ValueEnum>(keyword: &str, value: &str) -> PyResult<T> {
    T::from_str(value, false).map_err(|_| {
        let known: Vec<String> = T::value_variants()
            .iter()
            .filter_map(|v| v.to_possible_value().map(|p| p.get_name().to_string()))
            .collect();
        PyValueError::new_err(format!(
            "{keyword}: one of {}, got `{value}`",
            known.join(", ")
        ))
    })
}

/// The rover a `rover=` keyword names: a preset name, a rover TOML path, or an `hfta.Rover`.
pub fn rover(value: Option<&Bound<'_, PyAny>>, default: &str) -> PyResult<Rover> {
    match value {
        None => py(Rover::load(default)),
        Some(v) => {
            if let Ok(r) = v.cast::<PyRover>() {
                return Ok(r.get().inner.clone());
            }
            let spec: String = v.extract().map_err(|_| {
                PyValueError::new_err("rover: a preset name, a rover TOML path or an hfta.Rover")
            })?;
            py(Rover::load(&spec))
        }
    }
}

/// The keywords every rollout takes, with the CLI's defaults.
pub struct RolloutKw {
    /// Time step, s.
    pub dt: f32,
    /// Soil samples per path.
    pub soil_samples: usize,
    /// Seed of the soil samples.
    pub soil_seed: u64,
    /// The follower's law.
    pub law: Law,
    /// The ranking statistic.
    pub rank_by: RankBy,
    /// Energy's weight in the HFTA cost.
    pub energy_weight: f32,
}

impl RolloutKw {
    /// Checked as the CLI's parsers check them (the batch checks the rest).
    pub fn new(
        dt: f32,
        soil_samples: usize,
        soil_seed: u64,
        law: &str,
        rank_by: &str,
        energy_weight: f32,
    ) -> PyResult<Self> {
        if !(0.001..=0.1).contains(&dt) {
            return Err(PyValueError::new_err(format!(
                "dt: a time step within 0.001 and 0.1 s, got {dt}"
            )));
        }
        if soil_samples == 0 || soil_samples > hfta::rollout::MAX_ROLLOUTS {
            return Err(PyValueError::new_err(format!(
                "soil_samples: 1 to {}, got {soil_samples}",
                hfta::rollout::MAX_ROLLOUTS
            )));
        }
        if !(0.0..=1.0).contains(&energy_weight) {
            return Err(PyValueError::new_err(format!(
                "energy_weight: within 0 and 1, got {energy_weight}"
            )));
        }
        Ok(Self {
            dt,
            soil_samples,
            soil_seed,
            law: choice("law", law)?,
            rank_by: choice("rank_by", rank_by)?,
            energy_weight,
        })
    }

    /// The batch settings, as `hfta rank` and `hfta plan` make them.
    pub fn spec(&self) -> BatchSpec {
        BatchSpec {
            dt: self.dt,
            soil_samples: self.soil_samples,
            soil_seed: self.soil_seed,
            spacing_m: 0.0,
            law: self.law,
        }
    }

    /// The HFTA weights.
    pub fn weights(&self) -> CostWeights {
        CostWeights::energy_share(self.energy_weight)
    }
}

/// The backends acquired so far, one per choice: a GPU context (or `auto`'s probe for one)
/// costs more than a whole CPU plan, so a process pays it once, on its first call.
static BACKENDS: Mutex<Vec<(BackendChoice, Backend)>> = Mutex::new(Vec::new());

/// The choice a `backend=` keyword names (`auto`: a hardware GPU if there is one, else the
/// CPU, as the CLI's `--backend auto`).
pub fn backend_choice(name: &str) -> PyResult<BackendChoice> {
    choice("backend", name)
}

/// `f` with the backend of `choice`, acquired on its first use and kept for the process. Calls
/// from several Python threads take turns (each plan already uses every core).
pub fn with_backend<T>(
    choice: BackendChoice,
    f: impl FnOnce(&mut Backend) -> anyhow::Result<T>,
) -> anyhow::Result<T> {
    let mut cache = BACKENDS.lock().unwrap_or_else(|e| e.into_inner());
    let k = match cache.iter().position(|(c, _)| *c == choice) {
        Some(k) => k,
        None => {
            let (b, _note) = Backend::select(choice)?;
            cache.push((choice, b));
            cache.len() - 1
        }
    };
    f(&mut cache[k].1)
}

/// An `(n, 2)` array-like of x, y metres as points.
pub fn points(what: &str, a: &Bound<'_, PyAny>) -> PyResult<Vec<[f32; 2]>> {
    let arr: PyArrayLike2<'_, f32, AllowTypeChange> = a.extract().map_err(|_| {
        PyValueError::new_err(format!(
            "{what}: an (n, 2) array of x, y metres (anything numpy.asarray turns into one)"
        ))
    })?;
    let v = arr.as_array();
    if v.ncols() != 2 || v.nrows() < 2 {
        return Err(PyValueError::new_err(format!(
            "{what}: an (n, 2) array of x, y metres with n >= 2, got shape {:?}",
            arr.shape()
        )));
    }
    Ok(v.rows().into_iter().map(|r| [r[0], r[1]]).collect())
}

/// An `(x, y)` pair of metres.
pub fn point(what: &str, p: (f64, f64)) -> PyResult<[f32; 2]> {
    let (x, y) = (p.0 as f32, p.1 as f32);
    if !(x.is_finite() && y.is_finite()) {
        return Err(PyValueError::new_err(format!(
            "{what}: finite x, y metres, got ({}, {})",
            p.0, p.1
        )));
    }
    Ok([x, y])
}

/// Paths from a dict of name -> `(n, 2)` array, a list of arrays (named `path0`, `path1`...,
/// or by `names`), or with `offsets` one `(N, 2)` array cut at those row offsets (a ragged
/// batch: path `k` is rows `offsets[k]..offsets[k+1]`).
pub fn paths(
    obj: &Bound<'_, PyAny>,
    offsets: Option<Vec<usize>>,
    names: Option<Vec<String>>,
) -> PyResult<Vec<NamedPath>> {
    let mut out: Vec<NamedPath> = Vec::new();
    if let Some(off) = offsets {
        let all = points("paths", obj)?;
        let ok = off.len() >= 2 && off.windows(2).all(|w| w[0] <= w[1]) && off[0] == 0;
        if !ok || off[off.len() - 1] != all.len() {
            return Err(PyValueError::new_err(format!(
                "offsets: rising row offsets from 0 to the {} rows of paths, got {off:?}",
                all.len()
            )));
        }
        for (k, w) in off.windows(2).enumerate() {
            out.push(NamedPath {
                name: format!("path{k}"),
                points: all[w[0]..w[1]].to_vec(),
            });
        }
    } else if let Ok(d) = obj.cast::<PyDict>() {
        for (k, v) in d.iter() {
            let name: String = k.str()?.to_string();
            out.push(NamedPath {
                points: points(&format!("paths[{name:?}]"), &v)?,
                name,
            });
        }
    } else {
        let list: Vec<Bound<'_, PyAny>> = obj.extract().map_err(|_| {
            PyValueError::new_err(
                "paths: a list of (n, 2) arrays, a dict of them, or an (N, 2) array with offsets",
            )
        })?;
        for (k, v) in list.iter().enumerate() {
            out.push(NamedPath {
                name: format!("path{k}"),
                points: points(&format!("paths[{k}]"), v)?,
            });
        }
    }
    if let Some(names) = names {
        if names.len() != out.len() {
            return Err(PyValueError::new_err(format!(
                "names: one per path ({}), got {}",
                out.len(),
                names.len()
            )));
        }
        for (p, n) in out.iter_mut().zip(names) {
            p.name = n;
        }
    }
    if out.is_empty() {
        return Err(PyValueError::new_err("paths: at least one path"));
    }
    Ok(out)
}

/// The ranking as a dict of equal-length NumPy arrays, best first: `rank`, `candidate`
/// (int64), `name`, `outcome` (str), and the float32 columns of the CLI's table: `cost` is
/// the statistic ranked on (`cost_cvar90` for `rank_by="cvar"`, else `cost_mean`), and
/// `energy_per_m` is NaN where the path was too short to say.
pub fn ranking<'py>(py: Python<'py>, scores: &[Score], by: RankBy) -> PyResult<Bound<'py, PyDict>> {
    let np = py.import("numpy")?;
    let d = PyDict::new(py);
    let ints =
        |f: fn(&Score) -> usize| -> Vec<i64> { scores.iter().map(|s| f(s) as i64).collect() };
    d.set_item("rank", PyArray1::from_vec(py, ints(|s| s.rank)))?;
    d.set_item("candidate", PyArray1::from_vec(py, ints(|s| s.candidate)))?;
    let strs = |v: Vec<&str>| -> PyResult<Bound<'py, PyAny>> {
        np.call_method1("asarray", (PyList::new(py, v)?, "U"))
    };
    d.set_item(
        "name",
        strs(scores.iter().map(|s| s.name.as_str()).collect())?,
    )?;
    d.set_item(
        "outcome",
        strs(scores.iter().map(|s| s.outcome.name()).collect())?,
    )?;
    let cols: [(&str, fn(&Score) -> f32); 9] = [
        ("energy_j", |s| s.energy_j),
        ("path_error_ms", |s| s.path_error_ms),
        ("time_s", |s| s.time_s),
        ("mean_slip", |s| s.mean_slip),
        ("slip_dist_m", |s| s.slip_dist_m),
        ("energy_per_m", |s| s.energy_per_m.unwrap_or(f32::NAN)),
        ("cost_mean", |s| s.cost_mean),
        ("cost_cvar90", |s| s.cost_cvar90),
        ("p_fail", |s| s.p_fail),
    ];
    let cost: Vec<f32> = scores.iter().map(|s| s.cost(by)).collect();
    d.set_item("cost", PyArray1::from_vec(py, cost))?;
    for (name, f) in cols {
        d.set_item(name, PyArray1::from_vec(py, scores.iter().map(f).collect()))?;
    }
    Ok(d)
}

/// Any serde value as the Python object `json.loads` makes of it (dicts, lists, floats).
pub fn to_python<'py>(py_: Python<'py>, v: &impl serde::Serialize) -> PyResult<Bound<'py, PyAny>> {
    let text = py(serde_json::to_string(v))?;
    py_.import("json")?.call_method1("loads", (text,))
}
