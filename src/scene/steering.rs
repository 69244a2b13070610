//! The steering sections of a scene: `[frames]` (the chain of Fig. 7, eq. 12-16, true and
//! estimated) and `[steering]` (path, arm, controller, sensors, disturbances), SI units,
//! validated with errors that name the key. docs/steering.md.
//!
//! ```toml
//! [frames]                       # every frame optional; default: the actuator's start frame
//! rob_T_eff = { position = [0, 0, 0], orientation = { axis = [0, 0, 1], angle_deg = 0 } }
//! eff_T_act = { position = [0.0878, 0.0711, -0.1473] }
//! eff_T_target = { position = [0.0, 0.05, 0.0] }
//! rob_T_cam = { position = [0.3, 0.0, 0.5], rotation = [[1, 0, 0], [0, -1, 0], [0, 0, -1]] }
//! cam_T_mic = { position = [0.0, 0.0, 0.4] }   # or calibration = "calibration.toml" (mic1)
//! M_T_m = { position = [0.0, 0.0, 0.0] }
//! [frames.estimated]             # what the controller believes; default: the true frames
//! eff_T_act = { position = [0.0880, 0.0710, -0.1470] }
//!
//! [steering]
//! control = "open_loop"          # or "closed_loop"
//! law = "paper"                  # closed loop: "paper", "lead" (kp, ki, max_correction) or
//!                                #  "track" (speed, [steering.track]: steering_control.rs)
//! tolerance = 200e-6             # closed loop, m
//! arrive = 20e-6                 # open loop: the planner's "reached", m
//! margin = 0.2                   # open loop: extra time per goal
//! compensate = true              # re-measure the markers every camera frame (eq. 16)
//! goal_timeout = 10.0            # s
//! hold = 0.0                     # s on after the last goal
//! max_time = 600.0               # s, the latest end of a run (default: spec::default_max_time)
//! start_offset = [0.0, 0.0]      # robot start - first goal, (u, v), m
//! start_spread = 0.0             # ensembles: disc of starts, m
//! eff_x_cp = [0.0878, 0.0711, -0.0883]   # optional, effector frame, m
//! seed = 1
//! [steering.path]                # shape = "rectangle" | "polyline" | "spiral" | "waypoints"
//! shape = "rectangle"
//! centre = [0.0, 0.0]
//! size = [0.01, 0.006]
//! spacing = 5e-4                 # m between goal points
//! [steering.motion]              # speed (m/s), accel (m/s^2), repeatability (m)
//! [steering.microscope]          # rate (Hz), latency (s), noise_px, pixel_size (m), fov (m)
//! [steering.camera]              # rate (Hz), translation_noise (m), rotation_noise_deg
//! [steering.planner]             # the planner's model: viscosity, ms, radius
//! [[steering.disturbance]]       # kind = "magnet" (dimension, polarization, position,
//!                                #  orientation, on, off) or "workspace" (at, ramp, displacement)
//! ```

use std::path::{Path, PathBuf};

use glam::{DAffine3, DMat3, DVec2, DVec3};

use super::actuator::{parse_magnet_with, parse_orientation};
use super::reader::{Node, TableNode};
use super::steering_path::parse_path;
use super::SceneError;
use crate::steer::frames::{check_rotation, workspace_frame, FrameChain};
use crate::steer::motion::MotionLimits;
use crate::steer::spec::{
    default_max_time, Camera, Disturbance, Microscope, PlannerModel, SteerSpec,
};
use crate::swarm::model::SwarmSpec;

const FRAME_KEYS: [&str; 6] = [
    "rob_T_eff",
    "eff_T_act",
    "eff_T_target",
    "rob_T_cam",
    "cam_T_mic",
    "M_T_m",
];

/// A pose `{ position = [..], orientation = {..} }` or `{ position, rotation = [[row], ..] }`;
/// a rotation matrix must be orthonormal with determinant +1.
fn parse_pose(node: &Node) -> Result<DAffine3, SceneError> {
    let t = node.table()?;
    t.deny_unknown(&["position", "orientation", "rotation"])?;
    let pos = t.require("position", "[x, y, z] in metres")?.vec3()?;
    let mut warnings = Vec::new();
    let rot = match (t.get("orientation"), t.get("rotation")) {
        (Some(_), Some(_)) => {
            return Err(SceneError::invalid(
                t.path(),
                "give either `orientation` or `rotation`, not both",
            ))
        }
        (Some(o), None) => DMat3::from_quat(parse_orientation(&o, &mut warnings)?),
        (None, Some(r)) => {
            let rows = r.vec3_list()?;
            if rows.len() != 3 {
                return Err(SceneError::invalid(
                    r.path(),
                    format!(
                        "has {} rows; expected a 3 x 3 matrix [[r00, r01, r02], ..]",
                        rows.len()
                    ),
                ));
            }
            let m = DMat3::from_cols(rows[0], rows[1], rows[2]).transpose();
            if let Err(dev) = check_rotation(&m) {
                return Err(SceneError::invalid(
                    r.path(),
                    format!(
                        "is not a rotation: R^T R differs from the identity (or det R from +1) \
                         by {dev:.3e}, over {:.0e}; give an orthonormal matrix with det +1",
                        crate::steer::frames::ORTHONORMAL_TOLERANCE
                    ),
                ));
            }
            m
        }
        (None, None) => DMat3::IDENTITY,
    };
    Ok(DAffine3 {
        matrix3: rot,
        translation: pos,
    })
}

