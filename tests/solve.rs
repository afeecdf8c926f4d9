//! Radiosity against closed forms, energy bookkeeping, the stop conditions, and the solver's
//! options (sample points, rotation, batches, full matrix).

mod common;

use common::{node_mean, solve_spec, with_pairs};
use hemibake::scenes;
use hemibake::solver::StopReason;

#[test]
fn a_closed_uniform_cube_reaches_e_over_one_minus_rho() {
    // Every face emits E = 1 and reflects ρ: in a closed room B = E / (1 − ρ) everywhere.
    // The plan shoots closed forms here (nothing can hide anything); `force_full` draws the
    // hemicubes: both must hold.
    for (rho, full) in [(0.5, "false"), (0.9, "false"), (0.5, "true"), (0.9, "true")] {
        let exact = 1.0 / (1.0 - rho);
        let (_, solved) = solve_spec(
            &scenes::closed_cube(rho, 1.0),
            &[
                ("element_size", "0.25"),
                ("patch_size", "0.5"),
                ("resolution", "256"),
                ("tolerance", "0.0001"),
                ("force_full", full),
            ],
        );
        assert_eq!(solved.plan.effects.occlusion, full == "true");
        let s = &solved.solution;
        assert_eq!(s.stop, Some(StopReason::Converged));
        for (i, l) in s.radiosity.iter().enumerate() {
            for c in l {
                assert!(
                    (c - exact).abs() <= 0.005 * exact,
                    "ρ = {rho}: element {i}: {c} vs {exact}"
                );
            }
        }
    }
}

/// The two-surface series for uniform radiosities: B₁ = E₁ + ρ₁ F B₂, B₂ = ρ₂ F B₁ with
/// F₁₂ = F₂₁ = F (equal areas).
fn two_surfaces(e1: f64, rho1: f64, rho2: f64, f: f64) -> (f64, f64) {
    let b1 = e1 / (1.0 - rho1 * rho2 * f * f);
    (b1, rho2 * f * b1)
}

#[test]
fn two_facing_squares_follow_the_two_surface_series() {
    let f = 0.199825; // Howell C-11, unit squares one apart.
    let (b1, b2) = two_surfaces(1.0, 0.5, 0.5, f);
    let (scene, solved) = solve_spec(
        &scenes::parallel_squares(1.0),
        &[
            ("element_size", "0.1"),
            ("patch_size", "0.2"),
            ("resolution", "256"),
            ("tolerance", "1e-6"),
        ],
    );
    let m1 = node_mean(&scene, &solved, "source")[0];
    let m2 = node_mean(&scene, &solved, "receiver")[0];
    assert!((m2 - b2).abs() <= 0.005 * b2, "receiver {m2} vs {b2}");
    assert!((m1 - b1).abs() <= 0.005 * b1, "source {m1} vs {b1}");
    // First order alone: ρ₂ F E₁, which the series exceeds by the interreflection.
    assert!(m2 > 0.5 * f);
}

#[test]
fn energy_is_accounted_for_and_nothing_is_negative_or_nan() {
    let (_, solved) = solve_spec(
        &scenes::cornell_box(),
        &[("element_size", "0.08"), ("resolution", "64")],
    );
    let s = &solved.solution;
    let e = s.energy;
    assert!(e.emitted > 0.0);
    assert!(e.absorbed <= e.emitted);
    let books = e.absorbed + e.escaped + e.unshot - e.excess;
    assert!((books - e.emitted).abs() <= 1e-9 * e.emitted, "{e:?}");
    assert!(
        e.excess <= 0.01 * e.emitted,
        "centroid quadrature surplus {e:?}"
    );
    assert!(s
        .radiosity
        .iter()
        .flatten()
        .all(|v| v.is_finite() && *v >= 0.0));
    assert!(s
        .irradiance
        .iter()
        .flatten()
        .all(|v| v.is_finite() && *v >= 0.0));
    assert!(
        s.history.windows(2).all(|w| w[1] <= w[0]),
        "unshot fraction rises: {:?}",
        s.history
    );
    assert_eq!(s.stop, Some(StopReason::Converged));
    assert!(s.unshot_fraction <= 1e-3);
}

