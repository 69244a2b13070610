//! Scenes, swarms and basins from Python: the same runs as `magswarm swarm` and
//! `magswarm basin` (src/engine/swarm.rs), their results as arrays instead of files.

use magswarm::analysis::ConvergencePoint;
use magswarm::engine::{run_basin, simulate, SwarmEngines};
use magswarm::swarm::basin::BasinCells;
use magswarm::swarm::model::SwarmSpec;
use magswarm::swarm::run::{to_actuator, SwarmSetup};
use magswarm::swarm::step::RobotState;
use pyo3::exceptions::{PyMemoryError, PyValueError};
use pyo3::prelude::*;
use pyo3::types::PyDict;

use crate::arrays::array;
use crate::device::{choose, Device};
use crate::field::describe;

/// A scene: magnets, and the workspace, robots and run settings when it has them.
#[pyclass(frozen, module = "magswarm._native")]
pub struct Scene {
    pub scene: magswarm::Scene,
}

fn scene_error(e: magswarm::scene::SceneError) -> PyErr {
    PyValueError::new_err(format!("cannot load the scene: {e}"))
}

#[pymethods]
impl Scene {
    /// Reads and checks a scene file (TOML), as `--scene` does.
    #[staticmethod]
    fn from_toml(py: Python<'_>, path: std::path::PathBuf) -> PyResult<Self> {
        let scene = py
            .detach(|| magswarm::Scene::from_path(&path))
            .map_err(scene_error)?;
        Ok(Self { scene })
    }

    /// Parses scene text; `origin` names it in messages.
    #[staticmethod]
    #[pyo3(signature = (text, origin = "<string>"))]
    fn from_str(text: &str, origin: &str) -> PyResult<Self> {
        let scene = magswarm::Scene::from_toml_str(text, origin).map_err(scene_error)?;
        Ok(Self { scene })
    }

    /// The embedded default scene (what the CLI runs without `--scene`).
    #[staticmethod]
    fn default() -> Self {
        Self {
            scene: magswarm::Scene::default_scene(),
        }
    }

    /// The magnets as an `(m, 13)` float64 array: dimension, polarization, position,
    /// quaternion `[x, y, z, w]` (local -> actuator frame).
    fn magnets<'py>(&self, py: Python<'py>) -> PyResult<Bound<'py, PyAny>> {
        let ms = &self.scene.actuator.magnets;
        let flat: Vec<f64> = ms
            .iter()
            .flat_map(|m| {
                let mut row = Vec::with_capacity(13);
                row.extend(m.dimension.to_array());
                row.extend(m.polarization.to_array());
                row.extend(m.position.to_array());
                row.extend(m.orientation.to_array());
                row
            })
            .collect();
        array(py, flat, &[ms.len(), 13])
    }

    /// Where the scene came from.
    #[getter]
    fn origin(&self) -> String {
        self.scene.origin.clone()
    }

    /// The scene's `name`, if any.
    #[getter]
    fn name(&self) -> Option<String> {
        self.scene.name.clone()
    }

    /// Non-fatal findings (overlapping magnets, normalised quaternions).
    #[getter]
    fn warnings(&self) -> Vec<String> {
        self.scene.warnings.clone()
    }

    /// Robots of the scene's `[[robots]]` entries (0 without a `[workspace]`).
    #[getter]
    fn robot_count(&self) -> usize {
        self.scene.swarm.as_ref().map_or(0, |s| s.robot_count())
    }

    fn __repr__(&self) -> String {
        format!(
            "magswarm.Scene('{}': {} magnets, {} robots)",
            self.scene.origin,
            self.scene.actuator.magnets.len(),
            self.robot_count()
        )
    }
}

/// The scene's swarm sections, with the CLI's message when it has none.
fn spec_of(scene: &magswarm::Scene, duration: Option<f64>) -> PyResult<SwarmSpec> {
    let Some(spec) = &scene.swarm else {
        return Err(PyValueError::new_err(format!(
            "scene `{}` has no `[workspace]` section; add `[workspace]` (origin, normal, \
             boundary) and `[[robots]]` (see scenes/paper_actuator.toml)",
            scene.origin
        )));
    };
    let mut spec = spec.clone();
    if let Some(d) = duration {
        if !(d.is_finite() && d > 0.0) {
            return Err(PyValueError::new_err(format!(
                "duration must be a positive number of seconds, got {d}"
            )));
        }
        spec.simulation.duration = d;
        spec.simulation
            .check_steps("duration")
            .map_err(PyValueError::new_err)?;
    }
    Ok(spec)
}

