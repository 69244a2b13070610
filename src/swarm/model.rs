//! What a swarm simulation is made of, in SI units: the fluid, the robot populations, the
//! workspace they are confined to and the run settings (the paper's section 2.2, eq. 17-20;
//! docs/swarm.md). Plain data, validated by `scene::swarm` when read from a scene.

use glam::DVec3;

use crate::analysis::plane::Plane;
use crate::physics::MagnetizationModel;

/// Boltzmann's constant, J/K (exact, SI 2019).
pub const BOLTZMANN: f64 = 1.380_649e-23;

/// The fluid around the robots.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Medium {
    /// Dynamic viscosity eta, Pa s (the paper: 80 % water, 20 % glycerol, 17.288e-4).
    pub viscosity: f64,
    /// Density, kg/m^3 (buoyancy only).
    pub density: f64,
    /// Temperature, K (Brownian motion only).
    pub temperature: f64,
}

impl Default for Medium {
    fn default() -> Self {
        Self {
            viscosity: 17.288e-4,
            density: 1050.0,
            temperature: 293.15,
        }
    }
}

/// One population of identical spherical robots.
#[derive(Debug, Clone, PartialEq)]
pub struct Population {
    /// Name for messages and outputs.
    pub name: String,
    /// Sphere radius r, m.
    pub radius: f64,
    /// Material density, kg/m^3 (mass m_p = density * volume).
    pub density: f64,
    /// How the robot's magnetisation responds to B (docs/swarm.md).
    pub model: MagnetizationModel,
    /// Initial centres in the actuator frame, m (one per robot).
    pub starts: Vec<DVec3>,
}

impl Population {
    /// Volume 4/3 pi r^3, m^3.
    pub fn volume(&self) -> f64 {
        4.0 / 3.0 * std::f64::consts::PI * self.radius.powi(3)
    }

    /// Mass, kg.
    pub fn mass(&self) -> f64 {
        self.density * self.volume()
    }

    /// The same robots at other starts (actuator frame, m).
    pub fn with_starts(&self, starts: Vec<DVec3>) -> Self {
        Self {
            starts,
            ..self.clone()
        }
    }
}

/// The robots' per-population constants derived from the medium (Stokes drag, eq. 19).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Drag {
    /// Stokes drag coefficient gamma = 6 pi eta r, N s/m.
    pub gamma: f64,
    /// Relaxation time tau = m_p / gamma, s.
    pub tau: f64,
    /// Diffusion coefficient D = k T / gamma, m^2/s.
    pub diffusion: f64,
}

impl Drag {
    /// The drag constants of `pop` in `medium`.
    pub fn new(pop: &Population, medium: &Medium) -> Self {
        let gamma = 6.0 * std::f64::consts::PI * medium.viscosity * pop.radius;
        Self {
            gamma,
            tau: pop.mass() / gamma,
            diffusion: BOLTZMANN * medium.temperature / gamma,
        }
    }
}

/// How robots are held in the workspace.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Confinement {
    /// Centres stay in the workspace plane (the normal force is taken by the walls).
    Plane,
    /// Between two walls parallel to the plane, `gap` apart (m), centred on it.
    Slab {
        /// Wall-to-wall distance, m (at least the robot's diameter).
        gap: f64,
    },
}

/// The workspace's outline in plane coordinates (u, v), centred on the plane's origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Boundary {
    /// A `size[0]` x `size[1]` rectangle along u and v (the paper's 2 x 3 cm, Fig. 14).
    Rectangle {
        /// Full side lengths, m.
        size: [f64; 2],
    },
    /// A disc (a Petri dish, Fig. 13).
    Circle {
        /// Radius, m.
        radius: f64,
    },
}

impl Boundary {
    /// Half extents of the bounding rectangle, m.
    pub fn half_extent(&self) -> [f64; 2] {
        match *self {
            Self::Rectangle { size } => [0.5 * size[0], 0.5 * size[1]],
            Self::Circle { radius } => [radius, radius],
        }
    }

    /// Whether a robot of radius `r` centred at (u, v) lies inside (touching allowed).
    pub fn holds(&self, u: f64, v: f64, r: f64) -> bool {
        match *self {
            Self::Rectangle { size } => {
                u.abs() <= 0.5 * size[0] - r && v.abs() <= 0.5 * size[1] - r
            }
            Self::Circle { radius } => (u * u + v * v).sqrt() <= radius - r,
        }
    }