/// A slab through a wall: the wall's sample points inside it see only the slab's backs.
/// Shot from there, a patch's light would be lost (the room is closed, so nothing else can
/// lose it); shot from its points outside, it all arrives. With the classical transfer
/// (rows never sum past 1) what is lost is `escaped`, for every method: 1.45% of the power
/// with the bit buffer while every sample point shot, 0.0000% with those inside dropped. The
/// slab's part outside the room sees the room's backs, which must stop its light (the bit
/// buffer once culled them as a closed shell's, letting light through the wall).
#[test]
fn light_is_not_shot_from_inside_a_solid_that_meets_the_patch() {
    let spec = scenes::slab_through_wall();
    for method in hemibake::params::Method::ALL {
        let (_, solved) = solve_spec(
            &spec,
            &[
                ("method", method.name()),
                ("transfer", "hemicube"),
                ("element_size", "0.25"),
                ("patch_size", "1"),
                ("resolution", "128"),
                ("tolerance", "1e-3"),
            ],
        );
        let e = solved.solution.energy;
        let lost = e.escaped / e.emitted;
        println!(
            "{method}: {:.4}% of the emitted power escaped",
            100.0 * lost
        );
        assert!(lost < 1e-3, "{method}: {e:?}");
    }
}

/// A shot from several points (an emitter's) takes each receiver's visible fraction point by
/// point. Culling skips a receiver wholly hidden from a point, covered pixels and all, so the
/// bit buffer's covered sums over the points would leave those points out: the hall's wall
/// above the gallery, seen through the sky's shaft by only part of the panel, then took up
/// to 20× its light from the panel's first shots, which delivered 2.3% more power than they
/// shot. The Z-buffer culls nothing; the two must agree on those shots.
#[test]
fn culling_does_not_change_what_a_shot_from_several_points_delivers() {
    let mut spec = scenes::hall(1);
    spec.lights.clear();
    let pairs = |method| {
        [
            ("method", method),
            ("quality", "medium"),
            ("max_shots", "4"),
            ("batch", "1"),
        ]
    };
    let (_, bit) = solve_spec(&spec, &pairs("bitbuffer"));
    let (_, z) = solve_spec(&spec, &pairs("zbuffer"));
    let (mut diff, mut total) = (0.0, 0.0);
    for ((e, a), b) in bit
        .mesh
        .elements
        .iter()
        .zip(&bit.solution.radiosity)
        .zip(&z.solution.radiosity)
    {
        diff += e.area * (a[0] - b[0]).abs();
        total += e.area * b[0];
    }
    let excess =
        |s: &hemibake::solver::Solved| s.solution.energy.excess / s.solution.energy.emitted;
    println!(
        "first 4 shots: radiosity differs by {:.2e} (L1, relative), excess {:.3}% (bit buffer), {:.3}% (Z-buffer)",
        diff / total,
        100.0 * excess(&bit),
        100.0 * excess(&z)
    );
    // Measured: 0 with the points taken one by one, 3.5e-3 with their sums.
    assert!(diff < 1e-6 * total, "{diff} of {total}");
}

#[test]
fn no_light_stops_at_once_with_zero_radiosity() {
    let (_, solved) = solve_spec(&scenes::closed_cube(0.5, 0.0), &[("element_size", "0.5")]);
    assert_eq!(solved.solution.stop, Some(StopReason::NoLight));
    assert_eq!(solved.solution.shots, 0);
    assert!(solved
        .solution
        .radiosity
        .iter()
        .flatten()
        .all(|&v| v == 0.0));
}

#[test]
fn max_shots_time_limit_and_cancel_stop_the_solve() {
    let spec = scenes::closed_cube(0.9, 1.0);
    let (_, s) = solve_spec(
        &spec,
        &[("element_size", "0.25"), ("max_shots", "5"), ("batch", "2")],
    );
    assert_eq!(
        (s.solution.stop, s.solution.shots),
        (Some(StopReason::MaxShots), 5)
    );
    let (_, s) = solve_spec(&spec, &[("element_size", "0.25"), ("time_limit", "1e-9")]);
    assert_eq!(s.solution.stop, Some(StopReason::TimeLimit));
    let scene = common::load(&spec.to_glb()).unwrap();
    let params = hemibake::params::RawParams::default()
        .validate(1.0)
        .unwrap();
    let control = hemibake::solver::Control::default();
    control
        .cancel
        .store(true, std::sync::atomic::Ordering::Relaxed);
    let s = hemibake::solver::solve(&scene, &params, &control).unwrap();
    assert_eq!(
        (s.solution.stop, s.solution.shots),
        (Some(StopReason::Cancelled), 0)
    );
    assert_eq!(control.progress.snapshot().shots, 0);
}

