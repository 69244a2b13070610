//! Planar calibration after Zhang (2000): homographies by normalised DLT, intrinsics in closed
//! form from three or more homographies, and the pattern pose in each view.

use glam::{DAffine3, DMat3, DVec2, DVec3};
use nalgebra::{DMatrix, Matrix3, SVD};

use super::camera::Intrinsics;

fn to_na(m: DMat3) -> Matrix3<f64> {
    Matrix3::from_column_slice(&m.to_cols_array())
}

fn from_na(m: &Matrix3<f64>) -> DMat3 {
    DMat3::from_cols_slice(m.as_slice())
}

/// The right singular vector of smallest singular value of `a`. A wide matrix is padded with
/// zero rows first: the thin SVD would otherwise drop the null space.
fn null_vector(a: &DMatrix<f64>) -> Option<Vec<f64>> {
    let a = if a.nrows() < a.ncols() {
        let mut p = DMatrix::zeros(a.ncols(), a.ncols());
        p.view_mut((0, 0), (a.nrows(), a.ncols())).copy_from(a);
        p
    } else {
        a.clone()
    };
    let svd = SVD::new(a, false, true);
    let vt = svd.v_t?;
    let (k, _) = svd
        .singular_values
        .iter()
        .enumerate()
        .min_by(|a, b| a.1.total_cmp(b.1))?;
    Some(vt.row(k).iter().copied().collect())
}

fn normaliser(pts: &[DVec2]) -> DMat3 {
    let c = pts.iter().copied().sum::<DVec2>() / pts.len() as f64;
    let d = pts.iter().map(|p| (*p - c).length()).sum::<f64>() / pts.len() as f64;
    let s = if d > 0.0 {
        std::f64::consts::SQRT_2 / d
    } else {
        1.0
    };
    DMat3::from_cols(
        DVec3::new(s, 0.0, 0.0),
        DVec3::new(0.0, s, 0.0),
        DVec3::new(-s * c.x, -s * c.y, 1.0),
    )
}

/// The homography H with `pixel ~ H [X, Y, 1]` from >= 4 correspondences (normalised DLT).
pub fn homography(pattern: &[DVec2], pixels: &[DVec2]) -> Option<DMat3> {
    if pattern.len() < 4 || pattern.len() != pixels.len() {
        return None;
    }
    let (tp, ti) = (normaliser(pattern), normaliser(pixels));
    let mut a = DMatrix::zeros(2 * pattern.len(), 9);
    for (k, (p, q)) in pattern.iter().zip(pixels).enumerate() {
        let p = tp * DVec3::new(p.x, p.y, 1.0);
        let q = ti * DVec3::new(q.x, q.y, 1.0);
        let (x, y, u, v) = (p.x, p.y, q.x, q.y);
        let r0 = [-x, -y, -1.0, 0.0, 0.0, 0.0, u * x, u * y, u];
        let r1 = [0.0, 0.0, 0.0, -x, -y, -1.0, v * x, v * y, v];
        for c in 0..9 {
            a[(2 * k, c)] = r0[c];
            a[(2 * k + 1, c)] = r1[c];
        }
    }
    let h = null_vector(&a)?;
    // h is row-major.
    let hn = DMat3::from_cols(
        DVec3::new(h[0], h[3], h[6]),
        DVec3::new(h[1], h[4], h[7]),
        DVec3::new(h[2], h[5], h[8]),
    );
    let h = ti.inverse() * hn * tp;
    Some(h / h.z_axis.z)
}

fn v_ij(h: &DMat3, i: usize, j: usize) -> [f64; 6] {
    let (hi, hj) = (h.col(i), h.col(j));
    [
        hi.x * hj.x,
        hi.x * hj.y + hi.y * hj.x,
        hi.y * hj.y,
        hi.z * hj.x + hi.x * hj.z,
        hi.z * hj.y + hi.y * hj.z,
        hi.z * hj.z,
    ]
}

