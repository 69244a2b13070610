//! Planned trajectories in the micro-workspace frame (u, v in the workspace plane), cut into
//! the paper's intermediate goal points `m_x_d = [x_d, y_d, 0]` (section 4.1): polylines
//! (the rectangle of Fig. 16(a) and 17(a) is one), Archimedean spirals (Fig. 16(b), 17(b))
//! and waypoint lists read from CSV. docs/steering.md.

use glam::{DVec2, DVec3};

/// A trajectory before discretisation.
#[derive(Debug, Clone, PartialEq)]
pub enum PathShape {
    /// Straight segments through the vertices (u, v), m; `closed` joins the last to the first.
    Polyline {
        /// Vertices.
        vertices: Vec<DVec2>,
        /// Whether the path returns to its first vertex.
        closed: bool,
    },
    /// `r = r0 + pitch theta / (2 pi)` about `centre`, from angle 0 for `turns` turns.
    Spiral {
        /// Centre (u, v), m.
        centre: DVec2,
        /// Radius at the start, m.
        r0: f64,
        /// Radius gained per turn, m (negative: inwards).
        pitch: f64,
        /// Number of turns.
        turns: f64,
    },
}

impl PathShape {
    /// A rectangle of `size` centred on `centre`, from its lower-left corner anticlockwise
    /// and back (the paper's rectangular trajectory).
    pub fn rectangle(centre: DVec2, size: DVec2) -> Self {
        let h = size * 0.5;
        Self::Polyline {
            vertices: vec![
                centre + DVec2::new(-h.x, -h.y),
                centre + DVec2::new(h.x, -h.y),
                centre + DVec2::new(h.x, h.y),
                centre + DVec2::new(-h.x, h.y),
            ],
            closed: true,
        }
    }

    /// The most goal points [`Self::goals`] makes at `spacing`, from the geometry alone (an
    /// upper bound, as f64 so that no count overflows): a polyline's vertices plus its length
    /// over the spacing; a spiral's arc length bounded by integral (r + |b|) dtheta. Checked
    /// before any goal is made, so a tiny spacing is refused instead of exhausting memory.
    pub fn goal_count_bound(&self, spacing: f64) -> f64 {
        match self {
            Self::Polyline { vertices, closed } => {
                let mut length: f64 = vertices.windows(2).map(|w| (w[1] - w[0]).length()).sum();
                if *closed && vertices.len() > 1 {
                    length += (vertices[0] - vertices[vertices.len() - 1]).length();
                }
                vertices.len() as f64 + 1.0 + length / spacing
            }
            Self::Spiral {
                r0, pitch, turns, ..
            } => 2.0 + Self::spiral_length_bound(*r0, *pitch, *turns) / spacing,
        }
    }

    fn spiral_length_bound(r0: f64, pitch: f64, turns: f64) -> f64 {
        let theta = turns * std::f64::consts::TAU;
        let r1 = r0 + pitch * turns;
        theta * (0.5 * (r0 + r1) + (pitch / std::f64::consts::TAU).abs())
    }

    /// The spiral's arc length is integrated on `max(4096, 64 theta)` samples: at most this
    /// many turns keep that table under 10^7 entries (80 MB).
    pub const MAX_SPIRAL_TURNS: f64 = 20_000.0;