#[test]
fn full_matrix_and_progressive_agree() {
    // Gauss–Seidel gathers along the element rows F(i → j) of the hemicube; shooting
    // transfers F(j → i) in closed form from each receiver to 0.5-sized patches, seen through
    // the patches' hemicubes. Both converge to 1e-5, so what separates them is how the two
    // estimate form factors: measured 1.7e-4 relative at ρ = 0.5; bound 1e-3 for both.
    for rho in [0.5, 0.9] {
        let spec = scenes::closed_cube(rho, 1.0);
        let common = [
            ("element_size", "0.25"),
            ("patch_size", "0.5"),
            ("resolution", "256"),
            ("tolerance", "1e-5"),
        ];
        let (_, shot) = solve_spec(&spec, &common);
        let mut with_matrix = common.to_vec();
        with_matrix.push(("form_factors", "true"));
        let (_, full) = solve_spec(&spec, &with_matrix);
        assert!(full.matrix.is_some());
        assert_eq!(full.solution.stop, Some(StopReason::Converged));
        for (a, b) in shot.solution.radiosity.iter().zip(&full.solution.radiosity) {
            assert!(
                (a[0] - b[0]).abs() <= 1e-3 * b[0],
                "ρ = {rho}: {} vs {}",
                a[0],
                b[0]
            );
        }
    }
}

#[test]
fn batches_change_the_order_not_the_answer() {
    let spec = scenes::cornell_box();
    let base = [
        ("element_size", "0.1"),
        ("resolution", "64"),
        ("tolerance", "1e-6"),
    ];
    let run = |batch: &str| {
        let mut p = base.to_vec();
        p.push(("batch", batch));
        solve_spec(&spec, &p).1.solution
    };
    // Measured worst relative difference 4.0e-5 with both converged to 1e-6 (1.05e-4, on a
    // dim element, at 1e-5).
    let (one, many) = (run("1"), run("16"));
    assert!(many.shots >= one.shots);
    for (a, b) in one.radiosity.iter().zip(&many.radiosity) {
        for c in 0..3 {
            assert!(
                (a[c] - b[c]).abs() <= 1e-4 * b[c].max(1e-3),
                "{a:?} vs {b:?}"
            );
        }
    }
    // Deterministic: the same batch gives the same numbers, whatever the threads did.
    assert_eq!(run("16").radiosity, many.radiosity);
}

/// Mean radiosity on the receiver of the perpendicular squares when the source is four large
/// triangle patches (each of the square's triangles halved: a patch size just under their
/// √2 diagonal, so they are cut, not clustered) shooting once each.
fn perpendicular_receiver(samples: &str, transfer: &str) -> f64 {
    let p = [
        ("element_size", "0.05"),
        ("patch_size", "1.4"),
        ("resolution", "256"),
        ("samples", samples),
        ("transfer", transfer),
        ("max_shots", "4"),
    ];
    let (scene, solved) = solve_spec(&scenes::perpendicular_squares(), &p);
    node_mean(&scene, &solved, "receiver")[0]
}

/// First bounce onto the receiver: ρ F₁₂ E₁ with C-14's F = 0.200044.
const PERPENDICULAR_FIRST: f64 = 0.5 * 0.200044;

#[test]
fn sample_points_cut_the_near_field_error_of_a_large_hemicube_shooter() {
    // With the classical hemicube transfer, one hemicube at each triangle's centroid
    // misjudges the receiver's elements along the common edge; 16 samples do far better.
    // Measured relative errors: 1.3e-2 with one sample, 8.0e-4 with 16.
    let (one, sixteen) = (
        perpendicular_receiver("1", "hemicube"),
        perpendicular_receiver("16", "hemicube"),
    );
    let (e1, e16) = (
        (one - PERPENDICULAR_FIRST).abs(),
        (sixteen - PERPENDICULAR_FIRST).abs(),
    );
    assert!(e16 < e1 / 2.0, "1 sample: {one}, 16 samples: {sixteen}");
    assert!(e16 < 0.005 * PERPENDICULAR_FIRST, "{sixteen}");
}

#[test]
fn the_analytic_transfer_gets_the_near_field_right_with_one_sample() {
    // Measured relative errors: hemicube transfer 1.3e-2, analytic 2.6e-5.
    let hemicube = (perpendicular_receiver("1", "hemicube") - PERPENDICULAR_FIRST).abs();
    let analytic = (perpendicular_receiver("1", "analytic") - PERPENDICULAR_FIRST).abs();
    assert!(
        analytic < 0.001 * PERPENDICULAR_FIRST,
        "analytic error {analytic}"
    );
    assert!(
        analytic < hemicube / 10.0,
        "analytic {analytic} vs hemicube {hemicube}"
    );
}

