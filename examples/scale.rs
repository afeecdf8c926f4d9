//! How a bake scales with a level's tessellation (issue 16): the hall of `hemibake::scenes`
//! at densities 1, 4, 8 and 16 (about 1k, 16k, 65k and 260k triangles of the same shapes),
//! meshed at `quality=medium`, side by side in one run: triangles, patches, elements, BSP
//! build time / depth / fragments (polygons after merging coplanar faces of an element), the
//! fraction of fragments culling skips (over 20 shooters), then the whole bake at `medium`
//! (to its tolerance, or `--shots N` shots) with the time per shot, wall and CPU time, the
//! heap's peak, and per-node mean radiosity of the flat surfaces (floor, walls, roof) against
//! the densest run, and the growth exponent of the bake time from ~16k to ~260k triangles.
//!
//! Each bake runs `--repeat R` times (default 3) and the quickest is reported (wall and CPU
//! time of that run; the heap's peak of the first): this machine's run-to-run noise is ±20%,
//! and the growth compares two runs of it.
//!
//! `--turn DEG` turns the hall by DEG degrees about the vertical and then about the x axis
//! before it is written (glTF's f32 positions then round its flat surfaces off their planes,
//! as a level modelled off the axes is): the same shapes, what orientation costs.
//!
//! `cargo run --release --example scale [-- --shots N --max-density D --repeat R --turn DEG
//! k=v ...]`, the `k=v` pairs (e.g. `object_elements=0`) added to the preset's parameters.

use std::time::Instant;

use hemibake::hemicube::DeltaTable;
use hemibake::meter::{CountingAlloc, Interval};
use hemibake::params::RawParams;
use hemibake::solver::{solve, Control};
use hemibake::visibility::{element_frame, Accum, BitBuffer, VisScene, Visibility};

#[global_allocator]
static ALLOC: CountingAlloc = CountingAlloc;

fn cpu_seconds() -> f64 {
    // utime + stime of this process, in clock ticks (100 per second on Linux).
    std::fs::read_to_string("/proc/self/stat")
        .ok()
        .and_then(|s| {
            let rest = s.rsplit(')').next()?.split_whitespace().collect::<Vec<_>>();
            let ticks: f64 =
                rest.get(11)?.parse::<f64>().ok()? + rest.get(12)?.parse::<f64>().ok()?;
            Some(ticks / 100.0)
        })
        .unwrap_or(f64::NAN)
}

fn arg(name: &str, default: usize) -> usize {
    let args: Vec<String> = std::env::args().collect();
    args.iter()
        .position(|a| a == name)
        .and_then(|i| args.get(i + 1))
        .and_then(|v| v.parse().ok())
        .unwrap_or(default)
}

const FLAT: [&str; 3] = ["floor", "walls", "roof"];

