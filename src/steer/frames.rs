//! The chain of frames of the paper's Fig. 7 and eq. 12-16: where the actuator, the camera,
//! the microscopes, the markers and the micro-workspace are, and how the controller turns a
//! goal point of the micro-workspace into a translation of the robot's end effector.
//!
//! Notation: `a_T_b` maps coordinates in frame `b` to frame `a` (a rigid transform, rotation
//! then translation). Frames: `rob` the robot's base (the world), `eff` the end effector,
//! `act` the actuator (the frame of the scene's magnets), `target` the pattern on the
//! effector, `cam` the camera, `mic` the microscopes, `M` the workspace's markers, `m` the
//! micro-workspace (origin and axes of the scene's `[workspace]`: u, v, normal).
//!
//! Two copies of the chain exist in a steering run (docs/steering.md): the **true** one moves
//! the physics; the **estimated** one is what the controller believes (calibration results).
//! By default they are equal, and with no `[frames]` section every frame is the actuator's
//! starting frame, so that the base frame is the frame of the scene's magnets.

use glam::{DAffine3, DMat3, DVec3};

/// Largest deviation of `R^T R` from the identity (any entry) accepted for a rotation.
pub const ORTHONORMAL_TOLERANCE: f64 = 1e-6;

/// Whether `m` is a proper rotation (orthonormal, determinant +1) within
/// [`ORTHONORMAL_TOLERANCE`]; returns the largest deviation found otherwise.
pub fn check_rotation(m: &DMat3) -> Result<(), f64> {
    let g = m.transpose() * *m;
    let mut worst: f64 = 0.0;
    for i in 0..3 {
        for j in 0..3 {
            let e = if i == j { 1.0 } else { 0.0 };
            worst = worst.max((g.col(j)[i] - e).abs());
        }
    }
    let det = m.determinant();
    worst = worst.max((det - 1.0).abs());
    if worst <= ORTHONORMAL_TOLERANCE {
        Ok(())
    } else {
        Err(worst)
    }
}

/// The rigid inverse of a rigid transform (exact transpose, no general inversion).
pub fn rigid_inverse(t: &DAffine3) -> DAffine3 {
    let r = t.matrix3.transpose();
    DAffine3 {
        matrix3: r,
        translation: -(r * t.translation),
    }
}

/// The fixed frames of one copy of the chain (the effector's pose over time and the
/// workspace's motion are not part of it: they are the run's state).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct FrameChain {
    /// The end effector's pose in the base at the start of the run (`rob_T_eff`, t = 0).
    pub rob_t_eff: DAffine3,
    /// The actuator on the effector (`eff_T_act`).
    pub eff_t_act: DAffine3,
    /// The target pattern on the effector (`eff_T_target`, the robot-camera calibration).
    pub eff_t_target: DAffine3,
    /// The camera in the base (`rob_T_cam`): where the camera is, which the vision system
    /// never needs but the simulation of what it sees does.
    pub rob_t_cam: DAffine3,
    /// The microscopes' frame in the camera (`cam_T_mic`, the hybrid calibration, section 3).
    pub cam_t_mic: DAffine3,
    /// The micro-workspace in the markers' frame (`M_T_m`).
    pub marker_t_m: DAffine3,
}

impl FrameChain {
    /// Every frame the actuator's starting frame: the chain of a scene without `[frames]`
    /// (base = effector = actuator = target = camera = microscopes = markers = micro-workspace's
    /// parent; the micro-workspace itself sits where the scene's `[workspace]` puts it).
    pub fn identity() -> Self {
        Self {
            rob_t_eff: DAffine3::IDENTITY,
            eff_t_act: DAffine3::IDENTITY,
            eff_t_target: DAffine3::IDENTITY,
            rob_t_cam: DAffine3::IDENTITY,
            cam_t_mic: DAffine3::IDENTITY,
            marker_t_m: DAffine3::IDENTITY,
        }
    }

    /// The actuator's pose in the base with the effector at `rob_t_eff`.
    pub fn rob_t_act(&self, rob_t_eff: &DAffine3) -> DAffine3 {
        *rob_t_eff * self.eff_t_act
    }

    /// What the camera measures of the effector's target (`cam_T_target`) with the effector
    /// at `rob_t_eff`: `rob_T_cam^-1 rob_T_eff eff_T_target`.
    pub fn cam_t_target(&self, rob_t_eff: &DAffine3) -> DAffine3 {
        rigid_inverse(&self.rob_t_cam) * *rob_t_eff * self.eff_t_target
    }

