//! The hybrid vision rig of section 3 (Fig. 5-6): a camera that sees a big planar grid, two
//! microscopes that see a small grid, the two grids rigidly linked by a known `M_T_m`; and a
//! synthetic rig with known truth that produces observations with pixel noise.

use glam::{DAffine3, DQuat, DVec2, DVec3};

use super::camera::{Distortion, DistortionTerms, Intrinsics, Sensor};
use crate::rng::SplitMix64;

/// A planar grid of `cols x rows` points (chessboard inner corners or circle centres) with
/// spacing `pitch` (m), in its own frame: z = 0, first point at the origin.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PlanarGrid {
    /// Points along x.
    pub cols: usize,
    /// Points along y.
    pub rows: usize,
    /// Spacing, m.
    pub pitch: f64,
}

impl PlanarGrid {
    /// Point `k` (row-major), in the grid frame.
    pub fn point(&self, k: usize) -> DVec3 {
        DVec3::new(
            (k % self.cols) as f64 * self.pitch,
            (k / self.cols) as f64 * self.pitch,
            0.0,
        )
    }

    /// All points.
    pub fn points(&self) -> Vec<DVec3> {
        (0..self.len()).map(|k| self.point(k)).collect()
    }

    /// Number of points.
    pub fn len(&self) -> usize {
        self.cols * self.rows
    }

    /// Whether the grid is empty.
    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }

    /// The grid's centre, in its frame.
    pub fn centre(&self) -> DVec3 {
        DVec3::new((self.cols - 1) as f64, (self.rows - 1) as f64, 0.0) * (0.5 * self.pitch)
    }
}

/// The three sensors, in a fixed order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash)]
pub enum SensorId {
    /// The camera (macro scale), which sees the big grid.
    Camera,
    /// Microscope 1, which sees the small grid.
    Mic1,
    /// Microscope 2, which sees the small grid.
    Mic2,
}

impl SensorId {
    /// All three.
    pub const ALL: [SensorId; 3] = [SensorId::Camera, SensorId::Mic1, SensorId::Mic2];

    /// Name used in files.
    pub fn name(self) -> &'static str {
        match self {
            Self::Camera => "camera",
            Self::Mic1 => "mic1",
            Self::Mic2 => "mic2",
        }
    }

    /// Parses a file name.
    pub fn parse(s: &str) -> Option<Self> {
        Self::ALL.into_iter().find(|id| id.name() == s)
    }

    /// The distortion terms estimated where a rig file names none.
    pub fn default_distortion(self) -> DistortionTerms {
        match self {
            Self::Camera => DistortionTerms::CAMERA,
            Self::Mic1 | Self::Mic2 => DistortionTerms::MICROSCOPE,
        }
    }
}

/// The rig's geometry: the patterns and their link (known), and the sensors (to estimate).
#[derive(Debug, Clone, PartialEq)]
pub struct Rig {
    /// The camera.
    pub camera: Sensor,
    /// Microscope 1.
    pub mic1: Sensor,
    /// Microscope 2.
    pub mic2: Sensor,
    /// `cam_T_mic1`.
    pub cam_t_mic1: DAffine3,
    /// `cam_T_mic2`.
    pub cam_t_mic2: DAffine3,
    /// The big grid (frame M), seen by the camera.
    pub big: PlanarGrid,
    /// The small grid (frame m), seen by the microscopes.
    pub small: PlanarGrid,
    /// `M_T_m`, the fixed and known link of the two grids.
    pub big_t_small: DAffine3,
}

impl Rig {
    /// The sensor by id.
    pub fn sensor(&self, id: SensorId) -> &Sensor {
        match id {
            SensorId::Camera => &self.camera,
            SensorId::Mic1 => &self.mic1,
            SensorId::Mic2 => &self.mic2,
        }
    }

    /// The grid a sensor sees.
    pub fn grid(&self, id: SensorId) -> &PlanarGrid {
        match id {
            SensorId::Camera => &self.big,
            _ => &self.small,
        }
    }

    /// `sensor_T_grid` of the grid a sensor sees, given the view's `cam_T_M` (eq. 6-7 chain).
    pub fn sensor_t_grid(&self, id: SensorId, cam_t_big: &DAffine3) -> DAffine3 {
        match id {
            SensorId::Camera => *cam_t_big,
            SensorId::Mic1 => self.cam_t_mic1.inverse() * *cam_t_big * self.big_t_small,
            SensorId::Mic2 => self.cam_t_mic2.inverse() * *cam_t_big * self.big_t_small,
        }
    }
}

