//! `hfta.Rover`, `hfta.Soil`, `hfta.soils` and `hfta.wheel` (one wheel of the SWS-1 model,
//! vectorised over loads and slips).

use std::path::Path;

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use hfta::rollout::Rover;
use hfta::rollout::kernel::wheel::{SoilGpu, operating_point};
use hfta::terrain::{SoilLibrary, SoilParams};

use crate::convert::{self, py};

/// A rover: every field a rover TOML can set (see `hfta/_hfta.pyi`).
#[pyclass(name = "Rover", module = "hfta", frozen)]
pub struct PyRover {
    pub inner: Rover,
}

#[pymethods]
impl PyRover {
    /// A preset (`rocky8`, `p3at`) or a rover TOML file, as the CLI's `--rover`.
    #[staticmethod]
    fn load(spec: &str) -> PyResult<Self> {
        Ok(Self {
            inner: py(Rover::load(spec))?,
        })
    }

    /// The rover's name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Every setting, as plan.json's `rover` holds them.
    fn to_dict<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_python(py_, &self.inner)
    }

    fn __repr__(&self) -> String {
        format!(
            "Rover('{}', {} kg, {} wheels)",
            self.inner.name,
            self.inner.mass_kg,
            self.inner.wheels_b.len()
        )
    }
}

/// A soil class in SI units.
#[pyclass(name = "Soil", module = "hfta", frozen)]
pub struct PySoil {
    pub inner: SoilParams,
}

#[pymethods]
impl PySoil {
    /// The class name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// Every parameter (SI: `k_c` N/m^(n+1), `k_phi` N/m^(n+2), `c_pa`, `phi_rad`,
    /// `k_shear_m`, `density_kg_m3`) and its source.
    fn to_dict<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        convert::to_python(py_, &self.inner)
    }

    fn __repr__(&self) -> String {
        let s = &self.inner;
        format!(
            "Soil('{}', n={}, k_c={}, k_phi={}, c={} Pa, phi={:.1} deg, K={} m)",
            s.name,
            s.n,
            s.k_c,
            s.k_phi,
            s.c_pa,
            s.phi_rad.to_degrees(),
            s.k_shear_m
        )
    }
}

/// The soil library: the built-in `terrains/soils.toml`, or a soils TOML of the same form.
fn library(path: Option<&str>) -> PyResult<SoilLibrary> {
    match path {
        Some(p) => py(SoilLibrary::load(Path::new(p))),
        None => Ok(SoilLibrary::builtin()),
    }
}

/// Every soil class of a library, name -> `hfta.Soil`.
#[pyfunction]
#[pyo3(signature = (path=None))]
pub fn soils<'py>(py_: Python<'py>, path: Option<&str>) -> PyResult<Bound<'py, PyDict>> {
    let d = PyDict::new(py_);
    for s in library(path)?.classes() {
        d.set_item(&s.name, PySoil { inner: s.clone() })?;
    }
    Ok(d)
}

/// One wheel on `soil` under loads `load_n` (N) at slips `slip`, broadcast against each other.
#[pyfunction]
#[pyo3(signature = (soil, load_n, slip, *, rover=None, soils=None))]
pub fn wheel<'py>(
    py_: Python<'py>,
    soil: &Bound<'py, PyAny>,
    load_n: &Bound<'py, PyAny>,
    slip: &Bound<'py, PyAny>,
    rover: Option<&Bound<'py, PyAny>>,
    soils: Option<&str>,
) -> PyResult<Bound<'py, PyDict>> {
    let params = match soil.cast::<PySoil>() {
        Ok(s) => s.get().inner.clone(),
        Err(_) => {
            let name: String = soil
                .extract()
                .map_err(|_| PyValueError::new_err("soil: a class name or an hfta.Soil"))?;
            let lib = library(soils)?;
            lib.get(&name).cloned().ok_or_else(|| {
                PyValueError::new_err(format!(
                    "unknown soil `{name}`; known: {}",
                    lib.names().join(", ")
                ))
            })?
        }
    };
    let rover = convert::rover(rover, "rocky8")?;
    let np = py_.import("numpy")?;
    let both = np.call_method1("broadcast_arrays", (load_n, slip))?;
    let f32s = |k: usize| -> PyResult<Bound<'py, PyArrayDyn<f32>>> {
        let a = np.call_method1("ascontiguousarray", (both.get_item(k)?, "float32"))?;
        Ok(a.cast_into::<PyArrayDyn<f32>>()?)
    };
    // The broadcast shape (ascontiguousarray makes a 0-d array 1-d).
    let shape: Vec<usize> = both.get_item(0)?.getattr("shape")?.extract()?;
    let (loads, slips) = (f32s(0)?, f32s(1)?);
    let (loads, slips) = (loads.readonly(), slips.readonly());
    let (loads, slips) = (loads.as_slice()?, slips.as_slice()?);
    let check = |what: &str, v: &[f32], lo: f32, hi: f32, unit: &str| -> PyResult<()> {
        match v.iter().position(|x| !(*x >= lo && *x <= hi)) {
            Some(k) => Err(PyValueError::new_err(format!(
                "{what}: within {lo} and {hi}{unit}, got {} at index {k}",
                v[k]
            ))),
            None => Ok(()),
        }
    };
    check("load_n", loads, 0.0, 1e6, " N")?;
    check("slip", slips, -1.0, 1.0, "")?;
    let sg = SoilGpu::from(&params);
    let ops: Vec<_> = loads
        .iter()
        .zip(slips)
        .map(|(&w, &s)| operating_point(&sg, w, s, rover.wheel_radius_m, rover.wheel_width_m))
        .collect();
    let d = PyDict::new(py_);
    let cols: [(
        &str,
        fn(&hfta::rollout::kernel::wheel::OperatingPoint) -> f32,
    ); 8] = [
        ("sinkage_m", |o| o.contact.sinkage_m),
        ("contact_length_m", |o| o.contact.length_m),
        ("resistance_n", |o| o.contact.resistance_n),
        ("capacity_n", |o| o.contact.capacity_n),
        ("thrust_n", |o| o.thrust_n),
        ("net_thrust_n", |o| o.net_thrust_n),
        ("torque_nm", |o| o.torque_nm),
        ("climb_limit_deg", |o| o.climb_limit_deg),
    ];
    for (name, f) in cols {
        let a = PyArray1::from_vec(py_, ops.iter().map(f).collect()).reshape(shape.clone())?;
        d.set_item(name, a)?;
    }
    Ok(d)
}