/// `path` relative to the scene file's folder (the current folder for the embedded scene).
pub(super) fn beside(origin: &str, path: &str) -> PathBuf {
    let p = Path::new(path);
    if p.is_absolute() {
        return p.to_path_buf();
    }
    match Path::new(origin).parent() {
        Some(dir) if !origin.starts_with('<') => dir.join(p),
        _ => p.to_path_buf(),
    }
}

/// One copy of the chain from `t` (missing frames from `base`).
fn parse_chain(
    t: &TableNode,
    base: FrameChain,
    origin: &str,
    extra: &[&str],
) -> Result<FrameChain, SceneError> {
    let mut allowed: Vec<&str> = FRAME_KEYS.to_vec();
    allowed.push("calibration");
    allowed.extend_from_slice(extra);
    t.deny_unknown(&allowed)?;
    let mut c = base;
    let get = |k: &str| -> Result<Option<DAffine3>, SceneError> {
        t.get(k).map(|n| parse_pose(&n)).transpose()
    };
    if let Some(p) = get("rob_T_eff")? {
        c.rob_t_eff = p;
    }
    if let Some(p) = get("eff_T_act")? {
        c.eff_t_act = p;
    }
    if let Some(p) = get("eff_T_target")? {
        c.eff_t_target = p;
    }
    if let Some(p) = get("rob_T_cam")? {
        c.rob_t_cam = p;
    }
    if let Some(p) = get("M_T_m")? {
        c.marker_t_m = p;
    }
    match (get("cam_T_mic")?, t.get("calibration")) {
        (Some(_), Some(n)) => {
            return Err(SceneError::invalid(
                n.path(),
                "give either `cam_T_mic` or `calibration`, not both",
            ))
        }
        (Some(p), None) => c.cam_t_mic = p,
        (None, Some(n)) => {
            let file = beside(origin, n.string()?);
            let text = std::fs::read_to_string(&file).map_err(|e| {
                SceneError::invalid(n.path(), format!("cannot read {}: {e}", file.display()))
            })?;
            let label = file.display().to_string();
            let doc = super::parse_toml(&text, &label)?;
            let (_, _, _, cam_t_mic1, _) =
                crate::vision::files::parse_calibration_table(&TableNode::root(&doc), &[])
                    .map_err(|e| {
                        SceneError::invalid(
                            n.path(),
                            format!(
                                "{label} is not a calibration written by `magswarm calibrate`: {e}"
                            ),
                        )
                    })?;
            c.cam_t_mic = cam_t_mic1;
        }
        (None, None) => {}
    }
    Ok(c)
}

pub(super) fn opt_f64(
    t: &TableNode,
    key: &str,
    default: f64,
    check: fn(&Node) -> Result<f64, SceneError>,
) -> Result<f64, SceneError> {
    match t.get(key) {
        Some(n) => check(&n),
        None => Ok(default),
    }
}

pub(super) fn positive(n: &Node) -> Result<f64, SceneError> {
    n.positive_f64("the value")
}

pub(super) fn non_negative(n: &Node) -> Result<f64, SceneError> {
    n.non_negative_f64("the value")
}

pub(super) fn vec2(n: &Node) -> Result<DVec2, SceneError> {
    let v = n.finite_array(2)?;
    Ok(DVec2::new(v[0], v[1]))
}

