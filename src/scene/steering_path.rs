//! The steered path of a scene, `[steering.path]`: a rectangle, a polyline, a spiral or a
//! waypoints file (Fig. 16-17), cut into goal points that must lie in the workspace.

use glam::{DVec2, DVec3};

use super::reader::{Node, TableNode};
use super::steering::{beside, opt_f64, positive, vec2};
use super::SceneError;
use crate::steer::path::{parse_waypoints, PathShape};
use crate::swarm::model::SwarmSpec;

/// The goal points of `[steering.path]`, each checked to lie in the workspace.
pub(super) fn parse_path(
    t: &TableNode,
    origin: &str,
    swarm: &SwarmSpec,
) -> Result<Vec<DVec3>, SceneError> {
    let shape = t.require(
        "shape",
        "\"rectangle\", \"polyline\", \"spiral\" or \"waypoints\"",
    )?;
    let spacing = opt_f64(t, "spacing", 5e-4, positive)?;
    let kind = shape.string()?;
    let path = parse_shape(t, origin, &shape, kind)?;
    if let PathShape::Spiral { turns, .. } = path {
        if turns > PathShape::MAX_SPIRAL_TURNS {
            return Err(SceneError::invalid(
                format!("{}.turns", t.path()),
                format!("is {turns}; at most {} turns", PathShape::MAX_SPIRAL_TURNS),
            ));
        }
    }
    // Bounded from the geometry before any goal is made (a spacing of 1e-15 m would ask for
    // terabytes).
    let bound = path.goal_count_bound(spacing);
    if bound > 1e6 {
        return Err(SceneError::invalid(
            format!("{}.spacing", t.path()),
            format!(
                "is {spacing} m, which cuts the path into about {bound:.3e} goal points; at \
                 most 10^6: a larger spacing or a shorter path"
            ),
        ));
    }
    let goals = path.goals(spacing);
    let r = swarm.populations.first().map_or(0.0, |p| p.radius);
    let b = swarm.workspace.boundary;
    if let Some((i, g)) = goals
        .iter()
        .enumerate()
        .find(|(_, g)| !b.holds(g.x, g.y, r))
    {
        let [hu, hv] = b.half_extent();
        return Err(SceneError::invalid(
            t.path(),
            format!(
                "goal point {i} at (u, v) = ({:.6}, {:.6}) m is outside the workspace \
                 (half extents {hu} x {hv} m, robot radius {r} m); move or shrink the path",
                g.x, g.y
            ),
        ));
    }
    Ok(goals)
}

/// The path's shape from `[steering.path]` (`kind` its `shape`).
fn parse_shape(
    t: &TableNode,
    origin: &str,
    shape: &Node,
    kind: &str,
) -> Result<PathShape, SceneError> {
    Ok(match kind {
        "rectangle" => {
            t.deny_unknown(&["shape", "spacing", "centre", "size"])?;
            let centre = t
                .get("centre")
                .map(|n| vec2(&n))
                .transpose()?
                .unwrap_or(DVec2::ZERO);
            let size = vec2(&t.require("size", "[width along u, height along v] in metres")?)?;
            if size.x <= 0.0 || size.y <= 0.0 {
                return Err(SceneError::invalid(
                    format!("{}.size", t.path()),
                    format!("is {size}; both sides must be positive"),
                ));
            }
            PathShape::rectangle(centre, size)
        }
        "polyline" | "waypoints" => parse_polyline(t, origin, kind)?,
        "spiral" => {
            t.deny_unknown(&["shape", "spacing", "centre", "r0", "pitch", "turns"])?;
            let centre = t
                .get("centre")
                .map(|n| vec2(&n))
                .transpose()?
                .unwrap_or(DVec2::ZERO);
            let r0 = t
                .require("r0", "the start radius in metres")?
                .non_negative_f64("r0")?;
            let pitch = t
                .require("pitch", "the radius gained per turn in metres")?
                .finite_f64()?;
            let turns = t
                .require("turns", "the number of turns")?
                .positive_f64("turns")?;
            if r0 + pitch * turns < 0.0 {
                return Err(SceneError::invalid(
                    format!("{}.pitch", t.path()),
                    "makes the radius negative before the last turn",
                ));
            }
            PathShape::Spiral {
                centre,
                r0,
                pitch,
                turns,
            }
        }
        other => {
            return Err(SceneError::invalid(
                shape.path(),
                format!(
                "is \"{other}\"; expected \"rectangle\", \"polyline\", \"spiral\" or \"waypoints\""
            ),
            ))
        }
    })
}

/// A polyline's vertices, given in the scene or read from a waypoints file beside it.
fn parse_polyline(t: &TableNode, origin: &str, kind: &str) -> Result<PathShape, SceneError> {
    let vertices = if kind == "polyline" {
        t.deny_unknown(&["shape", "spacing", "vertices", "closed"])?;
        t.require("vertices", "[[u, v], ...] in metres")?
            .vec2_list()?
            .into_iter()
            .map(DVec2::from_array)
            .collect()
    } else {
        t.deny_unknown(&["shape", "spacing", "file", "closed"])?;
        let n = t.require("file", "a CSV of waypoints with header u,v (m)")?;
        let file = beside(origin, n.string()?);
        let text = std::fs::read_to_string(&file).map_err(|e| {
            SceneError::invalid(n.path(), format!("cannot read {}: {e}", file.display()))
        })?;
        parse_waypoints(&text, &file.display().to_string())
            .map_err(|e| SceneError::invalid(n.path(), e))?
    };
    if vertices.is_empty() {
        return Err(SceneError::invalid(t.path(), "has no points"));
    }
    let closed = match t.get("closed") {
        Some(n) => n.boolean()?,
        None => false,
    };
    Ok(PathShape::Polyline { vertices, closed })
}