#[test]
fn rotation_is_seeded_and_reproducible() {
    let spec = scenes::cornell_box();
    let p = |seed: &'static str| {
        vec![
            ("element_size", "0.1"),
            ("resolution", "32"),
            ("rotate", "true"),
            ("seed", seed),
        ]
    };
    let a = solve_spec(&spec, &p("1")).1.solution.radiosity;
    let b = solve_spec(&spec, &p("1")).1.solution.radiosity;
    let c = solve_spec(&spec, &p("2")).1.solution.radiosity;
    assert!(a == b, "same seed, same result");
    assert!(a != c, "another seed turns the hemicubes differently");
    // Both are the same light to within the hemicube's discretisation at N = 32.
    let total = |r: &Vec<[f64; 3]>| r.iter().map(|l| l[0]).sum::<f64>();
    assert!((total(&a) - total(&c)).abs() < 0.02 * total(&a));
}

#[test]
fn small_receivers_are_not_lost_at_low_resolution() {
    // Regression: receivers a few pixels wide, read off their own pixels, got nothing when
    // no pixel centre fell on them and nothing extra when one did, so the Cornell floor lost
    // 23% of its light at N = 64. Measured now: floor mean 0.1121 at N = 64, 0.1141 at 256.
    let spec = scenes::cornell_box();
    let floor = |n: &str, transfer: &str| {
        let (scene, solved) = solve_spec(
            &spec,
            &[
                ("element_size", "0.05"),
                ("resolution", n),
                ("transfer", transfer),
            ],
        );
        node_mean(&scene, &solved, "floor")[0]
    };
    let (low, high) = (floor("64", "analytic"), floor("256", "analytic"));
    assert!(
        (low - high).abs() < 0.03 * high,
        "N = 64: {low}, N = 256: {high}"
    );
    let classical = floor("256", "hemicube");
    assert!(
        (classical - high).abs() < 0.03 * high,
        "hemicube transfer {classical} vs analytic {high}"
    );
}

#[test]
fn turned_hemicubes_avoid_the_aliasing_of_aligned_pixel_rows() {
    // Facing squares half a unit apart, 0.1 patches, N = 32. A hemicube aligned with the
    // squares' edges saw every receiver's elements through the same pixel rows, so their
    // errors lined up: RMS 1.7e-2 per receiving element against N = 1024, before every
    // hemicube was turned. Now a fixed hemicube is turned by the generic angle, a rotated one
    // by a seeded angle per shot; measured 6.2e-4 and 2.9e-3.
    let spec = scenes::parallel_squares(0.5);
    let run = |n: &str, rotate: &str| {
        let p = [
            ("element_size", "0.1"),
            ("patch_size", "0.1"),
            ("tolerance", "1e-6"),
            ("resolution", n),
            ("rotate", rotate),
            // The squares cannot hide each other, so the plan would shoot closed forms and
            // draw no hemicube at all; this test is about the hemicube.
            ("force_full", "true"),
        ];
        solve_spec(&spec, &p).1.solution.radiosity
    };
    let reference = run("1024", "false");
    let rms = |r: &[[f64; 3]]| {
        let sq: f64 = r
            .iter()
            .zip(&reference)
            .map(|(a, b)| (a[0] - b[0]).powi(2))
            .sum();
        (sq / r.len() as f64).sqrt()
    };
    let (fixed, rotated) = (rms(&run("32", "false")), rms(&run("32", "true")));
    assert!(
        fixed < 2e-3 && rotated < 6e-3,
        "fixed {fixed:e}, rotated {rotated:e}"
    );
}