fn main() {
    ALLOC.install();
    let shots = arg("--shots", 0);
    let max_density = arg("--max-density", 16);
    let repeat = arg("--repeat", 3).max(1);
    let turn = (arg("--turn", 0) as f64).to_radians();
    println!(
        "{:>9} {:>9} {:>9} {:>7} {:>6} {:>9} {:>7} {:>6} {:>9} {:>8} {:>8} {:>9} {:>8}",
        "triangles",
        "patches",
        "elements",
        "bsp s",
        "depth",
        "fragments",
        "culled",
        "shots",
        "ms/shot",
        "wall s",
        "cpu s",
        "peak MiB",
        "unshot"
    );
    let mut means: Vec<(usize, Vec<[f64; 3]>)> = Vec::new();
    let mut walls: Vec<(f64, f64)> = Vec::new();
    for d in [1usize, 4, 8, 16].into_iter().filter(|&d| d <= max_density) {
        let mut spec = hemibake::scenes::hall(d);
        if turn != 0.0 {
            // About the vertical, then about the x axis: positions and the sun alike.
            let (s, c) = turn.sin_cos();
            let rotate = |[x, y, z]: [f64; 3]| {
                let (x, z) = (c * x - s * z, s * x + c * z);
                [x, c * y - s * z, s * y + c * z]
            };
            for surface in &mut spec.surfaces {
                surface.positions.iter_mut().for_each(|p| *p = rotate(*p));
            }
            for light in &mut spec.lights {
                light.direction = rotate(light.direction);
            }
        }
        let scene = hemibake::scene::import(&spec.to_glb(), &Default::default()).unwrap();
        let shots_text = shots.to_string();
        let mut pairs = vec![("quality", "medium")];
        if shots > 0 {
            pairs.push(("max_shots", shots_text.as_str()));
        }
        let given: Vec<String> = std::env::args().filter(|a| a.contains('=')).collect();
        pairs.extend(given.iter().filter_map(|a| a.split_once('=')));
        let raw = RawParams::from_pairs(pairs).unwrap();
        let params = raw.validate(scene.bounds().diagonal()).unwrap();
        let mesh = hemibake::mesh::subdivide(&scene, &params.mesh).unwrap();
        let t = Instant::now();
        let vis = VisScene::new(&mesh, Default::default());
        let bsp_s = t.elapsed().as_secs_f64();
        let table = std::sync::Arc::new(DeltaTable::new(params.resolution as usize));
        let (mut on, mut off) = (
            BitBuffer::new(table.clone()),
            BitBuffer::without_culling(table),
        );
        let mut acc = Accum::new(mesh.elements.len());
        let step = (mesh.elements.len() / 20).max(1);
        for i in (0..mesh.elements.len()).step_by(step) {
            let frame = element_frame(&mesh, &vis, i);
            on.form_factors(&vis, &frame, &mut acc);
            off.form_factors(&vis, &frame, &mut acc);
            acc.drain_sorted(&mut Vec::new());
        }
        let culled = 1.0 - on.projected as f64 / off.projected.max(1) as f64;
        drop(vis);
        let (mut best, mut peak) = (None::<(f64, f64, _)>, 0.0);
        for run in 0..repeat {
            let (cpu0, wall) = (cpu_seconds(), Instant::now());
            let interval = Interval::begin();
            let solved = solve(&scene, &params, &Control::default()).unwrap();
            let wall_s = wall.elapsed().as_secs_f64();
            if run == 0 {
                peak = interval.map_or(0, |i| i.end()) as f64 / (1 << 20) as f64;
            }
            let cpu = cpu_seconds() - cpu0;
            if best.as_ref().is_none_or(|b| wall_s < b.0) {
                best = Some((wall_s, cpu, solved));
            }
        }
        let (wall_s, cpu, solved) = best.expect("at least one run");
        let s = &solved.solution;
        println!(
            "{:>9} {:>9} {:>9} {:>7.2} {:>6} {:>9} {:>6.0}% {:>6} {:>9.1} {:>8.1} {:>8.1} {:>9.0} {:>8.2e}",
            scene.triangles.len(),
            solved.stats.patches,
            solved.stats.elements,
            bsp_s,
            solved.stats.bsp_depth,
            solved.stats.bsp_fragments,
            100.0 * culled,
            s.shots,
            solved.stats.solve_ms / s.shots.max(1) as f64,
            wall_s,
            cpu,
            peak,
            s.unshot_fraction
        );
        let surfaces =
            hemibake::bake::surface_means(&scene, &solved.mesh, &s.radiosity, &s.irradiance);
        let flat: Vec<[f64; 3]> = FLAT
            .iter()
            .map(|name| {
                surfaces
                    .iter()
                    .find(|m| m.node == *name)
                    .map_or([0.0; 3], |m| m.radiosity)
            })
            .collect();
        means.push((scene.triangles.len(), flat));
        walls.push((scene.triangles.len() as f64, wall_s));
    }
    if let (Some(a), Some(b)) = (walls.iter().find(|w| w.0 > 10_000.0), walls.last()) {
        if b.0 > a.0 {
            println!(
                "\nbake wall time from {:.0} to {:.0} triangles: {:.1}× ({:.2} s → {:.2} s), \
                 exponent {:.2}",
                a.0,
                b.0,
                b.1 / a.1,
                a.1,
                b.1,
                (b.1 / a.1).ln() / (b.0 / a.0).ln()
            );
        }
    }
    if let Some((_, densest)) = means.last().cloned() {
        println!(
            "\nper-node mean radiosity (green) of the flat surfaces (not converged where the unshot \
             fraction is large), and its difference from the densest run"
        );
        for (triangles, flat) in &means {
            let cells: Vec<String> = FLAT
                .iter()
                .zip(flat.iter().zip(&densest))
                .map(|(name, (m, r))| {
                    format!("{name} {:.2} ({:+.1}%)", m[1], 100.0 * (m[1] / r[1] - 1.0))
                })
                .collect();
            println!("{triangles:>9} triangles: {}", cells.join(", "));
        }
    }
}
