//! The canonical scenes import as described: sizes, orientations, materials.

mod common;

use glam::DVec3;
use hemibake::geometry::{triangle_centroid, triangle_normal};
use hemibake::scenes;

fn normals_by_node(spec: &hemibake::scenes::SceneSpec) -> Vec<(String, DVec3, DVec3)> {
    let scene = common::load(&spec.to_glb()).unwrap();
    scene
        .triangles
        .iter()
        .map(|t| {
            let name = scene.surfaces[t.surface as usize].node_name.clone();
            (
                name,
                triangle_centroid(&t.vertices),
                triangle_normal(&t.vertices).unwrap(),
            )
        })
        .collect()
}

#[test]
fn cornell_walls_face_in_and_blocks_face_out() {
    let inside = DVec3::new(0.278, 0.2744, 0.2796);
    let tris = normals_by_node(&scenes::cornell_box());
    // A point inside each (convex) block: the mean of its triangles' centroids.
    let block_centre = |block: &str| {
        let cs: Vec<DVec3> = tris.iter().filter(|t| t.0 == block).map(|t| t.1).collect();
        cs.iter().sum::<DVec3>() / cs.len() as f64
    };
    for (name, c, n) in &tris {
        if name.ends_with("_block") {
            assert!(n.dot(*c - block_centre(name)) > 0.0, "{name} faces in");
        } else {
            assert!(n.dot(inside - *c) > 0.0, "{name} faces out");
        }
    }
    let scene = common::load(&scenes::cornell_box().to_glb()).unwrap();
    let light = scene
        .surfaces
        .iter()
        .find(|s| s.node_name == "light")
        .unwrap();
    let m = &scene.materials[light.material];
    // emissiveFactor (17, 12, 4) / 17 is stored as f32.
    for (e, want) in m.emission.iter().zip([17.0, 12.0, 4.0]) {
        assert!((e - want).abs() < 1e-6 * want, "{:?}", m.emission);
    }
    assert!((scene.area() - 1.920696).abs() < 1e-5, "{}", scene.area());
}

#[test]
fn the_cube_faces_inward_and_the_squares_face_each_other() {
    let centre = DVec3::splat(0.5);
    for (name, c, n) in normals_by_node(&scenes::closed_cube(0.5, 1.0)) {
        assert!(n.dot(centre - c) > 0.4, "{name}");
    }
    let d = 2.0;
    for (name, _, n) in normals_by_node(&scenes::parallel_squares(d)) {
        let want = if name == "source" {
            DVec3::Z
        } else {
            -DVec3::Z
        };
        assert!((n - want).length() < 1e-12, "{name}");
    }
    let blocked = normals_by_node(&scenes::blocked_parallel_squares(1.0, 0.5));
    assert!(blocked
        .iter()
        .any(|(name, c, _)| name == "blocker" && (c.z - 0.5).abs() < 1e-12));
    for (name, _, n) in normals_by_node(&scenes::perpendicular_squares()) {
        let want = if name == "source" { DVec3::Z } else { DVec3::X };
        assert!((n - want).length() < 1e-12, "{name}");
    }
}

#[test]
fn embedded_gltf_and_glb_of_every_scene_agree() {
    for (name, spec) in scenes::all() {
        let a = common::load(&spec.to_glb()).unwrap();
        let b = common::load(&spec.to_gltf()).unwrap();
        assert_eq!(a.triangles, b.triangles, "{name}");
        assert!(a.warnings.is_empty(), "{name}: {:?}", a.warnings);
    }
}