/// Observations: per sensor, per view, the pixel of every grid point, or `None` where the
/// pattern was not found in that view (the view is then skipped for that sensor).
#[derive(Debug, Clone, Default, PartialEq)]
pub struct Observations {
    /// Number of views.
    pub views: usize,
    /// Camera observations.
    pub camera: Vec<Option<Vec<DVec2>>>,
    /// Microscope 1 observations.
    pub mic1: Vec<Option<Vec<DVec2>>>,
    /// Microscope 2 observations.
    pub mic2: Vec<Option<Vec<DVec2>>>,
    /// Per sensor (camera, mic1, mic2), per view, the covariance of every point, px^2
    /// `(xx, xy, yy)`, where the detector measured it (the model-fitting corner refiner); empty
    /// or `None` where not known: those points weigh as if of 1 px^2 relative to each other.
    pub covariance: [Vec<Option<Vec<[f64; 3]>>>; 3],
}

impl Observations {
    /// The observations of one sensor.
    pub fn of(&self, id: SensorId) -> &Vec<Option<Vec<DVec2>>> {
        match id {
            SensorId::Camera => &self.camera,
            SensorId::Mic1 => &self.mic1,
            SensorId::Mic2 => &self.mic2,
        }
    }

    /// The covariances of one sensor's points in one view, if measured.
    pub fn covariance_of(&self, id: SensorId, view: usize) -> Option<&[[f64; 3]]> {
        self.covariance[id as usize]
            .get(view)
            .and_then(|c| c.as_deref())
    }

    /// Mutable access.
    pub fn of_mut(&mut self, id: SensorId) -> &mut Vec<Option<Vec<DVec2>>> {
        match id {
            SensorId::Camera => &mut self.camera,
            SensorId::Mic1 => &mut self.mic1,
            SensorId::Mic2 => &mut self.mic2,
        }
    }
}

/// How the views of a synthetic rig are drawn.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ViewSpec {
    /// Number of views.
    pub count: usize,
    /// Seed of the poses.
    pub seed: u64,
    /// Largest tilt about the pattern's x and y axes, degrees.
    pub max_tilt_deg: f64,
    /// Largest turn about its normal, degrees.
    pub max_turn_deg: f64,
    /// Largest shift along each axis, m.
    pub jitter_m: f64,
}

/// A synthetic rig with known truth, in the paper's configuration: 20 poses of the linked
/// pattern and 42 points per microscope view by default.
#[derive(Debug, Clone, PartialEq)]
pub struct SyntheticRig {
    /// The true rig.
    pub truth: Rig,
    /// The true `cam_T_M` of every view.
    pub views: Vec<DAffine3>,
    /// The nominal `cam_T_M` the views were drawn about.
    pub nominal: DAffine3,
    /// How they were drawn.
    pub spec: ViewSpec,
}