#[test]
fn a_wall_standing_across_a_shooting_patch_gets_the_floor_in_front_of_it() {
    // A unit floor emitting 1 (black) shot as one patch, and a wall reflecting 0.5 standing
    // on it at x = 0.4, facing −x: the patch's centre lies behind the wall's plane, so its
    // hemicube cannot see the wall, which only the floor in front (x < 0.4) lights. The
    // wall's mean is 0.5 · F(wall → that strip), Howell's C-14. Before receivers whose plane
    // cuts the shooting patch were taken element by element, the wall got nothing from the
    // hemicube's centre.
    let mut s = scenes::SceneSpec::default();
    let lamp = s.material("lamp", [0.0; 3], [1.0; 3]);
    let grey = s.material("grey", [0.5; 3], [0.0; 3]);
    let floor = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [1.0, 0.0, 1.0],
        [0.0, 0.0, 1.0],
    ];
    s.quads(
        "floor",
        &[floor],
        lamp,
        scenes::Facing::Toward([0.5, 1.0, 0.5]),
    );
    let wall = [
        [0.4, 0.0, 0.0],
        [0.4, 0.5, 0.0],
        [0.4, 0.5, 1.0],
        [0.4, 0.0, 1.0],
    ];
    s.quads(
        "wall",
        &[wall],
        grey,
        scenes::Facing::Toward([0.0, 0.25, 0.5]),
    );
    let exact = 0.5 * hemibake::geometry::configuration::perpendicular_rectangles(1.0, 0.5, 0.4);
    // Contact lines off: the floor's two triangles are clustered, and with the wall's line
    // on them the clusters keep apart along it (below); without, one patch straddles it, as
    // where a contact is not found (a line along the floor's own edges, or past MAX_LINES).
    for (samples, contacts) in [("1", "false"), ("16", "false"), ("1", "true")] {
        let (scene, solved) = solve_spec(
            &s,
            &[
                ("element_size", "0.05"),
                ("patch_size", "2"),
                ("resolution", "256"),
                ("samples", samples),
                ("contacts", contacts),
            ],
        );
        let floor: Vec<_> = solved
            .mesh
            .patches
            .iter()
            .filter(|p| p.normal.y > 0.5)
            .collect();
        if contacts == "false" {
            // The premise: the floor is (almost all) one patch, centred behind the wall's plane.
            let main = floor
                .iter()
                .max_by(|a, b| a.area.total_cmp(&b.area))
                .unwrap();
            assert!(main.area > 0.99 && main.centroid.x > 0.4, "{main:?}");
        } else {
            // In front of the wall and behind it: two patches, none straddling.
            let front: f64 = floor
                .iter()
                .filter(|p| p.centroid.x < 0.4)
                .map(|p| p.area)
                .sum();
            assert!((front - 0.4).abs() < 0.01, "{front}");
        }
        let wall = node_mean(&scene, &solved, "wall")[0];
        assert!(
            // Measured: 0.03% at 1 and 16 samples.
            (wall - exact).abs() < 0.005 * exact,
            "{samples} samples, contacts {contacts}: wall {wall}, exact {exact}"
        );
    }
}

/// The refinement tests' meshing and hemicube: coarse, so that each solve takes a moment.
const COARSE: [(&str, &str); 3] = [
    ("element_size", "0.1"),
    ("patch_size", "0.2"),
    ("resolution", "64"),
];

#[test]
fn refinement_refines_where_light_changes_and_applies_only_to_bakes() {
    let spec = scenes::cornell_box();
    let with =
        |extra: &[(&'static str, &'static str)]| solve_spec(&spec, &with_pairs(&COARSE, extra)).1;
    let flat = with(&[]);
    let refined = with(&[("refine", "2")]);
    let depth = |s: &hemibake::solver::Solved, e: usize| {
        s.mesh.faces[s.mesh.elements[e].first_face as usize]
            .leaf
            .depth
    };
    assert!(refined.mesh.elements.len() > flat.mesh.elements.len());
    assert!((0..refined.mesh.elements.len()).any(|e| depth(&refined, e) == 2));
    assert!(refined.mesh.elements.len() <= 4 * flat.mesh.elements.len());
    // The refined elements are where light changes: across the refined mesh, neighbours
    // (consecutive elements of one patch) differ more among the refined than the others.
    let contrast = |s: &hemibake::solver::Solved, deep: bool| {
        let (mut sum, mut n) = (0.0, 0);
        for p in &s.mesh.patches {
            for e in p.elements().skip(1) {
                if (depth(s, e) > 0) == deep && depth(s, e - 1) == depth(s, e) {
                    let (a, b) = (s.solution.irradiance[e][1], s.solution.irradiance[e - 1][1]);
                    sum += (a - b).abs() / a.max(b).max(1e-300);
                    n += 1;
                }
            }
        }
        sum / n.max(1) as f64
    };
    assert!(
        contrast(&refined, true) > contrast(&refined, false),
        "refined {:.3} vs unrefined {:.3}",
        contrast(&refined, true),
        contrast(&refined, false)
    );
    // A kept transport, a form-factor job and element_size = 0 mesh as asked: no refinement.
    let kept = with(&[("refine", "2"), ("keep_transport", "true")]);
    assert_eq!(kept.mesh.elements.len(), flat.mesh.elements.len());
    let matrix = with(&[("refine", "2"), ("form_factors", "true")]);
    assert!(matrix.mesh.faces.iter().all(|f| f.leaf.depth == 0));
    // A stop cuts refinement short without losing the result.
    let limited = with(&[("refine", "3"), ("max_shots", "50")]);
    assert_eq!(limited.solution.stop, Some(StopReason::MaxShots));
    assert_eq!(limited.mesh.elements.len(), flat.mesh.elements.len());
}

