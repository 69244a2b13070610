//! The calibration of section 3: each sensor from its planar views (Zhang, then nonlinear
//! refinement), the initial `cam_T_mic` from eq. 6-7 combined over all views (rotations
//! averaged), then the bundle adjustment of eq. 8-11 over all sensors and views with the
//! minimal parametrisation (microscope poses relative to the camera, not per view).

use glam::{DAffine3, DVec2, DVec3};
use thiserror::Error;

use super::bundle::{adjust, Outlier};
use super::camera::{Distortion, DistortionTerms, Intrinsics, Sensor};
use super::homography::{
    focal_from_homographies, homography, intrinsics_from_homographies, pose_from_homography,
};
use super::pose::{average_pose, from_pose6, to_pose6};
use super::rig::{Observations, PlanarGrid, Rig, SensorId};
use super::solve::solve;

/// Why a calibration failed.
#[derive(Debug, Error)]
pub enum CalibrationError {
    /// Too few usable views for a sensor.
    #[error("{sensor}: only {found} view(s) show the whole pattern; at least 3 are needed")]
    TooFewViews {
        /// Sensor name.
        sensor: &'static str,
        /// Views with the pattern.
        found: usize,
    },
    /// A view's point count does not match the pattern.
    #[error("{sensor}: no view matches the pattern description (view {view} has {found} points, the pattern {expected}); check rows and cols")]
    PatternMismatch {
        /// Sensor name.
        sensor: &'static str,
        /// View index.
        view: usize,
        /// Points found.
        found: usize,
        /// Points in the pattern description.
        expected: usize,
    },
    /// A closed-form step had no solution (degenerate views).
    #[error(
        "{0}: the planar views are degenerate (all nearly parallel?); add views at other angles"
    )]
    Degenerate(&'static str),
    /// No view shows both the camera's and a microscope's pattern.
    #[error("no view shows the pattern in both the camera and {0}")]
    NoCommonView(&'static str),
}

/// Parameters of one sensor in the solvers: fx, fy, cx, cy, then the distortion terms in
/// [`DistortionTerms::NAMES`] order (k1, k2, p1, p2, k3, k4, k5, k6).
pub(super) const SENSOR_PARAMS: usize = 12;

pub(super) fn sensor_to_params(s: &Sensor) -> [f64; SENSOR_PARAMS] {
    let c = DistortionTerms::coefficients(&s.dist);
    let mut p = [0.0; SENSOR_PARAMS];
    p[..4].copy_from_slice(&[s.k.fx, s.k.fy, s.k.cx, s.k.cy]);
    p[4..].copy_from_slice(&c);
    p
}

/// Whether a sensor's principal point is held at the image centre. For a microscope (near
/// affine: 4 mm field at 60 mm) it is not identifiable: on the synthetic rig with 0.3 px noise
/// a free principal point wandered 100-300 px, compensated by a 0.5-1 degree rotation.
pub(super) fn centred_principal_point(id: SensorId) -> bool {
    !matches!(id, SensorId::Camera)
}

/// The sensor of a parameter vector: `like`'s image size and distortion terms (those it does
/// not estimate are zero), a microscope's principal point at the image centre.
pub(super) fn sensor_from_params(p: &[f64], like: &Sensor, id: SensorId) -> Sensor {
    let (cx, cy) = if centred_principal_point(id) {
        (0.5 * like.width as f64, 0.5 * like.height as f64)
    } else {
        (p[2], p[3])
    };
    Sensor {
        k: Intrinsics {
            fx: p[0],
            fy: p[1],
            cx,
            cy,
        },
        dist: like.model.distortion(&p[4..SENSOR_PARAMS]),
        model: like.model,
        width: like.width,
        height: like.height,
    }
}

fn sensor_steps() -> [f64; SENSOR_PARAMS] {
    [
        1e-3, 1e-3, 1e-3, 1e-3, 1e-7, 1e-7, 1e-8, 1e-8, 1e-7, 1e-7, 1e-7, 1e-7,
    ]
}

const POSE_STEPS: [f64; 6] = [1e-8, 1e-8, 1e-8, 1e-9, 1e-9, 1e-9];

/// One sensor calibrated from its own planar views.
#[derive(Debug, Clone)]
pub struct SensorCalibration {
    /// Intrinsics and distortion.
    pub sensor: Sensor,
    /// `sensor_T_grid` of every view (None where the pattern was not seen).
    pub poses: Vec<Option<DAffine3>>,
    /// RMS reprojection error, px.
    pub rms_px: f64,
    /// Views skipped, with the reason (pattern cut off or not found).
    pub skipped: Vec<(usize, String)>,
}

/// Zhang's method then Levenberg-Marquardt over intrinsics, distortion and poses; `pattern`
/// gives the image size and the distortion terms to estimate (its other parameters are not
/// used).
pub fn calibrate_sensor(
    id: SensorId,
    grid: &PlanarGrid,
    views: &[Option<Vec<DVec2>>],
    pattern: &Sensor,
) -> Result<SensorCalibration, CalibrationError> {
    let name = id.name();
    let (size, model) = ((pattern.width, pattern.height), pattern.model);
    let UsableViews { used, hs, skipped } = usable_views(id, grid, views)?;
    // Zhang's closed form; where it fails or lands far from the image (near-affine views), the
    // principal point at the image centre and the focal length alone.
    let (cx0, cy0) = (0.5 * size.0 as f64, 0.5 * size.1 as f64);
    let plausible = |k: &Intrinsics| {
        (k.cx - cx0).abs() < 0.5 * size.0 as f64
            && (k.cy - cy0).abs() < 0.5 * size.1 as f64
            && (k.fx / k.fy - 1.0).abs() < 0.2
    };
    let closed = if centred_principal_point(id) {
        None
    } else {
        intrinsics_from_homographies(&hs)
    };
    let k0 = closed
        .filter(plausible)
        .or_else(|| focal_from_homographies(&hs, cx0, cy0))
        .ok_or(CalibrationError::Degenerate(name))?;
    let like = Sensor {
        k: k0,
        dist: Distortion::default(),
        model,
        width: size.0,
        height: size.1,
    };
    let mut x0: Vec<f64> = sensor_to_params(&like).to_vec();
    for h in &hs {
        x0.extend_from_slice(&to_pose6(&pose_from_homography(h, &k0)));
    }
    let grid_pts = grid.points();
    let f = |x: &[f64], r: &mut Vec<f64>| {
        let s = sensor_from_params(&x[..SENSOR_PARAMS], &like, id);
        for (k, &v) in used.iter().enumerate() {
            let t = from_pose6(&x[SENSOR_PARAMS + 6 * k..SENSOR_PARAMS + 6 * k + 6]);
            let obs = views[v].as_ref().expect("used views have observations");
            for (p, o) in grid_pts.iter().zip(obs) {
                let px = s.project_from(&t, *p).unwrap_or(DVec2::splat(f64::NAN));
                r.push(px.x - o.x);
                r.push(px.y - o.y);
            }
        }
    };
    let mut steps = sensor_steps().to_vec();
    for _ in &used {
        steps.extend_from_slice(&POSE_STEPS);
    }
    let sol = solve(&f, &x0, &steps);
    let sensor = sensor_from_params(&sol.params[..SENSOR_PARAMS], &like, id);
    let mut poses = vec![None; views.len()];
    for (k, &v) in used.iter().enumerate() {
        poses[v] = Some(from_pose6(
            &sol.params[SENSOR_PARAMS + 6 * k..SENSOR_PARAMS + 6 * k + 6],
        ));
    }
    Ok(SensorCalibration {
        sensor,
        poses,
        rms_px: sol.rms,
        skipped,
    })
}

/// The views whose points match the pattern, each with its homography from the grid's plane,
/// and why each other view was left out; an error where fewer than three are usable (or where
/// no view matches the pattern's description, which is then wrong).
fn usable_views(
    id: SensorId,
    grid: &PlanarGrid,
    views: &[Option<Vec<DVec2>>],
) -> Result<UsableViews, CalibrationError> {
    let name = id.name();
    let pts2: Vec<DVec2> = grid.points().iter().map(|p| p.truncate()).collect();
    let mut used = Vec::new();
    let mut hs = Vec::new();
    let mut skipped = Vec::new();
    let mut mismatch = None;
    for (v, obs) in views.iter().enumerate() {
        let Some(obs) = obs else {
            skipped.push((
                v,
                "no points: the image is missing or unreadable, or the pattern was not found"
                    .to_string(),
            ));
            continue;
        };
        if obs.len() != grid.len() {
            skipped.push((
                v,
                format!("{} of {} points (pattern cut off)", obs.len(), grid.len()),
            ));
            mismatch.get_or_insert(CalibrationError::PatternMismatch {
                sensor: name,
                view: v,
                found: obs.len(),
                expected: grid.len(),
            });
            continue;
        }
        match homography(&pts2, obs) {
            Some(h) => {
                used.push(v);
                hs.push(h);
            }
            None => skipped.push((v, "degenerate point set".to_string())),
        }
    }
    // No view matches the pattern description: the description is wrong, not the views.
    if used.is_empty() {
        if let Some(e) = mismatch {
            return Err(e);
        }
    }
    if used.len() < 3 {
        return Err(CalibrationError::TooFewViews {
            sensor: name,
            found: used.len(),
        });
    }
    Ok(UsableViews { used, hs, skipped })
}

/// A sensor's usable views ([`usable_views`]).
struct UsableViews {
    /// The views used, by index.
    used: Vec<usize>,
    /// Their homographies from the grid's plane to the image.
    hs: Vec<glam::DMat3>,
    /// The views left out, and why.
    skipped: Vec<(usize, String)>,
}

/// Reprojection statistics of one microscope (the Table 1 analogue): pixels, and micrometres
/// in the small grid's frame (each observed pixel back-projected onto the grid's plane).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ErrorStats {
    /// Mean reprojection error, px.
    pub mean_px: f64,
    /// Standard deviation, px.
    pub std_px: f64,
    /// Mean error in the small grid's frame, m.
    pub mean_m: f64,
    /// Standard deviation in the small grid's frame, m.
    pub std_m: f64,
    /// Points counted.
    pub points: usize,
}

