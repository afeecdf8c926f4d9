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

/// A convex closed shell (the hall's statue at density 4, a 32 × 64 sphere on its plinth) is
/// kept whole in the tree, in unordered subtrees (`visibility/closed.rs`), and every method
/// drawing through that tree sees what it sees through the tree that orders the shell's
/// faces as any others: from every element (the statue's own and the plinth's under it
/// among them), from around the statue, from just off its surface and from inside it.
#[test]
fn a_convex_shell_is_kept_whole_and_seen_as_through_an_ordered_tree() {
    use glam::DVec3;
    use hemibake::hemicube::Frame;
    use hemibake::mesh::{subdivide, MeshParams};
    use hemibake::visibility::{element_frame, Accum, VisScene};
    let mut spec = hemibake::scenes::hall(4);
    spec.lights.clear();
    let scene = common::load(&spec.to_glb()).unwrap();
    let mesh = subdivide(
        &scene,
        &MeshParams::resolve(Some(1.5), Some(0.0), 1.0).unwrap(),
    )
    .unwrap();
    let h = Default::default();
    let vis = VisScene::new(&mesh, h);
    vis.bsp.assert_well_formed().unwrap();
    let centre = DVec3::new(15.0, 2.0, 7.5) - vis.centre;
    let statue = (0..vis.shells.len() as u32)
        .find(|&s| vis.shells[s as usize].contains(centre))
        .expect("the statue is a closed shell");
    assert!(vis.is_convex(statue));
    let faces = vis.polygons.iter().filter(|p| p.shell == statue).count();
    let on_statue = |v: &VisScene| {
        v.bsp
            .fragments
            .iter()
            .filter(|f| v.polygons[f.source as usize].shell == statue)
            .count()
    };
    // Measured: 3,968 faces, 3,968 fragments; 6,475 in the ordered tree (depth 27 and 76).
    assert_eq!(on_statue(&vis), faces, "no face of the statue is cut");
    assert!(vis.bsp.nodes.iter().any(|n| n.unordered));
    let mut ordered = VisScene::new(&mesh, h);
    ordered.order_convex_shells(&mesh, h);
    ordered.bsp.assert_well_formed().unwrap();
    assert!(!ordered.bsp.nodes.iter().any(|n| n.unordered));
    eprintln!(
        "statue: {faces} faces, {} fragments unordered, {} ordered; depth {} against {}",
        on_statue(&vis),
        on_statue(&ordered),
        vis.bsp.depth,
        ordered.bsp.depth
    );
    let mut frames: Vec<Frame> = (0..mesh.elements.len())
        .filter(|i| {
            i % 50 == 0
                || vis.shells[statue as usize].contains(mesh.elements[*i].centroid - vis.centre)
        })
        .map(|i| element_frame(&mesh, &vis, i))
        .collect();
    for k in 0..24 {
        // Around the statue, 1.02 to 4 radii from its centre, looking at it or away.
        let (a, b) = (k as f64 * 2.399, (k as f64 / 24.0 - 0.4) * 2.6);
        let r = [1.02, 1.3, 2.0, 4.0][k % 4];
        let d = DVec3::new(b.cos() * a.cos(), b.sin(), b.cos() * a.sin());
        let toward = if k % 3 == 0 { d } else { -d };
        frames.push(Frame::new(centre + r * d, toward, 0.1 * k as f64));
    }
    // Inside the solid, where every face is a back face.
    frames.push(Frame::new(centre, DVec3::Y, 0.0));
    frames.push(Frame::new(
        centre + DVec3::new(0.3, -0.5, 0.2),
        DVec3::X,
        0.7,
    ));
    // The methods that draw through the tree (the Z-buffer does not), and the bit buffer
    // without culling, whose skip of a convex shell's back faces is its own branch.
    let table = Arc::new(DeltaTable::new(128));
    type Make = Box<dyn Fn() -> Box<dyn hemibake::visibility::Visibility>>;
    let mut methods: Vec<(String, Make)> = [
        Method::Bitbuffer,
        Method::BspFrontToBack,
        Method::BspBackToFront,
    ]
    .into_iter()
    .map(|m| {
        let t = table.clone();
        (
            m.to_string(),
            Box::new(move || workspace(m, t.clone())) as Make,
        )
    })
    .collect();
    let t = table.clone();
    methods.push((
        "bitbuffer without culling".into(),
        Box::new(move || Box::new(hemibake::visibility::BitBuffer::without_culling(t.clone()))),
    ));
    for (method, make) in &methods {
        let (mut a, mut b) = (make(), make());
        let (mut acc_a, mut acc_b) = (
            Accum::new(mesh.elements.len()),
            Accum::new(mesh.elements.len()),
        );
        let (mut ra, mut rb) = (Vec::new(), Vec::new());
        let mut worst = 0.0f64;
        for (k, frame) in frames.iter().enumerate() {
            a.form_factors(&vis, frame, &mut acc_a);
            b.form_factors(&ordered, frame, &mut acc_b);
            acc_a.drain_with_coverage(&mut ra);
            acc_b.drain_with_coverage(&mut rb);
            let mut rows = std::collections::BTreeMap::<u32, [f64; 2]>::new();
            for &(j, v, _) in &ra {
                rows.entry(j).or_default()[0] = v;
            }
            for &(j, v, _) in &rb {
                rows.entry(j).or_default()[1] = v;
            }
            for (j, [x, y]) in rows {
                worst = worst.max((x - y).abs());
                assert!(
                    (x - y).abs() <= 1e-12,
                    "{method}, frame {k}: receiver {j} sees {x:e} unordered, {y:e} ordered"
                );
            }
        }
        eprintln!(
            "{method}: worst difference {worst:e} over {} frames",
            frames.len()
        );
    }
    // Shadow rays through the unordered subtrees are blocked as through the ordered tree.
    let (mut sa, mut sb) = (Vec::new(), Vec::new());
    let mut blocked = 0;
    for k in 0..2000 {
        let t = k as f64 * 0.618_033_988_749_895;
        let from = centre + DVec3::new(3.0 * t.cos(), 2.5 * (t * 1.7).sin(), 3.0 * t.sin());
        let to = centre
            - DVec3::new(
                2.5 * (t * 0.9).cos(),
                1.5 * (t * 2.3).cos(),
                2.5 * (t * 0.9).sin(),
            );
        let x = vis.bsp.segment_blocked(from, to, |_| false, &mut sa);
        assert_eq!(
            x,
            ordered.bsp.segment_blocked(from, to, |_| false, &mut sb),
            "segment {k}"
        );
        blocked += x as usize;
    }
    assert!(blocked > 200 && blocked < 1800, "{blocked} of 2000 blocked");
}
