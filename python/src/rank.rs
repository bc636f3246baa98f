//! `hfta.rank` (given paths rolled out and ranked, as `hfta rank`) and `hfta.rollout_trace`
//! (one rollout's per-step trace).

use numpy::PyArray1;
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use hfta::path::NamedPath;
use hfta::rollout::Batch;

use crate::convert::{self, RolloutKw, py};
use crate::terrain::PyTerrain;

/// Roll `paths` out on `terrain` under every soil sample and rank them by the HFTA cost.
#[pyfunction]
#[pyo3(signature = (terrain, paths, *, offsets=None, names=None, rover=None, soil_samples=1, soil_seed=7, dt=hfta::rollout::BatchSpec::default().dt, law="carrot", rank_by="mean", energy_weight=0.5, backend="auto"))]
#[allow(clippy::too_many_arguments)]
pub fn rank<'py>(
    py_: Python<'py>,
    terrain: &PyTerrain,
    paths: &Bound<'py, PyAny>,
    offsets: Option<Vec<usize>>,
    names: Option<Vec<String>>,
    rover: Option<&Bound<'py, PyAny>>,
    soil_samples: usize,
    soil_seed: u64,
    dt: f32,
    law: &str,
    rank_by: &str,
    energy_weight: f32,
    backend: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let kw = RolloutKw::new(dt, soil_samples, soil_seed, law, rank_by, energy_weight)?;
    let named = convert::paths(paths, offsets, names)?;
    let rover = convert::rover(rover, "rocky8")?;
    let choice = convert::backend_choice(backend)?;
    let (weights, by, spec) = (kw.weights(), kw.rank_by, kw.spec());
    let ranked = py_.detach(|| -> anyhow::Result<_> {
        let plant = terrain
            .plant(&rover, &spec)
            .map_err(|e| anyhow::Error::new(e).context("building the rollout batch"))?;
        convert::with_backend(choice, |be| {
            hfta::pipeline::rank_paths(&plant, &named, weights, by, be, &mut |_, _, _| {})
                .map_err(|e| anyhow::Error::new(e).context("rolling out the paths"))
        })
    });
    convert::ranking(py_, &py(ranked)?.scores, by)
}

/// One rollout of `path` under soil sample `soil_sample`, step by step.
#[pyfunction]
#[pyo3(signature = (terrain, path, *, rover=None, soil_sample=0, soil_samples=1, soil_seed=7, dt=hfta::rollout::BatchSpec::default().dt, law="carrot"))]
#[allow(clippy::too_many_arguments)]
pub fn rollout_trace<'py>(
    py_: Python<'py>,
    terrain: &PyTerrain,
    path: &Bound<'py, PyAny>,
    rover: Option<&Bound<'py, PyAny>>,
    soil_sample: usize,
    soil_samples: usize,
    soil_seed: u64,
    dt: f32,
    law: &str,
) -> PyResult<Bound<'py, PyDict>> {
    let kw = RolloutKw::new(dt, soil_samples, soil_seed, law, "mean", 0.5)?;
    if soil_sample >= soil_samples {
        return Err(PyValueError::new_err(format!(
            "soil_sample: below soil_samples ({soil_samples}), got {soil_sample}"
        )));
    }
    let named = [NamedPath {
        name: "path".into(),
        points: convert::points("path", path)?,
    }];
    let rover = convert::rover(rover, "rocky8")?;
    let spec = kw.spec();
    let traced = py_.detach(|| -> anyhow::Result<_> {
        let batch = terrain
            .plant(&rover, &spec)
            .and_then(|plant| Batch::on(&plant, &named))
            .map_err(|e| anyhow::Error::new(e).context("building the rollout batch"))?;
        let (result, trace) = batch.trace(soil_sample);
        Ok((result, trace, batch.path_points(0).to_vec()))
    });
    let (result, trace, pts) = py(traced)?;
    let d = PyDict::new(py_);
    let cols: [(&str, fn(&hfta::rollout::cpu::reference::TracePoint) -> f32); 8] = [
        ("t_s", |p| p.t),
        ("x_m", |p| p.x),
        ("y_m", |p| p.y),
        ("power_w", |p| p.power_w),
        ("slip", |p| p.slip),
        ("v_mps", |p| p.v),
        ("v_cmd_mps", |p| p.v_cmd),
        ("omega_cmd_rps", |p| p.omega_cmd),
    ];
    for (name, f) in cols {
        d.set_item(name, PyArray1::from_vec(py_, trace.iter().map(f).collect()))?;
    }
    d.set_item("result", convert::to_python(py_, &result)?)?;
    d.set_item("path", crate::plan::points_array(py_, &pts)?)?;
    Ok(d)
}