fn mean_std(v: &[f64]) -> (f64, f64) {
    let n = v.len().max(1) as f64;
    let m = v.iter().sum::<f64>() / n;
    let s = (v.iter().map(|x| (x - m) * (x - m)).sum::<f64>() / n).sqrt();
    (m, s)
}

/// Calls `f(sensor_T_grid, point index, observed pixel)` for every complete microscope view
/// that has a camera pose.
fn each_microscope_point(
    rig: &Rig,
    id: SensorId,
    cam_t_big: &[Option<DAffine3>],
    obs: &Observations,
    mut f: impl FnMut(&DAffine3, usize, DVec2),
) {
    for (v, o) in obs.of(id).iter().enumerate() {
        let (Some(o), Some(cam_t_big)) = (o, cam_t_big.get(v).copied().flatten()) else {
            continue;
        };
        if o.len() != rig.small.len() {
            continue; // a skipped (cut-off) view
        }
        let t = rig.sensor_t_grid(id, &cam_t_big);
        for (k, px) in o.iter().enumerate() {
            f(&t, k, *px);
        }
    }
}

/// Residual vectors (predicted minus observed, px) of a microscope through the chain.
pub fn microscope_residuals(
    rig: &Rig,
    id: SensorId,
    cam_t_big: &[Option<DAffine3>],
    obs: &Observations,
) -> Vec<DVec2> {
    let sensor = rig.sensor(id);
    let mut out = Vec::new();
    each_microscope_point(rig, id, cam_t_big, obs, |t, k, px| {
        if let Some(pred) = sensor.project_from(t, rig.small.point(k)) {
            out.push(pred - px);
        }
    });
    out
}

