//! numpy arrays in and out: contiguous float64 rows in, owned arrays of any shape out.

use glam::DVec3;
use numpy::ndarray::{ArrayD, IxDyn};
use numpy::{Element, IntoPyArray, PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

/// A numpy array of `shape` holding `data` (row-major).
pub fn array<'py, T: Element>(
    py: Python<'py>,
    data: Vec<T>,
    shape: &[usize],
) -> PyResult<Bound<'py, PyAny>> {
    let a = ArrayD::from_shape_vec(IxDyn(shape), data)
        .map_err(|e| PyValueError::new_err(format!("internal shape error: {e}")))?;
    Ok(a.into_pyarray(py).into_any())
}

/// The rows of an `(n, k)` float64 array, checked to have `k` columns; `what` names the
/// argument in the message.
pub fn rows<'a>(a: &'a PyReadonlyArray2<'_, f64>, k: usize, what: &str) -> PyResult<&'a [f64]> {
    let shape = a.shape();
    if shape[1] != k {
        return Err(PyValueError::new_err(format!(
            "{what} must have shape (n, {k}); got {shape:?}"
        )));
    }
    a.as_slice()
        .map_err(|_| PyValueError::new_err(format!("{what} must be C-contiguous")))
}

/// Points from an `(n, 3)` float64 array, refusing non-finite coordinates as `magswarm eval`
/// refuses them in a points file (the field at a NaN point means nothing; docs/python.md).
pub fn points(a: &PyReadonlyArray2<'_, f64>, what: &str) -> PyResult<Vec<DVec3>> {
    let flat = rows(a, 3, what)?;
    let mut out = Vec::with_capacity(flat.len() / 3);
    for (i, p) in flat.chunks_exact(3).enumerate() {
        for (v, name) in p.iter().zip(["x", "y", "z"]) {
            if !v.is_finite() {
                return Err(PyValueError::new_err(format!(
                    "{what}[{i}] (row {i} of the points flattened to shape (n, 3)): {name} = \
                     {v} is not finite; every coordinate must be a finite number of metres"
                )));
            }
        }
        out.push(DVec3::new(p[0], p[1], p[2]));
    }
    Ok(out)
}

/// Three finite numbers, for vector arguments.
pub fn vec3(v: [f64; 3], what: &str) -> PyResult<DVec3> {
    if v.iter().all(|x| x.is_finite()) {
        Ok(DVec3::from_array(v))
    } else {
        Err(PyValueError::new_err(format!(
            "{what} must be three finite numbers x, y, z; got {v:?}"
        )))
    }
}