#[test]
fn the_shots_reported_count_every_refinement_pass() {
    // A job's progress must never go back (its event stream says so): each pass's shots
    // are reported after those of the passes before it, and the last report is the total.
    let scene = common::load(&scenes::cornell_box().to_glb()).unwrap();
    let solve = |refine: &str| {
        let params =
            hemibake::params::RawParams::from_pairs(with_pairs(&COARSE, &[("refine", refine)]))
                .unwrap()
                .validate(scene.bounds().diagonal())
                .unwrap();
        let control = hemibake::solver::Control::default();
        let solved = hemibake::solver::solve(&scene, &params, &control).unwrap();
        (solved.stats.shots, control.progress.snapshot().shots)
    };
    let (flat, flat_reported) = solve("0");
    let (refined, refined_reported) = solve("2");
    assert_eq!(flat_reported, flat);
    assert_eq!(refined_reported, refined);
    assert!(refined > flat, "{flat} shots unrefined, {refined} refined");
}

#[test]
fn a_dense_input_clustered_into_few_elements_is_refined_too() {
    // The refined mesh's element limit is a multiple of the unrefined mesh's elements, but
    // the scene is counted before meshing as every mesh is: at least a patch per input
    // triangle. A dense input clustered into far fewer elements than it has triangles (a game
    // level: 260k triangles into 8,792 elements at `medium`) was refused its refinement by
    // that count, and solved again from scratch at the unrefined level.
    let spec = scenes::cornell_box().gridded(|_, _| (16, 16));
    let scene = common::load(&spec.to_glb()).unwrap();
    let with =
        |refine: &'static str| solve_spec(&spec, &with_pairs(&COARSE, &[("refine", refine)])).1;
    let flat = with("0");
    assert!(
        scene.triangles.len() > 4 * flat.mesh.elements.len(),
        "{} triangles clustered into {} elements",
        scene.triangles.len(),
        flat.mesh.elements.len()
    );
    let refined = with("1");
    assert!(
        refined.mesh.elements.len() > flat.mesh.elements.len(),
        "{} elements unrefined, {} refined",
        flat.mesh.elements.len(),
        refined.mesh.elements.len()
    );
    assert!(refined.mesh.faces.iter().any(|f| f.leaf.depth == 1));
    assert_eq!(refined.solution.stop, Some(StopReason::Converged));
}

#[test]
fn a_pass_that_marks_nothing_shoots_on_and_is_the_unrefined_solve() {
    // The pass is stopped at the marking tolerance to mark; with nothing to mark (a closed
    // cube that emits and reflects alike everywhere is lit evenly) it shoots on from there:
    // the same shots as without refinement, and the same light to the bit, nothing shot
    // twice.
    let with = |spec: &hemibake::scenes::SceneSpec, extra: &[(&'static str, &'static str)]| {
        solve_spec(spec, &with_pairs(&COARSE, extra)).1
    };
    let cube = scenes::closed_cube(0.5, 1.0);
    let flat = with(&cube, &[("refine", "0")]);
    let smooth = with(&cube, &[("refine", "1")]);
    assert!(flat.stats.shots > 0);
    assert_eq!(smooth.stats.shots, flat.stats.shots);
    assert_eq!(smooth.solution.shots, flat.solution.shots);
    assert_eq!(smooth.solution.radiosity, flat.solution.radiosity);
    assert_eq!(smooth.solution.stop, Some(StopReason::Converged));
    // With marks, the first pass ends at the marking tolerance and the refined mesh is
    // solved to the tolerance.
    let (cornell, refine) = (scenes::cornell_box(), [("refine", "1")]);
    let (flat, refined) = (with(&cornell, &[("refine", "0")]), with(&cornell, &refine));
    assert!(refined.mesh.elements.len() > flat.mesh.elements.len());
    assert!(refined.solution.unshot_fraction <= 1e-3);
    assert!(refined.stats.shots > flat.stats.shots);
}
