//! Sub-pixel chessboard corner detection: X-junctions found as maxima of the saddle response
//! `Ixy^2 - Ixx Iyy` of the smoothed image, refined by the gradient-orthogonality condition
//! (every gradient near a corner is orthogonal to the vector from the corner, as in
//! OpenCV's cornerSubPix), then ordered into the grid through a homography fitted to the four
//! outer corners; the 180-degree ambiguity is resolved by the colour of the square beyond the
//! grid origin (black by construction of the pattern), which needs cols + rows odd (an
//! asymmetric board, as OpenCV recommends). A view where the pattern is not found whole is
//! reported, never guessed.

use glam::{DMat3, DVec2, DVec3};
use thiserror::Error;

use super::corner_fit::{fit_corner, CornerFit, GreyField};
use super::homography::homography;
use super::render::gaussian_blur;
use super::rig::PlanarGrid;

/// Why a pattern was not found.
#[derive(Debug, Error, PartialEq)]
pub enum DetectError {
    /// Fewer corners than the pattern has.
    #[error("found {found} chessboard corners, the pattern has {expected}: pattern missing, cut off or too blurred")]
    TooFewCorners {
        /// Found.
        found: usize,
        /// Expected.
        expected: usize,
    },
    /// The board looks the same turned by half a turn.
    #[error(
        "a {cols} x {rows} chessboard is symmetric under a half turn; use one with cols + rows odd"
    )]
    Symmetric {
        /// Columns.
        cols: usize,
        /// Rows.
        rows: usize,
    },
    /// The corners do not form the pattern's grid.
    #[error("the corners found do not form a {cols} x {rows} grid")]
    NotAGrid {
        /// Columns.
        cols: usize,
        /// Rows.
        rows: usize,
    },
}

fn refine(g: &GreyField, p: DVec2, radius: i64) -> DVec2 {
    let mut q = p;
    for _ in 0..20 {
        let (mut a, mut b) = ([0.0f64; 3], DVec2::ZERO);
        for dy in -radius..=radius {
            for dx in -radius..=radius {
                let s = q + DVec2::new(dx as f64, dy as f64);
                let gx = 0.5 * (g.sample(s + DVec2::X) - g.sample(s - DVec2::X));
                let gy = 0.5 * (g.sample(s + DVec2::Y) - g.sample(s - DVec2::Y));
                let wgt = (-((dx * dx + dy * dy) as f64) / (radius * radius) as f64).exp();
                let (xx, xy, yy) = (gx * gx * wgt, gx * gy * wgt, gy * gy * wgt);
                a[0] += xx;
                a[1] += xy;
                a[2] += yy;
                b += DVec2::new(xx * s.x + xy * s.y, xy * s.x + yy * s.y);
            }
        }
        let det = a[0] * a[2] - a[1] * a[1];
        if det.abs() < 1e-12 {
            break;
        }
        let n = DVec2::new(
            (a[2] * b.x - a[1] * b.y) / det,
            (-a[1] * b.x + a[0] * b.y) / det,
        );
        let step = (n - q).length();
        q = n;
        if step < 1e-4 {
            break;
        }
    }
    q
}

fn cross(o: DVec2, a: DVec2, b: DVec2) -> f64 {
    (a - o).perp_dot(b - o)
}

/// How detected corners are refined to sub-pixel positions.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum CornerMethod {
    /// A model of the blurred junction fitted to the raw image ([`fit_corner`]); each corner
    /// gets a covariance. The default: the more accurate (docs/vision.md, "Corner accuracy").
    #[default]
    Model,
    /// The gradient-orthogonality condition alone (OpenCV's `cornerSubPix`).
    Gradient,
}

impl std::str::FromStr for CornerMethod {
    type Err = String;
    fn from_str(s: &str) -> Result<Self, String> {
        match s {
            "model" => Ok(Self::Model),
            "gradient" => Ok(Self::Gradient),
            _ => Err(format!(
                "unknown corner method '{s}': use 'model' (fit of the blurred junction) or \
                 'gradient' (cornerSubPix's condition)"
            )),
        }
    }
}

impl std::fmt::Display for CornerMethod {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(match self {
            Self::Model => "model",
            Self::Gradient => "gradient",
        })
    }
}

/// The corners of a pattern found in an image.
#[derive(Debug, Clone, PartialEq)]
pub struct Detection {
    /// The corners, ordered like [`PlanarGrid::point`] (row-major), px.
    pub points: Vec<DVec2>,
    /// Per corner, the model fit ([`CornerMethod::Model`]; `None` where it failed and the
    /// gradient position was kept); empty for [`CornerMethod::Gradient`].
    pub fits: Vec<Option<CornerFit>>,
}