fn put_cp(d: &Bound<'_, PyDict>, cp: Option<&ConvergencePoint>) -> PyResult<()> {
    d.set_item("convergence_point", cp.map(|c| c.position.to_array()))?;
    d.set_item("convergence_point_plane", cp.map(|c| c.plane_coords))?;
    Ok(())
}

/// Runs the scene's robots for `duration` (default `simulation.duration`) and returns every
/// recorded frame (every `simulation.output_interval`) and the final states.
#[pyfunction]
#[pyo3(signature = (scene, duration = None, seed = None, backend = "auto", device = None))]
pub fn swarm<'py>(
    py: Python<'py>,
    scene: PyRef<'py, Scene>,
    duration: Option<f64>,
    seed: Option<u64>,
    backend: &str,
    device: Option<PyRef<'py, Device>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scene = &scene.scene;
    let mut spec = spec_of(scene, duration)?;
    if let Some(s) = seed {
        spec.simulation.seed = s;
    }
    if let Some(m) = spec.no_robots_message(&scene.origin) {
        return Err(PyValueError::new_err(m));
    }
    let n = spec.robot_count();
    let sim = spec.simulation;
    let frames = sim.frames();
    magswarm::output::budget::check_memory(
        &format!("swarm of {n} robots, {frames} frames"),
        frames.saturating_mul(n as u64 * 48),
        "shorten duration or raise simulation.output_interval",
    )
    .map_err(|e| PyMemoryError::new_err(e.to_string()))?;
    let mut chosen = choose(py, backend, device.as_deref())?;
    let actuator = &scene.actuator;
    let engine = chosen.engine();
    let backend = chosen.backend;
    let rec = py
        .detach(|| record_swarm(engine, backend, actuator, &spec))
        .map_err(crate::DeviceError::new_err)?;
    let (cp, last) = (rec.cp, &rec.last);
    chosen.notes.extend(rec.notes);
    if rec.effective == "cpu" {
        chosen.device = None;
    }
    if cp.is_none() {
        chosen.notes.push(
            "no local maximum of |B| inside the workspace; no robot can count as converged".into(),
        );
    }
    let d = PyDict::new(py);
    let nf = rec.times.len();
    d.set_item("t", array(py, rec.times, &[nf])?)?;
    d.set_item("positions", array(py, rec.pos, &[nf, n, 3])?)?;
    d.set_item("velocities", array(py, rec.vel, &[nf, n, 3])?)?;
    let conv: Vec<bool> = last.iter().map(|s| s.t_enter >= 0.0).collect();
    let tc: Vec<f64> = last
        .iter()
        .map(|s| {
            if s.t_enter >= 0.0 {
                s.t_enter
            } else {
                f64::NAN
            }
        })
        .collect();
    d.set_item("converged", array(py, conv, &[n])?)?;
    d.set_item("t_converge", array(py, tc, &[n])?)?;
    d.set_item("field_evaluation", rec.field_evaluation)?;
    d.set_item("dt", sim.dt)?;
    d.set_item("seed", sim.seed)?;
    d.set_item("tolerance", sim.tolerance)?;
    put_cp(&d, cp.as_ref())?;
    describe(&d, &chosen)?;
    Ok(d)
}

/// What a swarm run recorded for Python: the convergence point, the engine's notes and field
/// evaluation, every frame's time, positions and velocities (actuator frame), the final
/// states and the engine that ran.
struct Recorded {
    cp: Option<ConvergencePoint>,
    notes: Vec<String>,
    field_evaluation: String,
    times: Vec<f64>,
    pos: Vec<f64>,
    vel: Vec<f64>,
    last: Vec<RobotState>,
    effective: &'static str,
}

/// Runs the swarm of `spec` on `engine` (without the GIL), recording every frame.
fn record_swarm(
    engine: magswarm::engine::Engine,
    backend: magswarm::engine::Backend,
    actuator: &magswarm::physics::Actuator,
    spec: &SwarmSpec,
) -> Result<Recorded, String> {
    let sim = spec.simulation;
    let ws = &spec.workspace;
    let (setup, cp) = SwarmSetup::prepare(actuator, spec, None);
    let engines = SwarmEngines::on(engine, backend).map_err(|e| e.to_string())?;
    let mut notes = Vec::new();
    let (mut eng, note) = engines
        .swarm_engine(actuator, &setup)
        .map_err(|e| e.to_string())?;
    notes.extend(note);
    let field_evaluation = eng.field_evaluation();
    let mut times = Vec::new();
    let mut pos = Vec::new();
    let mut vel = Vec::new();
    let mut frame = |step: u64, states: &[RobotState]| -> std::io::Result<()> {
        times.push(step as f64 * sim.dt);
        for s in states {
            let (p, v) = to_actuator(ws, s);
            pos.extend(p.to_array());
            vel.extend(v.to_array());
        }
        Ok(())
    };
    let last = simulate(
        &mut eng,
        actuator,
        &setup,
        sim.steps(),
        sim.frame_every().max(1),
        Some(&mut frame),
        &mut |_, _| {},
    )
    .map_err(|e| e.to_string())?;
    Ok(Recorded {
        cp,
        notes,
        field_evaluation,
        times,
        pos,
        vel,
        last,
        effective: engines.effective().backend_name(),
    })
}