/// Reprojection errors of a microscope through the chain `mic_T_m = cam_T_mic^-1 cam_T_M M_T_m`.
pub fn microscope_errors(
    rig: &Rig,
    id: SensorId,
    cam_t_big: &[Option<DAffine3>],
    obs: &Observations,
) -> ErrorStats {
    let sensor = rig.sensor(id);
    let px_err: Vec<f64> = microscope_residuals(rig, id, cam_t_big, obs)
        .iter()
        .map(|d| d.length())
        .collect();
    let mut m_err = Vec::new();
    each_microscope_point(rig, id, cam_t_big, obs, |t, k, px| {
        // Back-project the observed pixel onto the grid plane z = 0 of frame m.
        let inv = t.inverse();
        let n = sensor.normalised(px);
        let origin = inv.transform_point3(DVec3::ZERO);
        let dir = inv.transform_vector3(DVec3::new(n.x, n.y, 1.0));
        if dir.z.abs() > 1e-12 {
            let s = -origin.z / dir.z;
            m_err.push((origin + dir * s - rig.small.point(k)).length());
        }
    });
    let (mean_px, std_px) = mean_std(&px_err);
    let (mean_m, std_m) = mean_std(&m_err);
    ErrorStats {
        mean_px,
        std_px,
        mean_m,
        std_m,
        points: px_err.len(),
    }
}

/// The full calibration result.
#[derive(Debug, Clone)]
pub struct Calibration {
    /// Per-sensor planar calibrations (the starting point).
    pub sensors: [SensorCalibration; 3],
    /// The rig after the initial chain estimate (eq. 6-7), before bundle adjustment.
    pub initial: Rig,
    /// The rig after bundle adjustment.
    pub adjusted: Rig,
    /// `cam_T_M` per view before and after bundle adjustment.
    pub views_initial: Vec<Option<DAffine3>>,
    /// After.
    pub views_adjusted: Vec<Option<DAffine3>>,
    /// Microscope errors before bundle adjustment: (mic1, mic2).
    pub before: (ErrorStats, ErrorStats),
    /// After.
    pub after: (ErrorStats, ErrorStats),
    /// RMS of all residuals after bundle adjustment, px.
    pub rms_px: f64,
    /// 1-sigma of every adjusted parameter ([`Calibration::sigma_of`]).
    pub sigma: Vec<Option<f64>>,
    /// Whether the adjustment weighted the points by measured corner covariances.
    pub weighted: bool,
    /// Points the robust loss down-weighted.
    pub outliers: Vec<Outlier>,
    /// Weighted residual variance per degree of freedom.
    pub chi2_dof: f64,
}

