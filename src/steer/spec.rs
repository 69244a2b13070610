//! What a steering run is made of (the scene's `[frames]` and `[steering]` sections, read by
//! `scene::steering`): the true and estimated chains of frames, the goal points, the arm, the
//! controller, the sensors and the disturbances. Plain data in SI units. docs/steering.md.

use glam::{DAffine3, DVec3};

use super::frames::FrameChain;
use super::motion::MotionLimits;
use crate::physics::CuboidMagnet;

/// How the next goal point is chosen and where the convergence point is put.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Control {
    /// Section 4.2: the time on each goal predicted before the run from the planner's model
    /// (eq. 20), no feedback on the robot.
    OpenLoop {
        /// The predicted time is the planner robot's time to come within this distance of the
        /// goal, m.
        arrive: f64,
        /// Extra time on each goal, as a fraction of the predicted time.
        margin: f64,
        /// `law = "track"`: instead of goals held until the planner's robot arrives, the
        /// effector's trajectory that makes the planner's robot follow the tracking law's
        /// reference (`SteerSetup::plan`), replayed as it is.
        track: Option<TrackParams>,
    },
    /// Fig. 18: the next goal once the robot, seen by a microscope, is within `tolerance`.
    ClosedLoop {
        /// The paper's 200 um, m.
        tolerance: f64,
        /// Where the convergence point is put.
        law: Law,
    },
}

/// The closed loop's default tolerance under the paper's and the lead law: the paper's 200 um.
pub const PAPER_TOLERANCE: f64 = 200e-6;

/// The closed loop's default tolerance under the tracking law (the start and the end, where
/// the robot should be on the path), m.
pub const TRACK_TOLERANCE: f64 = 20e-6;

impl Control {
    /// The tracking law's settings, closed or open loop, if the control uses it.
    pub fn track(&self) -> Option<TrackParams> {
        match self {
            Self::ClosedLoop {
                law: Law::Track(p), ..
            }
            | Self::OpenLoop { track: Some(p), .. } => Some(*p),
            _ => None,
        }
    }

    /// The closed loop's tolerance, or the open loop's arrival distance, m.
    pub fn tolerance(&self) -> f64 {
        match self {
            Self::ClosedLoop { tolerance, .. } => *tolerance,
            Self::OpenLoop { arrive, .. } => *arrive,
        }
    }

    /// A name for summaries: `open_loop`, `closed_loop (paper)`, `closed_loop (lead)`.
    pub fn name(&self) -> &'static str {
        match self {
            Self::OpenLoop { track: None, .. } => "open_loop",
            Self::OpenLoop { track: Some(_), .. } => "open_loop (track)",
            Self::ClosedLoop {
                law: Law::Paper, ..
            } => "closed_loop (paper)",
            Self::ClosedLoop {
                law: Law::Lead { .. },
                ..
            } => "closed_loop (lead)",
            Self::ClosedLoop {
                law: Law::Track(_), ..
            } => "closed_loop (track)",
        }
    }
}

/// Where a closed-loop controller puts the convergence point for the current goal `g`.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Law {
    /// The paper's rule: on the goal.
    Paper,
    /// On the goal plus a proportional-integral correction of the observed error
    /// `e = g - x_observed`: `g + kp e + ki integral(e dt)`, the correction clamped to
    /// `max_correction`. The robot lags behind a moving maximum (it needs a displacement to
    /// feel a force); the correction cancels the lag.
    Lead {
        /// Proportional gain (dimensionless).
        kp: f64,
        /// Integral gain, 1/s.
        ki: f64,
        /// Largest correction, m.
        max_correction: f64,
    },
    /// A reference point moves along the path at a set speed and the convergence point is put
    /// where the controller's model of the robot says the robot moves with it (a feedforward
    /// of eq. 20), corrected by feedback on the model's prediction of the robot
    /// (`steer::track`, docs/steering.md "The tracking law").
    Track(TrackParams),
}

/// The lead law's default proportional gain.
pub const LEAD_KP: f64 = 1.0;
/// The lead law's default integral gain, 1/s.
pub const LEAD_KI: f64 = 0.0;
/// The lead law's default largest correction, m.
pub const LEAD_MAX_CORRECTION: f64 = 1e-3;

impl Law {
    /// The lead law with its defaults.
    pub const LEAD: Law = Law::Lead {
        kp: LEAD_KP,
        ki: LEAD_KI,
        max_correction: LEAD_MAX_CORRECTION,
    };
}

