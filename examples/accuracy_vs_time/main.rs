//! The accuracy-vs-time study: what each setting costs and what it buys, on scenes with known
//! answers. Writes `docs/accuracy.md` (tables) and `docs/accuracy.svg` (plots).
//!
//! ```sh
//! cargo run --release --example accuracy_vs_time              # the full study (< 10 min, 2 cores)
//! cargo run --release --example accuracy_vs_time -- --quick   # under a minute, to target/
//! cargo run --release --example accuracy_vs_time -- --out DIR # write elsewhere
//! ```
//!
//! Form factors: the three analytic cases (Howell's closed forms), every method × resolution ×
//! element size; error of the source-to-receiver factor aggregated over the source's elements,
//! and per element against the closed-form point factor where nothing blocks. Radiosity: the
//! closed cube, B = E / (1 − ρ), through the hemicube (`force_full`) by resolution × samples ×
//! rotation, and as planned (closed forms). Cornell box: each quality preset against the
//! path-traced reference of `tests/reference` (independent of the solver: its own ray
//! tracing and sampling), per surface, and against the `reference` preset.
//! CPU time and peak memory come from Linux's /proc.

mod measure;
mod plot;
#[path = "../../tests/reference/mod.rs"]
mod reference;
mod study;

use std::fmt::Write as _;
use std::path::PathBuf;
use std::time::Instant;

use hemibake::params::{Method, Quality};
use measure::{CubeRun, FfRun};
use study::{sweep, Study, Target};

/// The closed cube's reflectance: B = 1 / (1 − ρ) = 2.
const RHO: f64 = 0.5;