/// The corners of the grid in `img`, ordered like [`PlanarGrid::point`] (row-major), refined
/// by the default method ([`CornerMethod::Model`]).
pub fn detect_chessboard(
    img: &image::GrayImage,
    grid: &PlanarGrid,
) -> Result<Vec<DVec2>, DetectError> {
    detect_corners(img, grid, CornerMethod::default()).map(|d| d.points)
}

/// The corners of the grid in `img`, refined by `method`.
pub fn detect_corners(
    img: &image::GrayImage,
    grid: &PlanarGrid,
    method: CornerMethod,
) -> Result<Detection, DetectError> {
    let ordered = detect_gradient(img, grid)?;
    match method {
        CornerMethod::Gradient => Ok(Detection {
            points: ordered,
            fits: Vec::new(),
        }),
        CornerMethod::Model => Ok(refine_by_model(img, grid, ordered)),
    }
}

/// The board's unit row and column directions at corner `k` (from its grid neighbours) and
/// the distance to its nearest neighbour, px.
fn local_frame(pts: &[DVec2], grid: &PlanarGrid, k: usize) -> ([DVec2; 2], f64) {
    let (i, j) = (k % grid.cols, k / grid.cols);
    let at = |i: usize, j: usize| pts[j * grid.cols + i];
    let span = |lo: DVec2, hi: DVec2, steps: f64| (hi - lo) / steps;
    let (il, ih) = (i.saturating_sub(1), (i + 1).min(grid.cols - 1));
    let (jl, jh) = (j.saturating_sub(1), (j + 1).min(grid.rows - 1));
    let row = span(at(il, j), at(ih, j), (ih - il) as f64);
    let col = span(at(i, jl), at(i, jh), (jh - jl) as f64);
    let nearest = [il, ih]
        .iter()
        .filter(|&&n| n != i)
        .map(|&n| (at(n, j) - at(i, j)).length())
        .chain(
            [jl, jh]
                .iter()
                .filter(|&&n| n != j)
                .map(|&n| (at(i, n) - at(i, j)).length()),
        )
        .fold(f64::INFINITY, f64::min);
    ([row.normalize_or_zero(), col.normalize_or_zero()], nearest)
}

/// The patch radius of the model fit: a third of the distance to the nearest corner (the
/// patch holds this junction's two edges and no other), at most `MODEL_RADIUS_MAX` px. The
/// noise's share of a corner's error falls as the patch grows (more of the two edges), and the
/// model holds over the whole patch (straight edges under perspective, the bend of distortion
/// to second order, its third-order part symmetric about the corner). On the paper rig's
/// renders (10 views, seeds 1-3) a cap of 8, 16, 24 and 32 px gave 0.0281, 0.0184, 0.0147 and
/// 0.0134 px RMS at noise 5 (0.0183, 0.0106, 0.0083, 0.0075 at blur 1.5), and the detection
/// took 2.5 times as long at 24 as at 8
/// (docs/vision.md "Corner accuracy"); 24 keeps it well under OpenCV's time.
const MODEL_RADIUS_MAX: f64 = 24.0;

fn refine_by_model(img: &image::GrayImage, grid: &PlanarGrid, pts: Vec<DVec2>) -> Detection {
    let raw = GreyField {
        w: img.width() as usize,
        h: img.height() as usize,
        v: img.as_raw().iter().map(|v| *v as f64).collect(),
    };
    let mut points = pts.clone();
    let mut fits = Vec::with_capacity(pts.len());
    for (k, p) in points.iter_mut().enumerate() {
        let (dirs, nearest) = local_frame(&pts, grid, k);
        let radius = (nearest / 3.0).min(MODEL_RADIUS_MAX);
        let fit = fit_corner(&raw, *p, dirs, radius);
        if let Some(f) = &fit {
            *p = f.position;
        }
        fits.push(fit);
    }
    Detection { points, fits }
}