/// The convergence basin (Fig. 4, 15): a robot like population `population`'s at the
/// centre of every valid cell of a `resolution` grid over the workspace, run for `duration`.
#[pyfunction]
#[pyo3(signature = (scene, resolution = (64, 64), duration = None, tolerance = None,
    population = 0, backend = "auto", device = None))]
#[allow(clippy::too_many_arguments)]
pub fn basin<'py>(
    py: Python<'py>,
    scene: PyRef<'py, Scene>,
    resolution: (usize, usize),
    duration: Option<f64>,
    tolerance: Option<f64>,
    population: usize,
    backend: &str,
    device: Option<PyRef<'py, Device>>,
) -> PyResult<Bound<'py, PyDict>> {
    let scene = &scene.scene;
    let mut spec = spec_of(scene, duration)?;
    if let Some(t) = tolerance {
        if !(t.is_finite() && t > 0.0) {
            return Err(PyValueError::new_err(format!(
                "tolerance must be a positive distance in metres, got {t}"
            )));
        }
        spec.simulation.tolerance = t;
    }
    let (nu, nv) = resolution;
    if nu == 0 || nv == 0 || nu.saturating_mul(nv) > 16_000_000 {
        return Err(PyValueError::new_err(format!(
            "resolution ({nu}, {nv}) must have at least 1 and at most 16 million cells"
        )));
    }
    let Some(proto) = spec.populations.get(population).cloned() else {
        return Err(PyValueError::new_err(format!(
            "population {population}: the scene has {} `[[robots]]` entries",
            spec.populations.len()
        )));
    };
    let actuator = &scene.actuator;
    let cells = BasinCells::new(&spec.workspace, actuator, proto.radius, nu, nv);
    if cells.starts.is_empty() {
        return Err(PyValueError::new_err(format!(
            "no cell of the {nu}x{nv} grid is a valid start inside the workspace"
        )));
    }
    let mut chosen = choose(py, backend, device.as_deref())?;
    let engine = chosen.engine();
    let run = py.detach(|| -> Result<_, String> {
        let engines = SwarmEngines::on(engine, chosen.backend).map_err(|e| e.to_string())?;
        let notes: Vec<String> = Vec::new();
        let run = run_basin(&engines, actuator, &spec, &proto, &cells, &mut |_, _| {})
            .map_err(|e| e.to_string())?;
        Ok((run, notes, engines.effective().backend_name()))
    });
    let (run, notes, effective) = run.map_err(crate::DeviceError::new_err)?;
    chosen.notes.extend(notes);
    chosen.notes.extend(run.note.clone());
    if effective == "cpu" {
        chosen.device = None;
    }
    let o = &run.outcome;
    let d = PyDict::new(py);
    let col = |k: usize| -> Vec<f64> { o.data.iter().map(|c| c[k] as f64).collect() };
    d.set_item("converged", array(py, col(0), &[nv, nu])?)?;
    d.set_item("t_converge", array(py, o.t_converge.clone(), &[nv, nu])?)?;
    let fin: Vec<f64> = o
        .data
        .iter()
        .flat_map(|c| [c[2] as f64, c[3] as f64, c[4] as f64])
        .collect();
    d.set_item("final_positions", array(py, fin, &[nv, nu, 3])?)?;
    let g = cells.grid;
    let (us, vs) = g.axes();
    d.set_item("u", array(py, us, &[nu])?)?;
    d.set_item("v", array(py, vs, &[nv])?)?;
    d.set_item("cells_in_workspace", o.valid)?;
    d.set_item("cells_converged", o.converged)?;
    d.set_item("cell_area", cells.cell_area())?;
    d.set_item(
        "largest_converging_disc_radius",
        o.disc_radius.filter(|r| r.is_finite()),
    )?;
    d.set_item("whole_workspace_converges", o.whole())?;
    d.set_item("field_evaluation", run.field_evaluation.clone())?;
    d.set_item("tolerance", spec.simulation.tolerance)?;
    d.set_item(
        "duration",
        spec.simulation.steps() as f64 * spec.simulation.dt,
    )?;
    put_cp(&d, run.cp.as_ref())?;
    describe(&d, &chosen)?;
    Ok(d)
}
