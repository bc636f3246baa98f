//! `hfta.Terrain`: a loaded terrain, kept in memory between calls.

use std::path::Path;
use std::sync::{Arc, Mutex};

use numpy::{PyArray1, PyArrayDyn, PyArrayMethods, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;
use pyo3::types::PyDict;

use hfta::rollout::{BatchSpec, Plant, RolloutError, Rover};
use hfta::terrain::arrays::{SoilLayout, TerrainArrays};
use hfta::terrain::maps::{self, GoodnessParams};
use hfta::terrain::open::TerrainSource;
use hfta::terrain::{Grid, SoilLibrary, Terrain, TriageThresholds};

use crate::convert::py;

/// A terrain: heights, a soil class per cell and obstacles (see `hfta/_hfta.pyi`).
#[pyclass(name = "Terrain", module = "hfta", frozen)]
pub struct PyTerrain {
    pub inner: Arc<Terrain>,
    /// The plants rankings on it were rolled out on, most recent last.
    plants: Mutex<Vec<Arc<Plant>>>,
}

/// Plants a terrain keeps: one per rover and batch settings a session alternates between.
const PLANTS_KEPT: usize = 4;

impl PyTerrain {
    fn new(t: Terrain) -> Self {
        Self {
            inner: Arc::new(t),
            plants: Mutex::new(Vec::new()),
        }
    }

    /// The plant of `rover` and `spec` on this terrain (its buffers, soil table and follower),
    /// built on its first use and kept, as a campaign worker keeps one per terrain: repeated
    /// rankings on one loaded terrain pay for the rollouts alone.
    pub fn plant(&self, rover: &Rover, spec: &BatchSpec) -> Result<Arc<Plant>, RolloutError> {
        let mut kept = self.plants.lock().unwrap_or_else(|e| e.into_inner());
        if let Some(k) = kept
            .iter()
            .position(|p| p.rover == *rover && p.spec == *spec)
        {
            let p = kept.remove(k);
            kept.push(Arc::clone(&p));
            return Ok(p);
        }
        let p = Arc::new(Plant::new(&self.inner, rover, spec)?);
        if kept.len() == PLANTS_KEPT {
            kept.remove(0);
        }
        kept.push(Arc::clone(&p));
        Ok(p)
    }
}

/// A `(ny, nx)` array of a grid, row 0 the southern.
fn grid_array<'py, T: numpy::Element + Clone>(
    py: Python<'py>,
    g: &Grid<T>,
) -> PyResult<Bound<'py, PyAny>> {
    Ok(PyArray1::from_vec(py, g.data.clone())
        .reshape([g.ny, g.nx])?
        .into_any())
}

/// Triage thresholds as the CLI's `--triage` spells them.
pub fn triage(value: Option<&str>) -> PyResult<Option<TriageThresholds>> {
    value
        .map(|s| {
            s.parse()
                .map_err(|e: String| PyValueError::new_err(format!("triage: {e}")))
        })
        .transpose()
}

/// A `(ny, nx)` array-like as row-major samples of `dtype` (NumPy's conversion), checked
/// against the heights' shape.
fn layer<T: numpy::Element + Copy>(
    what: &str,
    a: &Bound<'_, PyAny>,
    dtype: &str,
    shape: Option<[usize; 2]>,
) -> PyResult<(Vec<T>, [usize; 2])> {
    let expected = || {
        PyValueError::new_err(format!(
            "{what}: a 2-D array (ny, nx) of {dtype}, row 0 the southern"
        ))
    };
    let np = a.py().import("numpy")?;
    let arr = np
        .call_method1("ascontiguousarray", (a, dtype))
        .map_err(|_| expected())?
        .cast_into::<PyArrayDyn<T>>()
        .map_err(|_| expected())?;
    if arr.ndim() != 2 {
        return Err(PyValueError::new_err(format!(
            "{what}: a 2-D array (ny, nx), got shape {:?}",
            arr.shape()
        )));
    }
    let s = [arr.shape()[0], arr.shape()[1]];
    if let Some(want) = shape
        && want != s
    {
        return Err(PyValueError::new_err(format!(
            "{what}: the heights' shape {want:?}, got {s:?}"
        )));
    }
    let ro = arr.readonly();
    Ok((ro.as_slice()?.to_vec(), s))
}

#[pymethods]
impl PyTerrain {
    /// A shipped terrain's name, a manifest, or a DEM file, as the CLI's TERRAIN.
    #[staticmethod]
    #[pyo3(signature = (spec, *, window=None, soil=None))]
    fn load(
        py_: Python<'_>,
        spec: String,
        window: Option<[f64; 4]>,
        soil: Option<String>,
    ) -> PyResult<Self> {
        let src = TerrainSource { spec, window, soil };
        let opened = py_.detach(|| src.open(None));
        Ok(Self::new(py(opened)?.terrain))
    }

