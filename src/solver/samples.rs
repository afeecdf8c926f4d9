//! Hemicube sample points on a shooting patch, and the per-shot rotation angles.

use glam::DVec3;

/// The centroids of the `n²` congruent sub-triangles of `t` (n per edge): equal-area samples
/// of the patch, so their form factors average with equal weights.
pub fn sample_points(t: &[DVec3; 3], n: usize, out: &mut Vec<DVec3>) {
    out.clear();
    let (a, u, v) = (t[0], t[1] - t[0], t[2] - t[0]);
    let at = |i: f64, j: f64| a + u * (i / n as f64) + v * (j / n as f64);
    for i in 0..n {
        for j in 0..n - i {
            out.push(at(i as f64 + 1.0 / 3.0, j as f64 + 1.0 / 3.0));
            if i + j + 2 <= n {
                out.push(at(i as f64 + 2.0 / 3.0, j as f64 + 2.0 / 3.0));
            }
        }
    }
}

/// SplitMix64 (Steele, Lea and Flood 2014): a tiny, well-mixed hash of (seed, counter), so a
/// shot's rotation depends only on the seed and the shot, not on threads or timing.
fn splitmix(mut x: u64) -> u64 {
    x = x.wrapping_add(0x9E37_79B9_7F4A_7C15);
    x = (x ^ (x >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    x = (x ^ (x >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    x ^ (x >> 31)
}

/// Rotation about the normal, in [0, 2π), of sample `sample` of shot `shot`.
pub fn rotation(seed: u64, shot: u64, sample: usize) -> f64 {
    let h = splitmix(splitmix(seed ^ splitmix(shot)) ^ sample as u64);
    (h >> 11) as f64 / (1u64 << 53) as f64 * std::f64::consts::TAU
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::triangle_centroid;

    #[test]
    fn samples_are_n_squared_and_average_to_the_centroid() {
        let t = [
            DVec3::ZERO,
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(0.5, 1.5, 0.3),
        ];
        let mut pts = Vec::new();
        for n in 1..=8 {
            sample_points(&t, n, &mut pts);
            assert_eq!(pts.len(), n * n);
            let mean = pts.iter().sum::<DVec3>() / pts.len() as f64;
            assert!((mean - triangle_centroid(&t)).length() < 1e-12);
        }
    }

    #[test]
    fn rotations_are_deterministic_and_spread() {
        assert_eq!(rotation(3, 10, 0), rotation(3, 10, 0));
        assert_ne!(rotation(3, 10, 0), rotation(3, 11, 0));
        assert_ne!(rotation(3, 10, 0), rotation(4, 10, 0));
        let mean: f64 = (0..10_000).map(|s| rotation(1, s, 0)).sum::<f64>() / 10_000.0;
        assert!((mean - std::f64::consts::PI).abs() < 0.05, "{mean}");
    }
}