    /// Area, m^2.
    pub fn area(&self) -> f64 {
        match *self {
            Self::Rectangle { size } => size[0] * size[1],
            Self::Circle { radius } => std::f64::consts::PI * radius * radius,
        }
    }
}

/// A cylindrical post across the slab (axis along the plane's normal), in plane coordinates.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Obstacle {
    /// Centre (u, v), m.
    pub center: [f64; 2],
    /// Radius, m.
    pub radius: f64,
}

/// The workspace: plane, confinement, outline, obstacles and wall friction.
#[derive(Debug, Clone, PartialEq)]
pub struct Workspace {
    /// The plane in the actuator frame: origin, in-plane axes u and v (normal = u x v).
    pub plane: Plane,
    /// How robots are held.
    pub confinement: Confinement,
    /// The outline.
    pub boundary: Boundary,
    /// Posts.
    pub obstacles: Vec<Obstacle>,
    /// Coulomb friction coefficient mu of the walls (0 = frictionless).
    pub friction: f64,
}

impl Workspace {
    /// Plane coordinates (u, v, w) of an actuator-frame point (w along the normal).
    pub fn to_plane(&self, p: DVec3) -> DVec3 {
        self.vector_to_plane(p - self.plane.origin)
    }

    /// An actuator-frame vector (a shift) in plane coordinates: its components along u, v and
    /// the normal.
    pub fn vector_to_plane(&self, d: DVec3) -> DVec3 {
        DVec3::new(
            d.dot(self.plane.u),
            d.dot(self.plane.v),
            d.dot(self.plane.normal()),
        )
    }

    /// Half extents of the box of robot centres in plane coordinates: the boundary's bounding
    /// rectangle, and half the gap across a slab (0 in a plane).
    pub fn half_box(&self) -> DVec3 {
        let [hu, hv] = self.boundary.half_extent();
        let hw = match self.confinement {
            Confinement::Plane => 0.0,
            Confinement::Slab { gap } => 0.5 * gap,
        };
        DVec3::new(hu, hv, hw)
    }

    /// The actuator-frame point of plane coordinates (u, v, w).
    pub fn from_plane(&self, q: DVec3) -> DVec3 {
        self.plane.origin + self.plane.u * q.x + self.plane.v * q.y + self.plane.normal() * q.z
    }

    /// Indices of the magnets of `actuator` that the workspace's volume (its boundary's bounding
    /// rectangle, as thick as the slab or a robot of radius `r`) intersects: robots there would
    /// sit inside a magnet, where the field model and the figures make no sense.
    pub fn magnets_cut(&self, actuator: &crate::physics::Actuator, r: f64) -> Vec<usize> {
        let [hu, hv] = self.boundary.half_extent();
        let [w0, w1] = self.w_limits(r);
        let (hw, wc) = (0.5 * (w1 - w0) + r, 0.5 * (w0 + w1));
        let n = self.plane.normal();
        let rot = glam::DMat3::from_cols(self.plane.u, self.plane.v, n);
        let slab = crate::physics::CuboidMagnet {
            dimension: DVec3::new(2.0 * hu, 2.0 * hv, 2.0 * hw),
            polarization: DVec3::ZERO,
            position: self.plane.origin + n * wc,
            orientation: glam::DQuat::from_mat3(&rot),
        };
        (0..actuator.magnets.len())
            .filter(|&i| actuator.magnets[i].overlaps(&slab))
            .collect()
    }

    /// The range of w a robot of radius `r` may take.
    pub fn w_limits(&self, r: f64) -> [f64; 2] {
        match self.confinement {
            Confinement::Plane => [0.0, 0.0],
            Confinement::Slab { gap } => [-(0.5 * gap - r), 0.5 * gap - r],
        }
    }
}

/// Equations of motion.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Dynamics {
    /// Eq. 20 with inertia: m dv/dt = F - gamma v.
    Inertial,
    /// The limit tau -> 0: v = F / gamma.
    Overdamped,
}

/// How the GPU engine evaluates the field at the robots (the f64 CPU engine, the reference,
/// always evaluates it directly).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum FieldEvaluation {
    /// Interpolated over workspace tiles where the error bound holds (`swarm::field_tiles`),
    /// directly otherwise.
    Auto,
    /// Interpolated over workspace tiles; an error where no tiling meets the bound.
    Interpolated,
    /// At every robot, every step.
    Direct,
}

