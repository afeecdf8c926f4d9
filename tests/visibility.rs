//! Sidedness (single-sided surfaces receive on their front only but occlude from both
//! sides; double-sided ones have two live faces) and hemicube memory per method.

mod common;

use std::sync::Arc;

use common::node_factors;
use hemibake::hemicube::DeltaTable;
use hemibake::params::Method;
use hemibake::scenes::{Facing, SceneSpec};
use hemibake::visibility::{hemicube_bytes, workspace};

/// Unit source at z = 0 (facing +z), a `middle` square at z = 1 whose front faces away from
/// the source (+z), and a `far` square at z = 2 facing the source. The middle square hides
/// the far one completely: every ray from the source to it crosses z = 1 inside [0, 1]².
fn stack(middle_double_sided: bool) -> SceneSpec {
    let mut s = SceneSpec::default();
    let source = s.material("source", [0.5; 3], [1.0; 3]);
    let grey = s.material("grey", [0.5; 3], [0.0; 3]);
    let middle = s.material("middle", [0.5; 3], [0.0; 3]);
    s.materials[middle].double_sided = middle_double_sided;
    let sq = |z: f64| [[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]];
    s.quads(
        "source",
        &[sq(0.0)],
        source,
        Facing::Toward([0.5, 0.5, 1.0]),
    );
    s.quads(
        "middle",
        &[sq(1.0)],
        middle,
        Facing::AwayFrom([0.5, 0.5, 0.0]),
    );
    s.quads("far", &[sq(2.0)], grey, Facing::Toward([0.5, 0.5, 0.0]));
    s
}

#[test]
fn a_single_sided_back_face_receives_nothing_but_still_occludes() {
    for m in Method::ALL {
        let f = node_factors(&stack(false), m, 128, 0.1, &["source"]);
        assert_eq!(
            f.get("source", "middle"),
            0.0,
            "{m}: the back face is absorbed"
        );
        assert_eq!(f.get("source", "far"), 0.0, "{m}: the back face occludes");
        // What the source sees of the middle square's back is lost, not credited elsewhere.
        let row_sum: f64 = (0..f.elements.rows).map(|i| f.elements.row_sum(i)).sum();
        assert_eq!(row_sum, 0.0, "{m}");
    }
}

#[test]
fn a_double_sided_surface_receives_on_the_face_it_shows() {
    // C-11 for unit squares one apart.
    let exact = 0.19982;
    for m in Method::ALL {
        let f = node_factors(&stack(true), m, 256, 0.1, &["source"]);
        let got = f.get("source", "middle");
        assert!((got - exact).abs() < 0.002, "{m}: {got}");
        assert_eq!(f.get("source", "far"), 0.0, "{m}");
        // All of it lands on the back-face twins (the face turned to the source).
        for i in 0..f.elements.rows {
            for (j, _) in f.elements.row(i) {
                let e = &f.mesh.elements[j];
                assert!(
                    e.twin.is_some() && e.normal.z < 0.0,
                    "{m}: credited to the wrong face"
                );
            }
        }
    }
}

#[test]
fn both_faces_of_a_double_sided_surface_shoot() {
    // The middle square's two faces see the source and the far square respectively.
    let f = node_factors(&stack(true), Method::Bitbuffer, 128, 0.25, &["middle"]);
    let (mut to_source, mut to_far) = (0.0, 0.0);
    for i in 0..f.elements.rows {
        for (j, v) in f.elements.row(i) {
            let t = &f.scene.triangles[f.mesh.elements[j].triangle as usize];
            match f.scene.surfaces[t.surface as usize].node_name.as_str() {
                "source" => to_source += v,
                "far" => to_far += v,
                other => panic!("{other}"),
            }
        }
    }
    assert!(to_source > 0.0 && to_far > 0.0);
    assert!(
        (to_source - to_far).abs() < 1e-9 * to_far,
        "the configuration is symmetric"
    );
}

