//! The laser check of section 5.1.2 (Fig. 10-11, eq. 23-25, Table 2), simulated on a synthetic
//! rig: a laser line on the end-effector, with a pose known in the camera frame, targets 9
//! points of the small grid whose positions come from the calibrated chain (microscope ->
//! camera through `cam_T_mic`), moved from the first target to each other by a pure
//! translation (eq. 23) or a pure rotation about the laser's origin (eq. 24-25). The error is
//! where the real beam then meets the grid's plane, against the real target, in micrometres
//! and in microscope-1 pixels.

use glam::{DAffine3, DQuat, DVec3};

use super::rig::{Rig, SensorId};

/// One target of the check.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct LaserTarget {
    /// Index of the grid point.
    pub point: usize,
    /// Error after a pure translation, m.
    pub translation_error_m: f64,
    /// The same in microscope-1 pixels.
    pub translation_error_px: f64,
    /// Error after a pure rotation, m.
    pub rotation_error_m: f64,
    /// The same in microscope-1 pixels.
    pub rotation_error_px: f64,
}

/// Where the beam (origin `o`, unit direction `d`) meets the plane through `p` with normal `n`.
fn hit(o: DVec3, d: DVec3, p: DVec3, n: DVec3) -> DVec3 {
    o + d * ((p - o).dot(n) / d.dot(n))
}

/// The 9 targets: the small grid's corners, edge midpoints and centre (3 x 3).
pub fn nine_targets(rig: &Rig) -> Vec<usize> {
    let (c, r) = (rig.small.cols, rig.small.rows);
    let mut out = Vec::new();
    for j in [0, (r - 1) / 2, r - 1] {
        for i in [0, (c - 1) / 2, c - 1] {
            out.push(j * c + i);
        }
    }
    out
}

/// Runs the check for one view: `truth` and the true `cam_T_M` give the real targets;
/// `estimated` and its `cam_T_M` the positions the controller aims at. The laser is fixed in
/// the big grid's frame (as in the paper, that link is known), 0.3 m from the first target,
/// tilted 10 degrees and aimed at it exactly; the controller knows its pose only through the
/// camera's estimate of the big grid, and the motion it computes moves the real laser.
pub fn laser_check(
    truth: &Rig,
    cam_t_big: &DAffine3,
    estimated: &Rig,
    cam_t_big_est: &DAffine3,
) -> Vec<LaserTarget> {
    let targets = nine_targets(truth);
    let real = |k: usize| (*cam_t_big * truth.big_t_small).transform_point3(truth.small.point(k));
    let aim = |k: usize| {
        (*cam_t_big_est * estimated.big_t_small).transform_point3(estimated.small.point(k))
    };
    let plane_n = (*cam_t_big * truth.big_t_small).transform_vector3(DVec3::Z);
    // The laser in the big grid's frame M.
    let p0_m = truth
        .big_t_small
        .transform_point3(truth.small.point(targets[0]));
    let d_m = (DQuat::from_rotation_x(10f64.to_radians()) * -DVec3::Z).normalize();
    let o_m = p0_m - d_m * 0.3;
    let (origin, d0) = (
        cam_t_big.transform_point3(o_m),
        cam_t_big.transform_vector3(d_m),
    );
    let (origin_est, d0_est) = (
        cam_t_big_est.transform_point3(o_m),
        cam_t_big_est.transform_vector3(d_m).normalize(),
    );
    let mic = truth.sensor(SensorId::Mic1);
    let mic_t_cam = truth.cam_t_mic1.inverse();
    let px_err = |a: DVec3, b: DVec3| match (
        mic.project_from(&mic_t_cam, a),
        mic.project_from(&mic_t_cam, b),
    ) {
        (Some(x), Some(y)) => (x - y).length(),
        _ => f64::NAN,
    };
    let a0 = aim(targets[0]);
    targets
        .iter()
        .skip(1)
        .map(|&k| {
            let (pk, ak) = (real(k), aim(k));
            // Eq. 23: translate so that the beam through a0 passes through ak.
            let step = ak - a0;
            let t = step - d0_est * step.dot(d0_est);
            let h_t = hit(origin + t, d0, pk, plane_n);
            // Eq. 24-25: rotate the beam about its origin from a0 to ak.
            let (u0, uk) = ((a0 - origin_est).normalize(), (ak - origin_est).normalize());
            let axis = u0.cross(uk);
            let rot = if axis.length() > 0.0 {
                DQuat::from_axis_angle(axis.normalize(), u0.dot(uk).clamp(-1.0, 1.0).acos())
            } else {
                DQuat::IDENTITY
            };
            let h_r = hit(origin, rot * d0, pk, plane_n);
            LaserTarget {
                point: k,
                translation_error_m: (h_t - pk).length(),
                translation_error_px: px_err(h_t, pk),
                rotation_error_m: (h_r - pk).length(),
                rotation_error_px: px_err(h_r, pk),
            }
        })
        .collect()
}
