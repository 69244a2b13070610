//! Sub-pixel refinement of a chessboard X-junction by fitting a model of the blurred junction
//! to the image patch around it (least squares), in the spirit of the saddle- and cone-fitting
//! refiners of the calibration literature. Why a model and not the gradient-orthogonality
//! condition of OpenCV's `cornerSubPix`: the gradient condition weights every pixel by its
//! squared gradient, so noise on the steep edges biases it, and it knows nothing of the
//! junction's shape; the model uses every pixel with its proper weight (the noise is the same
//! in every pixel) and reaches the noise's limit (docs/vision.md, "Corner accuracy").
//!
//! The model, in a patch around the corner `c`:
//!
//! `I(p) = m + g . (p - c0) + a E(u1) E(u2)`, `u_i = n_i . (p - c) + k_i (t_i . (p - c))^2 / 2`,
//! `E(u) = erf(u / (sqrt 2 s))`,
//!
//! two edges through `c` with unit normals `n_i = (cos t_i, sin t_i)` and tangents `t_i`, each
//! with a curvature `k_i` (lens distortion bends a board's lines; a straight-line model would
//! be pulled towards the bend by about `k R^2 / 6` over a patch of radius `R`), the mean grey
//! level `m` with a gradient `g` over the patch (uneven illumination: a ramp is odd under the
//! point reflection about the corner, so left out of the model it would move the corner), the
//! half contrast `a` (its sign says which quadrants are dark) and the blur `s`
//! (the optics' Gaussian and the pixel's area, `s^2 ~ sigma^2 + 1/12`; averaging the model over
//! each pixel by 3 x 3 Gauss-Legendre points moved noise-free corners by 1e-5 px, at nine times
//! the cost). The product of two
//! blurred edges is exact for perpendicular edges and, for oblique ones, differs from the
//! blurred junction by a residual that is symmetric under the point reflection about `c`, as
//! the junction is, so it does not move the fitted corner.

use glam::DVec2;
use nalgebra::{SMatrix, SVector};

/// Parameters of the junction model: c.x, c.y, t1, t2, k1, k2, m, a, s, gx, gy.
const P: usize = 11;

/// A refined corner.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct CornerFit {
    /// The corner, px (pixel centres on integer coordinates).
    pub position: DVec2,
    /// Covariance of the position, px^2: (xx, xy, yy); the fit's residual variance times the
    /// inverse of its normal matrix.
    pub covariance: [f64; 3],
    /// RMS residual of the fit, grey levels (the image noise where the model holds).
    pub residual: f64,
    /// Fitted blur `s`, px.
    pub blur_px: f64,
    /// Fitted contrast `2|a|`, grey levels.
    pub contrast: f64,
    /// Pixels in the patch.
    pub pixels: usize,
}

/// A grey image as f64 samples, edges clamped.
#[derive(Debug, Clone)]
pub struct GreyField {
    /// Width, px.
    pub w: usize,
    /// Height, px.
    pub h: usize,
    /// Row-major samples.
    pub v: Vec<f64>,
}

impl GreyField {
    /// The sample at (x, y), the nearest edge pixel outside the image.
    pub fn at(&self, x: i64, y: i64) -> f64 {
        let x = x.clamp(0, self.w as i64 - 1) as usize;
        let y = y.clamp(0, self.h as i64 - 1) as usize;
        self.v[y * self.w + x]
    }

    /// Bilinear sample.
    pub fn sample(&self, p: DVec2) -> f64 {
        let (x0, y0) = (p.x.floor(), p.y.floor());
        let (fx, fy) = (p.x - x0, p.y - y0);
        let (x0, y0) = (x0 as i64, y0 as i64);
        let a = self.at(x0, y0) * (1.0 - fx) + self.at(x0 + 1, y0) * fx;
        let b = self.at(x0, y0 + 1) * (1.0 - fx) + self.at(x0 + 1, y0 + 1) * fx;
        a * (1.0 - fy) + b * fy
    }
}

