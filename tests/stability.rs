//! Hard cases stay numerically stable, for every method: slivers, degenerate input, z-fighting,
//! polygons crossing or touching the shooter, scale and translation, reflectance near and at
//! 1, extreme emission, the largest resolution, random scenes (seeded property tests) and an
//! allocation bound on damaged files.

mod common;

use std::alloc::{GlobalAlloc, Layout, System};
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::Arc;

use common::{load, solve_spec};
use glam::DVec3;
use hemibake::hemicube::DeltaTable;
use hemibake::mesh::{subdivide, Mesh, MeshParams};
use hemibake::params::Method;
use hemibake::scene::Scene;
use hemibake::scenes::{self, Facing, SceneSpec};
use hemibake::solver::StopReason;
use hemibake::visibility::{element_rows, FormFactorMatrix, VisScene, Workspaces};
use proptest::prelude::*;

/// Counts the bytes this test binary holds and the most it ever held.
struct Counting;

static HELD: AtomicUsize = AtomicUsize::new(0);
static PEAK: AtomicUsize = AtomicUsize::new(0);

unsafe impl GlobalAlloc for Counting {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let p = unsafe { System.alloc(layout) };
        if !p.is_null() {
            let now = HELD.fetch_add(layout.size(), Ordering::Relaxed) + layout.size();
            PEAK.fetch_max(now, Ordering::Relaxed);
        }
        p
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) };
        HELD.fetch_sub(layout.size(), Ordering::Relaxed);
    }
}

#[global_allocator]
static ALLOCATOR: Counting = Counting;

/// Tests that measure the peak hold this, so that they do not count each other.
static MEASURING: std::sync::Mutex<()> = std::sync::Mutex::new(());

/// Every element's row with `method` at resolution `n`, each element its own patch.
fn rows(scene: &Scene, element_size: f64, method: Method, n: usize) -> (Mesh, FormFactorMatrix) {
    let mesh = subdivide(
        scene,
        &MeshParams::resolve(Some(element_size), Some(0.0), 1.0).unwrap(),
    )
    .unwrap();
    let vis = VisScene::new(&mesh, Default::default());
    vis.bsp.assert_well_formed().unwrap();
    let ws = Workspaces::new(method, Arc::new(DeltaTable::new(n)), mesh.elements.len());
    let m = element_rows(&mesh, &vis, &ws, &|_| true, &|_| {});
    (mesh, m)
}

/// Finite, non-negative factors; every row at most 1 (the delta form factors sum to 1 within
/// 1e-12, so 1e-9 is rounding's room many times over).
fn assert_sane(m: &FormFactorMatrix, what: &str) {
    for i in 0..m.rows {
        for (j, v) in m.row(i) {
            assert!(v.is_finite() && v >= 0.0, "{what}: F({i} → {j}) = {v}");
        }
        let sum = m.row_sum(i);
        assert!(sum <= 1.0 + 1e-9, "{what}: row {i} sums to {sum}");
    }
}

/// Adds the unit square at z = 0 facing up, as node `name`.
fn add_floor(s: &mut SceneSpec, name: &str, material: usize) {
    s.quads(
        name,
        &[quad(0.0, true)],
        material,
        Facing::Toward([0.5, 0.5, 1.0]),
    );
}

fn quad(z: f64, facing_up: bool) -> [[f64; 3]; 4] {
    let q = [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]];
    if facing_up {
        q
    } else {
        [q[0], q[3], q[2], q[1]]
    }
}

/// A lit floor and ceiling with a sliver of aspect `aspect` as occluder between them, and two
/// more as emitter (in the ceiling's plane) and receiver (on the floor).
fn sliver_scene(aspect: f64) -> SceneSpec {
    let mut s = SceneSpec::default();
    let white = s.material("white", [0.7; 3], [0.0; 3]);
    let lamp = s.material("lamp", [0.5; 3], [1.0; 3]);
    add_floor(&mut s, "floor", white);
    s.quads(
        "ceiling",
        &[quad(1.0, false)],
        white,
        Facing::Toward([0.5, 0.5, 0.0]),
    );
    let w = 1.0 / aspect;
    let sliver = |z: f64, x: f64| vec![[x, 0.1, z], [x + w, 0.1, z], [x + w / 2.0, 0.9, z]];
    s.triangles("occluder", sliver(0.5, 0.5), vec![0, 1, 2], white);
    s.triangles("emitter", sliver(0.999, 0.3), vec![0, 2, 1], lamp);
    s.triangles("receiver", sliver(0.001, 0.7), vec![0, 1, 2], white);
    s
}