/// Detection with the gradient refinement, ordered.
fn detect_gradient(img: &image::GrayImage, grid: &PlanarGrid) -> Result<Vec<DVec2>, DetectError> {
    if (grid.cols + grid.rows) % 2 == 0 {
        return Err(DetectError::Symmetric {
            cols: grid.cols,
            rows: grid.rows,
        });
    }
    let (w, h) = (img.width() as usize, img.height() as usize);
    let raw: Vec<f64> = img.as_raw().iter().map(|v| *v as f64).collect();
    let g = GreyField {
        w,
        h,
        v: gaussian_blur(&raw, w, h, 1.5),
    };
    let n = grid.len();
    let (s, smax) = saddle_response(&g);
    let sf = GreyField { w, h, v: s };
    // X-junctions of a visible pattern are far stronger than noise: require a saddle of at
    // least (2 % of the image's contrast)^2 per px^4.
    let (lo, hi) =
        g.v.iter()
            .fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), v| {
                (a.min(*v), b.max(*v))
            });
    let floor = (0.02 * (hi - lo)).powi(2);
    // An image of less than 20 grey levels of contrast holds no pattern to find.
    if hi - lo < 20.0 {
        return Err(DetectError::TooFewCorners {
            found: 0,
            expected: n,
        });
    }
    let mut cands = saddle_maxima(&sf, smax, floor);
    // Only X-junctions: a square's outer corner against the margin is a saddle too, and where
    // the blur grows across the image (defocus) a sharp one outranks the blurred junctions.
    cands.retain(|c| point_symmetry(&g, c.1, SYMMETRY_RADIUS) > MIN_SYMMETRY);
    cands.sort_by(|a, b| b.0.total_cmp(&a.0));
    if cands.len() < n {
        return Err(DetectError::TooFewCorners {
            found: cands.len(),
            expected: n,
        });
    }
    let pts: Vec<DVec2> = cands[..n].iter().map(|c| refine(&g, c.1, 4)).collect();
    let not_grid = DetectError::NotAGrid {
        cols: grid.cols,
        rows: grid.rows,
    };
    order_corners(&g, &pts, grid).ok_or(not_grid)
}

/// The disc over which a candidate's point symmetry is measured, px.
const SYMMETRY_RADIUS: i64 = 4;

/// The point symmetry above which a saddle is taken for an X-junction: an ideal junction has
/// 1, a square's outer corner -1/3, an edge -1. Measured about the nearest pixel on noise-free
/// renders at 0.5-2.5 px of blur: every junction at least 0.71, every point where the board's
/// outer squares meet the margin at most -0.56 (the test below).
const MIN_SYMMETRY: f64 = 0.3;

/// How nearly the image is symmetric under the point reflection about pixel `c`, over a disc
/// of `r` px: the correlation of each pixel's deviation from the disc's mean with its mirror
/// pixel's. An X-junction maps each square onto the opposite one of the same colour (1); a
/// square's outer corner maps its black quadrant onto white (-1/3); a straight edge maps dark
/// onto bright (-1).
fn point_symmetry(g: &GreyField, c: DVec2, r: i64) -> f64 {
    let (cx, cy) = (c.x as i64, c.y as i64);
    let disc: Vec<(i64, i64)> = (-r..=r)
        .flat_map(|dy| (-r..=r).map(move |dx| (dx, dy)))
        .filter(|(dx, dy)| dx * dx + dy * dy <= r * r)
        .collect();
    let mean = disc
        .iter()
        .map(|(dx, dy)| g.at(cx + dx, cy + dy))
        .sum::<f64>()
        / disc.len() as f64;
    let (mut cross, mut norm) = (0.0, 0.0);
    for (dx, dy) in &disc {
        let a = g.at(cx + dx, cy + dy) - mean;
        cross += a * (g.at(cx - dx, cy - dy) - mean);
        norm += a * a;
    }
    if norm > 0.0 {
        cross / norm
    } else {
        0.0
    }
}

/// The saddle response ixy^2 - ixx iyy of the blurred image at every pixel (0 within two
/// pixels of the border), and its largest value.
fn saddle_response(g: &GreyField) -> (Vec<f64>, f64) {
    let mut s = vec![0.0; g.w * g.h];
    let mut smax: f64 = 0.0;
    for y in 2..g.h as i64 - 2 {
        for x in 2..g.w as i64 - 2 {
            let c = g.at(x, y);
            let ixx = g.at(x + 1, y) - 2.0 * c + g.at(x - 1, y);
            let iyy = g.at(x, y + 1) - 2.0 * c + g.at(x, y - 1);
            let ixy = 0.25
                * (g.at(x + 1, y + 1) - g.at(x + 1, y - 1) - g.at(x - 1, y + 1)
                    + g.at(x - 1, y - 1));
            let r = ixy * ixy - ixx * iyy;
            s[y as usize * g.w + x as usize] = r;
            smax = smax.max(r);
        }
    }
    (s, smax)
}

