//! What the float32 GPU kernels can represent. The kernels take SI coordinates in float32;
//! a magnet far smaller than the coordinates around it, or coordinates beyond float32's
//! range, give NaN or a field of the wrong sign instead of the f64 path's answer (measured on
//! the paper's actuator with `magswarm eval --backend gpu`: B within 4e-7 of the f64 path
//! out to 1e4 m, exactly 0 from 1e6 m, NaN at 1e100 m; a magnet of edge 1e-300 m gave NaN
//! where the f64 path gives 0). docs/gpu.md, "What float32 can represent".

use glam::DVec3;

use crate::physics::Actuator;

/// The largest ratio of a coordinate (of a magnet's far corner or an observer) to the
/// smallest magnet edge that the float32 path takes: ten times below the 1e6 where the
/// measured error was still 4e-7, and far beyond any actuator and workspace of the field
/// (a 1 mm magnet seen from 100 m).
pub const MAX_SCALE_TO_SIZE: f64 = 1e5;

/// The smallest magnet edge the float32 path takes, m: its powers stay normal floats.
pub const MIN_EDGE: f64 = 1e-9;

/// Why the float32 path cannot evaluate `actuator` at `points` (None when it can): what to
/// name, the value and the limit, for a refusal or a note.
pub fn float32_problem(actuator: &Actuator, points: &[DVec3]) -> Option<String> {
    let mut size = f64::INFINITY;
    let mut scale: f64 = 0.0;
    for m in &actuator.magnets {
        size = size.min(m.dimension.min_element());
        scale = scale.max(m.position.abs().max_element() + 0.5 * m.dimension.length());
    }
    if actuator.magnets.is_empty() {
        return None;
    }
    if size < MIN_EDGE {
        return Some(format!(
            "a magnet edge of {size:e} m is below the {MIN_EDGE:e} m the float32 GPU path can \
             represent"
        ));
    }
    for p in points {
        scale = scale.max(p.abs().max_element());
    }
    let ratio = scale / size;
    (ratio > MAX_SCALE_TO_SIZE).then(|| {
        format!(
            "coordinates up to {scale:e} m around magnet edges of {size:e} m (a ratio of \
             {ratio:.1e}, above the {MAX_SCALE_TO_SIZE:e} the float32 GPU path can represent)"
        )
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::physics::CuboidMagnet;

    fn cube(edge: f64, at: DVec3) -> Actuator {
        Actuator {
            magnets: vec![CuboidMagnet {
                dimension: DVec3::splat(edge),
                polarization: DVec3::new(0.0, 0.0, 1.0),
                position: at,
                orientation: glam::DQuat::IDENTITY,
            }],
        }
    }

    #[test]
    fn tiny_magnets_and_far_points_are_named_and_the_field_s_sizes_pass() {
        let a = cube(0.01, DVec3::new(0.02, 0.0, 0.0));
        assert!(float32_problem(&a, &[DVec3::new(0.0, 0.0, 0.05)]).is_none());
        assert!(float32_problem(&a, &[DVec3::new(0.0, 0.0, 999.0)]).is_none());
        let far = float32_problem(&a, &[DVec3::new(0.0, 0.0, 1e10)]).unwrap();
        assert!(far.contains("1e10 m"), "{far}");
        let tiny = float32_problem(&cube(1e-300, DVec3::ZERO), &[DVec3::ZERO]).unwrap();
        assert!(tiny.contains("1e-300 m"), "{tiny}");
        // A far magnet is as bad as a far observer.
        assert!(float32_problem(&cube(0.01, DVec3::new(1e9, 0.0, 0.0)), &[]).is_some());
    }
}