fn parse_disturbance(t: &TableNode) -> Result<Disturbance, SceneError> {
    let kind = t.require("kind", "\"magnet\" or \"workspace\"")?;
    match kind.string()? {
        "magnet" => {
            let on = t
                .require("on", "the time it is brought, s")?
                .non_negative_f64("on")?;
            let off_n = t.require("off", "the time it is taken away, s")?;
            let off = off_n.finite_f64()?;
            if off <= on {
                return Err(SceneError::invalid(
                    off_n.path(),
                    format!("is {off} s; must be after `on` = {on} s"),
                ));
            }
            let mut warnings = Vec::new();
            let magnet = parse_magnet_with(t, &mut warnings, &["kind", "on", "off"])?;
            Ok(Disturbance::Magnet { magnet, on, off })
        }
        "workspace" => {
            t.deny_unknown(&["kind", "at", "ramp", "displacement"])?;
            Ok(Disturbance::Workspace {
                at: t
                    .require("at", "the start time, s")?
                    .non_negative_f64("at")?,
                ramp: opt_f64(t, "ramp", 0.0, non_negative)?,
                displacement: t
                    .require("displacement", "[dx, dy, dz] in metres, base frame")?
                    .vec3()?,
            })
        }
        other => Err(SceneError::invalid(
            kind.path(),
            format!("is \"{other}\"; expected \"magnet\" or \"workspace\""),
        )),
    }
}

/// Reads `[frames]` and `[steering]`. `None` when the scene has neither.
pub(crate) fn parse_steering(
    root: &TableNode,
    origin: &str,
    swarm: Option<&SwarmSpec>,
) -> Result<Option<SteerSpec>, SceneError> {
    let frames = root.subtable("frames")?;
    let steering = root.subtable("steering")?;
    if frames.is_none() && steering.is_none() {
        return Ok(None);
    }
    let Some(swarm) = swarm else {
        return Err(SceneError::invalid(
            if steering.is_some() {
                "steering"
            } else {
                "frames"
            },
            "needs a `[workspace]` and a `[[robots]]` population (the steered robot)",
        ));
    };
    if swarm.populations.is_empty() {
        return Err(SceneError::invalid(
            "robots",
            "missing; steering needs one `[[robots]]` population (the steered robot)",
        ));
    }
    let (truth, estimate) = parse_frames(frames.as_ref(), origin)?;
    let ws = &swarm.workspace;
    let act_t_m = workspace_frame(ws.plane.origin, ws.plane.u, ws.plane.v);
    let empty = toml::Table::new();
    let st = steering.unwrap_or_else(|| TableNode::root(&empty));
    st.deny_unknown(&STEERING_KEYS)?;
    let goals = match st.subtable("path")? {
        Some(p) => parse_path(&p, origin, swarm)?,
        None => vec![DVec3::ZERO],
    };
    let motion = parse_motion(&st)?;
    let control = super::steering_control::parse_control(&st, &motion)?;
    let microscope = parse_microscope(&st)?;
    let camera = parse_camera(&st)?;
    let planner = parse_planner(&st)?;
    let disturbances = match st.get("disturbance") {
        Some(n) => n
            .tables()?
            .iter()
            .map(parse_disturbance)
            .collect::<Result<_, _>>()?,
        None => Vec::new(),
    };
    let dt = swarm.simulation.dt;
    for (name, rate) in [
        ("steering.microscope.rate", microscope.rate),
        ("steering.camera.rate", camera.rate),
    ] {
        if rate * dt > 1.0 {
            return Err(SceneError::invalid(name, format!("is {rate} Hz, faster than one frame per simulation.dt = {dt} s; lower it or the time step")));
        }
    }
    let goal_timeout = opt_f64(&st, "goal_timeout", 10.0, positive)?;
    let hold = opt_f64(&st, "hold", 0.0, non_negative)?;
    let max_time = match st.get("max_time") {
        Some(n) => positive(&n)?,
        None => default_max_time(&goals, &control, goal_timeout, hold, motion.speed),
    };
    let (robot_starts, start_offset) = parse_starts(&st, swarm)?;
    Ok(Some(SteerSpec {
        truth,
        estimate,
        act_t_m,
        goals,
        motion,
        control,
        microscope,
        camera,
        compensate: match st.get("compensate") {
            Some(n) => n.boolean()?,
            None => true,
        },
        disturbances,
        start_offset: DVec3::new(start_offset.x, start_offset.y, 0.0),
        robot_starts,
        world_starts: Vec::new(),
        start_spread: opt_f64(&st, "start_spread", 0.0, non_negative)?,
        eff_x_cp: st.get("eff_x_cp").map(|n| n.vec3()).transpose()?,
        planner,
        uncertainty: super::steering_uncertainty::parse_uncertainty(&st)?,
        goal_timeout,
        hold,
        max_time,
        max_time_is_default: st.get("max_time").is_none(),
        seed: match st.get("seed") {
            Some(n) => n.count()?,
            None => swarm.simulation.seed,
        },
    }))
}

/// The keys `[steering]` may hold.
const STEERING_KEYS: [&str; 25] = [
    "control",
    "law",
    "tolerance",
    "kp",
    "ki",
    "max_correction",
    "speed",
    "track",
    "arrive",
    "margin",
    "compensate",
    "goal_timeout",
    "hold",
    "max_time",
    "start_offset",
    "start_spread",
    "eff_x_cp",
    "seed",
    "path",
    "motion",
    "microscope",
    "camera",
    "planner",
    "disturbance",
    "uncertainty",
];