impl FieldEvaluation {
    /// Every setting, in the order the scene documents them.
    pub const ALL: [Self; 3] = [Self::Auto, Self::Interpolated, Self::Direct];

    /// The scene's spelling.
    pub fn name(self) -> &'static str {
        match self {
            Self::Auto => "auto",
            Self::Interpolated => "interpolated",
            Self::Direct => "direct",
        }
    }

    /// The setting spelled `name`, if any.
    pub fn from_name(name: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|f| f.name() == name)
    }
}

/// Run settings.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Simulation {
    /// Time step, s.
    pub dt: f64,
    /// Duration, s.
    pub duration: f64,
    /// Interval between recorded frames, s.
    pub output_interval: f64,
    /// Seed of the initial positions and of the Brownian kicks.
    pub seed: u64,
    /// A robot has converged while its centre is within this distance of the convergence
    /// point, m.
    pub tolerance: f64,
    /// Equations of motion.
    pub dynamics: Dynamics,
    /// Brownian kicks (D = k T / gamma).
    pub brownian: bool,
    /// Gravity and buoyancy, (rho_p - rho_f) V g.
    pub gravity: bool,
    /// Gravitational acceleration in the actuator frame, m/s^2 (default +z: the actuator
    /// looks down its z axis onto the dish).
    pub gravity_vector: DVec3,
    /// How the GPU engine evaluates the field.
    pub field: FieldEvaluation,
}

impl Default for Simulation {
    fn default() -> Self {
        Self {
            dt: 1e-3,
            duration: 10.0,
            output_interval: 0.05,
            seed: 1,
            tolerance: 1e-4,
            dynamics: Dynamics::Inertial,
            brownian: false,
            gravity: false,
            gravity_vector: DVec3::new(0.0, 0.0, 9.806_65),
            field: FieldEvaluation::Auto,
        }
    }
}

impl Simulation {
    /// Number of steps: duration / dt, rounded to the nearest whole step (at least 1).
    pub fn steps(&self) -> u64 {
        ((self.duration / self.dt).round() as u64).max(1)
    }

    /// Steps between frames (at least 1).
    pub fn frame_every(&self) -> u64 {
        ((self.output_interval / self.dt).round() as u64).max(1)
    }

    /// Frames a run records (the start, then every [`Self::frame_every`] steps), saturating:
    /// a size estimate that wrapped to 0 would pass every check.
    pub fn frames(&self) -> u64 {
        (self.steps() / self.frame_every()).saturating_add(1)
    }

    /// Refuses more than `u32::MAX` steps (the Brownian noise is keyed by a 32-bit step
    /// index); `key` names the setting that gave the duration.
    pub fn check_steps(&self, key: &str) -> Result<(), String> {
        let steps = self.duration / self.dt;
        if steps.round() <= u32::MAX as f64 {
            return Ok(());
        }
        Err(format!(
            "{key} = {} s gives {steps:.3e} steps of simulation.dt = {} s; at most {} steps \
             per run",
            self.duration,
            self.dt,
            u32::MAX
        ))
    }
}

/// Everything a swarm run needs besides the actuator.
#[derive(Debug, Clone, PartialEq)]
pub struct SwarmSpec {
    /// The fluid.
    pub medium: Medium,
    /// Robot populations (may be empty: `basin` places its own robots).
    pub populations: Vec<Population>,
    /// The workspace.
    pub workspace: Workspace,
    /// Run settings.
    pub simulation: Simulation,
}

impl SwarmSpec {
    /// Total robots.
    pub fn robot_count(&self) -> usize {
        self.populations.iter().map(|p| p.starts.len()).sum()
    }

    /// What to tell the user of a scene (`origin`) that places no robot, or None: a scene
    /// without `[[robots]]` lacks an entry; one whose entries hold none has a count of 0.
    pub fn no_robots_message(&self, origin: &str) -> Option<String> {
        if self.robot_count() > 0 {
            return None;
        }
        let n = self.populations.len();
        Some(if n == 0 {
            format!(
                "scene `{origin}` has no robots; add a `[[robots]]` entry with positions, grid \
                 or random"
            )
        } else {
            format!(
                "scene `{origin}`: its {n} `[[robots]]` entr{} place no robot (a `count` of 0 \
                 or an empty `positions` list); give at least one entry one robot or more",
                if n == 1 { "y" } else { "ies" }
            )
        })
    }
}
