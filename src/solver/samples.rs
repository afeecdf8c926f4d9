//! Hemicube sample points on a shooting patch, and the per-shot rotation angles.

use glam::DVec3;

use crate::mesh::Mesh;

/// The hemicube positions of patch `p` for `n²` samples, each with the normal its hemicube
/// faces along, in `out`: on a triangle patch the centroids of [`sample_points`] with the
/// patch's normal; on a cluster its anchor for one sample, else up to `n²` of its faces, one
/// per cell of an `n × n` stratification of equal area along its two longest extents (the
/// face nearest each cell's centroid, with that face's own normal, so a curved cluster is
/// sampled where it faces). Cells hold about equal areas, so samples average with equal
/// weights.
pub fn patch_samples(mesh: &Mesh, p: usize, n: usize, out: &mut Vec<(DVec3, DVec3)>) {
    out.clear();
    let patch = &mesh.patches[p];
    match patch.corners {
        Some(corners) => each_sample_point(&corners, n, |x| out.push((x, patch.normal))),
        None if n == 1 => out.push((patch.anchor, patch.anchor_normal)),
        None => {
            let faces = &mesh.faces[mesh.patch_faces(p)];
            let bounds: crate::geometry::Aabb = faces.iter().map(|f| f.centroid).collect();
            let extent = bounds.max - bounds.min;
            // The two axes of the largest extent: n strips of equal area along the first,
            // each cut into n runs of equal area along the second.
            let mut axes = [DVec3::X, DVec3::Y, DVec3::Z];
            axes.sort_by(|a, b| b.dot(extent).total_cmp(&a.dot(extent)));
            let mut order: Vec<usize> = (0..faces.len()).collect();
            let along = |axis: DVec3, order: &mut [usize]| {
                order.sort_by(|&a, &b| {
                    axis.dot(faces[a].centroid)
                        .total_cmp(&axis.dot(faces[b].centroid))
                })
            };
            along(axes[0], &mut order);
            for strip in equal_area(faces, &order, n) {
                let mut run: Vec<usize> = order[strip].to_vec();
                along(axes[1], &mut run);
                for r in equal_area(faces, &run, n) {
                    out.push(nearest(faces, &run[r]));
                }
            }
        }
    }
}

/// Cuts `order` into at most `n` consecutive runs of about equal area (fewer when there
/// are fewer faces than runs).
fn equal_area(
    faces: &[crate::mesh::Face],
    order: &[usize],
    n: usize,
) -> Vec<std::ops::Range<usize>> {
    let total: f64 = order.iter().map(|&f| faces[f].area).sum();
    let mut runs = Vec::with_capacity(n);
    let (mut start, mut area) = (0, 0.0);
    for (k, &f) in order.iter().enumerate() {
        area += faces[f].area;
        if area >= total * (runs.len() + 1) as f64 / n as f64 || k + 1 == order.len() {
            runs.push(start..k + 1);
            start = k + 1;
        }
    }
    runs
}

/// The centroid and normal of the face of `run` nearest the run's area-weighted centroid.
fn nearest(faces: &[crate::mesh::Face], run: &[usize]) -> (DVec3, DVec3) {
    let area: f64 = run.iter().map(|&f| faces[f].area).sum();
    let c = run
        .iter()
        .map(|&f| faces[f].centroid * faces[f].area)
        .sum::<DVec3>()
        / area;
    let f = run
        .iter()
        .map(|&f| &faces[f])
        .min_by(|a, b| {
            a.centroid
                .distance_squared(c)
                .total_cmp(&b.centroid.distance_squared(c))
        })
        .expect("runs are not empty");
    (f.centroid, f.normal)
}

/// The centroids of the `n²` congruent sub-triangles of `t` (n per edge): equal-area samples
/// of the patch, so their form factors average with equal weights.
pub fn sample_points(t: &[DVec3; 3], n: usize, out: &mut Vec<DVec3>) {
    out.clear();
    each_sample_point(t, n, |x| out.push(x));
}

/// Calls `each` with the points of [`sample_points`], in the same order, allocating nothing.
fn each_sample_point(t: &[DVec3; 3], n: usize, mut each: impl FnMut(DVec3)) {
    let (a, u, v) = (t[0], t[1] - t[0], t[2] - t[0]);
    let at = |i: f64, j: f64| a + u * (i / n as f64) + v * (j / n as f64);
    for i in 0..n {
        for j in 0..n - i {
            each(at(i as f64 + 1.0 / 3.0, j as f64 + 1.0 / 3.0));
            if i + j + 2 <= n {
                each(at(i as f64 + 2.0 / 3.0, j as f64 + 2.0 / 3.0));
            }
        }
    }
}

/// SplitMix64 (Steele, Lea and Flood 2014): a tiny, well-mixed hash of (seed, counter), so a
/// shot's rotation depends only on the seed and the shot, not on threads or timing.
pub(crate) fn splitmix(mut x: u64) -> u64 {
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
