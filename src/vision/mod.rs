//! The hybrid vision system of section 3 (Tables 1-2): sensor models, a synthetic rig with
//! known truth, planar calibration of each sensor and the bundle adjustment of the linked rig.

pub mod bundle;
pub mod calibrate;
pub mod camera;
pub mod corner_fit;
pub mod detect;
pub mod dual;
pub mod files;
pub mod homography;
pub mod laser;
pub mod pose;
pub mod render;
pub mod report;
pub mod report_precision;
pub mod rig;
mod sensor_toml;
pub mod solve;