#[test]
fn slivers_give_finite_non_negative_bounded_rows() {
    for aspect in [1e4, 1e6] {
        let scene = load(&sliver_scene(aspect).to_glb()).unwrap();
        for m in Method::ALL {
            let (_, f) = rows(&scene, 0.25, m, 64);
            assert_sane(&f, &format!("aspect {aspect:e}, {m}"));
        }
        let (_, solved) = solve_spec(&sliver_scene(aspect), &[("element_size", "0.25")]);
        for l in solved.solution.radiosity.iter().flatten() {
            assert!(l.is_finite() && *l >= 0.0);
        }
    }
}

#[test]
fn degenerate_triangles_are_dropped_and_counted_never_nan() {
    let mut s = scenes::parallel_squares(1.0);
    let m = 0;
    // Zero area (a repeated corner), repeated index, collinear corners.
    s.triangles(
        "junk",
        vec![
            [0.2, 0.2, 0.5],
            [0.2, 0.2, 0.5],
            [0.7, 0.3, 0.5],
            [0.1, 0.1, 0.5],
            [0.2, 0.2, 0.5],
            [0.3, 0.3, 0.5],
        ],
        vec![0, 1, 2, 3, 3, 4, 3, 4, 5],
        m,
    );
    let scene = load(&s.to_glb()).unwrap();
    assert_eq!(scene.dropped.total(), 3, "{:?}", scene.dropped);
    let (_, solved) = solve_spec(&s, &[("element_size", "0.25"), ("resolution", "32")]);
    assert!(solved
        .solution
        .radiosity
        .iter()
        .flatten()
        .all(|l| l.is_finite()));
}

/// Two identical squares in one plane (z-fighting) facing a receiver above them.
fn z_fighting() -> SceneSpec {
    let mut s = SceneSpec::default();
    let white = s.material("white", [0.5; 3], [0.0; 3]);
    add_floor(&mut s, "a", white);
    add_floor(&mut s, "b", white);
    s.quads(
        "top",
        &[quad(1.0, false)],
        white,
        Facing::Toward([0.5, 0.5, 0.0]),
    );
    s
}

#[test]
fn coincident_coplanar_squares_are_never_counted_twice() {
    let scene = load(&z_fighting().to_glb()).unwrap();
    let node = |mesh: &Mesh, j: usize| {
        let t = &scene.triangles[mesh.elements[j].triangle as usize];
        scene.surfaces[t.surface as usize].node_name.clone()
    };
    let mut to_floor = Vec::new();
    for m in Method::ALL {
        let (mesh, f) = rows(&scene, 0.25, m, 128);
        assert_sane(&f, &format!("{m}"));
        let (_, again) = rows(&scene, 0.25, m, 128);
        assert_eq!(f, again, "{m}: not deterministic");
        // From the top, what a and b show together is the one square's factor.
        let tops: Vec<usize> = (0..mesh.elements.len())
            .filter(|&i| node(&mesh, i) == "top")
            .collect();
        let both: f64 = tops
            .iter()
            .map(|&i| {
                f.row(i)
                    .filter(|&(j, _)| node(&mesh, j) != "top")
                    .map(|(_, v)| v)
                    .sum::<f64>()
            })
            .sum();
        to_floor.push(both);
    }
    // Which square wins a pixel may differ by method; their sum may not (1e-12: the same
    // pixels, summed in another order).
    for (k, v) in to_floor.iter().enumerate() {
        assert!(
            (v - to_floor[0]).abs() <= 1e-12 * to_floor[0],
            "{:?} method {k}",
            to_floor
        );
    }
}