    /// What the camera measures of the markers (`cam_T_M`) with the micro-workspace at
    /// `rob_t_m`: `rob_T_cam^-1 rob_T_m M_T_m^-1`.
    pub fn cam_t_markers(&self, rob_t_m: &DAffine3) -> DAffine3 {
        rigid_inverse(&self.rob_t_cam) * *rob_t_m * rigid_inverse(&self.marker_t_m)
    }

    /// Eq. 16: the micro-workspace in the microscopes' frame from the markers seen by the
    /// camera, `mic_T_m = mic_T_cam cam_T_M M_T_m`.
    pub fn mic_t_m(&self, cam_t_markers: &DAffine3) -> DAffine3 {
        rigid_inverse(&self.cam_t_mic) * *cam_t_markers * self.marker_t_m
    }

    /// Eq. 13: `eff_T_m = eff_T_target target_T_cam cam_T_mic mic_T_m`, from the camera's
    /// measurements of the target and of the markers (eq. 16 for `mic_T_m`).
    pub fn eff_t_m(&self, cam_t_target: &DAffine3, cam_t_markers: &DAffine3) -> DAffine3 {
        self.eff_t_target
            * rigid_inverse(cam_t_target)
            * self.cam_t_mic
            * self.mic_t_m(cam_t_markers)
    }

    /// Eq. 14: the convergence point in the effector's frame from its position measured by
    /// the microscopes, `eff_x_cp = eff_T_target target_T_cam cam_T_mic mic_x_cp`.
    pub fn eff_x_cp(&self, cam_t_target: &DAffine3, mic_x_cp: DVec3) -> DVec3 {
        (self.eff_t_target * rigid_inverse(cam_t_target) * self.cam_t_mic)
            .transform_point3(mic_x_cp)
    }

    /// A point of the base frame as the microscopes see it (`mic_T_cam cam_T_rob`).
    pub fn rob_to_mic(&self, p: DVec3) -> DVec3 {
        rigid_inverse(&(self.rob_t_cam * self.cam_t_mic)).transform_point3(p)
    }

    /// A point of the microscopes' frame in the base.
    pub fn mic_to_rob(&self, p: DVec3) -> DVec3 {
        (self.rob_t_cam * self.cam_t_mic).transform_point3(p)
    }
}

/// Eq. 12 and 15: the translation of the effector, in the base frame, that puts the
/// convergence point (`eff_x_cp`, effector frame) on the goal `m_x_d` (micro-workspace
/// frame), with the effector now at `rob_t_eff` and `eff_t_m` from eq. 13. The paper's
/// strategy (Fig. 8) only translates the effector, so the effector's axes keep their
/// orientation and `eff_t = eff_x_d - eff_x_cp` (eq. 15) is rotated into the base.
pub fn effector_translation(
    rob_t_eff: &DAffine3,
    eff_t_m: &DAffine3,
    m_x_d: DVec3,
    eff_x_cp: DVec3,
) -> DVec3 {
    let eff_x_d = eff_t_m.transform_point3(m_x_d); // eq. 12
    rob_t_eff.matrix3 * (eff_x_d - eff_x_cp) // eq. 15, in the base
}

