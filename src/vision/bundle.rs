//! The bundle adjustment of the linked rig (eq. 8-11): every sensor's intrinsics and
//! distortion, the two camera-microscope poses and the camera's pose of every view, refined
//! together on all reprojection residuals.
//!
//! - **Weighted**: each residual is whitened by its corner's covariance (the model-fitting
//!   refiner measures one per corner), so a sharp corner counts more than a blurred one.
//! - **Robust**: a Huber loss by iteratively reweighted least squares: a point whose whitened
//!   residual exceeds `HUBER_K` robust standard deviations weighs `k / e` of a good one; the
//!   points so down-weighted at the optimum are listed (a speck of dust on the board, a corner
//!   mis-detected).
//! - **Analytic Jacobian** by forward-mode differentiation ([`super::dual`]).
//! - **Covariance** of every parameter at the optimum: `s^2 (J^T W J)^-1` over the free
//!   parameters, `s^2` the weighted residual variance per degree of freedom (so a corner
//!   covariance that is right up to a common factor still gives the right spread).

use glam::{DAffine3, DVec2, DVec3};
use nalgebra::{DMatrix, DVector};

use super::calibrate::{
    centred_principal_point, sensor_from_params, sensor_to_params, SENSOR_PARAMS,
};
use super::camera::Sensor;
use super::dual::{rotate, Dual, DualVec3};
use super::pose::{from_pose6, to_pose6};
use super::rig::{Observations, Rig, SensorId};

/// Parameters one residual depends on: its sensor's 12, the view's pose, a microscope's pose.
const LOCAL: usize = SENSOR_PARAMS + 12;
type D = Dual<LOCAL>;

/// The Huber threshold, in robust standard deviations of the whitened residuals: 3 keeps
/// every point of Gaussian noise at full weight but one in a hundred (a 2-D residual beyond
/// 3 sigma has probability exp(-4.5) = 1.1 %), and down-weights gross errors.
pub const HUBER_K: f64 = 3.0;

/// Index of the first parameter of the two microscope poses and of the views.
const MIC_POSES: usize = 3 * SENSOR_PARAMS;
const VIEWS: usize = MIC_POSES + 12;

/// One observed point.
#[derive(Debug, Clone, Copy)]
struct Block {
    id: SensorId,
    /// Index of the view among the adjusted ones, and in the observations.
    k: usize,
    view: usize,
    point: usize,
    observed: DVec2,
    /// The grid point in the frame its sensor's chain starts from: the camera's grid, or the
    /// small grid through `M_T_m` (fixed by construction).
    p: DVec3,
    /// The point in its own grid's frame.
    grid_point: DVec3,
    /// The inverse of the Cholesky factor of the point's covariance: (1/l11, l21, 1/l22).
    white: [f64; 3],
}

impl Block {
    fn whiten(&self, r: DVec2) -> DVec2 {
        let a = r.x * self.white[0];
        DVec2::new(a, (r.y - self.white[1] * a) * self.white[2])
    }

    /// Global index of each local parameter (usize::MAX where unused).
    fn globals(&self) -> [usize; LOCAL] {
        let mut g = [usize::MAX; LOCAL];
        for (i, x) in g.iter_mut().take(SENSOR_PARAMS).enumerate() {
            *x = SENSOR_PARAMS * self.id as usize + i;
        }
        for i in 0..6 {
            g[SENSOR_PARAMS + i] = VIEWS + 6 * self.k + i;
            if self.id != SensorId::Camera {
                g[SENSOR_PARAMS + 6 + i] = MIC_POSES + 6 * (self.id as usize - 1) + i;
            }
        }
        g
    }
}

/// A point of the adjustment down-weighted by the robust loss.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Outlier {
    /// Sensor.
    pub sensor: SensorId,
    /// View.
    pub view: usize,
    /// Point of the grid.
    pub point: usize,
    /// Whitened residual in robust standard deviations.
    pub sigmas: f64,
}

