//! The swarm sections of a scene: `[medium]`, `[[robots]]`, `[workspace]` and `[simulation]`
//! (SI units), validated with errors that name the key.
//!
//! ```toml
//! [medium]
//! viscosity = 17.288e-4      # Pa s (default: the paper's water-glycerol mix)
//! density = 1050.0           # kg/m^3 (buoyancy)
//! temperature = 293.15       # K (Brownian motion)
//!
//! [[robots]]
//! name = "ndfeb"
//! radius = 250e-6            # m
//! density = 7500.0           # kg/m^3
//! model = "saturated"        # "saturated" (ms), "fixed_moment" (moment), "linear_soft" (chi, ms)
//! ms = 1.0e6                 # A/m
//! count = 200
//! random = { u = [-0.01, 0.01], v = [-0.005, 0.005] }   # plane coordinates, m
//! # or grid = { u = [..], v = [..], counts = [nu, nv] }, or positions = [[x, y, z], ...]
//!
//! [workspace]
//! origin = [0.0, 0.0, 0.059] # m, actuator frame
//! normal = [0.0, -1.0, 0.0]  # in-plane axes: u = u_axis (default x), v = normal x u
//! confinement = "plane"      # or "slab" with gap = 6e-4
//! boundary = { shape = "rectangle", size = [0.03, 0.02] }   # or { shape = "circle", radius = .. }
//! friction = 0.0
//! [[workspace.obstacle]]     # posts: centre (u, v) and radius, m
//! center = [0.004, 0.0]
//! radius = 3e-4
//! [[workspace.bristles]]     # a row of `count` posts from `from` to `to` (Fig. 19)
//!
//! [simulation]
//! dt = 1e-3                  # s
//! duration = 10.0
//! output_interval = 0.05
//! seed = 1
//! tolerance = 1e-4           # m, "converged" radius around the convergence point
//! dynamics = "inertial"      # or "overdamped"
//! brownian = false
//! gravity = false
//! field = "auto"             # GPU: "interpolated" over workspace tiles, "direct", or "auto"
//! ```

use glam::DVec3;

use super::reader::TableNode;
use super::SceneError;
use crate::analysis::plane::Plane;
use crate::physics::{Actuator, MagnetizationModel};
use crate::rng::SplitMix64;
use crate::swarm::model::{
    Boundary, Confinement, Dynamics, FieldEvaluation, Medium, Obstacle, Population, Simulation,
    SwarmSpec, Workspace,
};
use crate::swarm::starts::{random_starts, start_problem};

/// Reads the swarm sections. `None` when the scene has no `[workspace]` and no `[[robots]]`.
pub(crate) fn parse_swarm(
    root: &TableNode,
    actuator: &Actuator,
) -> Result<Option<SwarmSpec>, SceneError> {
    let ws_node = root.subtable("workspace")?;
    let robots_node = root.get("robots");
    let Some(ws_node) = ws_node else {
        if let Some(r) = robots_node {
            return Err(SceneError::invalid(
                "workspace",
                format!(
                    "missing; `{}` needs a `[workspace]` section (origin, normal, boundary)",
                    r.path()
                ),
            ));
        }
        for key in ["medium", "simulation"] {
            if root.has(key) {
                return Err(SceneError::invalid(
                    "workspace",
                    format!("missing; `[{key}]` needs a `[workspace]` section"),
                ));
            }
        }
        return Ok(None);
    };
    let medium = match root.subtable("medium")? {
        Some(t) => parse_medium(&t)?,
        None => Medium::default(),
    };
    let simulation = match root.subtable("simulation")? {
        Some(t) => parse_simulation(&t)?,
        None => Simulation::default(),
    };
    let workspace = parse_workspace(&ws_node)?;
    let mut populations = Vec::new();
    if let Some(node) = robots_node {
        for (i, t) in node.tables()?.iter().enumerate() {
            populations.push(parse_population(t, i, &workspace, actuator, &simulation)?);
        }
    }
    Ok(Some(SwarmSpec {
        medium,
        populations,
        workspace,
        simulation,
    }))
}

