//! Per-shot hemicube time of the four visibility methods, side by side in one run, on the
//! Cornell box meshed to about 5,000 elements, N = 128…4096:
//! `cargo run --release --example bench_methods` (`-- --quick` for N ≤ 512 and fewer shots).
//!
//! A shot is one hemicube: clear, project every visible polygon, sum the form factors. Shots
//! are taken from elements spread over the whole box, on one thread, so the figures are the
//! cost of one hemicube, not of the parallel row computation.

use std::sync::Arc;
use std::time::Instant;

use hemibake::hemicube::DeltaTable;
use hemibake::mesh::{subdivide, Mesh, MeshParams};
use hemibake::params::Method;
use hemibake::scene::{import, ImportLimits};
use hemibake::visibility::{element_frame, hemicube_bytes, workspace, Accum, VisScene};

fn cornell_mesh(target: usize) -> Mesh {
    let scene = import(
        &hemibake::scenes::cornell_box().to_glb(),
        &ImportLimits::default(),
    )
    .unwrap();
    let mut size = 0.08;
    loop {
        let mesh = subdivide(
            &scene,
            &MeshParams::resolve(Some(size), Some(0.0), 1.0).unwrap(),
        )
        .unwrap();
        if mesh.elements.len() >= target {
            return mesh;
        }
        size *= 0.97;
    }
}

fn main() {
    let quick = std::env::args().any(|a| a == "--quick");
    let mesh = cornell_mesh(5000);
    let t = Instant::now();
    let vis = VisScene::new(&mesh, Default::default());
    println!(
        "Cornell box: {} elements (element_size {:.4}), BSP {} fragments, depth {}, built in {:.1} ms",
        mesh.elements.len(),
        mesh.params.element_size,
        vis.bsp.fragments.len(),
        vis.bsp.depth,
        t.elapsed().as_secs_f64() * 1e3
    );
    let resolutions: &[usize] = if quick {
        &[128, 256, 512]
    } else {
        &[128, 256, 512, 1024, 2048, 4096]
    };
    let shots = if quick { 10 } else { 40 };
    let shooters: Vec<usize> = (0..shots)
        .map(|k| k * mesh.elements.len() / shots)
        .collect();
    println!();
    println!("ms per shot (mean over {shots} hemicubes, best of 3 passes, one thread)");
    print!("{:>6}", "N");
    for m in Method::ALL {
        print!(" {:>18}", m.name());
    }
    println!(" {:>12} {:>12}", "zbuf/bitbuf", "f2b/bitbuf");
    let mut memory = Vec::new();
    for &n in resolutions {
        let table = Arc::new(DeltaTable::new(n));
        let mut times = Vec::new();
        let mut sums = Vec::new();
        for m in Method::ALL {
            let mut ws = workspace(m, table.clone());
            let mut acc = Accum::new(vis.receivers);
            // A form-factor row: the visible sums only, as `fold_rows` takes them.
            acc.set_coverage(false);
            let mut row = Vec::new();
            let mut total = 0.0;
            // The best of three passes: the machine's jitter only ever adds time.
            let mut best = f64::INFINITY;
            for _ in 0..3 {
                total = 0.0;
                let t = Instant::now();
                for &i in &shooters {
                    ws.form_factors(&vis, &element_frame(&mesh, &vis, i), &mut acc);
                    total += acc.sum();
                    acc.drain_sorted(&mut row);
                }
                best = best.min(t.elapsed().as_secs_f64() * 1e3 / shots as f64);
            }
            times.push(best);
            sums.push(total);
        }
        print!("{n:>6}");
        for t in &times {
            print!(" {t:>18.3}");
        }
        println!(
            " {:>12.2} {:>12.2}",
            times[3] / times[0],
            times[1] / times[0]
        );
        let spread = sums.iter().fold(0.0f64, |a, &s| a.max((s - sums[0]).abs()));
        assert!(
            spread < 1e-6 * shots as f64,
            "methods disagree on the row sums: {sums:?}"
        );
        memory.push((n, Method::ALL.map(|m| hemicube_bytes(m, n))));
    }
    println!();
    println!(
        "hemicube buffer bytes per method (tables of delta form factors are shared, not counted)"
    );
    print!("{:>6}", "N");
    for m in Method::ALL {
        print!(" {:>18}", m.name());
    }
    println!(" {:>12}", "zbuf/bitbuf");
    for (n, b) in memory {
        print!("{n:>6}");
        for x in b {
            print!(" {x:>18}");
        }
        println!(" {:>12.1}", b[3] as f64 / b[0] as f64);
    }
}
