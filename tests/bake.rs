//! The baked glTF: valid structure, the input's names, hierarchy and transforms kept, vertex
//! colours from the radiosity; and the solution JSON with per-surface means.

mod common;

use common::{mesh_doc, solve_spec, TRI};
use glam::{DMat4, DQuat, DVec3};
use hemibake::bake::{bake_glb, write_solution_json};
use hemibake::params::RawParams;
use hemibake::scenes;
use hemibake::solver::solve;
use serde_json::json;
use std::f64::consts::FRAC_1_SQRT_2;

fn params(pairs: &[(&str, &str)], diagonal: f64) -> hemibake::params::SolveParams {
    RawParams::from_pairs(pairs.iter().copied())
        .unwrap()
        .validate(diagonal)
        .unwrap()
}

/// A lit scene with a hierarchy: `root` (translated) → `arm` (rotated, scaled, mirrored) →
/// the triangle mesh, plus `lamp` (a matrix node) holding an emitting triangle above it.
fn hierarchy() -> hemibake::gltf_writer::GltfBuilder {
    let (mut b, mesh) = mesh_doc(&TRI, Some(&[0, 1, 2]), 4);
    hemibake::gltf_writer::add_material(&mut b, "lamp", [0.0; 3], [5.0; 3], false);
    let lamp_pos = b.add_vec3(&[[0.0, 0.0, 0.0], [0.0, 1.0, 0.0], [1.0, 0.0, 0.0]]);
    let lamp_mesh = b.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": lamp_pos}, "material": 1}]}),
    );
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let arm = b.push(
        "nodes",
        json!({"name": "arm", "mesh": mesh, "rotation": [s, 0, 0, s], "scale": [-2, 2, 2]}),
    );
    let lamp = b.push(
        "nodes",
        json!({"name": "lamp", "mesh": lamp_mesh, "matrix": [1,0,0,0, 0,1,0,0, 0,0,1,0, 0,1,0,1]}),
    );
    let root = b.push(
        "nodes",
        json!({"name": "root", "translation": [5, 0, 0], "children": [arm]}),
    );
    b.set_scene(&[root, lamp]);
    b
}