fn parse_medium(t: &TableNode) -> Result<Medium, SceneError> {
    t.deny_unknown(&["viscosity", "density", "temperature"])?;
    let mut m = Medium::default();
    if let Some(n) = t.get("viscosity") {
        m.viscosity = n.positive_f64("the dynamic viscosity (Pa s)")?;
    }
    if let Some(n) = t.get("density") {
        m.density = n.non_negative_f64("the fluid density (kg/m^3)")?;
    }
    if let Some(n) = t.get("temperature") {
        m.temperature = n.positive_f64("the temperature (K)")?;
    }
    Ok(m)
}

fn parse_simulation(t: &TableNode) -> Result<Simulation, SceneError> {
    t.deny_unknown(&[
        "dt",
        "duration",
        "output_interval",
        "seed",
        "tolerance",
        "dynamics",
        "brownian",
        "gravity",
        "gravity_vector",
        "field",
    ])?;
    let mut s = Simulation::default();
    if let Some(n) = t.get("dt") {
        s.dt = n.positive_f64("the time step (s)")?;
    }
    if let Some(n) = t.get("duration") {
        s.duration = n.positive_f64("the duration (s)")?;
    }
    if let Some(n) = t.get("output_interval") {
        s.output_interval = n.positive_f64("the output interval (s)")?;
    }
    if let Some(n) = t.get("seed") {
        s.seed = n.count()?;
    }
    if let Some(n) = t.get("tolerance") {
        s.tolerance = n.positive_f64("the convergence tolerance (m)")?;
    }
    if let Some(n) = t.get("dynamics") {
        s.dynamics = match n.string()? {
            "inertial" => Dynamics::Inertial,
            "overdamped" => Dynamics::Overdamped,
            other => {
                return Err(SceneError::invalid(
                    n.path(),
                    format!("is \"{other}\"; expected \"inertial\" or \"overdamped\""),
                ))
            }
        };
    }
    if let Some(n) = t.get("brownian") {
        s.brownian = n.boolean()?;
    }
    if let Some(n) = t.get("gravity") {
        s.gravity = n.boolean()?;
    }
    if let Some(n) = t.get("gravity_vector") {
        s.gravity_vector = n.vec3()?;
    }
    if let Some(n) = t.get("field") {
        let name = n.string()?;
        s.field = FieldEvaluation::from_name(name).ok_or_else(|| {
            SceneError::invalid(
                n.path(),
                format!("is \"{name}\"; expected \"auto\", \"interpolated\" or \"direct\""),
            )
        })?;
    }
    s.check_steps("simulation.duration")
        .map_err(|m| SceneError::invalid("simulation.duration", m))?;
    Ok(s)
}

fn parse_workspace(t: &TableNode) -> Result<Workspace, SceneError> {
    t.deny_unknown(&[
        "origin",
        "normal",
        "u_axis",
        "confinement",
        "gap",
        "boundary",
        "friction",
        "obstacle",
        "bristles",
    ])?;
    let plane = parse_plane(t)?;
    let confinement = parse_confinement(t)?;
    let boundary = parse_boundary(t)?;
    let friction = match t.get("friction") {
        Some(node) => node.non_negative_f64("the friction coefficient")?,
        None => 0.0,
    };
    let obstacles = parse_obstacles(t)?;
    Ok(Workspace {
        plane,
        confinement,
        boundary,
        obstacles,
        friction,
    })
}