/// The model's value and its derivatives with respect to the parameters at offset `d` from
/// the corner's current estimate `c0` (the parameters' corner is `c0 + (x[0], x[1])`).
fn model(x: &SVector<f64, P>, d: DVec2) -> (f64, SVector<f64, P>) {
    let q = d - DVec2::new(x[0], x[1]);
    let s = x[8];
    let mut e = [0.0; 2];
    let mut g = [0.0; 2]; // dE/du
    let mut du_dc = [DVec2::ZERO; 2];
    let mut du_dt = [0.0; 2];
    let mut du_dk = [0.0; 2];
    let mut u = [0.0; 2];
    for i in 0..2 {
        let (sin, cos) = x[2 + i].sin_cos();
        let n = DVec2::new(cos, sin);
        let t = DVec2::new(-sin, cos);
        let (a, b) = (n.dot(q), t.dot(q));
        let k = x[4 + i];
        u[i] = a + 0.5 * k * b * b;
        // du/dc = -n - k b t; du/dtheta = t.q + k b (-n.q) = b - k a b.
        du_dc[i] = -n - k * b * t;
        du_dt[i] = b - k * a * b;
        du_dk[i] = 0.5 * b * b;
        let z = u[i] / (std::f64::consts::SQRT_2 * s);
        e[i] = libm::erf(z);
        g[i] = std::f64::consts::FRAC_2_SQRT_PI * (-z * z).exp() / (std::f64::consts::SQRT_2 * s);
    }
    let (m, a) = (x[6], x[7]);
    let value = m + x[9] * d.x + x[10] * d.y + a * e[0] * e[1];
    let mut j = SVector::<f64, P>::zeros();
    let dc = a * (g[0] * e[1] * du_dc[0] + e[0] * g[1] * du_dc[1]);
    j[0] = dc.x;
    j[1] = dc.y;
    j[2] = a * g[0] * e[1] * du_dt[0];
    j[3] = a * e[0] * g[1] * du_dt[1];
    j[4] = a * g[0] * e[1] * du_dk[0];
    j[5] = a * e[0] * g[1] * du_dk[1];
    j[6] = 1.0;
    j[7] = e[0] * e[1];
    // dE/ds = g (-u / s).
    j[8] = a * (g[0] * (-u[0] / s) * e[1] + e[0] * g[1] * (-u[1] / s));
    j[9] = d.x;
    j[10] = d.y;
    (value, j)
}

/// Residuals and normal equations of the fit over `patch` (offset from `c0`, grey level).
fn normal_equations(
    x: &SVector<f64, P>,
    patch: &[(DVec2, f64)],
) -> (f64, SMatrix<f64, P, P>, SVector<f64, P>) {
    let mut jtj = SMatrix::<f64, P, P>::zeros();
    let mut jtr = SVector::<f64, P>::zeros();
    let mut rss = 0.0;
    for &(d, v) in patch {
        let (f, j) = model(x, d);
        let r = f - v;
        rss += r * r;
        jtj += j * j.transpose();
        jtr += j * r;
    }
    (rss, jtj, jtr)
}

fn rss(x: &SVector<f64, P>, patch: &[(DVec2, f64)]) -> f64 {
    patch
        .iter()
        .map(|&(d, v)| {
            let r = model(x, d).0 - v;
            r * r
        })
        .sum()
}

/// Fits the junction model to the pixels of `img` within `radius` px of `start`, starting
/// from edges along the unit directions `dirs` (the board's row and column directions there).
/// `None` where the fit fails or lands more than half the radius from `start` (no junction
/// there: the caller keeps its own estimate and says so).
pub fn fit_corner(
    img: &GreyField,
    start: DVec2,
    dirs: [DVec2; 2],
    radius: f64,
) -> Option<CornerFit> {
    let c0 = DVec2::new(start.x.round(), start.y.round());
    let r = radius.ceil() as i64;
    let mut patch = Vec::with_capacity(((2 * r + 1) * (2 * r + 1)) as usize);
    for dy in -r..=r {
        for dx in -r..=r {
            let d = DVec2::new(dx as f64, dy as f64);
            let (px, py) = (c0.x as i64 + dx, c0.y as i64 + dy);
            if d.length_squared() <= radius * radius
                && (0..img.w as i64).contains(&px)
                && (0..img.h as i64).contains(&py)
            {
                patch.push((d, img.at(px, py)));
            }
        }
    }
    if patch.len() < 4 * P {
        return None;
    }
    // Start: the edges along the board's directions (their normals perpendicular), no
    // curvature, a blur of 1 px, and m, a from a linear fit of that geometry.
    let mut x = SVector::<f64, P>::zeros();
    x[0] = start.x - c0.x;
    x[1] = start.y - c0.y;
    for i in 0..2 {
        let n = dirs[i].perp();
        x[2 + i] = n.y.atan2(n.x);
    }
    x[8] = 1.0;
    x[7] = 1.0;
    let (mut s1, mut se, mut see, mut sv, mut sev) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for &(d, v) in &patch {
        let e = model(&x, d).1[7];
        s1 += 1.0;
        se += e;
        see += e * e;
        sv += v;
        sev += e * v;
    }
    let det = s1 * see - se * se;
    if det.abs() < 1e-9 {
        return None;
    }
    x[7] = (s1 * sev - se * sv) / det;
    x[6] = (sv - x[7] * se) / s1;
    levenberg_marquardt(&mut x, &patch)?;
    let (cost, jtj, _) = normal_equations(&x, &patch);
    let dof = (patch.len() - P) as f64;
    let var = cost / dof;
    let inv = jtj.try_inverse()?;
    let position = c0 + DVec2::new(x[0], x[1]);
    if !(position - start).length().is_finite() || (position - start).length() > 0.5 * radius {
        return None;
    }
    Some(CornerFit {
        position,
        covariance: [var * inv[(0, 0)], var * inv[(0, 1)], var * inv[(1, 1)]],
        residual: var.sqrt(),
        blur_px: x[8].abs(),
        contrast: 2.0 * x[7].abs(),
        pixels: patch.len(),
    })
}

