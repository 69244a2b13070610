//! Tests of `fieldmap`.

use super::*;
use crate::physics::MagnetizationModel;
use crate::rng::SplitMix64;

#[test]
fn a_map_takes_a_sixteenth_per_chunk_within_the_bounds() {
    let mi = 1 << 20;
    // 1024 x 1024: four chunks of the smallest default, not one of 1 Mi points.
    assert_eq!(default_map_chunk(1024 * 1024, mi), MIN_MAP_CHUNK_POINTS);
    // 4096 x 4096: sixteen of 1 Mi; 8192 x 8192: the engine's largest.
    assert_eq!(default_map_chunk(4096 * 4096, mi), mi);
    assert_eq!(default_map_chunk(8192 * 8192, mi), mi);
    assert_eq!(default_map_chunk(3000 * 3000, mi), 3000 * 3000 / MAP_CHUNKS);
    // A small map, or an engine allowing less than the smallest default: the engine's.
    assert_eq!(default_map_chunk(64 * 64, mi), MIN_MAP_CHUNK_POINTS);
    assert_eq!(default_map_chunk(1024 * 1024, 65_536), 65_536);
    assert_eq!(default_map_chunk(0, 0), 0);
}

/// A float32 of random sign and magnitude over 10^-12..10^1 (T and T/m of a field map),
/// now and then an exact zero, a negative zero, a subnormal, an infinity or a NaN.
fn value(rng: &mut SplitMix64) -> f32 {
    match rng.next_u64() % 40 {
        0 => 0.0,
        1 => -0.0,
        2 => f32::from_bits(1 + (rng.next_u64() % 1000) as u32),
        3 => f32::INFINITY,
        4 => f32::NAN,
        _ => {
            let sign = if rng.unit() < 0.5 { -1.0 } else { 1.0 };
            (sign * 10f64.powf(-12.0 + 13.0 * rng.unit())) as f32
        }
    }
}

/// The record path (float32 as it is) writes the channels of the sample path (widened to
/// f64 and narrowed back) bit for bit, for every quantity in any order, with and without
/// the GPU's derived values; NaN where the sample path writes NaN.
#[test]
fn record_channels_are_the_sample_channels() {
    let mut rng = SplitMix64::fresh("record channels");
    let robot = RobotModel {
        volume: 6.5e-11,
        model: MagnetizationModel::SaturatedAligned { ms: 1e6 },
    };
    let sets: [&[Quantity]; 6] = [
        &[Quantity::B],
        &[Quantity::Jacobian],
        &[Quantity::B, Quantity::Jacobian],
        &[
            Quantity::B,
            Quantity::Jacobian,
            Quantity::Grad,
            Quantity::Force,
        ],
        &[Quantity::Force, Quantity::B, Quantity::Grad],
        &[Quantity::Grad, Quantity::Jacobian],
    ];
    for n in 0..4000 {
        let r: GpuFieldValue = std::array::from_fn(|_| value(&mut rng));
        let d: GpuDerivedValue = std::array::from_fn(|_| value(&mut rng));
        let sample = to_sample(&r);
        assert!(
            b_channels(&r)[3].to_bits() == (sample.magnitude() as f32).to_bits()
                || sample.magnitude().is_nan(),
            "record {n}: {r:?}"
        );
        for qs in sets {
            let ch: usize = qs.iter().map(|q| q.channels().len()).sum();
            for derived in [None, Some(&d)] {
                let (mut fast, mut slow) = (vec![7f32; ch], vec![7f32; ch]);
                write_record_channels(&r, derived, qs, &robot, &mut fast);
                write_channels(&sample, derived, qs, &robot, &mut slow);
                for (c, (a, b)) in fast.iter().zip(&slow).enumerate() {
                    assert!(
                        a.to_bits() == b.to_bits() || (a.is_nan() && b.is_nan()),
                        "record {n} {r:?}, {qs:?}, derived {}: channel {c} {a} against {b}",
                        derived.is_some()
                    );
                }
            }
        }
    }
}