/// Intrinsics from >= 3 homographies (Zhang's closed form, zero skew imposed).
pub fn intrinsics_from_homographies(hs: &[DMat3]) -> Option<Intrinsics> {
    if hs.len() < 3 {
        return None;
    }
    let mut a = DMatrix::zeros(2 * hs.len() + 1, 6);
    for (k, h) in hs.iter().enumerate() {
        let v12 = v_ij(h, 0, 1);
        let (v11, v22) = (v_ij(h, 0, 0), v_ij(h, 1, 1));
        for c in 0..6 {
            a[(2 * k, c)] = v12[c];
            a[(2 * k + 1, c)] = v11[c] - v22[c];
        }
    }
    // Zero skew: B12 = 0, weighted like the other rows.
    let w = (0..a.nrows() - 1)
        .map(|r| a.row(r).norm())
        .fold(0.0, f64::max);
    a[(2 * hs.len(), 1)] = w;
    let mut b = null_vector(&a)?;
    if b[0] < 0.0 {
        b.iter_mut().for_each(|v| *v = -*v);
    }
    let [b11, b12, b22, b13, b23, b33] = [b[0], b[1], b[2], b[3], b[4], b[5]];
    let den = b11 * b22 - b12 * b12;
    let v0 = (b12 * b13 - b11 * b23) / den;
    let lambda = b33 - (b13 * b13 + v0 * (b12 * b13 - b11 * b23)) / b11;
    let alpha = (lambda / b11).sqrt();
    let beta = (lambda * b11 / den).sqrt();
    let gamma = -b12 * alpha * alpha * beta / lambda;
    let u0 = gamma * v0 / beta - b13 * alpha * alpha / lambda;
    let k = Intrinsics {
        fx: alpha,
        fy: beta,
        cx: u0,
        cy: v0,
    };
    [k.fx, k.fy, k.cx, k.cy]
        .iter()
        .all(|v| v.is_finite() && *v > 0.0)
        .then_some(k)
}

/// The pattern pose `sensor_T_pattern` of a view from its homography and the intrinsics.
pub fn pose_from_homography(h: &DMat3, k: &Intrinsics) -> DAffine3 {
    let kinv = DMat3::from_cols(
        DVec3::new(1.0 / k.fx, 0.0, 0.0),
        DVec3::new(0.0, 1.0 / k.fy, 0.0),
        DVec3::new(-k.cx / k.fx, -k.cy / k.fy, 1.0),
    );
    let (h1, h2, h3) = (kinv * h.x_axis, kinv * h.y_axis, kinv * h.z_axis);
    let mut s = 1.0 / h1.length();
    if (h3 * s).z < 0.0 {
        s = -s; // the pattern is in front of the sensor
    }
    let (r1, r2) = (h1 * s, h2 * s);
    let r = DMat3::from_cols(r1, r2, r1.cross(r2));
    // Nearest rotation (SVD).
    let svd = SVD::new(to_na(r), true, true);
    let (u, vt) = (svd.u.unwrap(), svd.v_t.unwrap());
    let mut rot = u * vt;
    if rot.determinant() < 0.0 {
        let mut u2 = u;
        u2.column_mut(2).neg_mut();
        rot = u2 * vt;
    }
    DAffine3::from_mat3_translation(from_na(&rot), h3 * s)
}

/// Fallback when the full closed form is ill-conditioned (long focal lengths, as in
/// microscopes, make the views nearly affine): the principal point at `(cx, cy)`, square
/// pixels, and the focal length from the same two constraints per view, which are then linear
/// in 1/f^2 (least squares over views).
pub fn focal_from_homographies(hs: &[DMat3], cx: f64, cy: f64) -> Option<Intrinsics> {
    let shift = DMat3::from_cols(DVec3::X, DVec3::Y, DVec3::new(-cx, -cy, 1.0));
    let (mut saa, mut sab) = (0.0, 0.0);
    for h in hs {
        let h = shift * *h;
        let (a, b) = (h.x_axis, h.y_axis);
        // h1^T B h2 = 0 and h1^T B h1 - h2^T B h2 = 0 with B = diag(w, w, 1), w = 1/f^2.
        let rows = [
            (a.x * b.x + a.y * b.y, a.z * b.z),
            (
                a.x * a.x + a.y * a.y - b.x * b.x - b.y * b.y,
                a.z * a.z - b.z * b.z,
            ),
        ];
        for (ca, cb) in rows {
            saa += ca * ca;
            sab += ca * cb;
        }
    }
    let w = -sab / saa;
    (w > 0.0 && w.is_finite()).then(|| {
        let f = 1.0 / w.sqrt();
        Intrinsics {
            fx: f,
            fy: f,
            cx,
            cy,
        }
    })
}
