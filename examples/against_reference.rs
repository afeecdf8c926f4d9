//! hemibake against the independent path-traced reference (`tests/reference`), per surface.
//!
//! `cargo run --release --example against_reference -- [cornell|crate|hall[:D]|sunhall[:D]] [samples] [k=v ...] [+ k=v ...]`
//! bakes the scene with the given parameters (e.g. `quality=medium`) and prints, for every
//! surface (a flat part of a node, or a curved node), the reference's mean exitant radiance,
//! its standard error, hemibake's area-weighted mean over the elements on it, and the relative
//! difference per channel; then the RMS and max over surfaces × channels whose value exceeds
//! 1e-4 of the brightest, per surface and per node. `hall:D` is the level at density D lit by its
//! sky panel alone, `sunhall:D` the same with its sun. Parameter sets separated by `+` are each
//! compared against the one reference (traced once), with a side-by-side summary at the end.

#[path = "../tests/reference/mod.rs"]
mod reference;

use std::time::Instant;

use hemibake::params::RawParams;
use hemibake::scene::{import, ImportLimits};
use hemibake::solver::solve;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("cornell");
    let samples: usize = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(200_000);
    // Parameter sets after the sample count, separated by `+`: each is baked and compared
    // against the one reference, side by side.
    let sets: Vec<Vec<(String, String)>> = args
        .get(2..)
        .unwrap_or_default()
        .split(|a| a == "+")
        .map(|set| {
            set.iter()
                .filter_map(|a| {
                    a.split_once('=')
                        .map(|(k, v)| (k.to_string(), v.to_string()))
                })
                .collect()
        })
        .collect();
    let spec = match name {
        "cornell" => hemibake::scenes::cornell_box(),
        "crate" => hemibake::scenes::crate_by_pillar(),
        hall if hall.starts_with("hall") || hall.starts_with("sunhall") => {
            // `hall` / `hall:D`: the level at density D (1 by default) lit by its sky panel
            // alone; `sunhall:D`: the same with its sun.
            let (kind, density) = hall.split_once(':').unwrap_or((hall, "1"));
            let density = density.parse().expect("a density after ':'");
            let mut s = hemibake::scenes::hall(density);
            if kind == "hall" {
                s.lights.clear();
            }
            s
        }
        other => panic!("unknown scene {other}: cornell, crate, hall[:D] or sunhall[:D]"),
    };
    let glb = spec.to_glb();
    let t = Instant::now();
    let reference = reference::trace(&glb, samples, 1);
    let traced = t.elapsed().as_secs_f64();

    let scene = import(&glb, &ImportLimits::default()).expect("the scene imports");
    let mut summary = Vec::new();
    for pairs in &sets {
        summary.push(compare(name, samples, traced, &reference, &scene, pairs));
    }
    if sets.len() > 1 {
        println!("\nside by side (per surface RMS / max, per node RMS / max, bake time):");
        for (pairs, line) in sets.iter().zip(&summary) {
            println!("  {line}  {pairs:?}");
        }
    }
}

/// Bakes `scene` with `pairs`, prints it against `reference` surface by surface, and returns
/// its one-line summary.
fn compare(
    name: &str,
    samples: usize,
    traced: f64,
    reference: &reference::Reference,
    scene: &hemibake::scene::Scene,
    pairs: &[(String, String)],
) -> String {
    let params = RawParams::from_pairs(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .and_then(|r| r.validate(scene.bounds().diagonal()))
        .expect("valid parameters");
    let t = Instant::now();
    let solved = solve(scene, &params, &Default::default()).expect("the bake");
    let baked = t.elapsed().as_secs_f64();
    let report = reference.compare(scene, &solved);
    println!(
        "{name}: reference {samples} paths per surface in {traced:.1} s; hemibake {} patches, {} elements, \
         {} shots in {baked:.2} s ({pairs:?})",
        solved.mesh.patches.len(),
        solved.mesh.elements.len(),
        solved.solution.shots
    );
    let en = &solved.solution.energy;
    println!(
        "energy: emitted {:.4e}, absorbed {:.1}%, escaped {:.1}%, excess {:.1}%, unshot {:.1}%",
        en.emitted,
        100.0 * en.absorbed / en.emitted,
        100.0 * en.escaped / en.emitted,
        100.0 * en.excess / en.emitted,
        100.0 * en.unshot / en.emitted
    );
    println!(
        "{:<14} {:>4} {:>30} {:>24} {:>26}",
        "surface", "", "reference (R G B)", "± stderr (%)", "hemibake − ref (%)"
    );
    for r in &report.rows {
        println!(
            "{:<14} {:>4} {:>9.4} {:>9.4} {:>9.4}   {:>6.2} {:>6.2} {:>6.2}   {:>7.2} {:>7.2} {:>7.2}",
            r.name,
            r.label,
            r.reference[0],
            r.reference[1],
            r.reference[2],
            r.stderr_pct[0],
            r.stderr_pct[1],
            r.stderr_pct[2],
            r.error_pct[0],
            r.error_pct[1],
            r.error_pct[2]
        );
    }
    let mut nodes: Vec<_> = report.nodes.iter().collect();
    nodes.sort_by(|a, b| {
        let worst = |e: &[f64; 3]| e.iter().fold(0.0f64, |m, x| m.max(x.abs()));
        worst(&b.1).total_cmp(&worst(&a.1))
    });
    println!("worst nodes, hemibake − ref (%):");
    for (name, e) in nodes.iter().take(12) {
        println!("  {name:<14} {:>7.2} {:>7.2} {:>7.2}", e[0], e[1], e[2]);
    }
    let line = format!(
        "per surface: RMS {:.2}%, max {:.2}%;  per node: RMS {:.2}%, max {:.2}%;  {baked:.2} s",
        report.surface_rms * 100.0,
        report.surface_max * 100.0,
        report.node_rms * 100.0,
        report.node_max * 100.0
    );
    println!("{line}");
    line
}
