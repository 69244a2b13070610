//! `getB`, `getJ` and `field_map`: B and its Jacobian at points and over plane grids, on the
//! f64 CPU path (float64 arrays) or the float32 GPU kernel (float32 arrays); docs/python.md.

use glam::DVec3;
use magswarm::analysis::Plane;
use magswarm::engine::Evaluator;
use magswarm::fieldmap::{Quantity, RobotModel};
use magswarm::gpu::field::{b_of, default_chunk, to_sample, FieldRun, GpuBValue, GpuFieldValue};
use magswarm::grid::PlaneGrid;
use magswarm::physics::{force, Actuator, FieldSample, MagnetizationModel};
use numpy::{PyReadonlyArray2, PyUntypedArrayMethods};
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;
use rayon::prelude::*;

use crate::arrays::{array, points, vec3};
use crate::device::{choose, device_error, Chosen, Device};

/// Fills the entries every result dict has: the engine it ran on and the notes to show.
pub fn describe(d: &Bound<'_, PyDict>, chosen: &Chosen) -> PyResult<()> {
    let engine = chosen.engine();
    d.set_item("backend", engine.backend_name())?;
    d.set_item("adapter", engine.adapter())?;
    d.set_item("precision", engine.precision())?;
    d.set_item("notes", chosen.notes.clone())?;
    Ok(())
}

/// B and the Jacobian of `actuator` at `pts` on the chosen engine, the GIL released.
fn evaluate(
    py: Python<'_>,
    chosen: &Chosen,
    actuator: &Actuator,
    pts: &[DVec3],
) -> PyResult<Vec<FieldSample>> {
    match &chosen.device {
        None => Ok(py.detach(|| magswarm::eval::eval_points_cpu(actuator, pts))),
        Some(d) => py
            .detach(|| {
                d.eval_raw::<GpuFieldValue>(actuator, pts)
                    .map(|raw| raw.iter().map(to_sample).collect())
            })
            .map_err(device_error),
    }
}

/// B (3 per point) and, when asked, J (9 per point, rows dB_a/dx_b) on the f64 CPU path,
/// written in parallel straight into the output arrays (the same per-point arithmetic as
/// [`magswarm::eval::eval_points_cpu`], so the values are identical to the bit).
fn cpu_arrays(actuator: &Actuator, pts: &[DVec3], jacobian: bool) -> (Vec<f64>, Vec<f64>) {
    let n = pts.len();
    let mut b = vec![0.0; 3 * n];
    let mut j = vec![0.0; if jacobian { 9 * n } else { 0 }];
    if jacobian {
        b.par_chunks_mut(3)
            .zip(j.par_chunks_mut(9))
            .zip(pts.par_iter())
            .for_each(|((bo, jo), p)| {
                let s = actuator.field(*p);
                bo.copy_from_slice(&s.b.to_array());
                for (o, v) in jo.iter_mut().zip(s.jacobian_rows().into_iter().flatten()) {
                    *o = v;
                }
            });
    } else {
        b.par_chunks_mut(3)
            .zip(pts.par_iter())
            .for_each(|(bo, p)| bo.copy_from_slice(&actuator.field(*p).b.to_array()));
    }
    (b, j)
}

/// The GPU's float32 records as B (n x 3) and J (n x 3 x 3) float32 arrays, straight from
/// the kernel's values (J_zz = -(J_xx + J_yy), J symmetric: [`to_sample`]).
fn pack_raw<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, raw: &[GpuFieldValue]) -> PyResult<()> {
    let n = raw.len();
    let b: Vec<f32> = raw.iter().flat_map(|v| [v[0], v[1], v[2]]).collect();
    d.set_item("B", array(py, b, &[n, 3])?)?;
    let j: Vec<f32> = raw
        .iter()
        .flat_map(|v| {
            let [_, _, _, xx, xy, xz, yy, yz] = *v;
            [xx, xy, xz, xy, yy, yz, xz, yz, -(xx + yy)]
        })
        .collect();
    d.set_item("J", array(py, j, &[n, 3, 3])?)
}

/// The B-only kernel's float32 records as a B (n x 3) array.
fn pack_b<'py>(py: Python<'py>, d: &Bound<'py, PyDict>, raw: &[GpuBValue]) -> PyResult<()> {
    let n = raw.len();
    let b: Vec<f32> = raw.iter().flat_map(|v| [v[0], v[1], v[2]]).collect();
    d.set_item("B", array(py, b, &[n, 3])?)
}

