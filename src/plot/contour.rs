//! Contour lines of a sampled scalar (marching squares), joined into polylines. Used for the
//! |B| contours that show the convergence point as a maximum within the plane (Fig. 2) and
//! for the zero-force arc (Fig. 4). Pure f64.

use std::collections::HashMap;

/// The polylines where the samples `values` (`nu * nv`, i fastest, sample (i, j) at
/// (`u[0] + i * du`, `v[0] + j * dv`), `du = (u[1] - u[0]) / (nu - 1)`) cross `level`,
/// linearly interpolated along cell edges. Cells with a non-finite corner are skipped, so a
/// masked magnet cuts a contour. A saddle cell (opposite corners on the same side) is
/// resolved by its centre value (the mean of its corners). Each polyline is a list of (u, v)
/// points; a closed contour ends where it starts.
pub fn contour_lines(
    values: &[f64],
    nu: usize,
    nv: usize,
    u: [f64; 2],
    v: [f64; 2],
    level: f64,
) -> Vec<Vec<[f64; 2]>> {
    if nu < 2 || nv < 2 || values.len() != nu * nv || !level.is_finite() {
        return Vec::new();
    }
    let du = (u[1] - u[0]) / (nu - 1) as f64;
    let dv = (v[1] - v[0]) / (nv - 1) as f64;
    let at = |i: usize, j: usize| values[j * nu + i];
    // Edge ids: horizontal edge (i, j)-(i+1, j) = 2 * (j * nu + i), vertical (i, j)-(i, j+1) =
    // 2 * (j * nu + i) + 1.
    let crossing = |e: usize| -> [f64; 2] {
        let (k, vertical) = (e / 2, e % 2 == 1);
        let (i, j) = (k % nu, k / nu);
        let (i2, j2) = if vertical { (i, j + 1) } else { (i + 1, j) };
        let (a, b) = (at(i, j), at(i2, j2));
        let t = ((level - a) / (b - a)).clamp(0.0, 1.0);
        let (ui, vj) = (u[0] + i as f64 * du, v[0] + j as f64 * dv);
        if vertical {
            [ui, vj + t * dv]
        } else {
            [ui + t * du, vj]
        }
    };
    let mut segments: Vec<[usize; 2]> = Vec::new();
    for j in 0..nv - 1 {
        for i in 0..nu - 1 {
            let c = [at(i, j), at(i + 1, j), at(i + 1, j + 1), at(i, j + 1)];
            if c.iter().any(|x| !x.is_finite()) {
                continue;
            }
            let above = c.map(|x| x > level);
            let bottom = 2 * (j * nu + i);
            let right = 2 * (j * nu + i + 1) + 1;
            let top = 2 * ((j + 1) * nu + i);
            let left = 2 * (j * nu + i) + 1;
            // Edges in corner order: bottom (0-1), right (1-2), top (2-3), left (3-0).
            let edges = [bottom, right, top, left];
            let cut: Vec<usize> = (0..4).filter(|&k| above[k] != above[(k + 1) % 4]).collect();
            match cut.len() {
                2 => segments.push([edges[cut[0]], edges[cut[1]]]),
                4 => {
                    let centre_above = 0.25 * (c[0] + c[1] + c[2] + c[3]) > level;
                    if centre_above == above[0] {
                        // Corner 0's region joins the centre: cut off corners 1 and 3.
                        segments.push([edges[0], edges[1]]);
                        segments.push([edges[2], edges[3]]);
                    } else {
                        segments.push([edges[3], edges[0]]);
                        segments.push([edges[1], edges[2]]);
                    }
                }
                _ => {}
            }
        }
    }
    chain(&segments)
        .into_iter()
        .map(|ids| ids.into_iter().map(crossing).collect())
        .collect()
}

/// Joins segments that share an edge crossing into polylines of crossing ids.
fn chain(segments: &[[usize; 2]]) -> Vec<Vec<usize>> {
    let mut by_end: HashMap<usize, Vec<usize>> = HashMap::new();
    for (k, s) in segments.iter().enumerate() {
        by_end.entry(s[0]).or_default().push(k);
        by_end.entry(s[1]).or_default().push(k);
    }
    let mut used = vec![false; segments.len()];
    let mut lines = Vec::new();
    let next = |end: usize, used: &[bool]| -> Option<usize> {
        by_end.get(&end)?.iter().copied().find(|&k| !used[k])
    };
    // Open lines first (from an end that only one segment touches), then closed loops; in
    // segment order, so the output does not depend on the hash map's order.
    let mut starts: Vec<(usize, usize)> = Vec::new();
    for (k, s) in segments.iter().enumerate() {
        for &e in s {
            if by_end[&e].len() == 1 {
                starts.push((k, e));
            }
        }
    }
    for (k, _) in segments.iter().enumerate() {
        starts.push((k, segments[k][0]));
    }
    for (k, start) in starts {
        if used[k] {
            continue;
        }
        used[k] = true;
        let s = segments[k];
        let mut line = vec![start, if s[0] == start { s[1] } else { s[0] }];
        while let Some(m) = next(*line.last().unwrap_or(&start), &used) {
            used[m] = true;
            let end = *line.last().unwrap_or(&start);
            let t = segments[m];
            line.push(if t[0] == end { t[1] } else { t[0] });
        }
        lines.push(line);
    }
    lines
}