/// The true chain of frames from `[frames]` and the controller's estimate of it from
/// `[frames.estimated]` (the truth where it is not given; eq. 12-16).
fn parse_frames(
    frames: Option<&TableNode>,
    origin: &str,
) -> Result<(FrameChain, FrameChain), SceneError> {
    let truth = match frames {
        Some(f) => parse_chain(f, FrameChain::identity(), origin, &["estimated"])?,
        None => FrameChain::identity(),
    };
    let estimate = match frames
        .map(|f| f.subtable("estimated"))
        .transpose()?
        .flatten()
    {
        Some(e) => parse_chain(&e, truth, origin, &[])?,
        None => truth,
    };
    Ok((truth, estimate))
}

/// The arm's limits, `[steering.motion]`.
fn parse_motion(st: &TableNode) -> Result<MotionLimits, SceneError> {
    let d = MotionLimits::default();
    Ok(match st.subtable("motion")? {
        Some(m) => {
            m.deny_unknown(&["speed", "accel", "repeatability"])?;
            MotionLimits {
                speed: opt_f64(&m, "speed", d.speed, positive)?,
                accel: opt_f64(&m, "accel", d.accel, positive)?,
                repeatability: opt_f64(&m, "repeatability", d.repeatability, non_negative)?,
            }
        }
        None => d,
    })
}

/// The microscope that sees the robot, `[steering.microscope]`.
fn parse_microscope(st: &TableNode) -> Result<Microscope, SceneError> {
    let dm = Microscope::default();
    Ok(match st.subtable("microscope")? {
        Some(m) => {
            m.deny_unknown(&["rate", "latency", "noise_px", "pixel_size", "fov"])?;
            Microscope {
                rate: opt_f64(&m, "rate", dm.rate, positive)?,
                latency: opt_f64(&m, "latency", dm.latency, non_negative)?,
                noise_px: opt_f64(&m, "noise_px", dm.noise_px, non_negative)?,
                pixel_size: opt_f64(&m, "pixel_size", dm.pixel_size, positive)?,
                fov_half: 0.5 * opt_f64(&m, "fov", 2.0 * dm.fov_half, positive)?,
            }
        }
        None => dm,
    })
}

/// The camera that sees the workspace's pose, `[steering.camera]`.
fn parse_camera(st: &TableNode) -> Result<Camera, SceneError> {
    let dc = Camera::default();
    Ok(match st.subtable("camera")? {
        Some(c) => {
            c.deny_unknown(&["rate", "translation_noise", "rotation_noise_deg"])?;
            Camera {
                rate: opt_f64(&c, "rate", dc.rate, positive)?,
                translation_noise: opt_f64(&c, "translation_noise", 0.0, non_negative)?,
                rotation_noise: opt_f64(&c, "rotation_noise_deg", 0.0, non_negative)?.to_radians(),
            }
        }
        None => dc,
    })
}

/// The model the tracking law plans with, `[steering.planner]` (the scene's where not given).
fn parse_planner(st: &TableNode) -> Result<PlannerModel, SceneError> {
    Ok(match st.subtable("planner")? {
        Some(p) => {
            p.deny_unknown(&["viscosity", "ms", "radius"])?;
            let o = |k: &str| p.get(k).map(|n| n.positive_f64(k)).transpose();
            PlannerModel {
                viscosity: o("viscosity")?,
                ms: o("ms")?,
                radius: o("radius")?,
            }
        }
        None => PlannerModel::default(),
    })
}

/// The steered robots' starts in the plane (robots[0]'s) and `steering.start_offset`, which a
/// run of several starts may not have.
fn parse_starts(st: &TableNode, swarm: &SwarmSpec) -> Result<(Vec<DVec3>, DVec2), SceneError> {
    let ws = &swarm.workspace;
    let robot_starts: Vec<DVec3> = swarm.populations[0]
        .starts
        .iter()
        .map(|p| ws.to_plane(*p))
        .collect();
    if robot_starts.len() > 1 && st.get("start_offset").is_some() {
        return Err(SceneError::invalid(
            "steering.start_offset",
            format!(
                "is given while robots[0] holds {} starts (robots.positions): a replay \
                 (--schedule) moves every robot from its own start, a steered run one robot \
                 from the path's start plus the offset; keep one of the two",
                robot_starts.len()
            ),
        ));
    }
    let start_offset = st
        .get("start_offset")
        .map(|n| vec2(&n))
        .transpose()?
        .unwrap_or(DVec2::ZERO);
    Ok((robot_starts, start_offset))
}