#[test]
fn a_polygon_crossing_the_shooters_plane_counts_only_above_it() {
    // A vertical wall through the middle of the floor, reaching 1 below it: the part below
    // must add nothing, so the factor equals that of the wall cut at the floor.
    let wall = |bottom: f64| {
        let mut s = SceneSpec::default();
        let white = s.material("white", [0.5; 3], [0.0; 3]);
        add_floor(&mut s, "floor", white);
        s.quads(
            "wall",
            &[[
                [0.5, 0.0, bottom],
                [0.5, 1.0, bottom],
                [0.5, 1.0, 1.0],
                [0.5, 0.0, 1.0],
            ]],
            white,
            Facing::Toward([0.0, 0.5, 0.5]),
        );
        load(&s.to_glb()).unwrap()
    };
    for m in Method::ALL {
        let (mesh_c, crossing) = rows(&wall(-1.0), 0.0, m, 128);
        let (mesh_u, upper) = rows(&wall(0.0), 0.0, m, 128);
        assert_sane(&crossing, &format!("{m}"));
        // Floor elements come first in both (same triangles); compare each floor row's sum.
        let floor = |mesh: &Mesh| {
            (0..mesh.elements.len())
                .filter(|&i| mesh.elements[i].normal.z > 0.5)
                .collect::<Vec<_>>()
        };
        for (&i, &j) in floor(&mesh_c).iter().zip(&floor(&mesh_u)) {
            let (a, b) = (crossing.row_sum(i), upper.row_sum(j));
            assert!((a - b).abs() <= 1e-9, "{m}: floor element {i}: {a} vs {b}");
            assert!(a.is_finite());
        }
    }
}

