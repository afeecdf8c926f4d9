//! Hierarchical occlusion culling in the bit buffer, side by side with the plain bit buffer in
//! one run: ms per hemicube on one thread (best of three passes over 100 shooters spread over
//! the scene) and the fraction of fragments it did not have to project, on a building of rooms
//! (most geometry hidden from most shooters), the Cornell box and the hall.
//! `cargo run --release --example culling`.

use std::sync::Arc;
use std::time::Instant;

use hemibake::hemicube::DeltaTable;
use hemibake::mesh::{subdivide, MeshParams};
use hemibake::visibility::{element_frame, Accum, BitBuffer, VisScene, Visibility};

fn ms_per_shot(ws: &mut BitBuffer, vis: &VisScene, mesh: &hemibake::mesh::Mesh) -> f64 {
    let mut acc = Accum::new(mesh.elements.len());
    let mut out = Vec::new();
    let step = (mesh.elements.len() / 100).max(1);
    let shooters: Vec<usize> = (0..mesh.elements.len()).step_by(step).collect();
    let mut best = f64::INFINITY;
    for _ in 0..3 {
        let t = Instant::now();
        for &i in &shooters {
            ws.form_factors(vis, &element_frame(mesh, vis, i), &mut acc);
            acc.drain_with_coverage(&mut out);
        }
        best = best.min(t.elapsed().as_secs_f64() * 1e3 / shooters.len() as f64);
    }
    best
}

fn main() {
    let scenes = [
        ("building 4x4 rooms", hemibake::scenes::building(4, 1), 1.0),
        ("building 8x8 rooms", hemibake::scenes::building(8, 1), 1.0),
        ("cornell box", hemibake::scenes::cornell_box(), 0.03),
        ("hall, density 4", hemibake::scenes::hall(4), 0.9),
    ];
    println!(
        "{:<20} {:>9} {:>6} {:>12} {:>12} {:>8} {:>9}",
        "scene", "fragments", "N", "plain ms", "culling ms", "speedup", "skipped"
    );
    for (name, spec, size) in scenes {
        let scene = hemibake::scene::import(&spec.to_glb(), &Default::default()).unwrap();
        let params = MeshParams::resolve(Some(size), Some(0.0), 1.0).unwrap();
        let mesh = subdivide(&scene, &params).unwrap();
        let vis = VisScene::new(&mesh, Default::default());
        for n in [128, 256, 512] {
            let table = Arc::new(DeltaTable::new(n));
            let mut plain = BitBuffer::without_culling(table.clone());
            let mut culling = BitBuffer::new(table);
            let (a, b) = (
                ms_per_shot(&mut plain, &vis, &mesh),
                ms_per_shot(&mut culling, &vis, &mesh),
            );
            let skipped = 1.0 - culling.projected as f64 / plain.projected as f64;
            println!(
                "{:<20} {:>9} {:>6} {:>12.3} {:>12.3} {:>7.2}x {:>8.0}%",
                name,
                vis.bsp.fragments.len(),
                n,
                a,
                b,
                a / b,
                100.0 * skipped
            );
        }
    }
}