fn opt(v: Option<f64>, f: impl Fn(f64) -> String) -> String {
    v.map_or("n/a".into(), f)
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let args: Vec<String> = std::env::args().collect();
    let quick = args.iter().any(|a| a == "--quick");
    let out = args
        .iter()
        .position(|a| a == "--out")
        .and_then(|k| args.get(k + 1))
        .map(PathBuf::from)
        .unwrap_or_else(|| {
            PathBuf::from(if quick {
                "target/accuracy-quick"
            } else {
                "docs"
            })
        });
    std::fs::create_dir_all(&out)?;
    let started = Instant::now();
    let (resolutions, elements): (&[usize], &[f64]) = if quick {
        (&[32, 64, 128, 256], &[0.2])
    } else {
        (&[32, 64, 128, 256, 512, 1024, 2048], &[0.2, 0.1])
    };
    let cases = measure::cases();

    // 1. Form factors.
    let mut ff: Vec<FfRun> = Vec::new();
    for &element in elements {
        // The finer elements stop at N = 1024: past it their error is the element size's.
        for &n in resolutions.iter().filter(|&&n| element >= 0.2 || n <= 1024) {
            for m in Method::ALL {
                for c in &cases {
                    ff.push(measure::form_factors(c, m, n, element));
                }
            }
            eprintln!(
                "form factors: element {element}, N = {n} [{:.0} s]",
                started.elapsed().as_secs_f64()
            );
        }
    }
    // One point per setting: the worst error over the cases, the CPU time of all three.
    struct Setting {
        method: Method,
        n: usize,
        element: f64,
        error: f64,
        seconds: f64,
    }
    let mut settings: Vec<Setting> = Vec::new();
    for chunk in ff.chunks(cases.len()) {
        settings.push(Setting {
            method: chunk[0].method,
            n: chunk[0].n,
            element: chunk[0].element,
            error: chunk.iter().map(|r| r.aggregate_error).fold(0.0, f64::max),
            seconds: chunk
                .iter()
                .map(|r| r.ms_per_hemicube * r.rows as f64 / 1e3)
                .sum(),
        });
    }
    let mut order: Vec<usize> = (0..settings.len()).collect();
    order.sort_by(|&a, &b| settings[a].seconds.total_cmp(&settings[b].seconds));
    let mut front = Vec::new();
    let mut best = f64::INFINITY;
    for &k in &order {
        if settings[k].error < best {
            best = settings[k].error;
            front.push((settings[k].seconds, settings[k].error.max(1e-9)));
        }
    }
    let cheapest = |threshold: f64| {
        order
            .iter()
            .map(|&k| &settings[k])
            .find(|s| s.error <= threshold)
            .map(|s| {
                format!(
                    "{} at N = {}, element size {} ({:.3} s of CPU for the three cases; worst error {:.2e})",
                    s.method, s.n, s.element, s.seconds, s.error
                )
            })
            .unwrap_or_else(|| "not reached in this sweep".into())
    };

    // 2. Radiosity in the closed cube.
    let (cube_n, combos): (&[usize], &[(u32, bool)]) = if quick {
        (&[32, 64], &[(1, false), (1, true)])
    } else {
        (
            &[32, 64, 128, 256],
            &[(1, false), (1, true), (4, false), (4, true)],
        )
    };
    let mut cube: Vec<CubeRun> = Vec::new();
    for &n in cube_n {
        for &(samples, rotate) in combos {
            cube.push(measure::cube(RHO, n, samples, rotate, false));
        }
    }
    cube.push(measure::cube(RHO, 256, 1, false, true));
    eprintln!("closed cube [{:.0} s]", started.elapsed().as_secs_f64());

    // 3. The Cornell box and the level: each preset, and settings one parameter away from
    //    one, against the path tracer.
    let presets: &[Quality] = if quick {
        &[Quality::Draft, Quality::Medium]
    } else {
        &Quality::ALL
    };
    let traced_paths = if quick { 20_000 } else { 200_000 };
    let cornell_glb = hemibake::scenes::cornell_box().to_glb();
    let cornell_scene =
        hemibake::scene::import(&cornell_glb, &Default::default()).expect("the Cornell box");
    let cornell: Vec<measure::Bake> = presets
        .iter()
        .map(|&q| measure::bake(&cornell_scene, q, &[]))
        .collect();
    eprintln!("Cornell box [{:.0} s]", started.elapsed().as_secs_f64());
    let reference = cornell.last().expect("a preset ran");
    let traced_start = Instant::now();
    let traced = reference::trace(&cornell_glb, traced_paths, 1);
    let traced_seconds = traced_start.elapsed().as_secs_f64();
    let reports: Vec<reference::Report> = cornell
        .iter()
        .map(|r| traced.compare(&cornell_scene, &r.solved))
        .collect();
    eprintln!(
        "path-traced reference [{:.0} s]",
        started.elapsed().as_secs_f64()
    );
    let mut cornell_study = Study::new(
        "Cornell box",
        "RMS per surface",
        Target::Surface,
        &[(Quality::Medium, 0.02), (Quality::High, 0.01)],
    );
    for (bake, report) in cornell.iter().zip(&reports) {
        cornell_study.add(bake, report);
    }
    for (q, overrides) in sweep::cornell(quick) {
        let bake = measure::bake(&cornell_scene, q, &overrides);
        let report = traced.compare(&cornell_scene, &bake.solved);
        cornell_study.add(&bake, &report);
    }
    eprintln!(
        "Cornell box, the settings around the presets [{:.0} s]",
        started.elapsed().as_secs_f64()
    );
    let mut hall = hemibake::scenes::hall(1);
    hall.lights.clear();
    let hall_glb = hall.to_glb();
    let hall_scene = hemibake::scene::import(&hall_glb, &Default::default()).expect("the hall");
    let hall_start = Instant::now();
    let hall_traced = reference::trace(&hall_glb, traced_paths, 1);
    let hall_traced_seconds = hall_start.elapsed().as_secs_f64();
    let mut level_study = Study::new(
        "the level (its sky panel alone)",
        "RMS per node",
        Target::Node,
        &[(Quality::Medium, 0.03), (Quality::High, 0.015)],
    );
    for (q, overrides) in sweep::level(quick) {
        let bake = measure::bake(&hall_scene, q, &overrides);
        let report = hall_traced.compare(&hall_scene, &bake.solved);
        level_study.add(&bake, &report);
    }
    eprintln!("the level [{:.0} s]", started.elapsed().as_secs_f64());

    // 4. The paper's figure: time per hemicube against resolution.
    let fig_n: &[usize] = if quick {
        &[64, 128, 256, 512]
    } else {
        &[64, 128, 256, 512, 1024, 2048]
    };
    let shots = if quick { 5 } else { 20 };
    let per: Vec<(usize, [f64; 4])> = fig_n
        .iter()
        .map(|&n| (n, measure::per_hemicube(n, shots)))
        .collect();
    eprintln!(
        "per-hemicube times [{:.0} s]",
        started.elapsed().as_secs_f64()
    );

    // The report.
    let mut md = String::new();
    writeln!(md, "# Accuracy against time")?;
    writeln!(md)?;
    writeln!(
        md,
        "Generated by `cargo run --release --example accuracy_vs_time{}` on a {}-thread machine in {:.0} s. \
         CPU times are user + system time of all threads.",
        if quick { " -- --quick" } else { "" },
        rayon::current_num_threads(),
        started.elapsed().as_secs_f64()
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "![error vs time, time and memory vs resolution](accuracy.svg)"
    )?;
    writeln!(md)?;
    writeln!(md, "## Form factors on the analytic cases")?;
    writeln!(md)?;
    writeln!(
        md,
        "Exact: {} (Howell C-11/C-12/C-14; the blocked case by inclusion–exclusion). The \
         error is |F − exact| / exact of the source-to-receiver factor aggregated over the \
         source's elements; per element, |F(i → receiver) − F(centroid → receiver)| against \
         the closed-form point factor (unblocked cases). Rows are the source's elements, each \
         its own patch.",
        cases.iter().map(|c| c.name).collect::<Vec<_>>().join(", ")
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "Cheapest setting reaching **1%** on all three cases: {}.  \nCheapest reaching **0.1%**: {}.",
        cheapest(0.01),
        cheapest(0.001)
    )?;
    writeln!(md)?;
    writeln!(md, "| method | N | element | ms/hemicube | bytes | peak MiB | parallel | perpendicular | blocked | element max (par, perp) | element RMS (par, perp) |")?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|")?;
    for chunk in ff.chunks(cases.len()) {
        let r = &chunk[0];
        let ms: f64 = chunk.iter().map(|c| c.ms_per_hemicube).sum::<f64>() / chunk.len() as f64;
        let e = |k: usize| format!("{:.2e}", chunk[k].aggregate_error);
        let pair = |f: &dyn Fn(&FfRun) -> Option<f64>| {
            format!(
                "{}, {}",
                opt(f(&chunk[0]), |v| format!("{v:.1e}")),
                opt(f(&chunk[1]), |v| format!("{v:.1e}"))
            )
        };
        writeln!(
            md,
            "| {} | {} | {} | {ms:.3} | {} | {} | {} | {} | {} | {} | {} |",
            r.method,
            r.n,
            r.element,
            r.bytes,
            opt(
                chunk.iter().filter_map(|c| c.peak_mib).reduce(f64::max),
                |v| format!("{v:.0}")
            ),
            e(0),
            e(1),
            e(2),
            pair(&|c| c.element_max),
            pair(&|c| c.element_rms)
        )?;
    }
    writeln!(md)?;
    writeln!(
        md,
        "## Radiosity in the closed cube (ρ = {RHO}, B = {} exactly)",
        1.0 / (1.0 - RHO)
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "Elements 0.125, patches 0.25, tolerance 1e-4. `hemicube` runs draw every shot's \
         hemicube (`force_full=true`); the planned run sees that nothing can hide anything and \
         shoots closed forms. Errors are relative, over every element."
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "| run | N | samples | rotate | max error | RMS error | seconds | shots |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    for c in &cube {
        writeln!(
            md,
            "| {} | {} | {} | {} | {:.2e} | {:.2e} | {:.2} | {} |",
            c.label, c.n, c.samples, c.rotate, c.max_error, c.rms_error, c.seconds, c.shots
        )?;
    }
    writeln!(md)?;
    writeln!(md, "## The Cornell box at each quality preset")?;
    writeln!(md)?;
    let worst_stderr = traced
        .surfaces
        .iter()
        .flat_map(|s| (0..3).map(|c| s.stderr[c] / s.mean[c].max(1e-300)))
        .fold(0.0, f64::max);
    writeln!(
        md,
        "No closed form exists. The independent reference is a path tracer (`tests/reference`: \
         the glTF read with the `gltf` crate, rays through the `obvhs` BVH, next-event \
         estimation with multiple importance sampling; it shares no code with the solver), \
         {traced_paths} paths per surface in {traced_seconds:.1} s, standard error at most \
         {:.2}% per surface and channel. Errors are relative differences of hemibake's mean \
         radiosity over each surface (a flat side of a node: the blocks' five faces apart) and \
         over each node, RMS and max over surfaces × channels. The last column compares node \
         means with the `{}` preset's run instead, which shares the solver's biases.",
        100.0 * worst_stderr,
        reference.quality.name()
    )?;
    writeln!(md)?;
    writeln!(md, "| quality | N | element size | samples | tolerance | elements | shots | seconds | peak MiB | RMS per surface | max per surface | RMS per node | max vs `{}` run |", reference.quality.name())?;
    writeln!(md, "|---|---|---|---|---|---|---|---|---|---|---|---|---|")?;
    for (r, report) in cornell.iter().zip(&reports) {
        let p = r.quality.preset();
        let mut err: f64 = 0.0;
        for (a, b) in r.means.iter().zip(&reference.means) {
            for c in 0..3 {
                err = err.max((a[c] - b[c]).abs() / b[c].max(1e-12));
            }
        }
        writeln!(
            md,
            "| {} | {} | {:.4} | {} | {:e} | {} | {} | {:.1} | {} | {:.2}% | {:.2}% | {:.2}% | {:.2}% |",
            r.quality.name(),
            p.resolution,
            r.solved.mesh.params.element_size,
            p.samples,
            p.tolerance,
            r.solved.mesh.elements.len(),
            r.solved.solution.shots,
            r.seconds,
            opt(r.peak_mib, |v| format!("{v:.0}")),
            100.0 * report.surface_rms,
            100.0 * report.surface_max,
            100.0 * report.node_rms,
            100.0 * err
        )?;
    }
    writeln!(md)?;
    let medium = cornell
        .iter()
        .position(|r| r.quality == Quality::Medium)
        .map(|k| &reports[k]);
    if let Some(report) = medium {
        writeln!(
            md,
            "Per surface at `medium` (hemibake − reference, %, R G B):"
        )?;
        writeln!(md)?;
        writeln!(md, "| surface | side | reference R | ± % | R | G | B |")?;
        writeln!(md, "|---|---|---|---|---|---|---|")?;
        for row in &report.rows {
            writeln!(
                md,
                "| {} | {} | {:.4} | {:.2} | {:+.2} | {:+.2} | {:+.2} |",
                row.name,
                row.label,
                row.reference[0],
                row.stderr_pct[0],
                row.error_pct[0],
                row.error_pct[1],
                row.error_pct[2]
            )?;
        }
    }
    writeln!(md)?;
    writeln!(
        md,
        "Node means of the reference run (red channel): {}.",
        reference
            .names
            .iter()
            .zip(&reference.means)
            .map(|(n, m)| format!("{n} {:.4}", m[0]))
            .collect::<Vec<_>>()
            .join(", ")
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "## Error against wall time: the Cornell box and the level"
    )?;
    writeln!(md)?;
    writeln!(
        md,
        "Each preset as it stands (in bold) and settings one parameter away from one, baked on \
         {} threads (wall time of the solve), against the path tracer: the Cornell box's \
         reference above, and the level (`scenes::hall(1)`, {} triangles, its sky panel \
         alone) traced the same way, {traced_paths} paths per surface in \
         {hall_traced_seconds:.1} s. The Cornell box is judged per surface, the level per node \
         (the accuracy issue's measures); the front is the settings no other beats in both.",
        rayon::current_num_threads(),
        hall_scene.triangles.len()
    )?;
    for study in [&cornell_study, &level_study] {
        writeln!(md)?;
        writeln!(md, "### {}", study.name)?;
        writeln!(md)?;
        study.markdown(&mut md)?;
    }
    writeln!(md)?;
    writeln!(
        md,
        "## Time per hemicube and memory against resolution (the paper's figure)"
    )?;
    writeln!(md)?;
    writeln!(md, "Cornell box at element size 0.03, {shots} shooters spread over the box, one thread, best of three passes; bytes are one hemicube's per-pixel buffers.")?;
    writeln!(md)?;
    write!(md, "| N |")?;
    for m in Method::ALL {
        write!(md, " {m} ms |")?;
    }
    writeln!(
        md,
        " zbuffer / bitbuffer | bitbuffer bytes | zbuffer bytes |"
    )?;
    writeln!(md, "|---|---|---|---|---|---|---|---|")?;
    for (n, t) in &per {
        writeln!(
            md,
            "| {n} | {:.3} | {:.3} | {:.3} | {:.3} | {:.2} | {} | {} |",
            t[0],
            t[1],
            t[2],
            t[3],
            t[3] / t[0],
            hemibake::visibility::hemicube_bytes(Method::Bitbuffer, *n),
            hemibake::visibility::hemicube_bytes(Method::Zbuffer, *n)
        )?;
    }
    std::fs::write(out.join("accuracy.md"), md)?;

    let study_plot = |study: &Study| {
        let at = |p: &study::Point| (p.seconds, 100.0 * study.error(p));
        plot::StudyPlot {
            title: format!("{}: error vs wall time", study.name),
            y_desc: format!("{} vs the path tracer (%)", study.measure),
            presets: study
                .points
                .iter()
                .filter(|p| p.preset)
                .map(|p| (p.label.clone(), at(p)))
                .collect(),
            others: study
                .points
                .iter()
                .filter(|p| !p.preset && p.same_as.is_none())
                .map(at)
                .collect(),
            front: study
                .front()
                .into_iter()
                .map(|k| at(&study.points[k]))
                .collect(),
        }
    };
    let figure = plot::Figure {
        studies: vec![study_plot(&cornell_study), study_plot(&level_study)],
        error_vs_time: Method::ALL
            .iter()
            .map(|&m| {
                let mut pts: Vec<(f64, f64)> = settings
                    .iter()
                    .filter(|s| s.method == m)
                    .map(|s| (s.seconds, s.error.max(1e-9)))
                    .collect();
                pts.sort_by(|a, b| a.0.total_cmp(&b.0));
                (m, pts)
            })
            .collect(),
        front,
        time_vs_n: Method::ALL
            .iter()
            .enumerate()
            .map(|(k, &m)| (m, per.iter().map(|(n, t)| (*n as f64, t[k])).collect()))
            .collect(),
        bytes_vs_n: Method::ALL
            .iter()
            .map(|&m| {
                let pts = fig_n
                    .iter()
                    .map(|&n| (n as f64, hemibake::visibility::hemicube_bytes(m, n) as f64))
                    .collect();
                (m, pts)
            })
            .collect(),
    };
    plot::write(&out.join("accuracy.svg"), &figure)?;
    eprintln!(
        "wrote {} and {} in {:.0} s",
        out.join("accuracy.md").display(),
        out.join("accuracy.svg").display(),
        started.elapsed().as_secs_f64()
    );
    Ok(())
}