/// Local maxima of the saddle response over 11 x 11 pixels, above 5 % of the largest and above
/// `floor`: the candidate X-junctions, with their responses (ties broken by position).
fn saddle_maxima(sf: &GreyField, smax: f64, floor: f64) -> Vec<(f64, DVec2)> {
    let mut cands: Vec<(f64, DVec2)> = Vec::new();
    let rad = 5i64;
    for y in rad..sf.h as i64 - rad {
        for x in rad..sf.w as i64 - rad {
            let v = sf.at(x, y);
            if v < 0.05 * smax || v < floor {
                continue;
            }
            let is_max = (-rad..=rad).all(|dy| {
                (-rad..=rad).all(|dx| {
                    (dx == 0 && dy == 0)
                        || sf.at(x + dx, y + dy) < v
                        || (sf.at(x + dx, y + dy) == v && (dy, dx) > (0, 0))
                })
            });
            if is_max {
                cands.push((v, DVec2::new(x as f64, y as f64)));
            }
        }
    }
    cands
}

/// The corners `pts` in the grid's order: the board's outer quadrilateral, each of its four
/// turns tried, the one whose origin square is black beside a white one kept.
fn order_corners(g: &GreyField, pts: &[DVec2], grid: &PlanarGrid) -> Option<Vec<DVec2>> {
    // The four outer corners: the largest quadrilateral on the corners' convex hull, at any
    // in-plane rotation of the board (extremes along the image diagonals, used before, picked
    // an edge's corner when a board edge lay near a diagonal).
    let mut quad = outer_corners(pts)?;
    if cross(quad[0], quad[1], quad[2]) < 0.0 {
        quad.swap(1, 3); // clockwise in the image (y down)
    }
    let (cols, rows) = (grid.cols as f64 - 1.0, grid.rows as f64 - 1.0);
    let ideal = [
        DVec2::ZERO,
        DVec2::new(cols, 0.0),
        DVec2::new(cols, rows),
        DVec2::new(0.0, rows),
    ];
    let mut best: Option<(f64, Vec<DVec2>)> = None;
    for rot in 0..4 {
        let q: Vec<DVec2> = (0..4).map(|k| quad[(k + rot) % 4]).collect();
        let Some(hm) = homography(&ideal, &q) else {
            continue;
        };
        let Some(ordered) = assign(pts, &hm, grid) else {
            continue;
        };
        // The square beyond the origin's outer diagonal is black, its neighbour along x white
        // (unambiguous under a half turn when cols + rows is odd).
        let black = project(&hm, DVec2::new(-0.5, -0.5));
        let white = project(&hm, DVec2::new(0.5, -0.5));
        let score = g.sample(white) - g.sample(black);
        if best.as_ref().is_none_or(|b| score > b.0) {
            best = Some((score, ordered));
        }
    }
    best.map(|b| b.1)
}

/// The convex hull of `pts`, counter-clockwise (Andrew's monotone chain), without collinear
/// points.
fn convex_hull(pts: &[DVec2]) -> Vec<DVec2> {
    let mut p: Vec<DVec2> = pts.to_vec();
    p.sort_by(|a, b| a.x.total_cmp(&b.x).then(a.y.total_cmp(&b.y)));
    p.dedup();
    if p.len() < 3 {
        return p;
    }
    let mut hull: Vec<DVec2> = Vec::with_capacity(2 * p.len());
    for pass in 0..2 {
        let start = hull.len();
        let iter: Box<dyn Iterator<Item = &DVec2>> = if pass == 0 {
            Box::new(p.iter())
        } else {
            Box::new(p.iter().rev())
        };
        for &q in iter {
            while hull.len() >= start + 2
                && cross(hull[hull.len() - 2], hull[hull.len() - 1], q) <= 0.0
            {
                hull.pop();
            }
            hull.push(q);
        }
        hull.pop(); // the last point starts the other chain
    }
    hull
}

/// The four hull vertices spanning the largest area: a board's outer corners (under any
/// perspective the grid's hull is a quadrilateral; border corners between them lie on its
/// edges, within the detection noise).
fn outer_corners(pts: &[DVec2]) -> Option<[DVec2; 4]> {
    let h = convex_hull(pts);
    let n = h.len();
    if n < 4 {
        return None;
    }
    let area = |a: DVec2, b: DVec2, c: DVec2, d: DVec2| 0.5 * ((c - a).perp_dot(d - b)).abs();
    let mut best = (0.0, [0usize; 4]);
    for i in 0..n {
        for j in i + 1..n {
            for k in j + 1..n {
                for l in k + 1..n {
                    let a = area(h[i], h[j], h[k], h[l]);
                    if a > best.0 {
                        best = (a, [i, j, k, l]);
                    }
                }
            }
        }
    }
    let [i, j, k, l] = best.1;
    (best.0 > 0.0).then_some([h[i], h[j], h[k], h[l]])
}

