//! Form factors at heat-transfer scale: the closed Cornell box with every face cut into
//! 16 × 16 quads (4,112 quads; with `aggregate=node` each convex quad is one element, 4,368 in
//! all with the ceiling's leftover triangles), `aggregate=node` at N = 128, 256,
//! 512, against the same at N = 1024 as the reference. Prints wall time, CPU time and peak
//! memory of each run, the worst error of the aggregated factors, and the closure (rows of the
//! closed box sum to 1; the floor's to 1 less the part under the blocks).
//!
//! ```sh
//! cargo run --release --example ff_scale            # the table (about a minute on 2 cores)
//! cargo run --release --example ff_scale -- --quick # 8 × 8 quads, N = 64 and 128
//! cargo run --release --example ff_scale -- --only 256 # one run, for a profiler
//! ```
//!
//! CPU time and peak memory come from Linux's /proc (utime + stime; VmHWM, reset before each
//! run through /proc/self/clear_refs), so they print as "n/a" elsewhere.

use std::time::Instant;

use hemibake::params::RawParams;
use hemibake::scene::{import, ImportLimits};
use hemibake::scenes::{closed_cornell_box_gridded, floor_fraction_under_blocks};
use hemibake::solver::{surface_form_factors, SurfaceFormFactors};

/// User + system CPU seconds of this process (clock ticks of 1/100 s, Linux's USER_HZ).
fn cpu_seconds() -> Option<f64> {
    let stat = std::fs::read_to_string("/proc/self/stat").ok()?;
    // Fields after the command name (which is in parentheses and may hold spaces).
    let rest = stat.rsplit(')').next()?;
    let f: Vec<&str> = rest.split_whitespace().collect();
    let (utime, stime): (f64, f64) = (f.get(11)?.parse().ok()?, f.get(12)?.parse().ok()?);
    Some((utime + stime) / 100.0)
}

fn reset_peak_memory() {
    let _ = std::fs::write("/proc/self/clear_refs", "5");
}

/// Peak resident memory since the last reset, in MiB.
fn peak_memory_mib() -> Option<f64> {
    let status = std::fs::read_to_string("/proc/self/status").ok()?;
    let line = status.lines().find(|l| l.starts_with("VmHWM:"))?;
    let kib: f64 = line.split_whitespace().nth(1)?.parse().ok()?;
    Some(kib / 1024.0)
}

fn fmt(v: Option<f64>, digits: usize) -> String {
    v.map_or("n/a".into(), |v| format!("{v:.digits$}"))
}

struct Run {
    n: u32,
    wall: f64,
    cpu: Option<f64>,
    peak: Option<f64>,
    ff: SurfaceFormFactors,
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let (grid, resolutions, reference): (usize, &[u32], u32) = if quick {
        (8, &[64, 128], 256)
    } else {
        (16, &[128, 256, 512], 1024)
    };
    let spec = closed_cornell_box_gridded(grid);
    let scene = import(&spec.to_glb(), &ImportLimits::default()).expect("the scene imports");
    let quads = scene.triangles.len() / 2;
    let run = |n: u32| -> Run {
        let pairs = [
            ("resolution", n.to_string()),
            ("element_size", "0".to_string()),
            ("aggregate", "node".to_string()),
        ];
        let params = RawParams::from_pairs(pairs.iter().map(|(k, v)| (*k, v.as_str())))
            .and_then(|r| r.validate(scene.bounds().diagonal()))
            .expect("valid parameters");
        reset_peak_memory();
        let (cpu0, start) = (cpu_seconds(), Instant::now());
        let ff = surface_form_factors(&scene, &params, &|_, _| {}).expect("form factors");
        let wall = start.elapsed().as_secs_f64();
        let cpu = cpu_seconds().zip(cpu0).map(|(b, a)| b - a);
        Run {
            n,
            wall,
            cpu,
            peak: peak_memory_mib(),
            ff,
        }
    };
    // `--only N`: one run at N, its time alone (for a profiler).
    if let Some(n) = std::env::args()
        .skip_while(|a| a != "--only")
        .nth(1)
        .and_then(|n| n.parse().ok())
    {
        let r = run(n);
        println!(
            "N = {n}: {} elements, {:.2} s wall, {} s CPU",
            r.ff.mesh.elements.len(),
            r.wall,
            fmt(r.cpu, 2)
        );
        return;
    }
    eprintln!("reference run at N = {reference} ...");
    let reference = run(reference);
    let hidden = floor_fraction_under_blocks(&scene, &reference.ff.mesh);
    println!(
        "closed Cornell box, {quads} quads ({} elements: quads and leftover triangles, each its own patch) in {} nodes; \
         {} threads",
        reference.ff.mesh.elements.len(),
        reference.ff.aggregated.groups,
        rayon::current_num_threads()
    );
    println!();
    println!("| N | wall s | CPU s | peak MiB | max abs error vs N = {} | max rel error (F > 0.01) | closure max abs(row − expected) |", reference.n);
    println!("|---|---|---|---|---|---|---|");
    let mut runs: Vec<Run> = resolutions.iter().map(|&n| run(n)).collect();
    runs.push(reference);
    let refm = &runs.last().expect("the reference").ff.aggregated;
    for r in &runs {
        let agg = &r.ff.aggregated;
        let (mut abs, mut rel, mut closure): (f64, f64, f64) = (0.0, 0.0, 0.0);
        for a in 0..agg.groups {
            let floor = r.ff.nodes.nodes[a].1 == "floor";
            let expected = if floor { 1.0 - hidden } else { 1.0 };
            closure = closure.max((agg.row(a).iter().sum::<f64>() - expected).abs());
            for b in 0..agg.groups {
                let (f, g) = (agg.get(a, b), refm.get(a, b));
                abs = abs.max((f - g).abs());
                if g > 0.01 {
                    rel = rel.max((f - g).abs() / g);
                }
            }
        }
        println!(
            "| {} | {:.2} | {} | {} | {abs:.1e} | {:.2}% | {closure:.1e} |",
            r.n,
            r.wall,
            fmt(r.cpu, 2),
            fmt(r.peak, 0),
            100.0 * rel
        );
    }
    println!();
    println!("(the last row is the reference itself; the floor's expected row is 1 − {hidden:.4}, the part under the blocks)");
}
