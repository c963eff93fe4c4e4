//! `import aec`: the AEC parts from Python (built by maturin; see `crates/aec-py/README.md`).
//!
//! This crate is the native module `aec._aec`: thin wrappers over the Rust crates' checked APIs.
//! The Python package around it (`python/aec`) adds the Gymnasium environments and
//! `aec.load_run`'s arrays.

mod arrays;
mod error;
mod nac;
mod run;
mod sparse;
mod world;

use pyo3::prelude::*;

/// The native part of the `aec` package.
#[pymodule]
fn _aec(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<sparse::PySparseCoder>()?;
    m.add_class::<nac::PyNaturalActorCritic>()?;
    m.add_class::<world::PyBinocularWorlds>()?;
    m.add_function(wrap_pyfunction!(run::load_run_native, m)?)?;
    m.add_function(wrap_pyfunction!(world::resolve_config, m)?)?;
    m.add_function(wrap_pyfunction!(world::load_textures, m)?)?;
    Ok(())
}
