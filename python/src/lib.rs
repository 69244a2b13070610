//! `magswarm._native`: the compiled half of the Python package (docs/python.md).
//!
//! The Python layer (`magswarm/__init__.py`) turns array-likes, magpylib objects and scipy
//! rotations into contiguous float64 arrays; this module validates them, runs magswarm's
//! engines with the GIL released, and hands back numpy arrays. Every message a user can see
//! is written here, in the words the CLI uses for the same mistake.

use pyo3::prelude::*;

mod arrays;
mod device;
mod field;
mod sources;
mod swarm;

pyo3::create_exception!(
    _native,
    DeviceError,
    pyo3::exceptions::PyRuntimeError,
    "The GPU could not be opened or refused a job (the message says which, and what to do)."
);

#[pymodule]
fn _native(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add("DeviceError", m.py().get_type::<DeviceError>())?;
    m.add_class::<device::Device>()?;
    m.add_class::<swarm::Scene>()?;
    m.add_function(wrap_pyfunction!(sources::check_magnet, m)?)?;
    m.add_function(wrap_pyfunction!(field::field, m)?)?;
    m.add_function(wrap_pyfunction!(field::check_field_memory, m)?)?;
    m.add_function(wrap_pyfunction!(field::field_map, m)?)?;
    m.add_function(wrap_pyfunction!(swarm::swarm, m)?)?;
    m.add_function(wrap_pyfunction!(swarm::basin, m)?)?;
    Ok(())
}