/// The 1-sigma of a sensor's parameters and of a camera-microscope pose.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct SensorSigma {
    /// fx, fy, cx, cy, k1, k2, p1, p2, k3, k4, k5, k6 (`None`: held fixed).
    pub params: [Option<f64>; SENSOR_PARAMS],
}

impl Calibration {
    /// The 1-sigma of sensor `id`'s parameters.
    pub fn sensor_sigma(&self, id: SensorId) -> SensorSigma {
        let base = SENSOR_PARAMS * id as usize;
        SensorSigma {
            params: std::array::from_fn(|i| self.sigma.get(base + i).copied().flatten()),
        }
    }

    /// The 1-sigma of `cam_T_mic` of a microscope: rotation vector (rad) and translation (m)
    /// components; `None` for the camera.
    pub fn pose_sigma(&self, id: SensorId) -> Option<[Option<f64>; 6]> {
        let base = 3 * SENSOR_PARAMS + 6 * (id as usize).checked_sub(1)?;
        Some(std::array::from_fn(|i| {
            self.sigma.get(base + i).copied().flatten()
        }))
    }
}

/// A synthetic paper-like rig (8 views, no noise) calibrated back:
///
/// ```
/// use magswarm::vision::calibrate::calibrate;
/// use magswarm::vision::rig::SyntheticRig;
///
/// let syn = SyntheticRig::paper(8, 1);
/// let observations = syn.observe(0.0, 1);
/// let cal = calibrate(&syn.truth, &observations)?;
/// assert!(cal.rms_px < 1e-3, "{} px", cal.rms_px);
/// # Ok::<(), magswarm::vision::calibrate::CalibrationError>(())
/// ```
///
/// Calibrates the rig from observations; `pattern` holds the known grids and their link and
/// the image sizes and distortion terms of its sensors (their other parameters are not used).
pub fn calibrate(pattern: &Rig, obs: &Observations) -> Result<Calibration, CalibrationError> {
    // The camera sees the big grid, the microscopes the small one.
    let alone = |id, grid, views| calibrate_sensor(id, grid, views, pattern.sensor(id));
    let cam = alone(SensorId::Camera, &pattern.big, &obs.camera)?;
    let m1 = alone(SensorId::Mic1, &pattern.small, &obs.mic1)?;
    let m2 = alone(SensorId::Mic2, &pattern.small, &obs.mic2)?;
    // Eq. 6-7: cam_T_mic = cam_T_M M_T_m (mic_T_m)^-1 in every view both see; averaged.
    let chain = |mic: &SensorCalibration,
                 name: &'static str|
     -> Result<DAffine3, CalibrationError> {
        let est: Vec<DAffine3> = cam
            .poses
            .iter()
            .zip(&mic.poses)
            .filter_map(|(c, m)| Some(*c.as_ref()? * pattern.big_t_small * m.as_ref()?.inverse()))
            .collect();
        if est.is_empty() {
            return Err(CalibrationError::NoCommonView(name));
        }
        Ok(average_pose(&est))
    };
    let initial = Rig {
        camera: cam.sensor,
        mic1: m1.sensor,
        mic2: m2.sensor,
        cam_t_mic1: chain(&m1, "mic1")?,
        cam_t_mic2: chain(&m2, "mic2")?,
        ..pattern.clone()
    };
    let views_initial = cam.poses.clone();
    let before = (
        microscope_errors(&initial, SensorId::Mic1, &views_initial, obs),
        microscope_errors(&initial, SensorId::Mic2, &views_initial, obs),
    );

    // Bundle adjustment (eq. 8-11): 3 x 12 sensor parameters, 2 microscope poses relative to
    // the camera, and cam_T_M of every view the camera saw.
    let adj = adjust(&initial, obs, &views_initial);
    let (adjusted, views_adjusted) = (adj.rig.clone(), adj.views.clone());
    let after = (
        microscope_errors(&adjusted, SensorId::Mic1, &views_adjusted, obs),
        microscope_errors(&adjusted, SensorId::Mic2, &views_adjusted, obs),
    );
    Ok(Calibration {
        sensors: [cam, m1, m2],
        initial,
        adjusted,
        views_initial,
        views_adjusted,
        before,
        after,
        rms_px: adj.rms_px,
        sigma: adj.sigma,
        weighted: adj.weighted,
        outliers: adj.outliers,
        chi2_dof: adj.chi2_dof,
    })
}
