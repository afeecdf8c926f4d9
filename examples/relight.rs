//! Relighting against baking, side by side: the Cornell box and the game level (hall,
//! density 1) baked with `keep_transport`, then relit (a new light colour; the sun brighter),
//! with the time of each, the transport's bytes, and the worst difference of the relit
//! solve from a fresh bake of the changed scene.
//!
//! Each time is the least of five runs (this machine's timings vary by a fifth from run to
//! run; the least is what the work costs).
//!
//! `cargo run --release --example relight [-- quality [density]]` (default `medium`, the hall
//! at density 1).

use std::time::Instant;

use hemibake::params::RawParams;
use hemibake::scene::{apply_changes, import, ImportLimits};
use hemibake::solver::{relight, solve, Control};
use serde_json::json;

const RUNS: usize = 5;

/// The last result of `f` run `runs` times, and the least of its wall times in seconds.
fn least_of<T>(runs: usize, mut f: impl FnMut() -> T) -> (T, f64) {
    let mut best = f64::INFINITY;
    let mut last = None;
    for _ in 0..runs {
        let t = Instant::now();
        last = Some(f());
        best = best.min(t.elapsed().as_secs_f64());
    }
    (last.expect("at least one run"), best)
}

fn main() {
    let quality = std::env::args().nth(1).unwrap_or_else(|| "medium".into());
    let density: usize = std::env::args()
        .nth(2)
        .map_or(1, |d| d.parse().expect("the density is a whole number"));
    println!("| scene | quality | elements | bake (keep_transport) | transport | relight | relight / bake | worst vs fresh bake |");
    println!("|---|---|---|---|---|---|---|---|");
    let cases = [
        (
            "Cornell box".to_string(),
            hemibake::scenes::cornell_box(),
            json!({"materials": {"light": {"emission": [8, 12, 17]}}}),
        ),
        (
            format!("hall, density {density}"),
            hemibake::scenes::hall(density),
            json!({"lights": {"sun": {"intensity": 60000}},
                   "materials": {"sky": {"emission": [400, 450, 900]}}}),
        ),
    ];
    for (name, spec, change) in cases {
        let scene = import(&spec.to_glb(), &ImportLimits::default()).expect("the scene imports");
        let params =
            RawParams::from_pairs([("quality", quality.as_str()), ("keep_transport", "true")])
                .and_then(|r| r.validate(scene.bounds().diagonal()))
                .expect("valid parameters");
        let (parent, bake) = least_of(RUNS, || {
            solve(&scene, &params, &Control::default()).expect("the bake")
        });
        let transport = parent.transport.as_ref().expect("kept");
        let mut changed = scene.clone();
        apply_changes(&mut changed, &change).expect("the change applies");
        let (relit, relit_s) = least_of(RUNS, || {
            relight(&changed, &params, transport, &Control::default()).expect("relit")
        });
        let fresh = solve(&changed, &params, &Control::default()).expect("the fresh bake");
        let brightest = fresh
            .solution
            .radiosity
            .iter()
            .flatten()
            .fold(0.0f64, |m, &v| m.max(v));
        let worst = relit
            .solution
            .radiosity
            .iter()
            .flatten()
            .zip(fresh.solution.radiosity.iter().flatten())
            .filter(|(_, &b)| b > 1e-3 * brightest)
            .map(|(a, b)| (a - b).abs() / b)
            .fold(0.0f64, f64::max);
        println!(
            "| {name} | {quality} | {} | {bake:.2} s | {:.1} MiB | {relit_s:.3} s | {:.1}% | {worst:.1e} |",
            parent.mesh.elements.len(),
            transport.bytes() as f64 / (1 << 20) as f64,
            100.0 * relit_s / bake
        );
    }
}
