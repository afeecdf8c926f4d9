//! Form factors against closed-form configuration factors (Howell, "A Catalog of Radiation
//! Heat Transfer Configuration Factors", 3rd ed.), for every visibility method, aggregated
//! from elements to surfaces by area weighting.

mod common;

use common::node_factors;
use hemibake::geometry::configuration::{
    parallel_offset_rectangles, parallel_rectangles, perpendicular_rectangles,
};
use hemibake::params::Method;
use hemibake::scenes;

/// The target of issue 3 at N = 512 with elements ≤ 0.05.
const TARGET: f64 = 0.002;

#[test]
fn closed_forms_are_the_catalog_values() {
    assert!((parallel_rectangles(1.0, 1.0, 1.0) - 0.19982).abs() < 1e-5);
    assert!((perpendicular_rectangles(1.0, 1.0, 1.0) - 0.20004).abs() < 1e-5);
    // The general parallel formula reduces to C-11 for opposed rectangles.
    for d in [0.5, 1.0, 2.0] {
        let g = parallel_offset_rectangles([0.0, 1.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], d);
        assert!((g - parallel_rectangles(1.0, 1.0, d)).abs() < 1e-12, "{g}");
    }
}

fn check(what: &str, got: f64, exact: f64, tol: f64) {
    // Printed for `cargo test -- --nocapture`: the measured errors quoted in the README.
    eprintln!(
        "{what}: {got:.6} vs exact {exact:.6}, error {:+.1e}",
        got - exact
    );
    assert!(
        (got - exact).abs() <= tol,
        "{what}: {got:.6} vs exact {exact:.6}"
    );
}

#[test]
fn parallel_opposed_squares() {
    for d in [0.5, 1.0, 2.0] {
        let exact = parallel_rectangles(1.0, 1.0, d);
        for m in Method::ALL {
            let f = node_factors(&scenes::parallel_squares(d), m, 512, 0.05, &["source"]);
            check(
                &format!("{m}, d = {d}"),
                f.get("source", "receiver"),
                exact,
                TARGET,
            );
        }
    }
}

#[test]
fn perpendicular_squares_with_a_common_edge() {
    let exact = perpendicular_rectangles(1.0, 1.0, 1.0);
    for m in Method::ALL {
        let f = node_factors(&scenes::perpendicular_squares(), m, 512, 0.05, &["source"]);
        check(&format!("{m}"), f.get("source", "receiver"), exact, TARGET);
    }
}

#[test]
fn small_element_under_a_coaxial_disk() {
    // Howell B-13: F = r² / (h² + r²). The 256-gon's area is short of the disk's by
    // (2π/256)²/6 ≈ 1e-4 relative, inside the target.
    let (r, h) = (0.5, 1.0);
    let exact = r * r / (h * h + r * r);
    for m in Method::ALL {
        let f = node_factors(
            &scenes::element_under_disk(0.01, r, h, 256),
            m,
            512,
            0.0,
            &["source"],
        );
        check(&format!("{m}"), f.get("source", "disk"), exact, TARGET);
    }
}

#[test]
fn a_blocker_halfway_lowers_the_factor_to_the_inclusion_exclusion_value() {
    let (d, s) = (1.0, 0.5);
    let source = [0.0, 1.0, 0.0, 1.0];
    let receiver = [-s, 1.0 + s, -s, 1.0 + s];
    let blocker = [0.5 - s / 2.0, 0.5 + s / 2.0, 0.5 - s / 2.0, 0.5 + s / 2.0];
    let unblocked = parallel_offset_rectangles(source, receiver, d);
    let to_blocker = parallel_offset_rectangles(source, blocker, d / 2.0);
    for m in Method::ALL {
        let f = node_factors(
            &scenes::blocked_parallel_squares(d, s),
            m,
            512,
            0.05,
            &["source"],
        );
        check(
            &format!("{m}: to the receiver"),
            f.get("source", "receiver"),
            unblocked - to_blocker,
            0.003,
        );
        check(
            &format!("{m}: to the blocker"),
            f.get("source", "blocker"),
            to_blocker,
            0.003,
        );
    }
}

#[test]
fn rows_of_a_closed_cube_sum_to_one() {
    for m in Method::ALL {
        let f = node_factors(&scenes::closed_cube(0.5, 1.0), m, 256, 0.25, &[]);
        for i in 0..f.mesh.elements.len() {
            let s = f.elements.row_sum(i);
            assert!((s - 1.0).abs() < 1e-3, "{m}: row {i} sums to {s}");
        }
        // Opposite faces of the unit cube: C-11 with a = b = c = 1.
        check(
            &format!("{m}: x0 → x1"),
            f.get("x0", "x1"),
            parallel_rectangles(1.0, 1.0, 1.0),
            0.01,
        );
    }
}

#[test]
fn the_four_methods_agree_where_nothing_overlaps() {
    // No polygon splits another in these scenes, so every method draws the same polygons with
    // the same coverage rule: the same pixels, hence the same sums to rounding. At N = 4096
    // the bit buffer reads its runs from the rows' polynomials (`hemicube::FIT_FROM`), the
    // others from the tables; below it, the bit buffer reads the tables' left halves only.
    const { assert!(hemibake::hemicube::FIT_FROM <= 4096) };
    for (name, spec, n, size) in [
        ("cube", scenes::closed_cube(0.5, 1.0), 128, 0.2),
        ("parallel", scenes::parallel_squares(1.0), 128, 0.2),
        ("cube", scenes::closed_cube(0.5, 1.0), 4096, 0.5),
    ] {
        let reference = node_factors(&spec, Method::Zbuffer, n, size, &[]).elements;
        for m in [
            Method::Bitbuffer,
            Method::BspFrontToBack,
            Method::BspBackToFront,
        ] {
            let f = node_factors(&spec, m, n, size, &[]).elements;
            assert_eq!(
                f.row_offsets, reference.row_offsets,
                "{name}: {m} covers other receivers"
            );
            assert_eq!(
                f.columns, reference.columns,
                "{name}: {m} covers other receivers"
            );
            for (a, b) in f.values.iter().zip(&reference.values) {
                assert!((a - b).abs() <= 1e-12, "{name}: {m}: {a} vs {b}");
            }
        }
    }
}