/// The adjusted rig and what is known of its precision.
#[derive(Debug, Clone)]
pub struct Adjustment {
    /// The rig.
    pub rig: Rig,
    /// `cam_T_M` of every view (`None` where the camera did not see it).
    pub views: Vec<Option<DAffine3>>,
    /// RMS of the unweighted residuals, px.
    pub rms_px: f64,
    /// 1-sigma of every parameter in the solver's layout (sensor parameters, then the
    /// microscope poses, then the views; `None` where held fixed or not identifiable).
    pub sigma: Vec<Option<f64>>,
    /// Whether the residuals were weighted by measured corner covariances.
    pub weighted: bool,
    /// Points the robust loss down-weighted at the optimum.
    pub outliers: Vec<Outlier>,
    /// Weighted residual variance per degree of freedom (1 where the corner covariances are
    /// right).
    pub chi2_dof: f64,
}

/// The points of the adjustment, whitened by their covariances where known (elsewhere by the
/// median covariance of the known ones, or 1 px^2 where none is).
fn blocks(rig: &Rig, obs: &Observations, view_ids: &[usize]) -> (Vec<Block>, bool) {
    let mut known: Vec<f64> = Vec::new();
    for id in SensorId::ALL {
        for &v in view_ids {
            if let Some(c) = obs.covariance_of(id, v) {
                known.extend(c.iter().map(|c| 0.5 * (c[0] + c[2])));
            }
        }
    }
    known.sort_by(f64::total_cmp);
    let fallback = known.get(known.len() / 2).copied().unwrap_or(1.0);
    let mut out = Vec::new();
    for (k, &v) in view_ids.iter().enumerate() {
        for id in SensorId::ALL {
            let Some(o) = &obs.of(id)[v] else { continue };
            let grid = rig.grid(id);
            if o.len() != grid.len() {
                continue; // skipped view (reported by the sensor's calibration)
            }
            let cov = obs.covariance_of(id, v).filter(|c| c.len() == o.len());
            for (point, px) in o.iter().enumerate() {
                let c = cov.map_or([fallback, 0.0, fallback], |c| c[point]);
                let p = match id {
                    SensorId::Camera => grid.point(point),
                    _ => rig.big_t_small.transform_point3(grid.point(point)),
                };
                out.push(Block {
                    id,
                    k,
                    view: v,
                    point,
                    observed: *px,
                    p,
                    grid_point: grid.point(point),
                    white: whitening(c, fallback),
                });
            }
        }
    }
    (out, !known.is_empty())
}

/// `(1/l11, l21, 1/l22)` of the Cholesky factor of `[[xx, xy], [xy, yy]]`; a covariance that
/// is not positive definite (a failed fit) is replaced by `fallback` on both axes.
fn whitening(c: [f64; 3], fallback: f64) -> [f64; 3] {
    let [xx, xy, yy] = c;
    let l11 = xx.sqrt();
    let l21 = xy / l11;
    let l22sq = yy - l21 * l21;
    if !(xx > 0.0 && l22sq > 0.0 && l11.is_finite() && l22sq.is_finite()) {
        let s = 1.0 / fallback.sqrt();
        return [s, 0.0, s];
    }
    [1.0 / l11, l21, 1.0 / l22sq.sqrt()]
}

/// The projection of a block's point and its derivatives with respect to its local
/// parameters, the same arithmetic as `Sensor::project_from` of the chain.
fn project_dual(x: &[f64], b: &Block, like: &Sensor) -> [D; 2] {
    let g = b.globals();
    let var = |i: usize| D::var(x[g[i]], i);
    let s: [D; SENSOR_PARAMS] = std::array::from_fn(var);
    let rv: DualVec3<LOCAL> = std::array::from_fn(|i| var(SENSOR_PARAMS + i));
    let tv: DualVec3<LOCAL> = std::array::from_fn(|i| var(SENSOR_PARAMS + 3 + i));
    let p = [b.p.x, b.p.y, b.p.z].map(D::constant);
    let cam = rotate(&rv, &p);
    let mut q: DualVec3<LOCAL> = std::array::from_fn(|i| cam[i] + tv[i]);
    if b.id != SensorId::Camera {
        // mic_T_cam = cam_T_mic^-1: rotate by -r the point less the translation.
        let rm: DualVec3<LOCAL> = std::array::from_fn(|i| -var(SENSOR_PARAMS + 6 + i));
        let d: DualVec3<LOCAL> = std::array::from_fn(|i| q[i] - var(SENSOR_PARAMS + 9 + i));
        q = rotate(&rm, &d);
    }
    distort_and_scale(&s, &q, like, b.id)
}