#[test]
fn the_bake_keeps_names_hierarchy_and_transforms() {
    let input = hierarchy().to_glb();
    let scene = common::load(&input).unwrap();
    let p = params(
        &[("element_size", "0.5"), ("resolution", "32")],
        scene.bounds().diagonal(),
    );
    let solved = solve(&scene, &p, &Default::default()).unwrap();
    let glb = bake_glb(&scene, &p, &solved);
    let out = gltf::Gltf::from_slice(&glb).expect("the gltf crate reads the bake");
    // The input's nodes, at their own indices.
    let names: Vec<_> = out.nodes().map(|n| n.name().unwrap().to_string()).collect();
    assert_eq!(names, vec!["arm", "lamp", "root"]);
    let root = out.nodes().find(|n| n.name() == Some("root")).unwrap();
    let children: Vec<_> = root
        .children()
        .map(|c| c.name().unwrap().to_string())
        .collect();
    assert_eq!(children, vec!["arm"]);
    let roots: Vec<_> = out
        .default_scene()
        .unwrap()
        .nodes()
        .map(|n| n.name().unwrap().to_string())
        .collect();
    assert_eq!(roots, vec!["root", "lamp"]);
    let arm = out.nodes().find(|n| n.name() == Some("arm")).unwrap();
    let (t, r, s) = arm.transform().decomposed();
    assert_eq!((t, s), ([0.0, 0.0, 0.0], [-2.0, 2.0, 2.0]));
    assert!(
        (r[0] - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-7
            && (r[3] - std::f32::consts::FRAC_1_SQRT_2).abs() < 1e-7
    );
    let lamp = out.nodes().find(|n| n.name() == Some("lamp")).unwrap();
    assert!(matches!(
        lamp.transform(),
        gltf::scene::Transform::Matrix { .. }
    ));
    assert_eq!(
        root.mesh().map(|m| m.index()),
        None,
        "a node without a mesh keeps none"
    );

    // The arm's baked vertices, carried through its world transform, land on the scene's
    // world-space triangle; the mirrored node's triangles are wound so that glTF shows the
    // same front face.
    let blob = out.blob.clone().unwrap();
    let world = DMat4::from_translation(DVec3::new(5.0, 0.0, 0.0))
        * DMat4::from_scale_rotation_translation(
            DVec3::new(-2.0, 2.0, 2.0),
            DQuat::from_xyzw(FRAC_1_SQRT_2, 0.0, 0.0, FRAC_1_SQRT_2),
            DVec3::ZERO,
        );
    let prim = arm.mesh().unwrap().primitives().next().unwrap();
    let reader = prim.reader(|_| Some(&blob));
    let positions: Vec<DVec3> = reader
        .read_positions()
        .unwrap()
        .map(|p| world.transform_point3(DVec3::from(p.map(|c| c as f64))))
        .collect();
    let indices: Vec<u32> = reader.read_indices().unwrap().into_u32().collect();
    let area: f64 = indices
        .chunks(3)
        .map(|t| {
            hemibake::geometry::triangle_area(&[
                positions[t[0] as usize],
                positions[t[1] as usize],
                positions[t[2] as usize],
            ])
        })
        .sum();
    assert!(
        (area - scene.area() + 0.5).abs() < 1e-5,
        "baked area {area}"
    );
    let normal = world_normal(&positions, &indices);
    let arm_tri = &scene.triangles[0];
    let want = hemibake::geometry::triangle_normal(&arm_tri.vertices).unwrap();
    // glTF: with a negative determinant the front is clockwise, i.e. the geometric normal of
    // the transformed triangle points away from the front.
    assert!(world.determinant() < 0.0);
    assert!((normal + want).length() < 1e-5, "{normal} vs {want}");
    assert!(prim.get(&gltf::Semantic::Colors(0)).is_some());
    assert!(prim
        .attributes()
        .any(|(s, _)| matches!(s, gltf::Semantic::Extras(ref n) if n == "RADIOSITY")));
    let json: serde_json::Value =
        serde_json::from_slice(&out.as_json().to_string_pretty().unwrap().into_bytes()).unwrap();
    assert_eq!(
        json["asset"]["extras"]["hemibake"]["params"]["resolution"],
        32
    );
    assert!(json["extensionsUsed"]
        .as_array()
        .unwrap()
        .iter()
        .any(|e| e == "KHR_materials_unlit"));
}

fn world_normal(p: &[DVec3], idx: &[u32]) -> DVec3 {
    let t = [p[idx[0] as usize], p[idx[1] as usize], p[idx[2] as usize]];
    hemibake::geometry::triangle_normal(&t).unwrap()
}

#[test]
fn colours_are_exposed_radiosity_clamped_and_radiosity_is_kept_raw() {
    let spec = scenes::cornell_box();
    let (scene, solved) = solve_spec(&spec, &[("element_size", "0.1"), ("resolution", "64")]);
    let p = params(
        &[("element_size", "0.1"), ("resolution", "64")],
        scene.bounds().diagonal(),
    );
    let glb = bake_glb(&scene, &p, &solved);
    let out = gltf::Gltf::from_slice(&glb).unwrap();
    let blob = out.blob.clone().unwrap();
    let (mut max_lit, mut max_raw_light) = (0.0f32, 0.0f32);
    for node in out.nodes() {
        for prim in node.mesh().unwrap().primitives() {
            let r = prim.reader(|_| Some(&blob));
            let colours: Vec<[f32; 4]> = r.read_colors(0).unwrap().into_rgba_f32().collect();
            let raw_acc = prim
                .attributes()
                .find(|(s, _)| matches!(s, gltf::Semantic::Extras(_)))
                .unwrap()
                .1;
            let view = raw_acc.view().unwrap();
            let raw: Vec<f32> = blob[view.offset()..view.offset() + view.length()]
                .chunks(4)
                .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
                .collect();
            assert!(colours
                .iter()
                .all(|c| c[..3].iter().all(|&x| (0.0..=1.0).contains(&x))));
            if node.name() == Some("light") {
                max_raw_light = raw.iter().cloned().fold(0.0, f32::max);
            } else {
                max_lit = colours
                    .iter()
                    .map(|c| c[0].max(c[1]).max(c[2]))
                    .fold(max_lit, f32::max);
            }
        }
    }
    // Auto exposure maps the brightest lit element to 1; vertex averaging softens the peak.
    assert!(max_lit > 0.5 && max_lit <= 1.0, "{max_lit}");
    // _RADIOSITY is unclamped: the light's own radiance (17, 12, 4) plus what it reflects.
    assert!(max_raw_light >= 17.0, "{max_raw_light}");
}

#[test]
fn the_json_has_radiosity_per_element_and_means_per_surface() {
    let spec = scenes::cornell_box();
    let pairs = [("element_size", "0.1"), ("resolution", "64")];
    let (scene, solved) = solve_spec(&spec, &pairs);
    let p = params(&pairs, scene.bounds().diagonal());
    let mut bytes = Vec::new();
    write_solution_json(&scene, &p, &solved, &mut bytes).unwrap();
    let doc: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    common::assert_valid(&common::schema_validator("solution"), &doc);
    let n = doc["patches"].as_array().unwrap().len();
    assert_eq!(doc["radiosity"].as_array().unwrap().len(), n);
    assert_eq!(doc["irradiance"].as_array().unwrap().len(), n);
    let surfaces = doc["surfaces"].as_array().unwrap();
    assert_eq!(surfaces.len(), 8);
    let mean = |name: &str| -> Vec<f64> {
        let s = surfaces.iter().find(|s| s["node"] == name).unwrap();
        s["radiosity"]
            .as_array()
            .unwrap()
            .iter()
            .map(|v| v.as_f64().unwrap())
            .collect()
    };
    let (red, green) = (mean("left_wall"), mean("right_wall"));
    assert!(red[0] > 3.0 * red[1], "the red wall is red: {red:?}");
    assert!(
        green[1] > 2.0 * green[0],
        "the green wall is green: {green:?}"
    );
    assert!(mean("light")[0] > 17.0);
    assert_eq!(doc["solve"]["stop"], "converged");
    // Radiosity = emission + ρ · irradiance / π, element by element.
    for (i, patch) in doc["patches"].as_array().unwrap().iter().enumerate() {
        for c in 0..3 {
            let rho = patch["reflectance"][c].as_f64().unwrap();
            let e = patch["emission"][c].as_f64().unwrap();
            let l = doc["radiosity"][i][c].as_f64().unwrap();
            let ir = doc["irradiance"][i][c].as_f64().unwrap();
            assert!(
                (l - (e + rho * ir / std::f64::consts::PI)).abs() <= 1e-9 * l.max(1.0),
                "element {i}"
            );
        }
    }
}

#[test]
fn a_double_sided_surface_bakes_both_faces() {
    let spec = scenes::blocked_parallel_squares(1.0, 0.5);
    let pairs = [("element_size", "0.25"), ("resolution", "32")];
    let (scene, solved) = solve_spec(&spec, &pairs);
    let glb = bake_glb(&scene, &params(&pairs, scene.bounds().diagonal()), &solved);
    let out = gltf::Gltf::from_slice(&glb).unwrap();
    let blocker = out.nodes().find(|n| n.name() == Some("blocker")).unwrap();
    assert_eq!(
        blocker.mesh().unwrap().primitives().count(),
        2,
        "front and back"
    );
    for p in blocker.mesh().unwrap().primitives() {
        assert!(
            !p.material().double_sided(),
            "each face is its own primitive"
        );
    }
}