/// The tracking law's settings (`[steering]` keys of `law = "track"`).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TrackParams {
    /// The reference's cruising speed along the path, m/s.
    pub speed: f64,
    /// Proportional gain of the velocity correction, 1/s.
    pub kp: f64,
    /// Integral gain of the velocity correction, 1/s^2.
    pub ki: f64,
    /// Largest velocity correction, m/s (`None`: what the force has beyond `speed`, see
    /// `steer::track::TrackPlan::max_correction`).
    pub max_correction: Option<f64>,
    /// Whether the convergence point is offset by the model's feedforward (off: on the
    /// reference, so the robot lags behind it; for comparison).
    pub feedforward: bool,
}

impl TrackParams {
    /// The defaults with `speed` (docs/steering.md says how the gains were chosen).
    pub fn with_speed(speed: f64) -> Self {
        Self {
            speed,
            kp: 3.0,
            ki: 2.25,
            max_correction: None,
            feedforward: true,
        }
    }
}

/// The microscopes as a position sensor of the robot (the calibrated sensor of section 3).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Microscope {
    /// Frames per second.
    pub rate: f64,
    /// Delay from exposure to the controller, s.
    pub latency: f64,
    /// Detection noise, px (standard deviation per axis).
    pub noise_px: f64,
    /// Size of a pixel on the workspace, m.
    pub pixel_size: f64,
    /// Half-width of the square field of view about the microscopes' axis, m.
    pub fov_half: f64,
}

impl Default for Microscope {
    /// 30 frames/s, 20 ms latency, 0.5 px noise, 10 um pixels, a 10 x 10 mm view: a
    /// microscope camera of the paper's kind (its noise and pixel scale as measured by the
    /// calibration's reprojection errors, Table 1: about 0.5 px, some tens of um).
    fn default() -> Self {
        Self {
            rate: 30.0,
            latency: 0.02,
            noise_px: 0.5,
            pixel_size: 10e-6,
            fov_half: 0.01,
        }
    }
}

/// The camera's measurements of the target on the effector and of the workspace markers.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Camera {
    /// Frames per second.
    pub rate: f64,
    /// Noise of a measured translation, m per axis.
    pub translation_noise: f64,
    /// Noise of a measured rotation, rad per axis.
    pub rotation_noise: f64,
}

impl Default for Camera {
    /// 30 frames/s, exact.
    fn default() -> Self {
        Self {
            rate: 30.0,
            translation_noise: 0.0,
            rotation_noise: 0.0,
        }
    }
}

/// Something that happens to the world during a run (Fig. 15-17).
#[derive(Debug, Clone, PartialEq)]
pub enum Disturbance {
    /// A small magnet near the workspace from `on` to `off` (Fig. 15, 16): its field added.
    Magnet {
        /// The magnet, in the base frame.
        magnet: CuboidMagnet,
        /// When it is brought, s.
        on: f64,
        /// When it is taken away, s.
        off: f64,
    },
    /// The workspace and the robot in it moved rigidly by `displacement` (base frame), from
    /// time `at` over `ramp` seconds (0: a step) (Fig. 17).
    Workspace {
        /// Start, s.
        at: f64,
        /// Duration of the motion, s.
        ramp: f64,
        /// Translation, m.
        displacement: DVec3,
    },
}

impl Disturbance {
    /// The workspace's displacement at `t` from this disturbance.
    pub fn workspace_shift(&self, t: f64) -> DVec3 {
        match self {
            Self::Workspace {
                at,
                ramp,
                displacement,
            } => {
                if t < *at {
                    DVec3::ZERO
                } else if *ramp <= 0.0 || t >= at + ramp {
                    *displacement
                } else {
                    *displacement * ((t - at) / ramp)
                }
            }
            Self::Magnet { .. } => DVec3::ZERO,
        }
    }
}

/// Where the planner's model of the robot and actuator differs from the truth (how open loop
/// fails in practice): `None` keeps the truth's value.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct PlannerModel {
    /// Viscosity the planner assumes, Pa s.
    pub viscosity: Option<f64>,
    /// Robot magnetisation the planner assumes, A/m (saturated robots).
    pub ms: Option<f64>,
    /// Robot radius the planner assumes, m.
    pub radius: Option<f64>,
}

