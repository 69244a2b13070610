//! Counter-based random numbers for the Brownian kicks: a pure function of (seed, robot, step,
//! component), so the result does not depend on the order in which threads run, and the GPU
//! (shaders/swarm.wgsl, `noise_u32`) and the CPU draw the same integers bit for bit.
//!
//! The mixer is Wellons' "lowbias32" integer hash (bias 0.17 in his avalanche measure),
//! chained over the four keys; Box-Muller turns pairs of uniforms into normals.

/// Wellons' lowbias32 hash.
pub fn lowbias32(mut x: u32) -> u32 {
    x ^= x >> 16;
    x = x.wrapping_mul(0x7feb_352d);
    x ^= x >> 15;
    x = x.wrapping_mul(0x846c_a68b);
    x ^= x >> 16;
    x
}

/// 32 random bits for component `k` of `robot` at `step`, for run `seed`.
pub fn noise_u32(seed: u64, robot: u32, step: u32, k: u32) -> u32 {
    let (lo, hi) = (seed as u32, (seed >> 32) as u32);
    let a = lowbias32(step.wrapping_mul(8).wrapping_add(k));
    let b = lowbias32(robot ^ a);
    let c = lowbias32(hi ^ b);
    lowbias32(lo ^ c)
}

/// A uniform in (0, 1) from the top 24 bits (exact in float32 too).
pub fn unit_open(bits: u32) -> f64 {
    ((bits >> 8) as f64 + 0.5) * (1.0 / 16_777_216.0)
}

/// Standard normals `2 pair` and `2 pair + 1` for `robot` at `step` (Box-Muller on uniforms
/// `2 pair`, `2 pair + 1`).
pub fn normal_pair(seed: u64, robot: u32, step: u32, pair: u32) -> [f64; 2] {
    let u1 = unit_open(noise_u32(seed, robot, step, 2 * pair));
    let u2 = unit_open(noise_u32(seed, robot, step, 2 * pair + 1));
    let r = (-2.0 * u1.ln()).sqrt();
    let a = 2.0 * std::f64::consts::PI * u2;
    [r * a.cos(), r * a.sin()]
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normals_have_unit_variance_and_keys_decorrelate() {
        let n = 200_000u32;
        let (mut s1, mut s2, mut cross) = (0.0, 0.0, 0.0);
        for i in 0..n {
            let [a, b] = normal_pair(7, i, 3, 0);
            let [c, _] = normal_pair(7, i, 4, 0);
            s1 += a;
            s2 += a * a + b * b;
            cross += a * c;
        }
        let nf = n as f64;
        // Standard errors: 1/sqrt(n) for the mean and the correlation, sqrt(2/n) for the
        // variance (about 0.0022, 0.0032); 5 sigma bounds.
        assert!((s1 / nf).abs() < 5.0 / nf.sqrt(), "mean {}", s1 / nf);
        assert!(
            (s2 / (2.0 * nf) - 1.0).abs() < 5.0 * (1.0 / nf).sqrt(),
            "variance {}",
            s2 / (2.0 * nf)
        );
        assert!(
            (cross / nf).abs() < 5.0 / nf.sqrt(),
            "step correlation {}",
            cross / nf
        );
    }
}
