//! `hfta.plan` and the `hfta.Plan` it returns: `hfta plan`'s pipeline, refinement included.

use std::path::PathBuf;
use std::sync::Arc;

use numpy::{PyArray1, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::{PyDict, PyList};

use hfta::pipeline::PlanRequest;
use hfta::plan_file::{Chosen, PlanFile};
use hfta::refine::choice::{RefineAsk, RefinedPlan};
use hfta::terrain::Terrain;
use hfta::terrain::maps::GoodnessParams;

use crate::convert::{self, RolloutKw, py};
use crate::terrain::PyTerrain;

/// A finished plan (see `hfta/_hfta.pyi`).
#[pyclass(name = "Plan", module = "hfta", frozen)]
pub struct PyPlan {
    terrain: Arc<Terrain>,
    req: PlanRequest,
    plan: RefinedPlan,
}

/// Points as an `(n, 2)` float32 array.
pub fn points_array<'py>(py_: Python<'py>, pts: &[[f32; 2]]) -> PyResult<Bound<'py, PyAny>> {
    let flat: Vec<f32> = pts.iter().flatten().copied().collect();
    Ok(PyArray1::from_vec(py_, flat)
        .reshape([pts.len(), 2])?
        .into_any())
}

/// Plan from `start` to `goal` on `terrain`, as `hfta plan` does with the same settings.
#[pyfunction]
#[pyo3(signature = (terrain, start, goal, *, rover=None, candidates=512, seed=1, iterations=1, population=None, elites=None, budget=None, time_budget=None, step_budget=None, soil_samples=1, soil_seed=7, dt=hfta::rollout::BatchSpec::default().dt, law="carrot", rank_by="mean", energy_weight=0.5, smooth=true, footprint_m=0.4, triage=None, backend="auto"))]
#[allow(clippy::too_many_arguments)]
pub fn plan(
    py_: Python<'_>,
    terrain: &PyTerrain,
    start: (f64, f64),
    goal: (f64, f64),
    rover: Option<&Bound<'_, PyAny>>,
    candidates: usize,
    seed: u64,
    iterations: usize,
    population: Option<usize>,
    elites: Option<usize>,
    budget: Option<usize>,
    time_budget: Option<f64>,
    step_budget: Option<u64>,
    soil_samples: usize,
    soil_seed: u64,
    dt: f32,
    law: &str,
    rank_by: &str,
    energy_weight: f32,
    smooth: bool,
    footprint_m: f32,
    triage: Option<&str>,
    backend: &str,
) -> PyResult<PyPlan> {
    let kw = RolloutKw::new(dt, soil_samples, soil_seed, law, rank_by, energy_weight)?;
    if candidates == 0 || candidates > hfta::plan::MAX_CANDIDATES {
        return Err(PyValueError::new_err(format!(
            "candidates: 1 to {}, got {candidates}",
            hfta::plan::MAX_CANDIDATES
        )));
    }
    if !(1..=64).contains(&iterations) {
        return Err(PyValueError::new_err(format!(
            "iterations: 1 to 64, got {iterations}"
        )));
    }
    let refine = py(RefineAsk {
        iterations,
        population,
        elites,
        budget,
        time_budget_s: time_budget,
        step_budget,
        ..RefineAsk::one_shot(candidates, seed, soil_samples)
    }
    .resolve())?;
    let req = PlanRequest::new(
        convert::point("start", start)?,
        convert::point("goal", goal)?,
    )
    .candidates(refine.first_candidates(candidates))
    .seed(seed)
    .smooth(smooth)
    .batch(kw.spec())
    .rover(convert::rover(rover, "rocky8")?)
    .weights(kw.weights())
    .rank_by(kw.rank_by)
    .triage(crate::terrain::triage(triage)?)
    .goodness(GoodnessParams {
        footprint_radius_m: footprint_m,
        ..Default::default()
    });
    let choice = convert::backend_choice(backend)?;
    let t = Arc::clone(&terrain.inner);
    let planned = py_.detach(|| {
        convert::with_backend(choice, |be| {
            refine
                .plan(&t, &req, be, &mut |_, _, _| {})
                .map_err(|e| anyhow::Error::new(e).context("planning"))
        })
    });
    Ok(PyPlan {
        terrain: t,
        req,
        plan: py(planned)?,
    })
}

#[pymethods]
impl PyPlan {
    /// The ranking of every candidate rolled out, best first (a dict of arrays).
    #[getter]
    fn ranking<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        convert::ranking(py_, &self.plan.outcome.scores, self.req.rank_by)
    }

    /// The candidate to drive, as plan.json's `chosen` (a `ValueError` when every candidate
    /// failed in every soil sample, as `hfta plan` fails).
    #[getter]
    fn chosen<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let c = py(Chosen::of(&self.plan.outcome))?;
        let d = convert::to_python(py_, &c)?;
        d.set_item("points", points_array(py_, &c.points)?)?;
        Ok(d)
    }

    /// The chosen path as the rollouts drove it, `(n, 2)` float32.
    #[getter]
    fn chosen_path<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let best = py(self.plan.outcome.chosen())?;
        points_array(py_, self.plan.outcome.batch.path_points(best.candidate))
    }

    /// Every candidate as rolled out, `(n, 2)` float32 arrays indexed by the ranking's
    /// `candidate`.
    #[getter]
    fn candidates<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyList>> {
        let b = &self.plan.outcome.batch;
        let v: PyResult<Vec<Bound<'py, PyAny>>> = (0..self.plan.outcome.scores.len())
            .map(|k| points_array(py_, b.path_points(k)))
            .collect();
        PyList::new(py_, v?)
    }

    /// The D* Lite path, `(n, 2)` float32.
    #[getter]
    fn dstar<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        points_array(py_, &self.plan.outcome.planned.dstar)
    }

    /// Wall time per stage, s.
    #[getter]
    fn times<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_python(py_, &self.plan.outcome.times)
    }

    /// Rollout throughput.
    #[getter]
    fn throughput<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_python(py_, &self.plan.outcome.throughput)
    }

    /// Which backend ran the rollouts.
    #[getter]
    fn backend(&self) -> &str {
        &self.plan.outcome.backend
    }

    /// One dict per refinement iteration (the one-shot plan's first).
    #[getter]
    fn iterations<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_python(py_, &self.plan.iterations)
    }

    /// What an anytime plan screened (None otherwise).
    #[getter]
    fn screening<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_python(py_, &self.plan.screening)
    }

    /// Write the plan file `hfta plan --out` writes, atomically.
    fn to_json(&self, path: PathBuf) -> PyResult<()> {
        let mut f = py(PlanFile::from_outcome(
            &self.terrain,
            &self.req,
            &self.plan.outcome,
            self.plan.iterations.clone(),
        ))?;
        f.screening = self.plan.screening.clone();
        f.write(&path).map_err(|e| {
            convert::value_error(
                anyhow::Error::new(e).context(format!("{}: cannot write", path.display())),
            )
        })
    }

    fn __repr__(&self) -> String {
        let o = &self.plan.outcome;
        let best = o.scores.first().map_or("none".into(), |s| s.name.clone());
        format!(
            "Plan('{}', {} candidates, best {best}, {:.3} s, {})",
            self.terrain.name,
            o.scores.len(),
            o.times.total_s,
            o.backend
        )
    }
}
