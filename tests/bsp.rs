//! The BSP tree: well-formed on real and random scenes, and its traversal order is a true
//! visibility order (checked by casting rays).

mod common;

use std::ops::ControlFlow;

use glam::DVec3;
use hemibake::bsp::{build, Bsp, Order, SplitHeuristic};
use hemibake::mesh::{subdivide, MeshParams};
use hemibake::scenes;
use proptest::prelude::*;

fn cornell_polygons(element_size: f64) -> Vec<(Vec<DVec3>, DVec3)> {
    polygons(&scenes::cornell_box(), element_size)
}

/// A scene's faces as BSP input, centred near the origin.
fn polygons(spec: &scenes::SceneSpec, element_size: f64) -> Vec<(Vec<DVec3>, DVec3)> {
    let scene = common::load(&spec.to_glb()).unwrap();
    let mesh = subdivide(
        &scene,
        &MeshParams::resolve(Some(element_size), Some(0.0), 1.0).unwrap(),
    )
    .unwrap();
    let b = scene.bounds();
    let centre = (b.min + b.max) / 2.0;
    (0..mesh.faces.len())
        .map(|f| {
            (
                mesh.face_corners(f).map(|p| p - centre).to_vec(),
                mesh.faces[f].normal,
            )
        })
        .collect()
}

/// Distance along the ray to the convex polygon, if it hits.
fn hit(origin: DVec3, dir: DVec3, poly: &[DVec3]) -> Option<f64> {
    let n = (poly[1] - poly[0]).cross(poly[2] - poly[0]);
    let denom = n.dot(dir);
    if denom.abs() < 1e-15 {
        return None;
    }
    let t = n.dot(poly[0] - origin) / denom;
    if t <= 1e-12 {
        return None;
    }
    let p = origin + dir * t;
    let k = poly.len();
    let signs: Vec<f64> = (0..k)
        .map(|i| (poly[(i + 1) % k] - poly[i]).cross(p - poly[i]).dot(n))
        .collect();
    (signs.iter().all(|&s| s >= 0.0) || signs.iter().all(|&s| s <= 0.0)).then_some(t)
}

/// For rays from `eye`, the nearest fragment hit must come first in front-to-back order and
/// last in back-to-front order, among the fragments the ray hits.
fn assert_visibility_order(bsp: &Bsp, eye: DVec3, rays: usize) {
    let mut stack = Vec::new();
    for order in [Order::FrontToBack, Order::BackToFront] {
        let mut rank = vec![0usize; bsp.fragments.len()];
        let mut k = 0;
        bsp.traverse(
            eye,
            order,
            &mut stack,
            |_| false,
            |f| {
                let index = (f as *const _ as usize - bsp.fragments.as_ptr() as usize)
                    / std::mem::size_of_val(f);
                rank[index] = k;
                k += 1;
                ControlFlow::Continue(())
            },
        );
        assert_eq!(k, bsp.fragments.len(), "every fragment is visited once");
        for r in 0..rays {
            // Directions spread over the sphere (a Fibonacci lattice).
            let z = 1.0 - 2.0 * (r as f64 + 0.5) / rays as f64;
            let phi = r as f64 * 2.399_963_229_728_653;
            let dir = DVec3::new(
                (1.0 - z * z).sqrt() * phi.cos(),
                (1.0 - z * z).sqrt() * phi.sin(),
                z,
            );
            let mut hits: Vec<(f64, usize)> = bsp
                .fragments
                .iter()
                .enumerate()
                .filter_map(|(i, f)| hit(eye, dir, bsp.fragment_points(f)).map(|t| (t, i)))
                .collect();
            if hits.len() < 2 {
                continue;
            }
            hits.sort_by(|a, b| a.0.total_cmp(&b.0));
            // Skip rays that graze two fragments at (nearly) the same distance: an edge.
            if hits[1].0 - hits[0].0 < 1e-9 {
                continue;
            }
            let nearest = rank[hits[0].1];
            let ranks = hits.iter().map(|h| rank[h.1]);
            match order {
                Order::FrontToBack => assert_eq!(ranks.min(), Some(nearest), "ray {r}: {dir}"),
                Order::BackToFront => assert_eq!(ranks.max(), Some(nearest), "ray {r}: {dir}"),
            }
        }
    }
}

#[test]
fn the_cornell_box_tree_is_well_formed_and_orders_visibility() {
    let polys = cornell_polygons(0.08);
    for heuristic in [SplitHeuristic::default(), SplitHeuristic::First] {
        let bsp = build(&polys, heuristic);
        bsp.assert_well_formed().unwrap();
        assert!(bsp.fragments.len() >= polys.len());
        eprintln!(
            "{heuristic:?}: {} polygons → {} fragments, depth {}",
            polys.len(),
            bsp.fragments.len(),
            bsp.depth
        );
        for eye in [
            DVec3::ZERO,
            DVec3::new(-0.2, -0.2, 0.1),
            DVec3::new(0.1, 0.25, -0.2),
        ] {
            assert_visibility_order(&bsp, eye, 400);
        }
    }
}