/// Pinhole, distortion and intrinsics on duals, with the sensor's fixed terms
/// (`sensor_from_params`: masked distortion, a microscope's centred principal point).
fn distort_and_scale(
    s: &[D; SENSOR_PARAMS],
    q: &DualVec3<LOCAL>,
    like: &Sensor,
    id: SensorId,
) -> [D; 2] {
    // The terms the sensor does not estimate are constant zeros, as in `sensor_from_params`.
    let t = |i: usize| {
        if like.model.has(i) {
            s[4 + i]
        } else {
            D::constant(0.0)
        }
    };
    let (k1, k2, p1, p2, k3) = (t(0), t(1), t(2), t(3), t(4));
    let (cx, cy) = if centred_principal_point(id) {
        (
            D::constant(0.5 * like.width as f64),
            D::constant(0.5 * like.height as f64),
        )
    } else {
        (s[2], s[3])
    };
    let (x, y) = (q[0] / q[2], q[1] / q[2]);
    let r2 = x * x + y * y;
    let mut radial = r2 * (k1 + r2 * (k2 + r2 * k3)) + 1.0;
    if (5..8).any(|i| like.model.has(i)) {
        // OpenCV's rational model (docs/vision.md "Distortion models").
        radial = radial / (r2 * (t(5) + r2 * (t(6) + r2 * t(7))) + 1.0);
    }
    let two = D::constant(2.0);
    let xd = x * radial + two * p1 * x * y + p2 * (r2 + two * x * x);
    let yd = y * radial + p1 * (r2 + two * y * y) + two * p2 * x * y;
    [s[0] * xd + cx, s[1] * yd + cy]
}

/// The parameter vector of a rig and the camera's pose of each adjusted view (the inverse of
/// [`unpack`] and of the views' slots).
fn pack(rig: &Rig, cam_t_big: &[DAffine3]) -> Vec<f64> {
    let mut x: Vec<f64> = Vec::new();
    for s in [&rig.camera, &rig.mic1, &rig.mic2] {
        x.extend_from_slice(&sensor_to_params(s));
    }
    x.extend_from_slice(&to_pose6(&rig.cam_t_mic1));
    x.extend_from_slice(&to_pose6(&rig.cam_t_mic2));
    for t in cam_t_big {
        x.extend_from_slice(&to_pose6(t));
    }
    x
}

/// The rig and view poses of a parameter vector.
pub fn unpack(x: &[f64], initial: &Rig) -> Rig {
    let n = SENSOR_PARAMS;
    Rig {
        camera: sensor_from_params(&x[0..n], &initial.camera, SensorId::Camera),
        mic1: sensor_from_params(&x[n..2 * n], &initial.mic1, SensorId::Mic1),
        mic2: sensor_from_params(&x[2 * n..3 * n], &initial.mic2, SensorId::Mic2),
        cam_t_mic1: from_pose6(&x[MIC_POSES..MIC_POSES + 6]),
        cam_t_mic2: from_pose6(&x[MIC_POSES + 6..MIC_POSES + 12]),
        ..initial.clone()
    }
}

/// The residual of every block, predicted minus observed, px (unweighted).
fn raw_residuals(x: &[f64], initial: &Rig, blocks: &[Block]) -> Vec<DVec2> {
    let rig = unpack(x, initial);
    blocks
        .iter()
        .map(|b| {
            let cam_t_big = from_pose6(&x[VIEWS + 6 * b.k..VIEWS + 6 * b.k + 6]);
            let t = rig.sensor_t_grid(b.id, &cam_t_big);
            let pred = rig
                .sensor(b.id)
                .project_from(&t, b.grid_point)
                .unwrap_or(DVec2::splat(f64::NAN));
            pred - b.observed
        })
        .collect()
}

/// The whitened derivatives of a block's two residuals with respect to its local parameters.
fn block_jacobian(x: &[f64], b: &Block, like: &Sensor) -> [[f64; LOCAL]; 2] {
    let [u, v] = project_dual(x, b, like);
    let mut out = [[0.0; LOCAL]; 2];
    for (l, (du, dv)) in u.d.iter().zip(&v.d).enumerate() {
        let w = b.whiten(DVec2::new(*du, *dv));
        out[0][l] = w.x;
        out[1][l] = w.y;
    }
    out
}

