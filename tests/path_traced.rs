//! hemibake against an independent reference: the path tracer of `tests/reference`, which
//! shares no code with the solver. First the reference itself against closed forms, then the
//! solver against the reference on the Cornell box and on a crate in the near field of one
//! large patch, and the energy a bake books on the hall.

mod common;
mod reference;

use common::{solve_spec, with_pairs};
use hemibake::geometry::configuration::parallel_offset_rectangles;
use hemibake::scenes::{self, Facing, SceneSpec};

/// Asserts `value` within `k` standard errors of `exact`, and the standard error below 1%.
fn assert_agrees(what: &str, value: f64, stderr: f64, exact: f64, k: f64) {
    assert!(
        stderr < 0.01 * exact,
        "{what}: standard error {stderr} too large"
    );
    assert!(
        (value - exact).abs() <= k * stderr,
        "{what}: {value} ± {stderr}, exact {exact}"
    );
}

/// Asserts the RMS and the largest relative error over surfaces × channels within `rms` and
/// `max`, printing every surface's errors when not.
fn assert_surfaces_within(report: &reference::Report, rms: f64, max: f64) {
    let table: Vec<String> = report
        .rows
        .iter()
        .map(|row| format!("{} {} {:.2?}", row.name, row.label, row.error_pct))
        .collect();
    assert!(
        report.surface_rms <= rms && report.surface_max <= max,
        "RMS {:.2}%, max {:.2}%:\n{}",
        report.surface_rms * 100.0,
        report.surface_max * 100.0,
        table.join("\n")
    );
}

#[test]
fn the_reference_gives_the_closed_cube_its_closed_form() {
    // Every face emits 1 and reflects ρ: every bounce is counted, so L = 1 / (1 − ρ).
    for rho in [0.3, 0.8] {
        let r = reference::trace(&scenes::closed_cube(rho, 1.0).to_glb(), 20_000, 7);
        assert_eq!(r.surfaces.len(), 6);
        for s in &r.surfaces {
            assert_agrees(
                &format!("{} at ρ = {rho}", s.node_name),
                s.mean[0],
                s.stderr[0],
                1.0 / (1.0 - rho),
                4.0,
            );
        }
    }
}

#[test]
fn the_reference_gives_opposed_squares_their_form_factor() {
    // A black unit square emitting 1 over a receiver reflecting 0.5: the receiver's mean
    // exitant radiance is 0.5 · F(receiver → source) (Howell's C-11, as
    // `geometry::configuration` has it), and nothing else bounces.
    for d in [0.5, 1.0, 2.0] {
        let mut s = SceneSpec::default();
        let lamp = s.material("lamp", [0.0; 3], [1.0; 3]);
        let grey = s.material("grey", [0.5; 3], [0.0; 3]);
        let square = |z: f64| [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]];
        s.quads("lamp", &[square(d)], lamp, Facing::Toward([0.5, 0.5, 0.0]));
        s.quads(
            "receiver",
            &[square(0.0)],
            grey,
            Facing::Toward([0.5, 0.5, d]),
        );
        let r = reference::trace(&s.to_glb(), 20_000, 3);
        let receiver = r
            .surfaces
            .iter()
            .find(|s| s.node_name == "receiver")
            .unwrap();
        assert_agrees(
            &format!("receiver at d = {d}"),
            receiver.mean[1],
            receiver.stderr[1],
            0.5 * parallel_offset_rectangles([0.0, 1.0, 0.0, 1.0], [0.0, 1.0, 0.0, 1.0], d),
            4.0,
        );
    }
}

#[test]
fn the_reference_is_the_same_at_any_thread_count_and_seeded() {
    let glb = scenes::cornell_box().to_glb();
    let a = reference::trace(&glb, 500, 11);
    let pool = rayon::ThreadPoolBuilder::new()
        .num_threads(1)
        .build()
        .unwrap();
    let b = pool.install(|| reference::trace(&glb, 500, 11));
    let c = reference::trace(&glb, 500, 12);
    let means = |r: &reference::Reference| r.surfaces.iter().map(|s| s.mean).collect::<Vec<_>>();
    assert_eq!(means(&a), means(&b));
    assert_ne!(means(&a), means(&c));
}

#[test]
fn medium_on_the_cornell_box_is_within_2_percent_of_the_path_traced_reference() {
    // Reference noise: about 0.4% per surface at 100k paths, in the RMS below.
    let spec = scenes::cornell_box();
    let r = reference::trace(&spec.to_glb(), 100_000, 1);
    let (scene, solved) = solve_spec(&spec, &[("quality", "medium")]);
    let report = r.compare(&scene, &solved);
    // Before the receivers whose plane cuts a shooting patch were taken element by element
    // and heavy shots sampled at 16 points: 4.3% RMS, 12% max (the blocks' sides too dark).
    assert_surfaces_within(&report, 0.02, 0.06);
    assert!(report.node_rms <= 0.015, "per node RMS {}", report.node_rms);
}

