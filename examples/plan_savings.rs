//! What the solve plan's skips save, each scene solved twice side by side in one run: as
//! planned, and with `force_full=true` (every effect simulated). Prints wall time of each,
//! the speed-up, and the largest difference in radiosity (relative to the largest value).
//!
//! ```sh
//! cargo run --release --example plan_savings
//! ```

use std::time::Instant;

use hemibake::params::RawParams;
use hemibake::scene::{import, ImportLimits};
use hemibake::scenes::{self, SceneSpec};
use hemibake::solver::{solve, Solved};

fn run(spec: &SceneSpec, pairs: &[(&str, &str)], full: bool) -> (f64, Solved) {
    let scene = import(&spec.to_glb(), &ImportLimits::default()).expect("the scene imports");
    let mut pairs = pairs.to_vec();
    pairs.push(("force_full", if full { "true" } else { "false" }));
    let params = RawParams::from_pairs(pairs)
        .and_then(|r| r.validate(scene.bounds().diagonal()))
        .expect("valid parameters");
    let start = Instant::now();
    let solved = solve(&scene, &params, &Default::default()).expect("the solve runs");
    (start.elapsed().as_secs_f64(), solved)
}

fn max_rel_diff(a: &[[f64; 3]], b: &[[f64; 3]]) -> f64 {
    let scale = a.iter().flatten().fold(0.0f64, |m, &v| m.max(v.abs()));
    let d = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0, f64::max);
    if scale > 0.0 {
        d / scale
    } else {
        d
    }
}

/// A scene, what its plan skips, and its parameters.
type Case = (
    &'static str,
    &'static str,
    SceneSpec,
    Vec<(&'static str, &'static str)>,
);

fn main() {
    let cases: Vec<Case> = vec![
        (
            "closed cube ρ 0.9 (no occlusion, grey)",
            "occlusion, colour",
            scenes::closed_cube(0.9, 1.0),
            vec![("element_size", "0.1"), ("tolerance", "1e-5")],
        ),
        (
            "facing squares d = 1 (no occlusion, grey)",
            "occlusion, colour",
            scenes::parallel_squares(1.0),
            vec![("element_size", "0.04"), ("tolerance", "1e-4")],
        ),
        (
            "blocked squares, full matrix (grey)",
            "colour",
            scenes::blocked_parallel_squares(1.0, 0.5),
            vec![
                ("element_size", "0.08"),
                ("form_factors", "true"),
                ("tolerance", "1e-6"),
            ],
        ),
        (
            "lamp over a black floor (nothing reflects)",
            "interreflection",
            scenes::lamp_over_black_floor(),
            vec![("element_size", "0.04"), ("tolerance", "1e-6")],
        ),
    ];
    println!("| scene | skipped | elements | planned s | force_full s | speed-up | max rel diff | planned vs exact |");
    println!("|---|---|---|---|---|---|---|---|");
    for (name, skipped, spec, pairs) in cases {
        let (t_plan, planned) = run(&spec, &pairs, false);
        let (t_full, full) = run(&spec, &pairs, true);
        // The closed cube's exact answer: B = E / (1 − ρ) on every element.
        let exact = if name.starts_with("closed cube") {
            let uniform = vec![[10.0; 3]; planned.mesh.elements.len()];
            format!(
                "{:.1e} (force_full {:.1e})",
                max_rel_diff(&uniform, &planned.solution.radiosity),
                max_rel_diff(&uniform, &full.solution.radiosity)
            )
        } else {
            "—".to_string()
        };
        println!(
            "| {name} | {skipped} | {} | {t_plan:.2} | {t_full:.2} | {:.1}× | {:.1e} | {exact} |",
            planned.mesh.elements.len(),
            t_full / t_plan,
            max_rel_diff(&planned.solution.radiosity, &full.solution.radiosity)
        );
    }
}