/// Sends a GPU call whose inputs float32 cannot represent (a tiny magnet, far points:
/// `magswarm::engine::float32`) to the f64 path with a note, or refuses it when the GPU was
/// asked for by name: never a NaN from the GPU for inputs the checks accept.
fn keep_representable(chosen: &mut Chosen, actuator: &Actuator, pts: &[DVec3]) -> PyResult<()> {
    if chosen.device.is_none() {
        return Ok(());
    }
    let Some(why) = magswarm::engine::float32::float32_problem(actuator, pts) else {
        return Ok(());
    };
    if chosen.backend == magswarm::engine::Backend::Gpu {
        return Err(PyValueError::new_err(format!(
            "sources and observers: {why}; use backend='cpu' (f64) or 'auto'"
        )));
    }
    chosen.device = None;
    chosen
        .notes
        .push(format!("{why}; evaluated on the f64 CPU path instead"));
    Ok(())
}

/// Bytes a point evaluation holds per point, estimated before anything is allocated: the
/// points as f64 (24), B (24 in f64) and J (72) when asked, the GPU's float32 records (32)
/// and their float32 arrays (48); `copied` adds the caller's contiguous copy of a strided
/// or non-float64 input (24).
fn point_bytes(jacobian: bool, gpu: bool, copied: bool) -> u64 {
    let mut b = 24 + 24 + if jacobian { 72 } else { 0 };
    if gpu {
        b += 32 + 48;
    }
    if copied {
        b += 24;
    }
    b
}

/// Refuses, with `MemoryError` and the estimate, a point evaluation of `n` points (as the
/// `(..., 3)` observers' leading size, computed without allocating) that would not fit in
/// the memory available (MemAvailable, and the process's address-space limit).
#[pyfunction]
#[pyo3(signature = (n, jacobian, backend = "auto", copied = false))]
pub fn check_field_memory(n: u64, jacobian: bool, backend: &str, copied: bool) -> PyResult<()> {
    let gpu = backend != "cpu";
    magswarm::output::budget::check_memory(
        &format!("the field at {n} observers"),
        n.saturating_mul(point_bytes(jacobian, gpu, copied)),
        "pass fewer observers per call (the results of a call are held whole)",
    )
    .map_err(|e| PyMemoryError::new_err(e.to_string()))
}

/// The field of `magnets` (an `(m, 13)` array, see `sources.rs`) at `points` (`(n, 3)`):
/// a dict with `B` (and `J` when `jacobian`), `backend`, `adapter`, `precision`, `notes`.
#[pyfunction]
#[pyo3(signature = (magnets, points_xyz, backend = "auto", device = None, jacobian = true))]
pub fn field<'py>(
    py: Python<'py>,
    magnets: PyReadonlyArray2<'py, f64>,
    points_xyz: PyReadonlyArray2<'py, f64>,
    backend: &str,
    device: Option<PyRef<'py, Device>>,
    jacobian: bool,
) -> PyResult<Bound<'py, PyDict>> {
    let actuator = crate::sources::actuator(&magnets)?;
    let mut chosen = choose(py, backend, device.as_deref())?;
    let n = points_xyz.shape()[0] as u64;
    check_field_memory(
        n,
        jacobian,
        if chosen.device.is_some() {
            "gpu"
        } else {
            "cpu"
        },
        false,
    )?;
    let pts = points(&points_xyz, "observers")?;
    keep_representable(&mut chosen, &actuator, &pts)?;
    let d = PyDict::new(py);
    match &chosen.device {
        None => {
            let (b, j) = py.detach(|| cpu_arrays(&actuator, &pts, jacobian));
            let n = pts.len();
            d.set_item("B", array(py, b, &[n, 3])?)?;
            if jacobian {
                d.set_item("J", array(py, j, &[n, 3, 3])?)?;
            }
        }
        // getB runs the B-only kernel (the Jacobian's arithmetic compiled out), getJ the full one.
        Some(dev) if jacobian => {
            let raw = py
                .detach(|| dev.eval_raw::<GpuFieldValue>(&actuator, &pts))
                .map_err(device_error)?;
            pack_raw(py, &d, &raw)?;
        }
        Some(dev) => {
            let raw = py
                .detach(|| dev.eval_raw::<GpuBValue>(&actuator, &pts))
                .map_err(device_error)?;
            pack_b(py, &d, &raw)?;
        }
    }
    describe(&d, &chosen)?;
    Ok(d)
}

/// A `[min, max]` window, checked as the CLI checks `--u-range`.
fn range(r: [f64; 2], name: &str) -> PyResult<[f64; 2]> {
    if r.iter().all(|v| v.is_finite()) && r[0] < r[1] {
        Ok(r)
    } else {
        Err(PyValueError::new_err(format!(
            "{name} must be two finite numbers (min, max) with min < max (metres), got {r:?}"
        )))
    }
}