    /// A terrain from NumPy arrays (see the stub for the keywords).
    #[staticmethod]
    #[pyo3(signature = (heights, cell_m, *, soil=None, soil_classes=None, obstacles=None, origin=(0.0, 0.0), name="arrays".to_string(), triage=None, soils=None))]
    #[allow(clippy::too_many_arguments)]
    fn from_arrays(
        heights: &Bound<'_, PyAny>,
        cell_m: f64,
        soil: Option<&Bound<'_, PyAny>>,
        soil_classes: Option<Vec<String>>,
        obstacles: Option<&Bound<'_, PyAny>>,
        origin: (f64, f64),
        name: String,
        triage: Option<&str>,
        soils: Option<String>,
    ) -> PyResult<Self> {
        let (h, [ny, nx]) = layer::<f32>("heights", heights, "float32", None)?;
        let layout = match soil {
            None => SoilLayout::Uniform("roams-sand".into()),
            Some(s) => match s.extract::<String>() {
                Ok(name) => SoilLayout::Uniform(name),
                Err(_) => {
                    let (wide, _) = layer::<i64>("soil", s, "int64", Some([ny, nx]))?;
                    if let Some(k) = wide.iter().position(|c| !(0..=255).contains(c)) {
                        return Err(PyValueError::new_err(format!(
                            "soil: class indices 0 to 255, got {} at cell ({}, {})",
                            wide[k],
                            k % nx,
                            k / nx
                        )));
                    }
                    let index = wide.iter().map(|&c| c as u8).collect();
                    let classes = soil_classes.ok_or_else(|| {
                        PyValueError::new_err(
                            "soil_classes: the class names the soil indices stand for",
                        )
                    })?;
                    SoilLayout::Classes { index, classes }
                }
            },
        };
        let obstacles = obstacles
            .map(|o| layer::<bool>("obstacles", o, "bool", Some([ny, nx])).map(|(v, _)| v))
            .transpose()?;
        let lib = match &soils {
            Some(p) => py(SoilLibrary::load(Path::new(p)))?,
            None => SoilLibrary::builtin(),
        };
        let a = TerrainArrays {
            name,
            nx,
            ny,
            cell_m,
            origin_w: [origin.0, origin.1],
            heights: h,
            soil: layout,
            obstacles,
            triage: self::triage(triage)?,
        };
        Ok(Self::new(py(Terrain::from_arrays(
            a,
            &lib,
            "Terrain.from_arrays",
        ))?))
    }

    /// The terrain's name.
    #[getter]
    fn name(&self) -> &str {
        &self.inner.name
    }

    /// `(ny, nx)`.
    #[getter]
    fn shape(&self) -> (usize, usize) {
        (self.inner.height.ny, self.inner.height.nx)
    }

    /// Edge of a cell, m.
    #[getter]
    fn cell_m(&self) -> f32 {
        self.inner.height.cell_m
    }

    /// `(x0, y0, x1, y1)`, m.
    #[getter]
    fn extent(&self) -> (f32, f32, f32, f32) {
        let e = self.inner.height.extent_w();
        (e[0], e[1], e[2], e[3])
    }

    /// The soil classes, in the order `soil_index()` counts them.
    #[getter]
    fn soil_classes(&self) -> Vec<String> {
        self.inner.soils.iter().map(|s| s.name.clone()).collect()
    }

    /// The named paths the terrain ships, name -> `(n, 2)` float32 array.
    #[getter]
    fn paths<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyDict>> {
        let d = PyDict::new(py_);
        for p in &self.inner.paths {
            let flat: Vec<f32> = p.points.iter().flatten().copied().collect();
            d.set_item(
                &p.name,
                PyArray1::from_vec(py_, flat).reshape([p.points.len(), 2])?,
            )?;
        }
        Ok(d)
    }

    /// The DEM's coordinate system (`EPSG:4326`, `EPSG:32613`...), None without GeoKeys.
    #[getter]
    fn crs(&self) -> Option<String> {
        self.inner.georef.as_ref().map(|g| g.crs.clone())
    }

    /// A point in the DEM's own coordinates (easting, northing; or lon, lat for a geographic
    /// DEM) in the terrain's local metres, as the CLI's `--coords crs` reads `--start`.
    fn to_local(&self, x: f64, y: f64) -> PyResult<(f32, f32)> {
        let p = py(self
            .inner
            .local_point([x, y], hfta::terrain::open::Coords::Crs))?;
        Ok((p[0], p[1]))
    }

    /// Heights, m, `(ny, nx)` float32 (NaN: nodata).
    fn heights<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        grid_array(py_, &self.inner.height)
    }

    /// Soil class index per cell, `(ny, nx)` uint8 (into `soil_classes`).
    fn soil_index<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        grid_array(py_, &self.inner.soil)
    }

    /// Not-traversable cells, `(ny, nx)` bool.
    fn obstacles<'py>(&self, py_: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        grid_array(py_, &self.inner.obstacle)
    }

    /// The goodness and triage maps: a dict of `goodness` (float32 in [0, 1]), `triage`
    /// (uint8: 0 not traversable, 1 unknown, 2 traversable) and `thresholds` (lo, hi).
    #[pyo3(signature = (*, footprint_m=0.4, triage=None))]
    fn maps<'py>(
        &self,
        py_: Python<'py>,
        footprint_m: f32,
        triage: Option<&str>,
    ) -> PyResult<Bound<'py, PyDict>> {
        let gp = GoodnessParams {
            footprint_radius_m: footprint_m,
            ..Default::default()
        };
        let tt = self::triage(triage)?.unwrap_or(self.inner.triage);
        let t = &self.inner;
        let m = py(py_.detach(|| maps::compute(t, &gp, tt)))?;
        let d = PyDict::new(py_);
        d.set_item("goodness", grid_array(py_, &m.goodness)?)?;
        let classes = Grid {
            data: m.triage.data.iter().map(|c| *c as u8).collect(),
            ..Grid::like(&m.triage, 0u8)
        };
        d.set_item("triage", grid_array(py_, &classes)?)?;
        d.set_item("thresholds", m.thresholds)?;
        Ok(d)
    }

    fn __repr__(&self) -> String {
        let t = &self.inner;
        format!(
            "Terrain('{}', {} x {} cells of {} m, soils {:?})",
            t.name,
            t.height.nx,
            t.height.ny,
            t.height.cell_m,
            self.soil_classes()
        )
    }
}
