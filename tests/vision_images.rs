//! Synthetic images of the rig's patterns (distortion, blur 0.8 px, noise 2 grey levels of 255)
//! and sub-pixel corner detection in them, against the true projections of the corners.
//! Tolerance 0.1 px mean, 0.3 px max: a detection check (the pattern found and ordered, every
//! corner near its projection); the refiners' accuracy is bounded far tighter in
//! `vision_corners.rs`.

use glam::{DAffine3, DVec3};
use magswarm::vision::detect::{detect_chessboard, DetectError};
use magswarm::vision::render::{render_view, RenderOptions};
use magswarm::vision::rig::{SensorId, SyntheticRig};

fn check(id: SensorId, view: usize) -> (f64, f64) {
    let syn = SyntheticRig::paper(4, 5);
    let rig = &syn.truth;
    let t = rig.sensor_t_grid(id, &syn.views[view]);
    let grid = rig.grid(id);
    let img = render_view(
        rig.sensor(id),
        &t,
        grid,
        &RenderOptions {
            ..Default::default()
        },
    );
    let found = detect_chessboard(&img, grid).unwrap_or_else(|e| panic!("{id:?} view {view}: {e}"));
    let errs: Vec<f64> = found
        .iter()
        .enumerate()
        .map(|(k, p)| (*p - rig.sensor(id).project_from(&t, grid.point(k)).unwrap()).length())
        .collect();
    let mean = errs.iter().sum::<f64>() / errs.len() as f64;
    let max = errs.iter().copied().fold(0.0, f64::max);
    println!("{id:?} view {view}: corner error mean {mean:.3} px, max {max:.3} px");
    (mean, max)
}

#[test]
fn corners_are_found_to_a_tenth_of_a_pixel_in_camera_and_microscope_images() {
    for (id, view) in [
        (SensorId::Camera, 0),
        (SensorId::Mic1, 1),
        (SensorId::Mic2, 2),
    ] {
        let (mean, max) = check(id, view);
        assert!(mean < 0.1 && max < 0.3, "{id:?}: mean {mean}, max {max}");
    }
}

#[test]
fn a_cut_off_or_missing_pattern_is_reported() {
    let syn = SyntheticRig::paper(1, 5);
    let rig = &syn.truth;
    let opts = RenderOptions::default();
    // Shift the pattern half out of the camera's image.
    let t = DAffine3::from_translation(DVec3::new(0.3, 0.0, 0.0))
        * rig.sensor_t_grid(SensorId::Camera, &syn.views[0]);
    let img = render_view(&rig.camera, &t, &rig.big, &opts);
    assert!(detect_chessboard(&img, &rig.big).is_err());
    // No pattern at all.
    let t = DAffine3::from_translation(DVec3::new(5.0, 0.0, 0.0));
    let img = render_view(&rig.camera, &t, &rig.big, &opts);
    let err = detect_chessboard(&img, &rig.big).unwrap_err();
    assert!(
        matches!(err, DetectError::TooFewCorners { found: 0, .. }),
        "{err}"
    );
}

/// The same microscope views rolled in the board's plane about its centre, in 5-degree steps
/// through 90 degrees: every roll whose corners all lie inside the image is detected, with the
/// right ordering (the reliability issue: 1-3 of 18 views were lost at 15-40 degrees, when a
/// board edge came within a few degrees of the image diagonal).
#[test]
fn rolled_boards_are_found_at_every_angle() {
    let syn = SyntheticRig::paper(3, 7);
    let rig = &syn.truth;
    let opts = RenderOptions::default();
    let mut tried = 0;
    for id in [SensorId::Mic1, SensorId::Mic2] {
        let grid = rig.grid(id);
        let sensor = rig.sensor(id);
        let c = DVec3::new(
            0.5 * (grid.cols as f64 - 1.0) * grid.pitch,
            0.5 * (grid.rows as f64 - 1.0) * grid.pitch,
            0.0,
        );
        for view in 0..2 {
            for step in 0..=18 {
                let roll = DAffine3::from_translation(c)
                    * DAffine3::from_rotation_z((5.0 * step as f64).to_radians())
                    * DAffine3::from_translation(-c);
                let t = rig.sensor_t_grid(id, &syn.views[view]) * roll;
                let truth: Vec<_> = (0..grid.len())
                    .map(|k| sensor.project_from(&t, grid.point(k)).unwrap())
                    .collect();
                let margin = 12.0;
                let inside = truth.iter().all(|p| {
                    p.x > margin
                        && p.y > margin
                        && p.x < sensor.width as f64 - margin
                        && p.y < sensor.height as f64 - margin
                });
                if !inside {
                    continue;
                }
                tried += 1;
                let img = render_view(sensor, &t, grid, &opts);
                let found = detect_chessboard(&img, grid)
                    .unwrap_or_else(|e| panic!("{id:?} view {view} rolled {} deg: {e}", 5 * step));
                let worst = found
                    .iter()
                    .zip(&truth)
                    .map(|(a, b)| (*a - *b).length())
                    .fold(0.0, f64::max);
                // A wrong ordering is off by a whole square (tens of px); sub-pixel accuracy is
                // the test above's (without supersampling the rendering's aliasing adds up to 0.6 px here).
                assert!(
                    worst < 1.0,
                    "{id:?} view {view} rolled {} deg: corner off by {worst} px",
                    5 * step
                );
            }
        }
    }
    println!("rolled views detected: {tried} of {tried}");
    assert!(tried >= 40, "only {tried} rolled views fit the image");
}