/// The workspace plane: its origin, its normal and its u axis (the actuator's x, or y when x
/// is along the normal, where `u_axis` is not given), v completing a right-handed frame.
fn parse_plane(t: &TableNode) -> Result<Plane, SceneError> {
    let origin = t
        .require("origin", "[x, y, z], a point of the workspace plane (m)")?
        .vec3()?;
    let normal_node = t.require("normal", "[x, y, z], the workspace plane's normal")?;
    let normal = normal_node.vec3()?;
    let Some(n) = normal.try_normalize() else {
        return Err(SceneError::invalid(
            normal_node.path(),
            format!(
                "is {:?}; the workspace normal must have non-zero length",
                normal.to_array()
            ),
        ));
    };
    let (u_guess, u_path) = match t.get("u_axis") {
        Some(node) => (node.vec3()?, Some(node.path().to_string())),
        None => {
            // The actuator's x axis, or y when x is along the normal.
            let x = if n.dot(DVec3::X).abs() > 0.99 {
                DVec3::Y
            } else {
                DVec3::X
            };
            (x, None)
        }
    };
    let Some(u) = (u_guess - n * n.dot(u_guess)).try_normalize() else {
        return Err(SceneError::invalid(
            u_path.unwrap_or_else(|| "workspace.u_axis".into()),
            format!(
                "is {:?}, along the normal; it must have a component in the plane",
                u_guess.to_array()
            ),
        ));
    };
    let v = n.cross(u);
    Ok(Plane { origin, u, v })
}

/// How robots are held to the plane: on it, or between the walls of a slab.
fn parse_confinement(t: &TableNode) -> Result<Confinement, SceneError> {
    let confinement = match t.get("confinement") {
        None => Confinement::Plane,
        Some(node) => match node.string()? {
            "plane" => Confinement::Plane,
            "slab" => Confinement::Slab {
                gap: t
                    .require("gap", "the wall-to-wall distance (m) of a slab")?
                    .positive_f64("the slab's gap (m)")?,
            },
            other => {
                return Err(SceneError::invalid(
                    node.path(),
                    format!("is \"{other}\"; expected \"plane\" or \"slab\""),
                ))
            }
        },
    };
    Ok(confinement)
}

/// The workspace's edge, a rectangle or a circle.
fn parse_boundary(t: &TableNode) -> Result<Boundary, SceneError> {
    let b = t
        .require(
            "boundary",
            "{ shape = \"rectangle\", size = [su, sv] } or { shape = \"circle\", radius = r }",
        )?
        .table()?;
    let boundary = match b
        .require("shape", "\"rectangle\" or \"circle\"")?
        .string()?
    {
        "rectangle" => {
            b.deny_unknown(&["shape", "size"])?;
            let node = b.require("size", "[su, sv], the side lengths (m)")?;
            let s = node.finite_array(2)?;
            if s[0] <= 0.0 || s[1] <= 0.0 {
                return Err(SceneError::invalid(
                    node.path(),
                    format!("is {s:?}; side lengths must be positive (m)"),
                ));
            }
            Boundary::Rectangle { size: [s[0], s[1]] }
        }
        "circle" => {
            b.deny_unknown(&["shape", "radius"])?;
            Boundary::Circle {
                radius: b
                    .require("radius", "the radius (m)")?
                    .positive_f64("the boundary radius (m)")?,
            }
        }
        other => {
            return Err(SceneError::invalid(
                format!("{}.shape", b.path()),
                format!("is \"{other}\"; expected \"rectangle\" or \"circle\""),
            ))
        }
    };
    Ok(boundary)
}

