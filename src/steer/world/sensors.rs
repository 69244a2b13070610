//! A world's sensors and its arm command: the camera's noisy measurements of the target and
//! of the markers, the microscope's exposures queued over their latency, and eq. 12-16 turned
//! into the arm's target (docs/steering.md, "Frames").

use glam::{DAffine3, DMat3, DQuat, DVec3};

use super::{World, STREAM_ARM, STREAM_CAMERA, STREAM_MICROSCOPE};
use crate::steer::frames::{effector_translation, rigid_inverse};

/// A small rotation of `sigma` rad per axis (normals `n`).
fn small_rotation(n: [f64; 3], sigma: f64) -> DMat3 {
    let v = DVec3::from_array(n) * sigma;
    if v.length() == 0.0 {
        return DMat3::IDENTITY;
    }
    DMat3::from_quat(DQuat::from_scaled_axis(v))
}

impl World<'_> {
    /// A noisy camera measurement of a rigid transform.
    pub(super) fn measured(&mut self, truth: DAffine3) -> DAffine3 {
        let cam = self.s.spec.camera;
        if cam.translation_noise == 0.0 && cam.rotation_noise == 0.0 {
            return truth;
        }
        let nt = self.normal3(STREAM_CAMERA);
        let nr = self.normal3(STREAM_CAMERA);
        DAffine3 {
            matrix3: small_rotation(nr, cam.rotation_noise) * truth.matrix3,
            translation: truth.translation + DVec3::from_array(nt) * cam.translation_noise,
        }
    }

    /// The camera's view of the markers now.
    pub(super) fn measure_markers(&mut self) -> DAffine3 {
        let t = self.time();
        let rob_t_m = DAffine3::from_translation(self.workspace_shift(t)) * self.rob_t_m0;
        let truth = self.truth.cam_t_markers(&rob_t_m);
        self.measured(truth)
    }

    /// Eq. 12-16: the effector's new target that puts the convergence point on `g` (micro-
    /// workspace frame), from the camera's measurements and the estimated chain. A new goal
    /// draws the arm's repeatability error for the move.
    pub(super) fn command(&mut self, g: DVec3, new_goal: bool) {
        let spec = self.s.spec;
        if spec.compensate {
            self.markers = self.measure_markers();
        }
        let target = self.measured(self.truth.cam_t_target(&self.rob_t_eff()));
        let eff_t_m = spec.estimate.eff_t_m(&target, &self.markers);
        let delta = effector_translation(&self.rob_t_eff(), &eff_t_m, g, self.eff_x_cp);
        let mut err = self.arm_error;
        if new_goal && spec.motion.repeatability > 0.0 {
            err = DVec3::from_array(self.normal3(STREAM_ARM)) * spec.motion.repeatability;
        }
        self.eff.target = self.eff.pos + delta + (err - self.arm_error);
        self.arm_error = err;
    }

    /// A microscope exposure now: queued for the controller after the latency, if the robot
    /// is in the field of view.
    pub(super) fn expose(&mut self) {
        let spec = self.s.spec;
        let mic = spec.microscope;
        let t = self.time();
        let x_rob = self.m_to_rob(t, self.state.q);
        let mut seen = self.truth.rob_to_mic(x_rob);
        if seen.x.abs() > mic.fov_half || seen.y.abs() > mic.fov_half {
            return;
        }
        let n = self.normal3(STREAM_MICROSCOPE);
        seen += DVec3::from_array(n) * (mic.noise_px * mic.pixel_size);
        // The controller's estimate: mic_T_m from the markers (eq. 16), inverted.
        let mic_t_m = spec.estimate.mic_t_m(&self.markers);
        let in_m = rigid_inverse(&mic_t_m).transform_point3(seen);
        let in_rob = self.truth.mic_to_rob(seen);
        self.pending.push_back((t + mic.latency, in_m, in_rob));
    }

    /// Eq. 14 (section 4.1): the actuator held still, the robot left to converge for
    /// `settle` seconds, then seen by the microscopes (with their noise) while the camera
    /// measures the target; the estimated chain gives the convergence point in the
    /// effector frame.
    pub fn measure_convergence_point(mut self, settle: f64) -> DVec3 {
        let steps = (settle / self.s.ctx.dt).ceil() as u64;
        for _ in 0..steps {
            self.step_robot();
            self.step += 1;
        }
        let spec = self.s.spec;
        let x_rob = self.m_to_rob(self.time(), self.state.q);
        let n = self.normal3(STREAM_MICROSCOPE);
        let mic = self.truth.rob_to_mic(x_rob)
            + DVec3::from_array(n) * (spec.microscope.noise_px * spec.microscope.pixel_size);
        let target = self.measured(self.truth.cam_t_target(&self.rob_t_eff()));
        spec.estimate.eff_x_cp(&target, mic)
    }
}