impl SyntheticRig {
    /// The paper-like rig: a 1280 x 1024 camera at 0.4 m from a 9 x 6 grid of 20 mm pitch; two
    /// 1280 x 1024 microscopes with a 4 mm field of view at 60 mm, tilted +-20 degrees, that
    /// see a 7 x 6 (42-point) grid of 0.4 mm pitch beside it; `views` poses of the linked
    /// pattern turned up to 30 degrees (tilt) and 10 degrees (about the normal) about the small
    /// grid's centre.
    pub fn paper(views: usize, seed: u64) -> Self {
        let camera = Sensor {
            k: Intrinsics {
                fx: 1500.0,
                fy: 1490.0,
                cx: 646.0,
                cy: 508.0,
            },
            dist: Distortion {
                k1: -0.12,
                k2: 0.05,
                p1: 1e-4,
                p2: -2e-4,
                ..Distortion::default()
            },
            model: DistortionTerms::CAMERA,
            width: 1280,
            height: 1024,
        };
        let mic = |fx: f64, k1: f64| Sensor {
            // Principal point on the image centre, as the model assumes for microscopes.
            k: Intrinsics {
                fx,
                fy: fx * 1.001,
                cx: 640.0,
                cy: 512.0,
            },
            dist: Distortion {
                k1,
                ..Distortion::default()
            },
            model: DistortionTerms::MICROSCOPE,
            width: 1280,
            height: 1024,
        };
        let big = PlanarGrid {
            cols: 9,
            rows: 6,
            pitch: 0.020,
        };
        let small = PlanarGrid {
            cols: 7,
            rows: 6,
            pitch: 0.0004,
        };
        // The small grid beside the big one, in its plane, turned 5 degrees.
        let big_t_small = DAffine3::from_rotation_translation(
            DQuat::from_rotation_z(5f64.to_radians()),
            DVec3::new(0.19, 0.06, 0.0),
        );
        // Nominal view: big grid centred 0.4 m in front of the camera.
        let nominal = DAffine3::from_translation(DVec3::new(-0.08, -0.06, 0.40));
        let pivot = (nominal * big_t_small).transform_point3(small.centre());
        let mic_pose = |tilt_deg: f64| {
            let q = DQuat::from_rotation_y(tilt_deg.to_radians());
            let axis = q * DVec3::Z;
            DAffine3::from_rotation_translation(q, pivot - axis * 0.060)
        };
        let truth = Rig {
            camera,
            mic1: mic(19200.0, 0.02),
            mic2: mic(19350.0, -0.015),
            cam_t_mic1: mic_pose(20.0),
            cam_t_mic2: mic_pose(-20.0),
            big,
            small,
            big_t_small,
        };
        let spec = ViewSpec {
            count: views,
            seed,
            max_tilt_deg: 30.0,
            max_turn_deg: 10.0,
            jitter_m: 1e-4,
        };
        Self::from_truth(truth, nominal, &spec)
    }

    /// A synthetic rig with the given truth: `spec.count` poses of the linked pattern, each the
    /// `nominal` `cam_T_M` turned about the small grid's centre by random tilts (about x and y)
    /// and turns (about z) within the spec's limits, and shifted by up to `jitter_m`.
    pub fn from_truth(truth: Rig, nominal: DAffine3, spec: &ViewSpec) -> Self {
        let pivot = (nominal * truth.big_t_small).transform_point3(truth.small.centre());
        let mut rng = SplitMix64::new(spec.seed);
        let mut poses = Vec::with_capacity(spec.count);
        for _ in 0..spec.count {
            let ax = (rng.unit() * 2.0 - 1.0) * spec.max_tilt_deg.to_radians();
            let ay = (rng.unit() * 2.0 - 1.0) * spec.max_tilt_deg.to_radians();
            let az = (rng.unit() * 2.0 - 1.0) * spec.max_turn_deg.to_radians();
            let q = DQuat::from_rotation_z(az)
                * DQuat::from_rotation_y(ay)
                * DQuat::from_rotation_x(ax);
            let jitter = DVec3::new(rng.unit() - 0.5, rng.unit() - 0.5, rng.unit() - 0.5)
                * (2.0 * spec.jitter_m);
            let about_pivot = DAffine3::from_translation(pivot + jitter)
                * DAffine3::from_quat(q)
                * DAffine3::from_translation(-pivot);
            poses.push(about_pivot * nominal);
        }
        Self {
            truth,
            views: poses,
            nominal,
            spec: *spec,
        }
    }

    /// Observations with Gaussian pixel noise of `sigma_px` on every point; a view is
    /// dropped for a sensor when any point falls outside its image.
    pub fn observe(&self, sigma_px: f64, seed: u64) -> Observations {
        let mut rng = SplitMix64::new(seed ^ 0xA5A5_5A5A_1234_5678);
        let mut obs = Observations {
            views: self.views.len(),
            ..Default::default()
        };
        for id in SensorId::ALL {
            let sensor = self.truth.sensor(id);
            let grid = self.truth.grid(id);
            for v in &self.views {
                let t = self.truth.sensor_t_grid(id, v);
                let pts: Option<Vec<DVec2>> = grid
                    .points()
                    .iter()
                    .map(|p| {
                        sensor
                            .project_from(&t, *p)
                            .filter(|px| sensor.in_image(*px))
                    })
                    .collect();
                let noisy = pts.map(|ps| {
                    ps.into_iter()
                        .map(|px| px + DVec2::new(rng.normal(), rng.normal()) * sigma_px)
                        .collect()
                });
                obs.of_mut(id).push(noisy);
            }
        }
        obs
    }
}