#[test]
fn the_sky_lit_hall_books_little_excess_energy() {
    // A closed hall lit through a roof opening: what receivers get beyond what was shot is
    // the transfer's quadrature error; it was 15% of the emitted power when every shot
    // sampled its patch at one point (the sky panel's centre sees more of the hall than its
    // edges do), and the path-traced reference put the hall's walls 11–28% too bright.
    let mut spec = scenes::hall(1);
    spec.lights.clear();
    // At `draft` it is 9% whatever the samples: elements of 3 m beside the shooters, where
    // the centroid rule itself is off (left for the accuracy issue's adaptive elements).
    let (_, solved) = solve_spec(&spec, &[("quality", "medium")]);
    let e = solved.solution.energy;
    assert!(
        e.excess <= 0.06 * e.emitted,
        "excess {:.1}% of the emitted power",
        100.0 * e.excess / e.emitted
    );
}

#[test]
fn mediums_refinement_pass_brings_the_sky_lit_hall_nearer_the_reference() {
    // `quality=medium` refines once at contrast 0.35 (`Preset::refine`). Against the path
    // tracer at 50,000 paths per surface (`examples/against_reference.rs`, seed 1): per surface
    // 5.07% RMS / 34.0% max unrefined, 3.75% / 20.9% refined (the crates' shadows and the
    // gaps between them, where uniform elements of half the size gain nothing); per node
    // 2.44% → 2.12%.
    let mut spec = scenes::hall(1);
    spec.lights.clear();
    let r = reference::trace(&spec.to_glb(), 50_000, 1);
    let (scene, refined) = solve_spec(&spec, &[("quality", "medium")]);
    let (_, flat) = solve_spec(&spec, &[("quality", "medium"), ("refine", "0")]);
    assert!(refined.mesh.elements.len() > flat.mesh.elements.len());
    let (a, b) = (r.compare(&scene, &flat), r.compare(&scene, &refined));
    println!(
        "per surface RMS / max, per node RMS: {:.2}% / {:.2}%, {:.2}% unrefined; \
         {:.2}% / {:.2}%, {:.2}% refined",
        100.0 * a.surface_rms,
        100.0 * a.surface_max,
        100.0 * a.node_rms,
        100.0 * b.surface_rms,
        100.0 * b.surface_max,
        100.0 * b.node_rms
    );
    assert!(
        b.surface_rms < 0.85 * a.surface_rms && b.surface_max < 0.8 * a.surface_max,
        "per surface RMS {:.2}% → {:.2}%, max {:.2}% → {:.2}%",
        100.0 * a.surface_rms,
        100.0 * b.surface_rms,
        100.0 * a.surface_max,
        100.0 * b.surface_max
    );
    // What the accuracy issue asks of `medium` on the level, per node.
    assert!(
        b.node_rms <= 0.03,
        "per node RMS {:.2}%",
        100.0 * b.node_rms
    );
}

#[test]
fn resampled_rows_book_less_energy_out_of_balance_on_the_hall() {
    // The hall is closed: each shot's transfers should deliver what it shot. Rows drawn from
    // one point deliver more or less where that point misjudges the patch's near field (a
    // sliver of floor along a crate, a wall patch across the gallery slab); `resample` draws
    // those again from four points.
    let mut spec = scenes::hall(1);
    spec.lights.clear();
    let booked = |resample: &str| {
        let (_, solved) = solve_spec(&spec, &[("quality", "medium"), ("resample", resample)]);
        let e = solved.solution.energy;
        (e.excess + e.escaped) / e.emitted
    };
    let (one, resampled) = (booked("false"), booked("true"));
    assert!(
        resampled < 0.85 * one,
        "out of balance: {:.2}% from one point, {:.2}% resampled",
        100.0 * one,
        100.0 * resampled
    );
}

#[test]
fn a_crate_between_a_pillar_and_one_large_floor_patch_gets_its_light() {
    // The floor is one patch of 16 elements: its hemicube stands near its centre (under the
    // crate, moved off to a lit element), and the crate's +z side, facing the pillar 0.5 m
    // away, sees the floor strip between them. Taking that side from the whole patch, or
    // from its elements behind one visibility segment (which met the pillar), left it 37%
    // dark and the pillar's facing side 10% (RMS 11.3%, max 37.2%); with the near receivers
    // taken element by element, each seen by itself, RMS 3.1% and every surface within 5.6%
    // of the reference (whose noise at 50k paths is under 0.6% per surface). What is left
    // is the 2 m elements' own quadrature: at 0.5 m, RMS 1.8%.
    let spec = scenes::crate_by_pillar();
    let r = reference::trace(&spec.to_glb(), 50_000, 5);
    let (scene, solved) = solve_spec(
        &spec,
        &[
            ("element_size", "2"),
            ("patch_size", "12"),
            ("resolution", "128"),
        ],
    );
    assert_eq!(solved.mesh.patches.len(), 16, "the floor is one patch");
    assert_surfaces_within(&r.compare(&scene, &solved), 0.04, 0.08);
}