#[test]
fn the_bit_buffer_needs_a_64th_of_the_z_buffer() {
    let table = Arc::new(DeltaTable::new(1024));
    let bytes = Method::ALL.map(|m| workspace(m, table.clone()).hemicube_bytes());
    for (m, b) in Method::ALL.iter().zip(bytes) {
        assert_eq!(b, hemicube_bytes(*m, 1024), "{m}");
    }
    let (bit, z) = (bytes[0], bytes[3]);
    assert_eq!(bit, 3 * 1024 * 1024 / 8);
    assert!(bit * 32 <= z, "{bit} vs {z}");
    assert_eq!(z / bit, 64);
}

/// Hierarchical occlusion culling (issue 16) is exact: with it the bit buffer gives every
/// receiver the same visible form factors, bit for bit, as without it (and every
/// single-triangle receiver the same covered ones); and in a
/// building of rooms it skips most of the geometry.
#[test]
fn culling_changes_no_form_factor_and_skips_hidden_rooms() {
    use hemibake::hemicube::{DeltaTable, Frame};
    use hemibake::mesh::{subdivide, MeshParams};
    use hemibake::visibility::{element_frame, Accum, BitBuffer, VisScene, Visibility};
    for (name, spec, size) in [
        ("cornell", hemibake::scenes::cornell_box(), 0.05),
        ("building", hemibake::scenes::building(3, 1), 1.0),
        ("hall", hemibake::scenes::hall(1), 1.5),
        // Dense enough that subtrees fall between pixel centres, and clustered.
        ("dense hall", hemibake::scenes::hall(4), 1.5),
    ] {
        let scene = common::load(&spec.to_glb()).unwrap();
        let mesh = subdivide(
            &scene,
            &MeshParams::resolve(Some(size), Some(0.0), 1.0).unwrap(),
        )
        .unwrap();
        let vis = VisScene::new(&mesh, Default::default());
        for n in [64, 256] {
            let table = std::sync::Arc::new(DeltaTable::new(n));
            let mut on = BitBuffer::new(table.clone());
            let mut off = BitBuffer::without_culling(table);
            let (mut a, mut b) = (
                Accum::new(mesh.elements.len()),
                Accum::new(mesh.elements.len()),
            );
            let (mut ra, mut rb) = (Vec::new(), Vec::new());
            let step = (mesh.elements.len() / 150).max(1);
            for i in (0..mesh.elements.len()).step_by(step) {
                let f = element_frame(&mesh, &vis, i);
                let turned = Frame::new(f.apex, f.n, 0.3 * i as f64);
                for frame in [f, turned] {
                    on.form_factors(&vis, &frame, &mut a);
                    off.form_factors(&vis, &frame, &mut b);
                    a.drain_with_coverage(&mut ra);
                    b.drain_with_coverage(&mut rb);
                    // A cluster's hidden faces are skipped whole, pixels they cover and
                    // all: its covered factor is what was projected, its visible one exact.
                    let single = |r: &mut Vec<(u32, f64, f64)>| {
                        for x in r.iter_mut().filter(|x| !mesh.is_single(x.0 as usize)) {
                            x.2 = 0.0;
                        }
                        std::mem::take(r)
                    };
                    assert_eq!(
                        single(&mut ra),
                        single(&mut rb),
                        "{name}, N = {n}, element {i}"
                    );
                }
            }
            let skipped = 1.0 - on.projected as f64 / off.projected as f64;
            eprintln!(
                "{name} N = {n}: {} fragments projected with culling, {} without; {:.0}% skipped",
                on.projected,
                off.projected,
                100.0 * skipped
            );
            if name == "building" {
                // Measured: 72% at N = 64 and 79% at N = 256 (3 × 3 rooms, 1 m elements).
                assert!(skipped > 0.6, "{name}: only {skipped} culled");
            }
        }
    }
}