/// The posts: single obstacles and rows of bristles (Fig. 19), at most 4096 in all.
fn parse_obstacles(t: &TableNode) -> Result<Vec<Obstacle>, SceneError> {
    let mut obstacles = Vec::new();
    if let Some(node) = t.get("obstacle") {
        for o in node.tables()? {
            o.deny_unknown(&["center", "radius"])?;
            let c = o.require("center", "[u, v] in plane coordinates (m)")?;
            let center = c.finite_array(2)?;
            obstacles.push(Obstacle {
                center: [center[0], center[1]],
                radius: o
                    .require("radius", "the post's radius (m)")?
                    .positive_f64("a post's radius (m)")?,
            });
        }
    }
    if let Some(node) = t.get("bristles") {
        for row in node.tables()? {
            row.deny_unknown(&["from", "to", "count", "radius"])?;
            let a = row
                .require("from", "[u, v] of the first post (m)")?
                .finite_array(2)?;
            let z = row
                .require("to", "[u, v] of the last post (m)")?
                .finite_array(2)?;
            let count_node = row.require("count", "the number of posts")?;
            let count = count_node.count()?;
            if count == 0 || count > 100_000 {
                return Err(SceneError::invalid(
                    count_node.path(),
                    format!("is {count}; expected 1 to 100000 posts"),
                ));
            }
            let radius = row
                .require("radius", "the posts' radius (m)")?
                .positive_f64("a post's radius (m)")?;
            for k in 0..count {
                let f = if count == 1 {
                    0.0
                } else {
                    k as f64 / (count - 1) as f64
                };
                obstacles.push(Obstacle {
                    center: [a[0] + f * (z[0] - a[0]), a[1] + f * (z[1] - a[1])],
                    radius,
                });
            }
        }
    }
    if obstacles.len() > 4096 {
        return Err(SceneError::invalid(
            "workspace.obstacle",
            format!(
                "{} posts in all; at most 4096 are supported",
                obstacles.len()
            ),
        ));
    }
    Ok(obstacles)
}

fn parse_model(t: &TableNode) -> Result<MagnetizationModel, SceneError> {
    let node = t.require(
        "model",
        "\"saturated\", \"fixed_moment\" or \"linear_soft\"",
    )?;
    Ok(match node.string()? {
        "saturated" => MagnetizationModel::SaturatedAligned {
            ms: t
                .require("ms", "the saturation magnetisation (A/m)")?
                .positive_f64("the saturation magnetisation (A/m)")?,
        },
        "fixed_moment" => MagnetizationModel::FixedMoment {
            moment: t
                .require("moment", "[mx, my, mz] in A m^2, actuator frame")?
                .vec3()?,
        },
        "linear_soft" => MagnetizationModel::LinearSoft {
            chi: t
                .require("chi", "the volume susceptibility")?
                .positive_f64("the susceptibility chi")?,
            ms: t
                .require("ms", "the saturation magnetisation (A/m)")?
                .positive_f64("the saturation magnetisation (A/m)")?,
        },
        other => {
            return Err(SceneError::invalid(
                node.path(),
                format!(
                    "is \"{other}\"; expected \"saturated\", \"fixed_moment\" or \"linear_soft\""
                ),
            ))
        }
    })
}

fn parse_population(
    t: &TableNode,
    index: usize,
    ws: &Workspace,
    actuator: &Actuator,
    sim: &Simulation,
) -> Result<Population, SceneError> {
    t.deny_unknown(&[
        "name",
        "radius",
        "density",
        "model",
        "ms",
        "moment",
        "chi",
        "count",
        "positions",
        "grid",
        "random",
    ])?;
    let name = match t.get("name") {
        Some(n) => n.string()?.to_string(),
        None => format!("robots[{index}]"),
    };
    let radius = t
        .require("radius", "the robot's radius (m)")?
        .positive_f64("a robot's radius (m)")?;
    let density = t
        .require("density", "the robot's density (kg/m^3)")?
        .positive_f64("a robot's density (kg/m^3)")?;
    let model = parse_model(t)?;
    if let Confinement::Slab { gap } = ws.confinement {
        if gap < 2.0 * radius {
            return Err(SceneError::invalid(
                "workspace.gap",
                format!(
                    "is {gap} m, less than the diameter {} m of `{}`",
                    2.0 * radius,
                    t.path()
                ),
            ));
        }
    }
    let kinds: Vec<&str> = ["positions", "grid", "random"]
        .into_iter()
        .filter(|k| t.has(k))
        .collect();
    if kinds.len() != 1 {
        return Err(SceneError::invalid(
            t.path(),
            format!(
                "give exactly one of `positions`, `grid` or `random` for the initial positions (found {})",
                if kinds.is_empty() { "none".to_string() } else { kinds.join(", ") }
            ),
        ));
    }
    let (starts, key) = match kinds[0] {
        "positions" => {
            let node = t.require("positions", "")?;
            if let Some(c) = t.get("count") {
                return Err(SceneError::invalid(
                    c.path(),
                    "is given with `positions`; the count is the number of positions",
                ));
            }
            (node.vec3_list()?, node.path().to_string())
        }
        "grid" => grid_starts(t, ws, radius)?,
        _ => random_starts_of(t, index, (ws, actuator), sim, radius)?,
    };
    for (k, p) in starts.iter().enumerate() {
        if let Some(why) = start_problem(*p, radius, ws, actuator) {
            return Err(SceneError::invalid(
                format!("{key}[{k}]"),
                format!("robot at [{:.6}, {:.6}, {:.6}] m {why}", p.x, p.y, p.z),
            ));
        }
    }
    Ok(Population {
        name,
        radius,
        density,
        model,
        starts,
    })
}