    /// The goal points: every vertex of a polyline, with each segment cut into pieces of at
    /// most `spacing`; a spiral at arc-length steps of at most `spacing` (from its analytic
    /// arc length). The first point is the start.
    pub fn goals(&self, spacing: f64) -> Vec<DVec3> {
        let pts: Vec<DVec2> = match self {
            Self::Polyline { vertices, closed } => {
                let mut v = vertices.clone();
                if *closed && !v.is_empty() {
                    v.push(v[0]);
                }
                let mut out = Vec::new();
                if let Some(first) = v.first() {
                    out.push(*first);
                }
                for w in v.windows(2) {
                    let n = ((w[1] - w[0]).length() / spacing).ceil().max(1.0) as usize;
                    for k in 1..=n {
                        out.push(w[0] + (w[1] - w[0]) * (k as f64 / n as f64));
                    }
                }
                out
            }
            Self::Spiral {
                centre,
                r0,
                pitch,
                turns,
            } => {
                let theta_end = turns * std::f64::consts::TAU;
                let b = pitch / std::f64::consts::TAU;
                let at = |th: f64| *centre + DVec2::from_angle(th) * (r0 + b * th);
                // Arc length by the trapezoid rule on a fine grid, then equal arc steps.
                let fine = 4096usize.max((theta_end * 64.0) as usize);
                let mut s = vec![0.0];
                for k in 1..=fine {
                    let (a0, a1) = (
                        theta_end * (k - 1) as f64 / fine as f64,
                        theta_end * k as f64 / fine as f64,
                    );
                    s.push(s[k - 1] + (at(a1) - at(a0)).length());
                }
                let total = s[fine];
                let n = (total / spacing).ceil().max(1.0) as usize;
                (0..=n)
                    .map(|j| {
                        let target = total * j as f64 / n as f64;
                        let k = s.partition_point(|&x| x < target).clamp(1, fine);
                        let f = if s[k] > s[k - 1] {
                            (target - s[k - 1]) / (s[k] - s[k - 1])
                        } else {
                            0.0
                        };
                        at(theta_end * (k as f64 - 1.0 + f) / fine as f64)
                    })
                    .collect()
            }
        };
        pts.into_iter().map(|p| DVec3::new(p.x, p.y, 0.0)).collect()
    }
}

/// Parses a waypoint CSV: header `u,v` (m, micro-workspace frame), one point per line.
pub fn parse_waypoints(text: &str, origin: &str) -> Result<Vec<DVec2>, String> {
    let mut lines = text.lines().enumerate();
    let header = lines.next().map(|(_, l)| l.trim()).unwrap_or("");
    if header.split(',').map(str::trim).collect::<Vec<_>>() != ["u", "v"] {
        return Err(format!(
            "{origin}: line 1 must be the header `u,v`, found `{header}`"
        ));
    }
    let mut pts = Vec::new();
    for (i, line) in lines {
        let row = line.trim();
        if row.is_empty() || row.starts_with('#') {
            continue;
        }
        let vals: Result<Vec<f64>, _> = row.split(',').map(|c| c.trim().parse::<f64>()).collect();
        match vals {
            Ok(v) if v.len() == 2 && v.iter().all(|x| x.is_finite()) => {
                pts.push(DVec2::new(v[0], v[1]))
            }
            _ => {
                return Err(format!(
                    "{origin}: line {}: `{row}` is not two finite numbers u,v (m)",
                    i + 1
                ))
            }
        }
    }
    if pts.is_empty() {
        return Err(format!("{origin}: no waypoints after the header"));
    }
    Ok(pts)
}