/// The normal equations `J^T W J`, `J^T W r` and the cost `r^T W r` of the weighted,
/// whitened residuals, assembled block by block (each block touches at most 24 parameters, so
/// the assembly costs 24^2 per point instead of a dense product).
fn normal_equations(
    x: &[f64],
    initial: &Rig,
    blocks: &[Block],
    weights: &[f64],
) -> (DMatrix<f64>, DVector<f64>, f64) {
    let n = x.len();
    let (mut jtj, mut jtr, mut cost) = (DMatrix::zeros(n, n), DVector::zeros(n), 0.0);
    let raw = raw_residuals(x, initial, blocks);
    for ((b, d), w) in blocks.iter().zip(raw).zip(weights) {
        let j = block_jacobian(x, b, initial.sensor(b.id));
        let r = b.whiten(d);
        cost += w * r.length_squared();
        let g = b.globals();
        for a in 0..LOCAL {
            if g[a] == usize::MAX {
                continue;
            }
            jtr[g[a]] += w * (j[0][a] * r.x + j[1][a] * r.y);
            for c in 0..LOCAL {
                if g[c] != usize::MAX {
                    jtj[(g[a], g[c])] += w * (j[0][a] * j[0][c] + j[1][a] * j[1][c]);
                }
            }
        }
    }
    (jtj, jtr, cost)
}

/// The weighted cost at `x`.
fn cost(x: &[f64], initial: &Rig, blocks: &[Block], weights: &[f64]) -> f64 {
    let c: f64 = blocks
        .iter()
        .zip(raw_residuals(x, initial, blocks))
        .zip(weights)
        .map(|((b, d), w)| w * b.whiten(d).length_squared())
        .sum();
    if c.is_finite() {
        c
    } else {
        f64::INFINITY
    }
}

/// Levenberg-Marquardt on the normal equations (Marquardt's diagonal damping, which makes the
/// step independent of the parameters' units: focal lengths of 1e4 px beside distortions of
/// 1e-2). Parameters no residual depends on (held fixed) keep their value.
fn solve_weighted(x0: &[f64], initial: &Rig, blocks: &[Block], weights: &[f64]) -> Vec<f64> {
    let mut x = x0.to_vec();
    let mut lambda = 1e-6;
    let (mut jtj, mut jtr, mut c) = normal_equations(&x, initial, blocks, weights);
    for _ in 0..200 {
        let mut a = jtj.clone();
        for k in 0..x.len() {
            let d = jtj[(k, k)];
            a[(k, k)] = if d > 0.0 { d * (1.0 + lambda) } else { 1.0 };
        }
        let Some(ch) = a.cholesky() else {
            lambda *= 10.0;
            continue;
        };
        let step = ch.solve(&(-&jtr));
        let trial: Vec<f64> = x.iter().zip(step.iter()).map(|(a, b)| a + b).collect();
        let tc = cost(&trial, initial, blocks, weights);
        if tc < c {
            let done = c - tc <= 1e-15 * c
                || step.amax() <= 1e-15 * (1.0 + x.iter().fold(0.0, |m: f64, v| m.max(v.abs())));
            x = trial;
            (jtj, jtr, c) = normal_equations(&x, initial, blocks, weights);
            lambda = (lambda / 3.0).max(1e-12);
            if done {
                break;
            }
        } else {
            lambda *= 4.0;
            if lambda > 1e12 {
                break;
            }
        }
    }
    x
}

