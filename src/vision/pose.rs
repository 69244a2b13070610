//! Rigid poses as 6 parameters (Rodrigues rotation vector, translation) for the solvers, and
//! rotation averaging for the initial rig estimate (eq. 6-7 combined over all views).

use glam::{DAffine3, DQuat, DVec3};

/// `[rx, ry, rz, tx, ty, tz]`: rotation vector (axis times angle, rad) and translation (m).
pub type Pose6 = [f64; 6];

/// The transform of a 6-vector.
pub fn from_pose6(p: &[f64]) -> DAffine3 {
    let r = DVec3::new(p[0], p[1], p[2]);
    let angle = r.length();
    let q = if angle > 0.0 {
        DQuat::from_axis_angle(r / angle, angle)
    } else {
        DQuat::IDENTITY
    };
    DAffine3::from_rotation_translation(q, DVec3::new(p[3], p[4], p[5]))
}

/// The 6-vector of a rigid transform.
pub fn to_pose6(t: &DAffine3) -> Pose6 {
    let q = DQuat::from_mat3(&t.matrix3).normalize();
    let (axis, angle) = q.to_axis_angle();
    let r = axis * angle;
    [
        r.x,
        r.y,
        r.z,
        t.translation.x,
        t.translation.y,
        t.translation.z,
    ]
}

/// The rotation nearest (in the chordal sense) to the mean of rotations: the unit
/// eigenvector of largest eigenvalue of sum q q^T (Markley et al. 2007), by power iteration.
pub fn average_rotation(qs: &[DQuat]) -> DQuat {
    let mut m = [[0.0f64; 4]; 4];
    for q in qs {
        let v = [q.x, q.y, q.z, q.w];
        for i in 0..4 {
            for j in 0..4 {
                m[i][j] += v[i] * v[j];
            }
        }
    }
    let mut v = qs
        .first()
        .map(|q| [q.x, q.y, q.z, q.w])
        .unwrap_or([0.0, 0.0, 0.0, 1.0]);
    for _ in 0..200 {
        let mut w = [0.0; 4];
        for i in 0..4 {
            for j in 0..4 {
                w[i] += m[i][j] * v[j];
            }
        }
        let n = w.iter().map(|x| x * x).sum::<f64>().sqrt();
        if n == 0.0 {
            break;
        }
        v = w.map(|x| x / n);
    }
    DQuat::from_xyzw(v[0], v[1], v[2], v[3]).normalize()
}

/// The average of rigid transforms: averaged rotation, mean translation.
pub fn average_pose(ts: &[DAffine3]) -> DAffine3 {
    let qs: Vec<DQuat> = ts
        .iter()
        .map(|t| DQuat::from_mat3(&t.matrix3).normalize())
        .collect();
    let mean_t = ts.iter().map(|t| t.translation).sum::<DVec3>() / ts.len().max(1) as f64;
    DAffine3::from_rotation_translation(average_rotation(&qs), mean_t)
}