/// The region of `u` and `v` (m) a grid or random placement covers: the whole workspace less
/// the robot's radius where not given.
fn region(
    node: &TableNode,
    ws: &Workspace,
    radius: f64,
) -> Result<([f64; 2], [f64; 2]), SceneError> {
    let [hu, hv] = ws.boundary.half_extent();
    let u = match node.get("u") {
        Some(n) => n.range()?,
        None => [-(hu - radius), hu - radius],
    };
    let v = match node.get("v") {
        Some(n) => n.range()?,
        None => [-(hv - radius), hv - radius],
    };
    Ok((u, v))
}

/// Starts on a grid, `robots.grid`, and the key they are reported under.
fn grid_starts(
    t: &TableNode,
    ws: &Workspace,
    radius: f64,
) -> Result<(Vec<DVec3>, String), SceneError> {
    let node = t.require("grid", "")?.table()?;
    node.deny_unknown(&["u", "v", "counts"])?;
    let (u, v) = region(&node, ws, radius)?;
    let cn = node.require("counts", "[nu, nv], robots along u and v")?;
    let c = cn.finite_array(2)?;
    if c.iter().any(|&x| x < 1.0 || x.fract() != 0.0 || x > 1e4) {
        return Err(SceneError::invalid(
            cn.path(),
            format!("is {c:?}; expected two whole numbers from 1 to 10000"),
        ));
    }
    let (nu, nv) = (c[0] as usize, c[1] as usize);
    let at = |r: [f64; 2], i: usize, n: usize| {
        if n == 1 {
            0.5 * (r[0] + r[1])
        } else {
            r[0] + (r[1] - r[0]) * i as f64 / (n - 1) as f64
        }
    };
    let mut starts = Vec::with_capacity(nu * nv);
    for j in 0..nv {
        for i in 0..nu {
            starts.push(ws.from_plane(DVec3::new(at(u, i, nu), at(v, j, nv), 0.0)));
        }
    }
    Ok((starts, node.path().to_string()))
}

/// Starts at random, `robots.random` (seeded by the simulation's seed and the population's
/// index), and the key they are reported under.
fn random_starts_of(
    t: &TableNode,
    index: usize,
    (ws, actuator): (&Workspace, &Actuator),
    sim: &Simulation,
    radius: f64,
) -> Result<(Vec<DVec3>, String), SceneError> {
    let node = t.require("random", "")?.table()?;
    node.deny_unknown(&["u", "v"])?;
    let (u, v) = region(&node, ws, radius)?;
    let count_node = t.require("count", "the number of robots placed at random")?;
    let count = count_node.count()?;
    if count > 50_000_000 {
        return Err(SceneError::invalid(
            count_node.path(),
            format!("is {count}; at most 50,000,000 robots"),
        ));
    }
    let mut rng = SplitMix64::new(sim.seed ^ (0xA5A5_0000 + index as u64));
    let starts =
        random_starts(ws, actuator, radius, u, v, count as usize, &mut rng).map_err(|k| {
            SceneError::invalid(
                node.path(),
                format!(
                    "found no free place for robot {k} in 1000 draws; the region \
                     u = {u:?}, v = {v:?} m is blocked (boundary, obstacles or magnets)"
                ),
            )
        })?;
    Ok((starts, node.path().to_string()))
}