/// Levenberg-Marquardt on the patch; `None` if it does not converge to a finite fit.
fn levenberg_marquardt(x: &mut SVector<f64, P>, patch: &[(DVec2, f64)]) -> Option<()> {
    let mut lambda = 1e-3;
    let (mut cost, mut jtj, mut jtr) = normal_equations(x, patch);
    for _ in 0..100 {
        let mut a = jtj;
        for k in 0..P {
            a[(k, k)] += lambda * jtj[(k, k)].max(1e-12);
        }
        let step = a.cholesky()?.solve(&(-jtr));
        let trial = *x + step;
        let trial_cost = rss(&trial, patch);
        if trial_cost.is_finite() && trial_cost <= cost {
            *x = trial;
            let converged = step[0].hypot(step[1]) < 1e-7 && (cost - trial_cost) <= 1e-12 * cost;
            (cost, jtj, jtr) = normal_equations(x, patch);
            lambda = (lambda * 0.3).max(1e-9);
            if converged {
                return x.iter().all(|v| v.is_finite()).then_some(());
            }
        } else {
            lambda *= 10.0;
            if lambda > 1e9 {
                break;
            }
        }
    }
    x.iter().all(|v| v.is_finite()).then_some(())
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Random model parameters: the corner within half a pixel, edges 1-2 rad apart, a blur of
    /// 0.6-1.6 px, a contrast of 100-200 grey levels either way, a small ramp.
    fn random_model(rng: &mut crate::rng::SplitMix64) -> SVector<f64, P> {
        let mut x = SVector::<f64, P>::zeros();
        x[0] = rng.unit() - 0.5;
        x[1] = rng.unit() - 0.5;
        x[2] = 6.0 * rng.unit();
        x[3] = x[2] + 1.0 + rng.unit();
        x[4] = 0.02 * (rng.unit() - 0.5);
        x[5] = 0.02 * (rng.unit() - 0.5);
        x[6] = 128.0;
        x[7] = 50.0 + 50.0 * rng.unit();
        if rng.unit() < 0.5 {
            x[7] = -x[7];
        }
        x[8] = 0.6 + rng.unit();
        x[9] = 0.5 * (rng.unit() - 0.5);
        x[10] = 0.5 * (rng.unit() - 0.5);
        x
    }

    /// The analytic derivatives of the model against central differences at random points.
    #[test]
    fn model_derivatives_match_central_differences() {
        let mut rng = crate::rng::SplitMix64::new(7);
        for _ in 0..200 {
            let x = random_model(&mut rng);
            let d = DVec2::new(6.0 * rng.unit() - 3.0, 6.0 * rng.unit() - 3.0);
            let (_, j) = model(&x, d);
            for k in 0..P {
                let h = 1e-6;
                let (mut xp, mut xm) = (x, x);
                xp[k] += h;
                xm[k] -= h;
                let fd = (model(&xp, d).0 - model(&xm, d).0) / (2.0 * h);
                // Central differences of a function of size ~100 with h = 1e-6: truncation
                // ~h^2 f''' and rounding ~1e-16 * 100 / h ~ 1e-8.
                assert!(
                    (fd - j[k]).abs() < 1e-6 * (1.0 + j[k].abs()),
                    "{k}: {fd} vs {}",
                    j[k]
                );
            }
        }
    }

    /// A patch drawn from the model itself (no curvature) is fitted back to its corner from a
    /// start 0.5 px off and edge directions 0.1 rad off (noise-free: to 1e-6 px, the solver's
    /// tolerance).
    #[test]
    fn a_model_patch_is_fitted_back_exactly() {
        let mut rng = crate::rng::SplitMix64::new(3);
        for _ in 0..50 {
            let mut x = random_model(&mut rng);
            (x[4], x[5]) = (0.0, 0.0);
            let (w, h) = (21usize, 21usize);
            let c = DVec2::new(10.0, 10.0);
            let v = (0..w * h)
                .map(|i| model(&x, DVec2::new((i % w) as f64, (i / w) as f64) - c).0)
                .collect();
            let img = GreyField { w, h, v };
            let dirs = [
                DVec2::new(-x[2].sin(), x[2].cos()) + 0.1 * DVec2::X,
                DVec2::new(-x[3].sin(), x[3].cos()),
            ];
            let truth = c + DVec2::new(x[0], x[1]);
            let f = fit_corner(
                &img,
                truth + DVec2::new(0.4, -0.3),
                [dirs[0].normalize(), dirs[1]],
                6.0,
            )
            .expect("fit");
            assert!(
                (f.position - truth).length() < 1e-6,
                "{:?} vs {truth:?}, res {}",
                f.position,
                f.residual
            );
        }
    }
}