#[test]
fn one_refinement_pass_brings_the_cornell_box_nearer_the_reference_with_half_the_elements() {
    // Against the same reference: `medium` and `medium` with one pass of adaptive elements.
    // Measured (examples/adaptive.rs, 200k paths): per surface 1.25% → 1.11% RMS, 2.70% →
    // 2.30% max, at 5,744 → 11,747 elements, where halving every element (22,944) reaches
    // 1.16% / 2.41%.
    //
    // Without contact meshing, which the refinement's first marks (the blocks' footprints)
    // resolve at the unrefined level already: with it, `medium` itself is at 0.93% / 2.30%
    // at these paths, and a pass adds elements along the blocks' dark sides for 1.02% /
    // 3.38% (the short block's dark −z side, 1.3% noise, −3.2%).
    let spec = scenes::cornell_box();
    let r = reference::trace(&spec.to_glb(), 100_000, 1);
    // At the first pass's resolution throughout, as when this was measured: the marks are
    // what is tested here (with the resolution following the refined elements, the default,
    // 1.07% / 2.46% → 0.94% / 2.52%: per point, what the resolution is for, the next test).
    // `medium`'s own pass is at 0.35; this is the default contrast's, as measured.
    let flat_params = [
        ("quality", "medium"),
        ("contacts", "false"),
        ("resolution", "128"),
        ("refine", "0"),
    ];
    let (scene, flat) = solve_spec(&spec, &flat_params);
    let (_, refined) = solve_spec(
        &spec,
        &with_pairs(
            &flat_params[..3],
            &[("refine", "1"), ("refine_contrast", "0.2")],
        ),
    );
    let (a, b) = (r.compare(&scene, &flat), r.compare(&scene, &refined));
    println!(
        "per surface RMS / max: {:.2}% / {:.2}% unrefined, {:.2}% / {:.2}% refined",
        100.0 * a.surface_rms,
        100.0 * a.surface_max,
        100.0 * b.surface_rms,
        100.0 * b.surface_max
    );
    assert!(
        b.surface_rms < a.surface_rms && b.surface_max < a.surface_max,
        "per surface RMS {:.2}% → {:.2}%, max {:.2}% → {:.2}%",
        100.0 * a.surface_rms,
        100.0 * b.surface_rms,
        100.0 * a.surface_max,
        100.0 * b.surface_max
    );
    // At these 100,000 paths: 1.07% / 2.46% unrefined, 0.96% / 2.43% refined (2026-12-24;
    // 1.44% / 3.70% and 1.30% / 2.93% when the test was written).
    assert_surfaces_within(&b, 0.015, 0.03);
    let (n0, n1) = (flat.mesh.elements.len(), refined.mesh.elements.len());
    assert!(n1 > n0 * 5 / 4 && n1 < n0 * 5 / 2, "{n0} → {n1} elements");
    assert_eq!(refined.mesh.patches.len(), flat.mesh.patches.len());
    // Both passes' shots are counted.
    assert!(refined.stats.shots > flat.stats.shots);
    assert_eq!(
        refined.solution.stop,
        Some(hemibake::solver::StopReason::Converged)
    );
}

/// `medium`'s element size halved and its patch size on `scene`, as parameter values.
fn medium_sizes(scene: &hemibake::scene::Scene) -> (String, String) {
    let medium = hemibake::params::RawParams::from_pairs([("quality", "medium")])
        .and_then(|r| r.validate(scene.bounds().diagonal()))
        .unwrap();
    (
        (medium.mesh.element_size / 2.0).to_string(),
        medium.mesh.patch_size.to_string(),
    )
}

