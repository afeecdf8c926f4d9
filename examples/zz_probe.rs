use hemibake::hemicube::{DeltaTable, Frame};
use hemibake::visibility::{Accum, BitBuffer, VisScene, Visibility};
use std::time::Instant;
fn main() {
    for drop in [Vec::<&str>::new()] {
        let mut spec = hemibake::scenes::hall(16);
        spec.surfaces
            .retain(|s| !drop.iter().any(|d| s.name.starts_with(d)));
        let scene = hemibake::scene::import(&spec.to_glb(), &Default::default()).unwrap();
        let full = hemibake::scenes::hall(16);
        let fs = hemibake::scene::import(&full.to_glb(), &Default::default()).unwrap();
        let raw = hemibake::params::RawParams::from_pairs([("quality", "medium")]).unwrap();
        let params = raw.validate(fs.bounds().diagonal()).unwrap();
        let mesh = hemibake::mesh::subdivide(&scene, &params.mesh).unwrap();
        let vis = VisScene::new(&mesh, Default::default());
        let table = std::sync::Arc::new(DeltaTable::new(128));
        let (mut on, mut off) = (
            BitBuffer::new(table.clone()),
            BitBuffer::without_culling(table),
        );
        let mut acc = Accum::new(mesh.elements.len());
        let shooters: Vec<usize> = (0..mesh.patches.len()).step_by(1).collect();
        let t = Instant::now();
        for &p in &shooters {
            let pt = &mesh.patches[p];
            on.form_factors(
                &vis,
                &Frame::new(pt.anchor - vis.centre, pt.anchor_normal, 0.0),
                &mut acc,
            );
            acc.drain_sorted(&mut Vec::new());
        }
        let ms = t.elapsed().as_secs_f64() * 1e3 / shooters.len() as f64;
        for &p in &shooters {
            let pt = &mesh.patches[p];
            off.form_factors(
                &vis,
                &Frame::new(pt.anchor - vis.centre, pt.anchor_normal, 0.0),
                &mut acc,
            );
            acc.drain_sorted(&mut Vec::new());
        }
        println!("without {drop:?}: polygons {} fragments {} ms/hemicube {ms:.2} projected/shot {} (no culling {})", vis.polygons.len(), vis.bsp.fragments.len(), on.projected / shooters.len() as u64, off.projected / shooters.len() as u64);
    }
}
