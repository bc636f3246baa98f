//! `hfta` from Python: the native module `hfta._hfta`, re-exported by the `hfta` package.
//!
//! A thin layer. Every computation is the library's (`hfta::pipeline`, `hfta::refine`,
//! `hfta::rollout`, `hfta::terrain`); this crate converts NumPy arrays and keywords into the
//! library's types and back, turns the library's errors into `ValueError`s whose message is the
//! CLI's (`hfta::io::error_message`), and releases the GIL around every rollout.

mod convert;
mod plan;
mod rank;
mod terrain;
mod wheel;

use pyo3::prelude::*;

/// The native module. Its members are documented in `hfta/_hfta.pyi`.
#[pymodule]
fn _hfta(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<terrain::PyTerrain>()?;
    m.add_class::<wheel::PyRover>()?;
    m.add_class::<wheel::PySoil>()?;
    m.add_class::<plan::PyPlan>()?;
    m.add_function(wrap_pyfunction!(plan::plan, m)?)?;
    m.add_function(wrap_pyfunction!(rank::rank, m)?)?;
    m.add_function(wrap_pyfunction!(rank::rollout_trace, m)?)?;
    m.add_function(wrap_pyfunction!(wheel::wheel, m)?)?;
    m.add_function(wrap_pyfunction!(wheel::soils, m)?)?;
    Ok(())
}