#[test]
fn halved_and_refined_elements_get_a_hemicube_fine_enough_for_them() {
    // `medium` with its elements halved (and its patches kept): with the resolution the
    // preset gives (128) the halved elements are worth about a pixel each seen from the
    // light, and each takes its visible fraction from whether a pixel centre falls on it;
    // when `resolution` is not given it follows the element size (256). Per point against
    // the path-traced probes (`examples/adaptive.rs`, 48 probes a surface of 16,384 paths):
    // 3.00% at N = 128, 1.94% at 256 (uniform h: 3.73%).
    let spec = scenes::cornell_box();
    let glb = spec.to_glb();
    let probes = reference::probe(&glb, 24, 4096, 2);
    let scene = common::load(&glb).unwrap();
    let validate = |pairs: &[(&str, &str)]| {
        hemibake::params::RawParams::from_pairs(pairs.iter().copied())
            .and_then(|r| r.validate(scene.bounds().diagonal()))
            .unwrap()
    };
    let (half, patch) = medium_sizes(&scene);
    let sizes = [
        ("quality", "medium"),
        ("element_size", &half),
        ("patch_size", &patch),
        ("refine", "0"),
    ];
    // The bake with `pairs` at a fixed N = 128 against the same with the resolution left to
    // follow: the per-point RMS must drop by a fifth or more.
    let gains = |what: &str, pairs: &[(&str, &str)]| {
        let mut pinned = pairs.to_vec();
        pinned.push(("resolution", "128"));
        let (_, fixed) = solve_spec(&spec, &pinned);
        let (_, followed) = solve_spec(&spec, pairs);
        let (a, b) = (
            reference::compare_points(&probes, &scene, &fixed),
            reference::compare_points(&probes, &scene, &followed),
        );
        println!(
            "{what}, per point RMS: {:.2}% at N = 128, {:.2}% following (probe noise {:.2}%)",
            100.0 * a.rms,
            100.0 * b.rms,
            100.0 * b.noise
        );
        assert!(
            b.rms < 0.8 * a.rms,
            "{what}: {:.2}% → {:.2}%",
            100.0 * a.rms,
            100.0 * b.rms
        );
    };
    assert_eq!(validate(&sizes).resolution, 256);
    gains("halved elements", &sizes);
    // Refinement passes halve the elements they mark, and the resolution follows each pass
    // (two passes: 128, 256, 512). Measured with the example's probes: 4.09% per point at a
    // fixed 128, 2.28% following (one pass: 3.17%, 2.37%; unrefined 3.73%).
    let refined = [
        ("quality", "medium"),
        ("refine", "2"),
        ("refine_contrast", "0.2"),
    ];
    assert_eq!(validate(&refined).max_resolution(), 512);
    gains("two refinement passes", &refined);
}

#[test]
fn two_refinement_passes_bake_the_cornell_box_as_near_as_halved_elements_with_half_of_them() {
    // As baked: each probe read from the vertex colours of the baked triangle holding it, as
    // a renderer shows the file; `medium`'s patches kept throughout. These are the probes of
    // `examples/adaptive.rs` (48 a surface of 16,384 paths, seeded): uniform h 1.87%, uniform
    // h/2 1.36% with 22,976 elements, two passes at contrast 0.3 1.31% with 11,727 (51%), as
    // in the README's table; per point (not interpolated) the passes are 2.88%, h/2 1.94%.
    let spec = scenes::cornell_box();
    let glb = spec.to_glb();
    let probes = reference::probe(&glb, 48, 16_384, 2);
    let scene = common::load(&glb).unwrap();
    let (half, patch) = medium_sizes(&scene);
    let kept = [("quality", "medium"), ("patch_size", &patch)];
    let unrefined = with_pairs(&kept, &[("refine", "0")]);
    let (_, uniform) = solve_spec(&spec, &unrefined);
    let (_, halved) = solve_spec(&spec, &with_pairs(&unrefined, &[("element_size", &half)]));
    let (_, refined) = solve_spec(
        &spec,
        &with_pairs(&kept, &[("refine", "2"), ("refine_contrast", "0.3")]),
    );
    let baked = |s: &hemibake::solver::Solved| reference::compare_points_baked(&probes, &scene, s);
    let (a, b, c) = (baked(&uniform), baked(&halved), baked(&refined));
    let elements = |s: &hemibake::solver::Solved| s.mesh.elements.len();
    println!(
        "as baked, RMS: uniform h {:.2}% ({}), h/2 {:.2}% ({}), two passes {:.2}% ({}); probe noise {:.2}%",
        100.0 * a.rms,
        elements(&uniform),
        100.0 * b.rms,
        elements(&halved),
        100.0 * c.rms,
        elements(&refined),
        100.0 * c.noise
    );
    assert!(
        elements(&refined) * 100 <= 55 * elements(&halved),
        "{} elements refined against {} halved",
        elements(&refined),
        elements(&halved)
    );
    assert!(
        c.rms <= 1.05 * b.rms && c.rms < 0.85 * a.rms,
        "as baked: h {:.2}%, h/2 {:.2}%, refined {:.2}%",
        100.0 * a.rms,
        100.0 * b.rms,
        100.0 * c.rms
    );
}