/// The quantities of `quantities=`, with the CLI's message for an unknown one.
fn quantities_of(names: &[String]) -> PyResult<Vec<Quantity>> {
    let mut qs = Vec::new();
    for n in names {
        let q = Quantity::parse(n).ok_or_else(|| {
            PyValueError::new_err(format!(
                "quantities: unknown quantity `{n}`; choose from b, jacobian, grad, force"
            ))
        })?;
        if !qs.contains(&q) {
            qs.push(q);
        }
    }
    if qs.is_empty() {
        return Err(PyValueError::new_err(
            "quantities is empty; choose from b, jacobian, grad, force",
        ));
    }
    Ok(qs)
}

/// The robot of the force channel: a saturated sphere aligned with B (the CLI's
/// `--robot-radius`, `--robot-ms`).
fn robot(radius: f64, ms: f64) -> PyResult<RobotModel> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(PyValueError::new_err(format!(
            "robot_radius must be a positive length in metres, got {radius}"
        )));
    }
    if !(ms.is_finite() && ms > 0.0) {
        return Err(PyValueError::new_err(format!(
            "robot_ms must be a positive magnetisation in A/m, got {ms}"
        )));
    }
    Ok(RobotModel {
        volume: 4.0 / 3.0 * std::f64::consts::PI * radius.powi(3),
        model: MagnetizationModel::SaturatedAligned { ms },
    })
}

/// Channel values of one sample for one quantity, in f64 (grad |B| and the force from the
/// GPU's derive kernel when given).
fn channel(q: Quantity, s: &FieldSample, derived: Option<&[f32; 8]>, r: &RobotModel) -> Vec<f64> {
    match (q, derived) {
        (Quantity::B, _) => s.b.to_array().to_vec(),
        (Quantity::Jacobian, _) => s.jacobian_rows().into_iter().flatten().collect(),
        (Quantity::Grad, Some(d)) => d[1..4].iter().map(|&v| v as f64).collect(),
        (Quantity::Grad, None) => s.grad_magnitude().to_array().to_vec(),
        (Quantity::Force, Some(d)) => d[4..7].iter().map(|&v| v as f64).collect(),
        (Quantity::Force, None) => force(&r.model, r.volume, s).to_array().to_vec(),
    }
}

/// A map of the quantities over the `nu x nv` pixel-centre grid of a plane window: a dict of
/// arrays indexed `[j, i]` (v index first, v increasing with j; docs/python.md).
#[pyfunction]
#[pyo3(signature = (magnets, origin, u_axis, v_axis, u_range, v_range, resolution, quantities,
    robot_radius = 250e-6, robot_ms = 1.0e6, backend = "auto", device = None))]
#[allow(clippy::too_many_arguments)]
pub fn field_map<'py>(
    py: Python<'py>,
    magnets: PyReadonlyArray2<'py, f64>,
    origin: [f64; 3],
    u_axis: [f64; 3],
    v_axis: [f64; 3],
    u_range: [f64; 2],
    v_range: [f64; 2],
    resolution: (usize, usize),
    quantities: Vec<String>,
    robot_radius: f64,
    robot_ms: f64,
    backend: &str,
    device: Option<PyRef<'py, Device>>,
) -> PyResult<Bound<'py, PyDict>> {
    let actuator = crate::sources::actuator(&magnets)?;
    let grid = map_grid(origin, (u_axis, v_axis), (u_range, v_range), resolution)?;
    let (plane, (nu, nv)) = (grid.plane, (grid.nu, grid.nv));
    let qs = quantities_of(&quantities)?;
    let r = robot(robot_radius, robot_ms)?;
    let mut chosen = choose(py, backend, device.as_deref())?;
    let pts = grid.points();
    keep_representable(&mut chosen, &actuator, &pts)?;
    let (samples, derived) = map_samples(py, &chosen, &actuator, &pts, (&qs, &r))?;
    let dict = PyDict::new(py);
    let gpu = chosen.device.is_some();
    let put = |name: &str, values: Vec<f64>, shape: &[usize]| -> PyResult<()> {
        let a = if gpu {
            array(py, values.into_iter().map(|v| v as f32).collect(), shape)?
        } else {
            array(py, values, shape)?
        };
        dict.set_item(name, a)
    };
    for &q in &qs {
        let mut values = Vec::with_capacity(samples.len() * 9);
        for (k, s) in samples.iter().enumerate() {
            let dv = derived.as_ref().map(|d| &d[k]);
            values.extend(channel(q, s, dv, &r));
        }
        match q {
            Quantity::B => {
                let mags = samples.iter().map(|s| s.magnitude()).collect();
                put("B", values, &[nv, nu, 3])?;
                put("Bmag", mags, &[nv, nu])?;
            }
            Quantity::Jacobian => put("J", values, &[nv, nu, 3, 3])?,
            Quantity::Grad => put("gradBmag", values, &[nv, nu, 3])?,
            Quantity::Force => put("F", values, &[nv, nu, 3])?,
        }
    }
    let (us, vs) = grid.axes();
    dict.set_item("u", array(py, us, &[nu])?)?;
    dict.set_item("v", array(py, vs, &[nv])?)?;
    let flat: Vec<f64> = pts.iter().flat_map(|p| p.to_array()).collect();
    dict.set_item("points", array(py, flat, &[nv, nu, 3])?)?;
    dict.set_item("u_axis", plane.u.to_array().to_vec())?;
    dict.set_item("v_axis", plane.v.to_array().to_vec())?;
    dict.set_item("origin", plane.origin.to_array().to_vec())?;
    describe(&dict, &chosen)?;
    Ok(dict)
}