/// How each world's truth is drawn around the scene's values (`[steering.uncertainty]`): an
/// ensemble of such worlds says how well a rig must be calibrated and its fluid known for a
/// controller to work. Standard deviations; zero keeps the scene's value. Each world draws
/// its own (seeded by the world), the same on either engine.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Uncertainty {
    /// Viscosity, relative.
    pub viscosity: f64,
    /// The robot's saturation magnetisation, relative.
    pub ms: f64,
    /// The robot's radius, relative.
    pub radius: f64,
    /// The actuator's mounting on the effector (`eff_T_act`), translation per axis, m.
    pub mounting_translation: f64,
    /// The mounting's rotation per axis, rad.
    pub mounting_rotation: f64,
    /// The camera-microscope calibration (`cam_T_mic`), translation per axis, m.
    pub calibration_translation: f64,
    /// The calibration's rotation per axis, rad.
    pub calibration_rotation: f64,
    /// A world succeeds when its path error's 95th percentile is within this and it finishes
    /// its path, m.
    pub success_tolerance: f64,
}

/// A steering run.
#[derive(Debug, Clone, PartialEq)]
pub struct SteerSpec {
    /// The frames that move the physics.
    pub truth: FrameChain,
    /// The frames the controller believes.
    pub estimate: FrameChain,
    /// The micro-workspace in the actuator frame at the start (the scene's `[workspace]`).
    pub act_t_m: DAffine3,
    /// Goal points, micro-workspace frame, m.
    pub goals: Vec<DVec3>,
    /// The arm.
    pub motion: MotionLimits,
    /// The controller.
    pub control: Control,
    /// The robot sensor.
    pub microscope: Microscope,
    /// The frame sensor.
    pub camera: Camera,
    /// Whether the controller re-measures the markers every camera frame (eq. 16) and so
    /// follows a moving workspace; otherwise it measures them once, at the start.
    pub compensate: bool,
    /// Disturbances.
    pub disturbances: Vec<Disturbance>,
    /// The robot's start relative to the first goal, micro-workspace frame, m.
    pub start_offset: DVec3,
    /// Ensembles: each world's start drawn uniformly from a disc of this radius about
    /// `start_offset`, m.
    pub start_spread: f64,
    /// The starts of the scene's first `[[robots]]` population, micro-workspace plane
    /// coordinates at t = 0, m (a replay of a swarm runs one world from each).
    pub robot_starts: Vec<DVec3>,
    /// When not empty, world `k` starts at `world_starts[k]` (micro-workspace frame, m)
    /// instead of the path's start plus the offset: a swarm under one actuator motion.
    pub world_starts: Vec<DVec3>,
    /// The convergence point in the effector frame the controller uses (eq. 14); `None`: the
    /// model's, from the estimated `eff_T_act` and the actuator's field.
    pub eff_x_cp: Option<DVec3>,
    /// The planner's model (open loop).
    pub planner: PlannerModel,
    /// Per-world draws of the truth (ensembles), if any.
    pub uncertainty: Option<Uncertainty>,
    /// The longest time on one goal before it counts as missed (closed loop) or the plan is
    /// refused (open loop), s.
    pub goal_timeout: f64,
    /// Time the run goes on after the last goal is reached (or its planned time is over),
    /// s: long enough to watch a disturbance and the recovery (Fig. 15).
    pub hold: f64,
    /// The latest end of a run, s (the path, the plan or the schedule may end it earlier).
    pub max_time: f64,
    /// Whether `max_time` is [`default_max_time`]'s (the scene gave none).
    pub max_time_is_default: bool,
    /// Seed of the sensor, arm and start noise.
    pub seed: u64,
}

/// The default `steering.max_time`: finite, so that a closed loop whose robot is lost (out of
/// the microscopes' view, held by a perturbation magnet) still ends. It is longer than any
/// healthy run: every goal given its whole `goal_timeout` (with the open loop's `margin` on
/// top), then `hold`, plus ten times the path's length at the arm's `speed`, plus a second
/// for the last observation's latency.
pub fn default_max_time(
    goals: &[DVec3],
    control: &Control,
    goal_timeout: f64,
    hold: f64,
    speed: f64,
) -> f64 {
    let length: f64 = goals.windows(2).map(|w| (w[1] - w[0]).length()).sum();
    let margin = match control {
        Control::OpenLoop { margin, .. } => *margin,
        Control::ClosedLoop { .. } => 0.0,
    };
    goals.len() as f64 * goal_timeout * (1.0 + margin) + hold + 10.0 * length / speed + 1.0
}
