//! Adaptive elements against uniform ones, both against the independent path-traced reference
//! (`tests/reference`), side by side.
//!
//! `cargo run --release --example adaptive -- [cornell|crate|hall[:D]] [k=v ...]` bakes the
//! scene at one preset (`quality=high` unless given) with its patches and hemicube fixed and
//! the elements uniform at the preset's size h, h/2 and h/4, then from h with `refine` = 1, 2
//! and 3 (`uniform=1,2`, `refines=1` and `contrasts=0.3,0.5` choose other runs). For each
//! it prints the elements, the shots, the bake's wall time, and three errors:
//! **per point**, the radiosity of the element holding each of 48 probe points per surface
//! against the radiance traced at that point (RMS over points × channels, the probes' own
//! noise taken out); **as baked**, the same with each probe's radiosity interpolated from the
//! baked vertex colours of the triangle holding it, as a renderer shows the baked file; and
//! **per surface**, the area-weighted means against the traced means.

#[path = "../tests/reference/mod.rs"]
mod reference;

use std::time::Instant;

use hemibake::params::RawParams;
use hemibake::scene::{import, ImportLimits};
use hemibake::solver::solve;

/// Probe points per surface, and paths per probe (their noise is about 1% of the radiance).
const PER_SURFACE: usize = 48;
const PATHS: usize = 16_384;
/// Paths per surface for the surface means.
const SAMPLES: usize = 200_000;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("cornell");
    let mut extra: Vec<(String, String)> = args
        .get(1..)
        .unwrap_or_default()
        .iter()
        .filter_map(|a| a.split_once('=').map(|(k, v)| (k.into(), v.into())))
        .collect();
    // Which runs: `uniform=1,2,4` (element sizes h / d) and `refines=1,2,3` (passes from h),
    // these by default, either empty (`uniform=`) to skip its runs; `contrasts=0.3,0.5` runs
    // each refinement at each `refine_contrast`.
    let mut list = |key: &str, default: &str| -> Vec<String> {
        let v = match extra.iter().position(|(k, _)| k == key) {
            Some(at) => extra.remove(at).1,
            None => default.to_string(),
        };
        v.split(',')
            .filter(|s| !s.is_empty())
            .map(String::from)
            .collect()
    };
    let int = |s: &String| -> u32 { s.parse().expect("a comma-separated list of integers") };
    let uniform: Vec<u32> = list("uniform", "1,2,4").iter().map(int).collect();
    let refines: Vec<u32> = list("refines", "1,2,3").iter().map(int).collect();
    let contrasts = list("contrasts", "");
    if !extra.iter().any(|(k, _)| k == "quality") {
        extra.push(("quality".into(), "high".into()));
    }
    let spec = match name {
        "cornell" => hemibake::scenes::cornell_box(),
        "crate" => hemibake::scenes::crate_by_pillar(),
        hall if hall.starts_with("hall") => {
            let density = hall.split_once(':').map_or(Ok(1), |(_, d)| d.parse());
            let mut s = hemibake::scenes::hall(density.expect("a density after ':'"));
            s.lights.clear();
            s
        }
        other => panic!("unknown scene {other}: cornell, crate or hall[:D]"),
    };
    let glb = spec.to_glb();
    let t = Instant::now();
    let means = reference::trace(&glb, SAMPLES, 1);
    let probes = reference::probe(&glb, PER_SURFACE, PATHS, 2);
    println!(
        "{name}: reference traced in {:.1} s ({} surfaces, {} probes of {PATHS} paths)",
        t.elapsed().as_secs_f64(),
        means.surfaces.len(),
        probes.len()
    );
    let scene = import(&glb, &ImportLimits::default()).expect("the scene imports");
    let validate = |pairs: &[(String, String)]| {
        RawParams::from_pairs(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
            .and_then(|r| r.validate(scene.bounds().diagonal()))
            .expect("valid parameters")
    };
    // The preset's sizes, made explicit so that only the elements change.
    let base = validate(&extra);
    let (h, patch) = (base.mesh.element_size, base.mesh.patch_size);
    let with = |element: f64, refine: u32, contrast: Option<&String>| {
        let mut pairs = extra.clone();
        pairs.retain(|(k, _)| k != "element_size" && k != "patch_size" && k != "refine");
        pairs.push(("element_size".into(), element.to_string()));
        pairs.push(("patch_size".into(), patch.to_string()));
        pairs.push(("refine".into(), refine.to_string()));
        let mut label = format!("h/{:<2} refine {refine}", (h / element).round());
        if let Some(c) = contrast {
            pairs.retain(|(k, _)| k != "refine_contrast");
            pairs.push(("refine_contrast".into(), c.clone()));
            label = format!("{label} at {c}");
        }
        (label, pairs)
    };
    let mut runs: Vec<_> = uniform
        .iter()
        .map(|&d| with(h / f64::from(d), 0, None))
        .collect();
    for &r in &refines {
        if contrasts.is_empty() {
            runs.push(with(h, r, None));
        }
        for c in &contrasts {
            runs.push(with(h, r, Some(c)));
        }
    }
    println!("h = {h:.4}, patch_size = {patch:.4}, {extra:?}");
    println!(
        "{:<22} {:>9} {:>8} {:>8} {:>14} {:>14} {:>22}",
        "elements",
        "count",
        "shots",
        "wall s",
        "per point RMS",
        "as baked",
        "per surface RMS / max"
    );
    let mut noise = 0.0;
    for (label, pairs) in &runs {
        let params = validate(pairs);
        let t = Instant::now();
        let solved = solve(&scene, &params, &Default::default()).expect("the bake");
        let wall = t.elapsed().as_secs_f64();
        let points = reference::compare_points(&probes, &scene, &solved);
        let baked = reference::compare_points_baked(&probes, &scene, &solved);
        let surfaces = means.compare(&scene, &solved);
        assert_eq!(points.missed, 0, "every probe lies on an element");
        assert_eq!(baked.missed, 0, "every probe lies on a baked triangle");
        noise = 100.0 * points.noise;
        println!(
            "{label:<22} {:>9} {:>8} {:>8.2} {:>13.2}% {:>13.2}% {:>13.2}% / {:.2}%",
            solved.mesh.elements.len(),
            solved.solution.shots,
            wall,
            100.0 * points.rms,
            100.0 * baked.rms,
            100.0 * surfaces.surface_rms,
            100.0 * surfaces.surface_max,
        );
    }
    println!("(the probes' own noise, taken out of the per-point figures: {noise:.2}% RMS)");
}
