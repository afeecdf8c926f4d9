//! Reciprocity `A_a F_ab = A_b F_ba` between surfaces, and the invariants of every row.

mod common;

use common::{node_factors, NodeFactors};
use hemibake::params::Method;
use hemibake::scenes;

/// Relative reciprocity defect of every ordered pair of nodes with F > 1%.
fn defects(f: &NodeFactors) -> Vec<(String, String, f64)> {
    let k = f.names.len();
    let mut area = vec![0.0; k];
    for e in &f.mesh.elements {
        let t = &f.scene.triangles[e.triangle as usize];
        let name = &f.scene.surfaces[t.surface as usize].node_name;
        area[f.names.iter().position(|n| n == name).unwrap()] += e.area;
    }
    let mut out = Vec::new();
    for a in 0..k {
        for b in 0..k {
            let (ab, ba) = (area[a] * f.matrix[a][b], area[b] * f.matrix[b][a]);
            if f.matrix[a][b] > 0.01 {
                out.push((
                    f.names[a].clone(),
                    f.names[b].clone(),
                    (ab - ba).abs() / (0.5 * (ab + ba)),
                ));
            }
        }
    }
    out
}

fn worst(d: &[(String, String, f64)]) -> f64 {
    d.iter().map(|x| x.2).fold(0.0, f64::max)
}

fn assert_rows_are_sane(f: &NodeFactors, what: &str) {
    for i in 0..f.elements.rows {
        assert!(
            f.elements.row(i).all(|(_, v)| v > 0.0 && v.is_finite()),
            "{what}: row {i}"
        );
        assert!(
            f.elements.row_sum(i) <= 1.0 + 1e-12,
            "{what}: row {i} sums to {}",
            f.elements.row_sum(i)
        );
    }
}

#[test]
fn the_cube_is_reciprocal_to_within_the_pixel_size() {
    // In the cube every element pair is symmetric under the cube's symmetries, so centroid
    // sampling errs alike both ways and what remains is pixel discretisation, which falls
    // like 1/N (bound 0.05 / N). With every hemicube turned by the same generic angle the
    // pixels err alike both ways too: measured 1.2e-14 at N = 64, 2.6e-14 at 256, 4.4e-15 at
    // 1024 (axis-aligned hemicubes gave 3.5e-4, 1.1e-4, 3.1e-5).
    let spec = scenes::closed_cube(0.5, 1.0);
    let mut last = f64::INFINITY;
    for n in [64, 256, 1024] {
        let f = node_factors(&spec, Method::Bitbuffer, n, 0.125, &[]);
        assert_rows_are_sane(&f, "cube");
        let d = worst(&defects(&f));
        assert!(d <= 0.05 / n as f64, "N = {n}: defect {d:e}");
        // Rounding is all that is left when the sampling errs alike both ways.
        assert!(
            d < last || d < 1e-12,
            "N = {n}: the defect does not fall with resolution"
        );
        last = d;
    }
}

#[test]
fn the_cornell_box_is_reciprocal_where_centroid_sampling_allows() {
    // Two error sources. Pixels: a small surface covers few pixels, and its edge pixels are
    // a fraction ~1/(N √Ω) of them; the light (Ω small) gives the worst, 4.2% at N = 64. Bound
    // 3/N for surfaces that do not touch (measured worst: 4.2e-2 at N = 64, 8.9e-3 at 256).
    // Centroid sampling: a floor element half under a block sees the block's side from its
    // centroid as if it were the whole element; this does not fall with N (4.3% for
    // floor ↔ short_block at element size 0.06, at both N; 0.7% at element size 0.03). Bound
    // 5% for the surfaces in contact at this element size.
    let touching = |a: &str, b: &str| {
        let pair = |x: &str, y: &str| (a == x && b == y) || (a == y && b == x);
        pair("floor", "short_block") || pair("floor", "tall_block")
    };
    for n in [64, 256] {
        let f = node_factors(&scenes::cornell_box(), Method::Bitbuffer, n, 0.06, &[]);
        assert_rows_are_sane(&f, "cornell");
        for (a, b, d) in defects(&f) {
            let bound = if touching(&a, &b) {
                0.05
            } else {
                3.0 / n as f64
            };
            assert!(d <= bound, "N = {n}: {a} → {b}: defect {d:e}");
        }
    }
}