/// The distance from `p` to the polyline through `goals` (the tracking error of a point of
/// a robot's path against the planned trajectory).
pub fn distance_to_polyline(goals: &[DVec3], p: DVec3) -> f64 {
    if goals.len() == 1 {
        return (p - goals[0]).length();
    }
    goals
        .windows(2)
        .map(|w| {
            let d = w[1] - w[0];
            let len2 = d.length_squared();
            let s = if len2 > 0.0 {
                ((p - w[0]).dot(d) / len2).clamp(0.0, 1.0)
            } else {
                0.0
            };
            (p - (w[0] + d * s)).length()
        })
        .fold(f64::INFINITY, f64::min)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn a_rectangle_is_cut_at_the_spacing_and_closes() {
        let r = PathShape::rectangle(DVec2::ZERO, DVec2::new(0.01, 0.004));
        let g = r.goals(0.001);
        // 10 + 4 + 10 + 4 pieces, plus the start.
        assert_eq!(g.len(), 29);
        assert_eq!(g[0], DVec3::new(-0.005, -0.002, 0.0));
        assert_eq!(g[28], g[0]);
        for w in g.windows(2) {
            assert!((w[1] - w[0]).length() <= 0.001 + 1e-15);
        }
        assert!(distance_to_polyline(&g, DVec3::new(0.0, -0.002, 0.0)) < 1e-15);
        assert!((distance_to_polyline(&g, DVec3::ZERO) - 0.002).abs() < 1e-15);
    }

    /// Equal arc steps on a spiral: every step within 1 % of the mean, the radius of each
    /// point on r0 + pitch theta / 2 pi, and the total close to the closed-form arc length.
    #[test]
    fn a_spiral_is_cut_into_equal_arcs() {
        let (r0, pitch, turns) = (0.001, 0.001, 3.0);
        let s = PathShape::Spiral {
            centre: DVec2::new(0.001, -0.002),
            r0,
            pitch,
            turns,
        };
        let g = s.goals(0.0005);
        let steps: Vec<f64> = g.windows(2).map(|w| (w[1] - w[0]).length()).collect();
        let mean = steps.iter().sum::<f64>() / steps.len() as f64;
        assert!(mean <= 0.0005);
        for st in &steps {
            assert!((st - mean).abs() < 0.01 * mean, "{st} vs {mean}");
        }
        let last = g[g.len() - 1] - DVec3::new(0.001, -0.002, 0.0);
        assert!((last.length() - (r0 + pitch * turns)).abs() < 1e-9);
        // Closed form of the Archimedean arc length, integral of sqrt(r^2 + b^2) dtheta.
        let b = pitch / std::f64::consts::TAU;
        let f = |th: f64| {
            let r = r0 + b * th;
            (r * (r * r + b * b).sqrt() + b * b * (r + (r * r + b * b).sqrt()).ln()) / (2.0 * b)
        };
        let exact = f(turns * std::f64::consts::TAU) - f(0.0);
        // Chords are shorter than the arcs they cut (by about s^2 / 24 r^2 of each): 0.2 %
        // at 0.5 mm steps on these radii; at 20 um steps the sum is the arc length to 1e-5.
        let chords: f64 = steps.iter().sum();
        assert!(
            chords < exact && chords > 0.99 * exact,
            "{chords} vs {exact}"
        );
        let fine = s.goals(2e-5);
        let fine_sum: f64 = fine.windows(2).map(|w| (w[1] - w[0]).length()).sum();
        assert!(
            (fine_sum - exact).abs() < 1e-5 * exact,
            "{fine_sum} vs {exact}"
        );
    }

    /// The bound holds on every shape and is close for fine spacings (it must never be below
    /// the count, or a run could pass the check and still exhaust memory).
    #[test]
    fn the_goal_count_bound_is_never_below_the_count() {
        let shapes = [
            PathShape::rectangle(DVec2::ZERO, DVec2::new(0.01, 0.004)),
            PathShape::Polyline {
                vertices: vec![
                    DVec2::ZERO,
                    DVec2::new(0.003, 0.001),
                    DVec2::new(0.0, 0.002),
                ],
                closed: false,
            },
            PathShape::Spiral {
                centre: DVec2::ZERO,
                r0: 0.004,
                pitch: -0.001,
                turns: 3.5,
            },
        ];
        for shape in &shapes {
            for spacing in [1e-5, 1e-4, 7e-4, 0.1] {
                let n = shape.goals(spacing).len() as f64;
                let bound = shape.goal_count_bound(spacing);
                assert!(bound >= n, "{shape:?} at {spacing}: {bound} < {n}");
                if spacing == 1e-5 {
                    assert!(bound < 1.1 * n, "{shape:?}: {bound} against {n}");
                }
            }
        }
    }

    #[test]
    fn waypoint_files_name_bad_lines() {
        assert_eq!(
            parse_waypoints("u,v\n0,0\n0.001,0.002\n", "w").unwrap(),
            vec![DVec2::ZERO, DVec2::new(0.001, 0.002)]
        );
        assert!(parse_waypoints("x,y\n0,0", "w")
            .unwrap_err()
            .contains("line 1"));
        assert!(parse_waypoints("u,v\n0,0\n1,nan", "w")
            .unwrap_err()
            .contains("line 3"));
        assert!(parse_waypoints("u,v\n", "w")
            .unwrap_err()
            .contains("no waypoints"));
    }
}