#[test]
fn touching_polygons_shared_edges_and_t_junctions_stay_finite() {
    // The shooter touches its neighbours: a shared edge, and a T-junction (a small square
    // meeting the middle of the shooter's edge at right angles).
    let mut s = SceneSpec::default();
    let white = s.material("white", [0.5; 3], [1.0; 3]);
    add_floor(&mut s, "floor", white);
    s.quads(
        "wall",
        &[[
            [0.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [0.0, 1.0, 1.0],
            [0.0, 0.0, 1.0],
        ]],
        white,
        Facing::Toward([1.0, 0.5, 0.5]),
    );
    s.quads(
        "tee",
        &[[
            [0.25, 1.0, 0.0],
            [0.75, 1.0, 0.0],
            [0.75, 1.0, 0.5],
            [0.25, 1.0, 0.5],
        ]],
        white,
        Facing::Toward([0.5, 0.0, 0.5]),
    );
    let scene = load(&s.to_glb()).unwrap();
    for m in Method::ALL {
        // Element size 0: elements touch at corners and edges exactly.
        let (_, f) = rows(&scene, 0.0, m, 256);
        assert_sane(&f, &format!("{m}"));
    }
    let (_, solved) = solve_spec(&s, &[("element_size", "0"), ("force_full", "true")]);
    assert!(solved
        .solution
        .radiosity
        .iter()
        .flatten()
        .all(|l| l.is_finite() && *l >= 0.0));
}

/// `spec` placed by node transforms (f64 in the glTF JSON, unlike f32 positions): turned by a
/// generic rotation, then scaled by `k` and moved by `t` along every axis.
fn placed(spec: &SceneSpec, k: f64, t: f64) -> Vec<u8> {
    let mut b = spec.builder();
    // A rotation by no special angle, so that no edge lands exactly on a pixel centre (where
    // a rounding of 1e-16 would decide between two neighbouring elements).
    let q = glam::DQuat::from_axis_angle(DVec3::new(0.3, -0.5, 0.8).normalize(), 0.7231);
    let nodes = b.json_mut()["nodes"].as_array_mut().unwrap();
    for n in nodes {
        n["rotation"] = serde_json::json!([q.x, q.y, q.z, q.w]);
        n["scale"] = serde_json::json!([k, k, k]);
        n["translation"] = serde_json::json!([t, t, t]);
    }
    b.to_glb()
}

#[test]
fn form_factors_do_not_drift_with_scale_or_position() {
    // Scale and translation change f64 world coordinates by relative rounding (2.2e-16 of
    // each coordinate's magnitude). The hemicube works in coordinates centred on the scene,
    // so the error relative to the scene's size is at most ~2.2e-16 × (|offset| / size), so
    // 2.2e-11 at an offset of 1e5 for a unit scene; a factor moves by that relative amount
    // unless an edge passes within that distance of a pixel centre (the generic rotation makes
    // that improbable). So 1e-9 relative holds with room.
    let base = scenes::blocked_parallel_squares(1.0, 0.5);
    let run = |k: f64, t: f64, m: Method| {
        let scene = load(&placed(&base, k, t)).unwrap();
        // 0.3, not a power of two: an edge exactly at the element size would split or not by
        // rounding of the scaled coordinates, changing the mesh rather than the factors.
        let (_, f) = rows(&scene, 0.3 * k, m, 128);
        f
    };
    for m in Method::ALL {
        let reference = run(1.0, 0.0, m);
        let mut worst: f64 = 0.0;
        for (k, t) in [(1e-4, 0.0), (1e4, 0.0), (1.0, 1e5)] {
            let f = run(k, t, m);
            assert_eq!(f.rows, reference.rows, "{m} × {k} + {t}: another mesh");
            assert!(
                f.row_offsets == reference.row_offsets && f.columns == reference.columns,
                "{m} × {k} + {t}: other receivers"
            );
            for (a, b) in f.values.iter().zip(&reference.values) {
                let d = (a - b).abs() / b.abs();
                worst = worst.max(d);
                assert!(d <= 1e-9, "{m} × {k} + {t}: {a} vs {b}");
            }
        }
        println!("{m}: worst relative change {worst:.1e}");
    }
}

#[test]
fn a_tiny_scene_far_from_the_origin_builds_a_small_tree_and_sane_rows() {
    // A 1e-4 scene at 1e5: world coordinates carry 1.1e-11 of rounding, 1e-7 of the scene's
    // size, far above the tree's relative epsilon (1e-9): the tree must widen its epsilon to
    // the rounding instead of splitting polygons by their own noise without end (it did:
    // gigabytes of fragments). The factors then agree with the scene at the origin to about
    // that rounding (1e-7 relative, bound 1e-5) where no edge sits on a pixel centre.
    let base = scenes::blocked_parallel_squares(1.0, 0.5);
    let scene = load(&placed(&base, 1e-4, 1e5)).unwrap();
    let mesh = subdivide(
        &scene,
        &MeshParams::resolve(Some(0.3e-4), Some(0.0), 1.0).unwrap(),
    )
    .unwrap();
    let vis = VisScene::new(&mesh, Default::default());
    vis.bsp.assert_well_formed().unwrap();
    assert!(
        vis.bsp.fragments.len() < 4 * vis.polygons.len(),
        "{} fragments",
        vis.bsp.fragments.len()
    );
    for m in Method::ALL {
        let (_, f) = rows(&scene, 0.3e-4, m, 128);
        assert_sane(&f, &format!("{m}"));
        let near: f64 = (0..f.rows).map(|i| f.row_sum(i)).sum();
        let (_, g) = rows(&load(&placed(&base, 1e-4, 0.0)).unwrap(), 0.3e-4, m, 128);
        let at_origin: f64 = (0..g.rows).map(|i| g.row_sum(i)).sum();
        assert!(
            (near - at_origin).abs() <= 1e-5 * at_origin,
            "{m}: {near} vs {at_origin}"
        );
    }
}

#[test]
fn a_closed_room_at_reflectance_0_99_converges_to_e_over_one_minus_rho() {
    let (_, s) = solve_spec(
        &scenes::closed_cube(0.99, 1.0),
        &[
            ("element_size", "0.5"),
            ("patch_size", "1"),
            ("tolerance", "1e-4"),
        ],
    );
    assert_eq!(s.solution.stop, Some(StopReason::Converged));
    for l in s.solution.radiosity.iter().flatten() {
        assert!((l - 100.0).abs() <= 0.005 * 100.0, "{l}");
    }
}

#[test]
fn reflectance_1_does_not_hang_and_says_why() {
    // A closed room that absorbs nothing never converges: no tolerance is ever reached.
    let spec = scenes::closed_cube(1.0, 1.0);
    let (_, s) = solve_spec(&spec, &[("element_size", "0.5"), ("patch_size", "1")]);
    assert_eq!(s.solution.stop, Some(StopReason::MaxShots));
    let why = s.solution.shortfall(1e-3).expect("a warning");
    assert!(why.contains("not converged"), "{why}");
    let (_, s) = solve_spec(
        &spec,
        &[
            ("element_size", "0.5"),
            ("time_limit", "0.2"),
            ("max_shots", "100000000"),
        ],
    );
    assert_eq!(s.solution.stop, Some(StopReason::TimeLimit));
    let (_, s) = solve_spec(
        &spec,
        &[
            ("element_size", "0.5"),
            ("form_factors", "true"),
            ("max_shots", "50"),
        ],
    );
    assert_eq!(s.solution.stop, Some(StopReason::MaxShots));
    assert!(s.solution.radiosity.iter().flatten().all(|l| l.is_finite()));
}

#[test]
fn huge_and_tiny_emission_scale_the_answer_exactly() {
    let run = |e: f64| {
        let mut s = scenes::blocked_parallel_squares(1.0, 0.5);
        s.materials[0].emission = [e; 3];
        // Converged far past the default tolerance: which of two patches of equal power
        // shoots first is decided by rounding, which the scale changes, and the answer is
        // only free of the shot order once converged.
        let (_, solved) = solve_spec(
            &s,
            &[
                ("element_size", "0.25"),
                ("resolution", "32"),
                ("tolerance", "1e-9"),
            ],
        );
        solved.solution.radiosity
    };
    let one = run(1.0);
    for e in [1e30, 1e-30] {
        let scaled = run(e);
        for (a, b) in scaled.iter().flatten().zip(one.iter().flatten()) {
            assert!(a.is_finite());
            // The emission passes through glTF's f32: 6e-8 relative.
            assert!(
                (a / e - b).abs() <= 1e-6 * b.abs().max(1e-300),
                "{e:e}: {a} vs {b}"
            );
        }
    }
}

#[test]
fn the_largest_resolution_runs_for_the_bit_buffer_within_memory() {
    let _measuring = MEASURING.lock().unwrap_or_else(|p| p.into_inner());
    let scene = load(&scenes::parallel_squares(1.0).to_glb()).unwrap();
    let before = HELD.load(Ordering::Relaxed);
    PEAK.store(before, Ordering::Relaxed);
    let (_, f) = rows(&scene, 0.5, Method::Bitbuffer, 4096);
    assert_sane(&f, "N = 4096");
    // The shared delta tables: 2 × 2048 × 4097 f64 = 134 MB; one bit per pixel per worker:
    // 6 MB each. Tests that do not measure run beside this one, so the bound has room.
    let peak = PEAK.load(Ordering::Relaxed) - before;
    assert!(peak < 400 << 20, "peak {peak} bytes");
    let e = hemibake::params::RawParams::from_pairs([("resolution", "8192")])
        .unwrap()
        .validate(1.0)
        .unwrap_err();
    assert!(e.to_string().contains("8..=4096"), "{e}");
}

#[test]
fn damaged_files_never_allocate_beyond_a_bound() {
    // Mutants of a valid file: lying counts and lengths must be checked before allocating.
    let _measuring = MEASURING.lock().unwrap_or_else(|p| p.into_inner());
    let glb = scenes::cornell_box().to_glb();
    let mut state = 0x9E37_79B9_7F4A_7C15u64;
    let mut next = move || {
        state ^= state << 13;
        state ^= state >> 7;
        state ^= state << 17;
        state
    };
    let mut worst = 0;
    for _ in 0..2000 {
        let mut b = glb.clone();
        let i = (next() as usize) % (b.len() - 4);
        match next() % 3 {
            0 => b[i..i + 4].copy_from_slice(&u32::MAX.to_le_bytes()),
            1 => b[i..i + 4].copy_from_slice(&((next() as u32) | 0x1000_0000).to_le_bytes()),
            _ => b.truncate(i),
        }
        let before = HELD.load(Ordering::Relaxed);
        PEAK.store(before, Ordering::Relaxed);
        let _ = load(&b);
        worst = worst.max(PEAK.load(Ordering::Relaxed).saturating_sub(before));
    }
    // A 7 KB file; other tests allocate meanwhile, so the bound is generous but finite.
    assert!(worst < 256 << 20, "a mutant allocated {worst} bytes");
}

/// A closed axis-aligned box `w × h × d` seen from inside, six grey faces.
fn closed_box(w: f64, h: f64, d: f64) -> SceneSpec {
    let mut s = scenes::closed_cube(0.5, 1.0);
    for surface in &mut s.surfaces {
        for p in &mut surface.positions {
            *p = [p[0] * w, p[1] * h, p[2] * d];
        }
    }
    s
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 12,
        rng_seed: proptest::test_runner::RngSeed::Fixed(7),
        ..ProptestConfig::default()
    })]

    #[test]
    fn random_soups_give_sane_rows(tris in proptest::collection::vec(
        proptest::array::uniform3(proptest::array::uniform3(-1.0f64..1.0)), 2..24),
        method in 0usize..4)
    {
        let mut s = SceneSpec::default();
        let m = s.material("grey", [0.5; 3], [1.0; 3]);
        let positions: Vec<[f64; 3]> = tris.iter().flatten().copied().collect();
        let indices: Vec<u32> = (0..positions.len() as u32).collect();
        s.triangles("soup", positions, indices, m);
        let scene = load(&s.to_glb()).unwrap();
        let (_, f) = rows(&scene, 0.5, Method::ALL[method], 32);
        assert_sane(&f, "soup");
    }

    #[test]
    fn random_closed_boxes_close_and_are_reciprocal(
        w in 0.2f64..3.0, h in 0.2f64..3.0, d in 0.2f64..3.0, method in 0usize..4)
    {
        let scene = load(&closed_box(w, h, d).to_glb()).unwrap();
        let n = 64;
        let size = w.max(h).max(d) / 3.0;
        let (mesh, f) = rows(&scene, size, Method::ALL[method], n);
        assert_sane(&f, "box");
        for i in 0..f.rows {
            // Closed: every row sums to 1 (to the delta form factors' rounding).
            prop_assert!((f.row_sum(i) - 1.0).abs() < 1e-9, "row {} = {}", i, f.row_sum(i));
        }
        // Reciprocity per pair of faces. At these coarse elements (a third of the longest side,
        // on faces as thin as 0.2) it is limited by the element size (a hemicube at each
        // element's centre), not by N: measured worst 6.1e-2 over the seeded cases (a
        // 1.0 × 1.9 × 0.21 box); finer elements bring it down (tests/aggregate.rs).
        let faces = hemibake::solver::NodeGroups::new(&scene, &mesh);
        let agg = hemibake::visibility::Aggregated::from_matrix(&mesh, &faces.group, faces.nodes.len(), &f);
        for a in 0..agg.groups {
            for b in 0..agg.groups {
                let (ab, ba) = (agg.areas[a] * agg.get(a, b), agg.areas[b] * agg.get(b, a));
                let scale = agg.areas[a].min(agg.areas[b]);
                let e = (ab - ba).abs() / scale;
                prop_assert!(e < 0.1, "faces {} {}: {} vs {}", a, b, ab, ba);
            }
        }
    }
}