#[test]
fn the_heuristic_splits_no_more_and_is_shallower_than_the_first_plane() {
    let polys = cornell_polygons(0.05);
    let sampled = build(&polys, SplitHeuristic::default());
    let first = build(&polys, SplitHeuristic::First);
    // Measured: 3696 fragments at depth 9, against 3716 at depth 13 for the first plane.
    assert!(
        sampled.fragments.len() <= first.fragments.len(),
        "{} vs {}",
        sampled.fragments.len(),
        first.fragments.len()
    );
    assert!(
        sampled.depth < first.depth,
        "{} vs {}",
        sampled.depth,
        first.depth
    );
    assert!(
        sampled.fragments.len() as f64 <= 1.05 * polys.len() as f64,
        "few splits"
    );
}

#[test]
fn the_validator_catches_a_fragment_on_the_wrong_side() {
    let polys = cornell_polygons(0.2);
    let mut bsp = build(&polys, SplitHeuristic::default());
    bsp.assert_well_formed().unwrap();
    // Flip the root's plane: its front subtree now lies behind it.
    let root = bsp.root as usize;
    bsp.nodes[root].plane.normal = -bsp.nodes[root].plane.normal;
    bsp.nodes[root].plane.offset = -bsp.nodes[root].plane.offset;
    assert!(bsp.assert_well_formed().unwrap_err().contains("wrong side"));
}

#[test]
fn culling_skips_whole_subtrees_and_only_those() {
    let polys = cornell_polygons(0.1);
    let bsp = build(&polys, SplitHeuristic::default());
    let mut stack = Vec::new();
    let mut visited = vec![false; bsp.fragments.len()];
    // Cull subtrees lying wholly at x < 0: what is skipped must lie there.
    bsp.traverse(
        DVec3::ZERO,
        Order::FrontToBack,
        &mut stack,
        |node| node.bounds.max.x < 0.0,
        |f| {
            let index = (f as *const _ as usize - bsp.fragments.as_ptr() as usize)
                / std::mem::size_of_val(f);
            visited[index] = true;
            ControlFlow::Continue(())
        },
    );
    let skipped: Vec<usize> = (0..visited.len()).filter(|&i| !visited[i]).collect();
    for i in skipped {
        assert!(
            bsp.fragment_points(&bsp.fragments[i])
                .iter()
                .all(|p| p.x < 0.0),
            "fragment {i}"
        );
    }
    let mut count = 0;
    bsp.traverse(
        DVec3::ZERO,
        Order::BackToFront,
        &mut stack,
        |_| true,
        |_| {
            count += 1;
            ControlFlow::Continue(())
        },
    );
    assert_eq!(count, 0, "culling the root skips everything");
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 48, rng_seed: proptest::test_runner::RngSeed::Fixed(3), ..ProptestConfig::default() })]

    /// Random triangle soups (intersecting, overlapping, any orientation) give well-formed
    /// trees whose traversal is a visibility order.
    #[test]
    fn random_soups_build_valid_trees(
        tris in proptest::collection::vec(proptest::array::uniform3(proptest::array::uniform3(-1.0f64..1.0)), 2..40),
        eye in proptest::array::uniform3(-1.5f64..1.5),
    ) {
        let polys: Vec<(Vec<DVec3>, DVec3)> = tris
            .iter()
            .map(|t| t.map(DVec3::from))
            .filter_map(|t| hemibake::geometry::triangle_normal(&t).map(|n| (t.to_vec(), n)))
            .collect();
        let bsp = build(&polys, SplitHeuristic::default());
        prop_assert!(bsp.assert_well_formed().is_ok(), "{:?}", bsp.assert_well_formed());
        assert_visibility_order(&bsp, DVec3::from(eye), 200);
    }
}

/// A cancel during the build (issue 16) ends it within a few hundred nodes, with no tree.
#[test]
fn a_cancelled_build_stops_at_once() {
    use hemibake::bsp::build_cancellable;
    use std::sync::atomic::{AtomicUsize, Ordering};
    // The hall's columns and statue make thousands of nodes.
    let polys = polygons(&scenes::hall(2), 2.0);
    let full = build(&polys, SplitHeuristic::default());
    let asked = AtomicUsize::new(0);
    let cancelled = || asked.fetch_add(1, Ordering::Relaxed) >= 1;
    assert!(build_cancellable(&polys, SplitHeuristic::default(), 0.0, &cancelled).is_none());
    // Asked once at the root, then every 256 nodes (and at the root of each subtree built
    // side by side, which stops as soon as any of them is told): the second look stops it,
    // and the threads' first looks are all that can come after.
    let asked = asked.load(Ordering::Relaxed);
    assert!(
        (2..=2 + rayon::current_num_threads()).contains(&asked),
        "asked {asked} times"
    );
    assert!(full.nodes.len() > 512, "{} nodes", full.nodes.len());
}