/// The map's plane grid from the Python arguments, its memory checked (points, samples and
/// channels: at most 21 float64s a point).
fn map_grid(
    origin: [f64; 3],
    (u_axis, v_axis): ([f64; 3], [f64; 3]),
    (u_range, v_range): ([f64; 2], [f64; 2]),
    (nu, nv): (usize, usize),
) -> PyResult<PlaneGrid> {
    let (o, u, v) = (
        vec3(origin, "origin")?,
        vec3(u_axis, "u_axis")?,
        vec3(v_axis, "v_axis")?,
    );
    let plane = Plane::new(o, u, v).ok_or_else(|| {
        PyValueError::new_err(format!(
            "u_axis {u_axis:?} and v_axis {v_axis:?} must be non-zero and not parallel"
        ))
    })?;
    if nu == 0 || nv == 0 {
        return Err(PyValueError::new_err(format!(
            "resolution must be at least (1, 1), got ({nu}, {nv})"
        )));
    }
    let grid = PlaneGrid {
        plane,
        u_range: range(u_range, "u_range")?,
        v_range: range(v_range, "v_range")?,
        nu,
        nv,
    };
    // Points, samples (96 bytes each) and the channels (at most 21 float64s per point).
    let per_point = 24 + 96 + 8 * 21;
    magswarm::output::budget::check_memory(
        &format!("field_map of {nu} x {nv} points"),
        (nu as u64)
            .saturating_mul(nv as u64)
            .saturating_mul(per_point),
        "lower resolution",
    )
    .map_err(|e| PyMemoryError::new_err(e.to_string()))?;
    Ok(grid)
}

/// The samples of the map's points on the chosen engine, with the derived quantities (grad |B|,
/// the force on robot `r`) where asked for on the GPU.
fn map_samples(
    py: Python<'_>,
    chosen: &crate::device::Chosen,
    actuator: &magswarm::physics::Actuator,
    pts: &[glam::DVec3],
    (qs, r): (&[Quantity], &RobotModel),
) -> PyResult<(
    Vec<FieldSample>,
    Option<Vec<magswarm::gpu::derive::GpuDerivedValue>>,
)> {
    let wants_derived = qs
        .iter()
        .any(|q| matches!(q, Quantity::Grad | Quantity::Force));
    Ok(match &chosen.device {
        None => (
            py.detach(|| magswarm::eval::eval_points_cpu(actuator, pts)),
            None,
        ),
        Some(d) if wants_derived => py
            .detach(|| {
                let derive = d.derive()?;
                let capacity = default_chunk(&d.ctx, actuator.magnets.len()).min(pts.len());
                let run = FieldRun::new(&d.ctx, &d.field, actuator, capacity)?;
                let mut ev = Evaluator::Gpu {
                    ctx: &d.ctx,
                    pipeline: &d.field,
                    derive: Some(&derive),
                    run: Box::new(run),
                    actuator,
                    raw: Vec::new(),
                    raw_b: Vec::new(),
                };
                ev.eval_with_derived(pts, r)
            })
            .map_err(device_error)?,
        // B alone: the B-only kernel, as the CLI's map (the Jacobian, NaN, is never read).
        Some(d) if Quantity::only_b(qs) => {
            let raw = py
                .detach(|| d.eval_raw::<GpuBValue>(actuator, pts))
                .map_err(device_error)?;
            let samples = raw.iter().map(|v| FieldSample::b_only(b_of(v))).collect();
            (samples, None)
        }
        Some(_) => (evaluate(py, chosen, actuator, pts)?, None),
    })
}