/// Adjusts the rig from `initial` and the camera's view poses `views` (the views the camera
/// saw are adjusted; the others stay `None`).
pub fn adjust(initial: &Rig, obs: &Observations, views: &[Option<DAffine3>]) -> Adjustment {
    let view_ids: Vec<usize> = (0..obs.views).filter(|v| views[*v].is_some()).collect();
    let (blocks, weighted) = blocks(initial, obs, &view_ids);
    let cam_t_big: Vec<DAffine3> = view_ids
        .iter()
        .map(|v| views[*v].expect("filtered"))
        .collect();
    let mut x = pack(initial, &cam_t_big);
    let mut weights = vec![1.0; blocks.len()];
    let (mut scale, mut e) = (1.0, Vec::new());
    for _ in 0..8 {
        x = solve_weighted(&x, initial, &blocks, &weights);
        e = whitened_norms(&x, initial, &blocks);
        scale = robust_scale(&e);
        let next: Vec<f64> = e.iter().map(|e| huber_weight(*e, scale)).collect();
        let change = next
            .iter()
            .zip(&weights)
            .map(|(a, b)| (a - b).abs())
            .fold(0.0, f64::max);
        weights = next;
        if change < 1e-3 {
            break;
        }
    }
    // `e` and `scale` are those of the final `x`: every pass ends with them.
    let outliers = blocks
        .iter()
        .zip(&e)
        .filter(|(_, e)| **e > HUBER_K * scale)
        .map(|(b, e)| Outlier {
            sensor: b.id,
            view: b.view,
            point: b.point,
            sigmas: e / scale,
        })
        .collect();
    let (sigma, chi2_dof) = parameter_sigmas(&x, initial, &blocks, &weights, &e);
    let raw = raw_residuals(&x, initial, &blocks);
    let rms_px = (raw.iter().map(|r| r.length_squared()).sum::<f64>()
        / (2 * raw.len()).max(1) as f64)
        .sqrt();
    let mut adjusted_views = vec![None; obs.views];
    for (k, &v) in view_ids.iter().enumerate() {
        adjusted_views[v] = Some(from_pose6(&x[VIEWS + 6 * k..VIEWS + 6 * k + 6]));
    }
    Adjustment {
        rig: unpack(&x, initial),
        views: adjusted_views,
        rms_px,
        sigma,
        weighted,
        outliers,
        chi2_dof,
    }
}

/// The whitened residual norm of every block.
fn whitened_norms(x: &[f64], initial: &Rig, blocks: &[Block]) -> Vec<f64> {
    blocks
        .iter()
        .zip(raw_residuals(x, initial, blocks))
        .map(|(b, d)| b.whiten(d).length())
        .collect()
}

/// The robust standard deviation (per axis) of 2-D residuals of norms `e`: their median over
/// the median of a unit 2-D Gaussian's norm, `sqrt(2 ln 2)`.
fn robust_scale(e: &[f64]) -> f64 {
    let mut s: Vec<f64> = e.iter().copied().filter(|v| v.is_finite()).collect();
    if s.is_empty() {
        return 1.0;
    }
    s.sort_by(f64::total_cmp);
    (s[s.len() / 2] / (2.0 * std::f64::consts::LN_2).sqrt()).max(1e-12)
}

/// The Huber weight of a residual of norm `e` at scale `scale`.
fn huber_weight(e: f64, scale: f64) -> f64 {
    let k = HUBER_K * scale;
    if e <= k {
        1.0
    } else if e.is_finite() {
        k / e
    } else {
        0.0
    }
}

/// 1-sigma of every parameter, and the weighted residual variance per degree of freedom.
fn parameter_sigmas(
    x: &[f64],
    initial: &Rig,
    blocks: &[Block],
    weights: &[f64],
    e: &[f64],
) -> (Vec<Option<f64>>, f64) {
    let (jtj, _, _) = normal_equations(x, initial, blocks, weights);
    let free: Vec<usize> = (0..x.len()).filter(|c| jtj[(*c, *c)] > 0.0).collect();
    let dof = (2 * blocks.len()).saturating_sub(free.len()).max(1) as f64;
    let chi2: f64 = e.iter().zip(weights).map(|(e, w)| w * e * e).sum();
    let chi2_dof = chi2 / dof;
    let jf = jtj.select_rows(&free).select_columns(&free);
    // Equilibrated before the inverse: the parameters span 1e-3 to 1e4 in their units.
    let d: Vec<f64> = (0..free.len()).map(|k| 1.0 / jf[(k, k)].sqrt()).collect();
    let scaled = DMatrix::from_fn(free.len(), free.len(), |r, c| jf[(r, c)] * d[r] * d[c]);
    let mut sigma = vec![None; x.len()];
    if let Some(ch) = scaled.cholesky() {
        let cov = ch.inverse();
        for (a, &c) in free.iter().enumerate() {
            let v = chi2_dof * cov[(a, a)] * d[a] * d[a];
            sigma[c] = (v.is_finite() && v >= 0.0).then(|| v.sqrt());
        }
    }
    (sigma, chi2_dof)
}

#[cfg(test)]
#[path = "bundle_tests.rs"]
mod tests;