fn project(hm: &DMat3, p: DVec2) -> DVec2 {
    let v = *hm * DVec3::new(p.x, p.y, 1.0);
    DVec2::new(v.x / v.z, v.y / v.z)
}

/// Each grid node's nearest corner through the homography, if every node gets its own.
fn assign(pts: &[DVec2], hm: &DMat3, grid: &PlanarGrid) -> Option<Vec<DVec2>> {
    let mut hm = *hm;
    let mut out = Vec::new();
    for _ in 0..2 {
        out.clear();
        let mut used = vec![false; pts.len()];
        for k in 0..grid.len() {
            let node = project(
                &hm,
                DVec2::new((k % grid.cols) as f64, (k / grid.cols) as f64),
            );
            let (i, d) = pts
                .iter()
                .enumerate()
                .map(|(i, p)| (i, (*p - node).length()))
                .min_by(|a, b| a.1.total_cmp(&b.1))?;
            let next = project(
                &hm,
                DVec2::new((k % grid.cols) as f64 + 1.0, (k / grid.cols) as f64),
            );
            if used[i] || d > 0.3 * (next - node).length() {
                return None;
            }
            used[i] = true;
            out.push(pts[i]);
        }
        // Refit on all nodes and assign again.
        let ideal: Vec<DVec2> = (0..grid.len())
            .map(|k| DVec2::new((k % grid.cols) as f64, (k / grid.cols) as f64))
            .collect();
        hm = homography(&ideal, &out)?;
    }
    Some(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::vision::render::{render_view, RenderOptions};
    use crate::vision::rig::{SensorId, SyntheticRig};

    /// Every corner of noise-free renders, sharp or blurred, is point-symmetric above
    /// `MIN_SYMMETRY` about its nearest pixel, and every point where the board's outer squares
    /// meet the white margin (one black quadrant: a square's outer corner) is below it.
    #[test]
    fn junctions_pass_the_point_symmetry_test_and_square_corners_fail_it() {
        let syn = SyntheticRig::paper(2, 4);
        let (mut junction_min, mut corner_max) = (f64::INFINITY, f64::NEG_INFINITY);
        for blur in [0.5, 1.5, 2.5] {
            for id in SensorId::ALL {
                for view in &syn.views {
                    let (sensor, grid) = (syn.truth.sensor(id), syn.truth.grid(id));
                    let t = syn.truth.sensor_t_grid(id, view);
                    let opts = RenderOptions {
                        blur_px: blur,
                        noise: 0.0,
                        ..Default::default()
                    };
                    let img = render_view(sensor, &t, grid, &opts);
                    let (w, h) = (img.width() as usize, img.height() as usize);
                    let raw: Vec<f64> = img.as_raw().iter().map(|v| *v as f64).collect();
                    let g = GreyField {
                        w,
                        h,
                        v: gaussian_blur(&raw, w, h, 1.5),
                    };
                    let symmetry = |x: f64, y: f64| {
                        let p = sensor.project_from(&t, glam::DVec3::new(x, y, 0.0))?;
                        let inside = p.x > 8.0 && p.y > 8.0;
                        let inside = inside && p.x < w as f64 - 8.0 && p.y < h as f64 - 8.0;
                        inside.then(|| point_symmetry(&g, p.round(), SYMMETRY_RADIUS))
                    };
                    for k in 0..grid.len() {
                        let q = grid.point(k);
                        junction_min = junction_min.min(symmetry(q.x, q.y).unwrap());
                    }
                    let (p, c, r) = (grid.pitch, grid.cols as f64, grid.rows as f64);
                    let left_right =
                        (0..grid.rows).flat_map(|j| [(-p, j as f64 * p), (c * p, j as f64 * p)]);
                    let top_bottom =
                        (0..grid.cols).flat_map(|i| [(i as f64 * p, -p), (i as f64 * p, r * p)]);
                    for (x, y) in left_right.chain(top_bottom) {
                        if let Some(s) = symmetry(x, y) {
                            corner_max = corner_max.max(s);
                        }
                    }
                }
            }
        }
        println!("junctions at least {junction_min:.3}, square corners at most {corner_max:.3}");
        assert!(junction_min > MIN_SYMMETRY, "a junction at {junction_min}");
        assert!(
            corner_max < MIN_SYMMETRY,
            "a square's corner at {corner_max}"
        );
    }
}