/// The unit cube as the accuracy issue found it: axis-aligned, its vertex data (or its nodes'
/// scale) multiplied by `k`, every triangle its own element, N = 256.
fn scaled_cube(k: f64, in_nodes: bool) -> FormFactorMatrix {
    let mut spec = scenes::closed_cube(0.5, 1.0);
    if !in_nodes {
        for s in &mut spec.surfaces {
            for p in &mut s.positions {
                *p = p.map(|c| c * k);
            }
        }
    }
    let mut b = spec.builder();
    if in_nodes {
        for n in b.json_mut()["nodes"].as_array_mut().unwrap() {
            n["scale"] = serde_json::json!([k, k, k]);
        }
    }
    rows(&load(&b.to_glb()).unwrap(), 0.0, Method::Bitbuffer, 256).1
}

#[test]
fn the_unit_cube_gives_the_same_rows_at_any_scale() {
    let one = scaled_cube(1.0, false);
    let mut worst: f64 = 0.0;
    for in_nodes in [false, true] {
        for k in [1e-4, 1e-2, 3.7, 1e4] {
            let f = scaled_cube(k, in_nodes);
            assert_eq!(f.columns, one.columns, "× {k}: other receivers");
            for (a, b) in f.values.iter().zip(&one.values) {
                worst = worst.max((a - b).abs() / b.abs());
            }
        }
    }
    assert!(worst <= 1e-9, "worst relative change {worst:.2e}");
}