/// The lowest level whose region above it, around sample `seed` (i, j), is still closed:
/// the region {value > level} connected to the seed (4-neighbours) neither touches the grid's
/// border nor a non-finite (masked) sample nor holds a value above the seed's. For a local
/// maximum at the seed this is the level of the saddle through which its hill joins a higher
/// one or leaves the view: the contours between it and the
/// maximum are the closed rings that make the point a maximum. None when the seed is not
/// finite or its region is open even just below its own value (no maximum there).
pub fn last_closed_level(
    values: &[f64],
    nu: usize,
    nv: usize,
    seed: (usize, usize),
) -> Option<f64> {
    if values.len() != nu * nv || seed.0 >= nu || seed.1 >= nv {
        return None;
    }
    let top = values[seed.1 * nu + seed.0];
    if !top.is_finite() {
        return None;
    }
    let mut seen = vec![u32::MAX; values.len()];
    let mut stack = Vec::new();
    let mut pass = 0u32;
    let mut closed = |level: f64| -> bool {
        pass += 1;
        stack.clear();
        stack.push(seed);
        seen[seed.1 * nu + seed.0] = pass;
        while let Some((i, j)) = stack.pop() {
            if i == 0 || j == 0 || i == nu - 1 || j == nv - 1 {
                return false;
            }
            for (a, b) in [(i - 1, j), (i + 1, j), (i, j - 1), (i, j + 1)] {
                let k = b * nu + a;
                if !values[k].is_finite() || values[k] > top {
                    return false;
                }
                if values[k] > level && seen[k] != pass {
                    seen[k] = pass;
                    stack.push((a, b));
                }
            }
        }
        true
    };
    let lowest = values
        .iter()
        .copied()
        .filter(|v| v.is_finite())
        .fold(f64::INFINITY, f64::min);
    let (mut lo, mut hi) = (lowest, top);
    // Just below the top the region is the seed's own neighbourhood.
    let just_below = top - 1e-9 * top.abs().max(1e-300);
    if !closed(just_below) {
        return None;
    }
    if closed(lo) {
        return Some(lo);
    }
    // closed(hi) holds, closed(lo) does not.
    hi = hi.min(just_below);
    for _ in 0..60 {
        let mid = 0.5 * (lo + hi);
        if closed(mid) {
            hi = mid;
        } else {
            lo = mid;
        }
    }
    Some(hi)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn sample(nu: usize, nv: usize, f: impl Fn(f64, f64) -> f64) -> Vec<f64> {
        let mut out = Vec::new();
        for j in 0..nv {
            for i in 0..nu {
                out.push(f(
                    -1.0 + 2.0 * i as f64 / (nu - 1) as f64,
                    -1.0 + 2.0 * j as f64 / (nv - 1) as f64,
                ));
            }
        }
        out
    }

    #[test]
    fn a_circle_is_one_closed_line_on_the_circle() {
        let values = sample(81, 61, |x, y| x * x + y * y);
        let lines = contour_lines(&values, 81, 61, [-1.0, 1.0], [-1.0, 1.0], 0.25);
        assert_eq!(lines.len(), 1);
        let l = &lines[0];
        assert_eq!(l.first(), l.last(), "closed");
        assert!(l.len() > 40);
        // Linear interpolation of r^2 along an edge: within (h/2)^2 of the radius squared.
        for p in l {
            let r2 = p[0] * p[0] + p[1] * p[1];
            assert!((r2 - 0.25).abs() < 1e-3, "{p:?}: r^2 {r2}");
        }
    }

    #[test]
    fn a_plane_gives_one_open_straight_line() {
        let values = sample(11, 11, |x, y| x + 0.5 * y);
        let lines = contour_lines(&values, 11, 11, [-1.0, 1.0], [-1.0, 1.0], 0.1);
        assert_eq!(lines.len(), 1);
        for p in &lines[0] {
            assert!((p[0] + 0.5 * p[1] - 0.1).abs() < 1e-12);
        }
        assert_ne!(lines[0].first(), lines[0].last());
    }

    #[test]
    fn the_last_closed_level_of_two_hills_is_their_saddle() {
        let hill = |x: f64, y: f64, c: f64| (-((x - c).powi(2) + y * y) / 0.1).exp();
        let (nu, nv) = (201, 101);
        let values = sample(nu, nv, |x, y| hill(x, y, 0.5) + 1.2 * hill(x, y, -0.5));
        // The right (lower) hill's top: x = 0.5 is i = 150, y = 0 is j = 50. The saddle lies
        // on y = 0 (the row j = 50, by symmetry): the lowest sample between the tops.
        let level = last_closed_level(&values, nu, nv, (150, 50)).expect("a maximum");
        let saddle = (50..150)
            .map(|i| values[50 * nu + i])
            .fold(f64::INFINITY, f64::min);
        assert!((level - saddle).abs() < 1e-9, "{level} vs {saddle}");
        assert!(saddle > 0.15 && saddle < 0.2, "{saddle}");
        // Not a maximum: a point on a slope.
        assert_eq!(last_closed_level(&values, nu, nv, (100, 80)), None);
    }

    #[test]
    fn masked_cells_cut_the_line_and_levels_outside_give_nothing() {
        let mut values = sample(41, 41, |x, y| x * x + y * y);
        assert!(contour_lines(&values, 41, 41, [-1.0, 1.0], [-1.0, 1.0], 5.0).is_empty());
        values[20 * 41 + 30] = f64::NAN; // on the circle r = 0.5 at (0.5, 0)
        let lines = contour_lines(&values, 41, 41, [-1.0, 1.0], [-1.0, 1.0], 0.25);
        assert_eq!(lines.len(), 1);
        assert_ne!(lines[0].first(), lines[0].last(), "the mask opens the loop");
    }
}