/// The micro-workspace frame of a `[workspace]` in the actuator frame: origin, u, v and the
/// normal as the frame's x, y, z axes.
pub fn workspace_frame(origin: DVec3, u: DVec3, v: DVec3) -> DAffine3 {
    let n = u.cross(v);
    DAffine3 {
        matrix3: DMat3::from_cols(u, v, n),
        translation: origin,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use glam::DQuat;

    fn pose(axis: DVec3, angle: f64, t: DVec3) -> DAffine3 {
        DAffine3::from_rotation_translation(DQuat::from_axis_angle(axis.normalize(), angle), t)
    }

    fn close(a: DVec3, b: DVec3, tol: f64) {
        assert!((a - b).length() < tol, "{a} vs {b}");
    }

    /// Round trips: a rigid transform and its inverse give the identity; a non-orthonormal
    /// matrix and a reflection are refused.
    #[test]
    fn rigid_inverses_round_trip_and_bad_rotations_are_refused() {
        let t = pose(DVec3::new(1.0, 2.0, -0.5), 0.7, DVec3::new(0.1, -0.2, 0.3));
        let p = DVec3::new(0.03, 0.04, -0.05);
        close(
            rigid_inverse(&t).transform_point3(t.transform_point3(p)),
            p,
            1e-15,
        );
        close((t * rigid_inverse(&t)).translation, DVec3::ZERO, 1e-15);
        assert!(check_rotation(&t.matrix3).is_ok());
        assert!(check_rotation(&(t.matrix3 * 1.01)).is_err());
        assert!(check_rotation(&DMat3::from_diagonal(DVec3::new(1.0, 1.0, -1.0))).is_err());
        let shear = DMat3::from_cols(DVec3::X, DVec3::new(0.1, 1.0, 0.0), DVec3::Z);
        assert!(check_rotation(&shear).unwrap_err() > 0.05);
    }

    /// Eq. 13 and 16 against transforms built by hand: with the camera's measurements made
    /// from the true chain, eff_T_m equals eff_T_rob rob_T_m, whatever the frames are.
    #[test]
    fn the_chain_of_eq_13_and_16_recovers_the_workspace_in_the_effector_frame() {
        let chain = FrameChain {
            rob_t_eff: pose(DVec3::Z, 0.3, DVec3::new(0.4, 0.1, 0.5)),
            eff_t_act: pose(DVec3::X, -0.2, DVec3::new(0.0, 0.0, 0.05)),
            eff_t_target: pose(DVec3::Y, 1.1, DVec3::new(0.02, 0.03, 0.0)),
            rob_t_cam: pose(DVec3::new(1.0, 1.0, 0.0), 2.5, DVec3::new(0.3, 0.6, 1.2)),
            cam_t_mic: pose(DVec3::new(0.0, 1.0, 1.0), 0.4, DVec3::new(0.05, -0.02, 0.7)),
            marker_t_m: pose(DVec3::Z, -0.9, DVec3::new(0.01, 0.01, 0.0)),
        };
        let rob_t_eff = pose(DVec3::Z, 0.3, DVec3::new(0.41, 0.12, 0.5));
        let rob_t_m = pose(DVec3::new(0.2, 0.1, 1.0), 0.05, DVec3::new(0.45, 0.2, 0.3));
        let meas_target = chain.cam_t_target(&rob_t_eff);
        let meas_markers = chain.cam_t_markers(&rob_t_m);
        let eff_t_m = chain.eff_t_m(&meas_target, &meas_markers);
        let by_hand = rigid_inverse(&rob_t_eff) * rob_t_m;
        let p = DVec3::new(0.004, -0.003, 0.0);
        close(
            eff_t_m.transform_point3(p),
            by_hand.transform_point3(p),
            1e-14,
        );
        // Eq. 14: a point measured by the microscopes, back in the effector frame.
        let x_rob = DVec3::new(0.42, 0.15, 0.31);
        let mic = chain.rob_to_mic(x_rob);
        close(chain.mic_to_rob(mic), x_rob, 1e-14);
        close(
            chain.eff_x_cp(&meas_target, mic),
            rigid_inverse(&rob_t_eff).transform_point3(x_rob),
            1e-14,
        );
    }

    /// Eq. 12 and 15: the translation moves the convergence point onto the goal.
    #[test]
    fn the_effector_translation_puts_the_convergence_point_on_the_goal() {
        let rob_t_eff = pose(DVec3::new(0.3, -1.0, 0.2), 0.8, DVec3::new(0.2, 0.0, 0.4));
        let rob_t_m = pose(DVec3::Y, 0.1, DVec3::new(0.25, 0.02, 0.35));
        let eff_t_m = rigid_inverse(&rob_t_eff) * rob_t_m;
        let eff_x_cp = DVec3::new(0.0878, 0.0711, -0.0883);
        let goal = DVec3::new(0.005, -0.002, 0.0);
        let t = effector_translation(&rob_t_eff, &eff_t_m, goal, eff_x_cp);
        let moved = DAffine3::from_translation(t) * rob_t_eff;
        close(
            moved.transform_point3(eff_x_cp),
            rob_t_m.transform_point3(goal),
            1e-15,
        );
    }

    #[test]
    fn the_workspace_frame_has_the_plane_axes() {
        let f = workspace_frame(DVec3::new(0.0, 0.0, 0.059), DVec3::X, DVec3::Z);
        close(
            f.transform_point3(DVec3::new(0.01, 0.02, 0.0)),
            DVec3::new(0.01, 0.0, 0.079),
            1e-15,
        );
        assert!(check_rotation(&f.matrix3).is_ok());
    }
}
