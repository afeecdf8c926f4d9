//! Scene import: transforms, primitive modes, materials, and every validation error.

mod common;

use common::*;
use glam::DVec3;
use hemibake::geometry::triangle_normal;
use hemibake::gltf_writer::GltfBuilder;
use hemibake::scene::{import, ImportLimits};
use serde_json::json;

const NO_Z: f64 = 1e-12;

fn world(b: &GltfBuilder) -> Vec<[DVec3; 3]> {
    load_glb(b)
        .unwrap()
        .triangles
        .iter()
        .map(|t| t.vertices)
        .collect()
}

#[test]
fn nested_trs_compose_parent_times_child_translation_rotation_scale() {
    let (mut b, mesh) = mesh_doc(&TRI, None, 4);
    // Child: scale 2, then a quarter turn about z, then translate by (0, 0, 1).
    let s = std::f64::consts::FRAC_1_SQRT_2;
    let child = b.push(
        "nodes",
        json!({"mesh": mesh, "scale": [2, 2, 2], "rotation": [0, 0, s, s], "translation": [0, 0, 1]}),
    );
    let parent = b.push(
        "nodes",
        json!({"translation": [10, 0, 0], "children": [child]}),
    );
    b.set_scene(&[parent]);
    let t = world(&b)[0];
    assert!(close(t[0], DVec3::new(10.0, 0.0, 1.0), NO_Z), "{t:?}");
    assert!(close(t[1], DVec3::new(10.0, 2.0, 1.0), NO_Z), "{t:?}");
    assert!(close(t[2], DVec3::new(8.0, 0.0, 1.0), NO_Z), "{t:?}");
}

#[test]
fn matrix_nodes_are_column_major() {
    let (mut b, mesh) = mesh_doc(&TRI, None, 4);
    // Translate by (1, 2, 3) and scale x by 3, written as a column-major matrix.
    let m = [3, 0, 0, 0, 0, 1, 0, 0, 0, 0, 1, 0, 1, 2, 3, 1];
    let n = b.push("nodes", json!({"mesh": mesh, "matrix": m}));
    b.set_scene(&[n]);
    let t = world(&b)[0];
    assert!(close(t[1], DVec3::new(4.0, 2.0, 3.0), NO_Z), "{t:?}");
}

#[test]
fn mirrored_transforms_keep_the_front_face_in_front() {
    // Mirroring x maps a +z-facing triangle to a +z-facing triangle with reversed winding;
    // glTF renders it front-facing, so the import must flip the winding back.
    let (mut b, mesh) = mesh_doc(&TRI, None, 4);
    let n = b.push("nodes", json!({"mesh": mesh, "scale": [-1, 1, 1]}));
    b.set_scene(&[n]);
    let scene = load_glb(&b).unwrap();
    assert!(scene.surfaces[0].mirrored);
    let normal = triangle_normal(&scene.triangles[0].vertices).unwrap();
    assert!(close(normal, DVec3::Z, NO_Z), "{normal}");
    // Mirrored twice (parent and child) is not mirrored.
    let (mut b, mesh) = mesh_doc(&TRI, None, 4);
    let c = b.push("nodes", json!({"mesh": mesh, "scale": [1, -1, 1]}));
    let p = b.push("nodes", json!({"scale": [-1, 1, 1], "children": [c]}));
    b.set_scene(&[p]);
    let scene = load_glb(&b).unwrap();
    assert!(!scene.surfaces[0].mirrored);
    assert!(close(
        triangle_normal(&scene.triangles[0].vertices).unwrap(),
        DVec3::Z,
        NO_Z
    ));
}

/// A unit square in z = 0 as four vertices, in the order a strip and a fan both want.
fn square_for(mode: u32) -> Vec<[f32; 3]> {
    match mode {
        5 => vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [0.0, 1.0, 0.0],
            [1.0, 1.0, 0.0],
        ],
        _ => vec![
            [0.0, 0.0, 0.0],
            [1.0, 0.0, 0.0],
            [1.0, 1.0, 0.0],
            [0.0, 1.0, 0.0],
        ],
    }
}

#[test]
fn strips_and_fans_make_front_facing_triangles_indexed_or_not() {
    for mode in [5, 6] {
        for indexed in [false, true] {
            let pos = square_for(mode);
            let idx = [0u32, 1, 2, 3];
            let (mut b, mesh) = mesh_doc(&pos, indexed.then_some(&idx[..]), mode);
            let n = b.push("nodes", json!({"mesh": mesh}));
            b.set_scene(&[n]);
            let scene = load_glb(&b).unwrap();
            assert_eq!(scene.triangles.len(), 2, "mode {mode}");
            assert!((scene.area() - 1.0).abs() < NO_Z, "mode {mode}");
            for t in &scene.triangles {
                assert!(
                    close(triangle_normal(&t.vertices).unwrap(), DVec3::Z, NO_Z),
                    "mode {mode}"
                );
            }
            assert_eq!(scene.triangles[1].index, 1);
        }
    }
}

#[test]
fn points_and_lines_are_skipped_with_a_warning() {
    let (mut b, mesh) = mesh_doc(&TRI, None, 1);
    let n = b.push("nodes", json!({"mesh": mesh}));
    b.set_scene(&[n]);
    let scene = load_glb(&b).unwrap();
    assert!(scene.triangles.is_empty());
    assert_eq!(
        scene.warnings,
        vec!["meshes[0].primitives[0]: mode Lines has no triangles; skipped"]
    );
}

#[test]
fn triangles_remember_their_source() {
    let (mut b, mesh) = mesh_doc(&square_for(4), Some(&[0, 1, 2, 0, 2, 3]), 4);
    let a = b.push("nodes", json!({"name": "floor", "mesh": mesh}));
    let c = b.push("nodes", json!({"mesh": mesh, "translation": [0, 0, 5]}));
    b.set_scene(&[a, c]);
    let scene = load_glb(&b).unwrap();
    assert_eq!(scene.triangles.len(), 4);
    let s1 = &scene.surfaces[scene.triangles[3].surface as usize];
    assert_eq!(
        (s1.node, s1.node_name.as_str(), s1.mesh, s1.primitive),
        (1, "node1", 0, 0)
    );
    assert_eq!(scene.surfaces[0].node_name, "floor");
    assert_eq!(scene.triangles[3].index, 1);
}

fn material_doc(material: serde_json::Value) -> GltfBuilder {
    let mut b = triangle_doc();
    b.json_mut()["materials"] = json!([material]);
    b
}

#[test]
fn materials_convert_base_colour_metallic_and_emissive_strength() {
    let mut b = material_doc(json!({
        "pbrMetallicRoughness": {"baseColorFactor": [0.8, 0.6, 0.4, 1.0], "metallicFactor": 0.25},
        "emissiveFactor": [1.0, 0.5, 0.0],
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 10.0}},
        "doubleSided": true
    }));
    b.use_extension("KHR_materials_emissive_strength");
    let m = &load_glb(&b).unwrap().materials[0];
    let r = m.reflectance;
    let f32_tol = 1e-7; // the factors are stored as f32 in the file
    assert!(
        (r[0] - 0.6).abs() < f32_tol
            && (r[1] - 0.45).abs() < f32_tol
            && (r[2] - 0.3).abs() < f32_tol,
        "{r:?}"
    );
    assert_eq!(m.emission, [10.0, 5.0, 0.0]);
    assert!(m.double_sided);
}

#[test]
fn a_primitive_without_material_gets_the_gltf_default() {
    let mut b = triangle_doc();
    b.json_mut()["meshes"][0]["primitives"][0]
        .as_object_mut()
        .unwrap()
        .remove("material");
    let scene = load_glb(&b).unwrap();
    let m = scene.material_of(&scene.triangles[0]);
    assert_eq!(m.gltf_index, None);
    assert_eq!(
        (m.reflectance, m.emission, m.double_sided),
        ([0.0; 3], [0.0; 3], false)
    );
    assert!(scene
        .warnings
        .iter()
        .any(|w| w.contains("default material")));
}

#[test]
fn reflectance_outside_the_unit_interval_is_named() {
    let b =
        material_doc(json!({"pbrMetallicRoughness": {"baseColorFactor": [1.5, 0.5, 0.5, 1.0]}}));
    assert_eq!(
        error_of(&b),
        "materials[0]: pbrMetallicRoughness.baseColorFactor[0] = 1.5 is outside [0, 1]"
    );
    let b = material_doc(json!({"pbrMetallicRoughness": {"metallicFactor": -0.5}}));
    assert!(error_of(&b).starts_with("materials[0]: pbrMetallicRoughness.metallicFactor = -0.5"));
}

#[test]
fn negative_emission_is_named() {
    let b = material_doc(json!({"emissiveFactor": [0.0, -1.0, 0.0]}));
    assert_eq!(
        error_of(&b),
        "materials[0]: emissiveFactor[1] = -1 is negative emission"
    );
    let b = material_doc(json!({
        "emissiveFactor": [1.0, 1.0, 1.0],
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": -2.0}}
    }));
    assert!(error_of(&b).starts_with(
        "materials[0]: extensions.KHR_materials_emissive_strength.emissiveStrength = -2"
    ));
}

#[test]
fn infinite_factors_are_refused() {
    // 1e39 overflows the f32 the factors are stored in.
    let b = material_doc(json!({"emissiveFactor": [1e39, 0.0, 0.0]}));
    assert_eq!(
        error_of(&b),
        "materials[0]: emissiveFactor[0] = inf is not finite"
    );
}

#[test]
fn nan_and_infinite_positions_are_named() {
    for bad in [f32::NAN, f32::INFINITY] {
        let (mut b, mesh) = mesh_doc(
            &[[0.0, 0.0, 0.0], [1.0, bad, 0.0], [0.0, 1.0, 0.0]],
            None,
            4,
        );
        let n = b.push("nodes", json!({"mesh": mesh}));
        b.set_scene(&[n]);
        // The builder's min/max would carry the NaN into the JSON; keep them finite.
        b.json_mut()["accessors"][0]["min"] = json!([0, 0, 0]);
        b.json_mut()["accessors"][0]["max"] = json!([1, 1, 0]);
        assert_eq!(
            error_of(&b).split(": vertex").next().unwrap(),
            "accessors[0] (meshes[0].primitives[0].attributes.POSITION)"
        );
        assert!(error_of(&b).contains("vertex 1 is not finite"));
    }
}

#[test]
fn an_index_out_of_range_is_named() {
    let (mut b, mesh) = mesh_doc(&TRI, Some(&[0, 1, 812]), 4);
    let n = b.push("nodes", json!({"mesh": mesh}));
    b.set_scene(&[n]);
    assert_eq!(
        error_of(&b),
        "meshes[0].primitives[0]: index 812 out of range for 3 vertices"
    );
}

#[test]
fn an_accessor_beyond_its_buffer_view_is_named() {
    let mut b = triangle_doc();
    b.json_mut()["accessors"][0]["count"] = json!(1000);
    let e = error_of(&b);
    assert!(
        e.starts_with("accessors[0] (meshes[0].primitives[0].attributes.POSITION): byteOffset 0 + 1000 elements"),
        "{e}"
    );
    assert!(e.contains("exceed bufferViews[0] (36 bytes)"), "{e}");
    let mut b = triangle_doc();
    b.json_mut()["accessors"][1]["byteOffset"] = json!(8);
    assert!(error_of(&b).starts_with("accessors[1] (meshes[0].primitives[0].indices)"));
}

#[test]
fn a_buffer_view_beyond_its_buffer_is_named() {
    let mut b = triangle_doc();
    b.json_mut()["bufferViews"][1]["byteLength"] = json!(4000);
    let e = error_of(&b);
    assert!(
        e.starts_with("bufferViews[1]: byteOffset 36 + byteLength 4000 exceeds buffers[0]"),
        "{e}"
    );
}

#[test]
fn a_stride_smaller_than_the_element_is_named() {
    let mut b = triangle_doc();
    b.json_mut()["bufferViews"][0]["byteStride"] = json!(4);
    let e = error_of(&b);
    assert!(
        e.starts_with("bufferViews[0]: byteStride 4 is smaller than the 12-byte elements"),
        "{e}"
    );
}

#[test]
fn a_dangling_reference_is_named() {
    let mut b = triangle_doc();
    b.json_mut()["nodes"][0]["mesh"] = json!(7);
    assert_eq!(error_of(&b), "nodes[0].mesh: Index out of bounds");
}

#[test]
fn truncated_and_malformed_glb_are_refused() {
    let glb = triangle_doc().to_glb();
    for n in [0, 5, 12, 19, 40, glb.len() - 1] {
        let e = load(&glb[..n]).unwrap_err().to_string();
        assert!(
            e.starts_with("GLB: ") || e.starts_with("glTF JSON: "),
            "{n}: {e}"
        );
    }
    let mut lying = glb.clone();
    lying[16..20].copy_from_slice(b"NOPE");
    assert_eq!(
        load(&lying).unwrap_err().to_string(),
        "GLB: the first chunk is not JSON"
    );
    assert!(load(b"{not json")
        .unwrap_err()
        .to_string()
        .starts_with("glTF JSON: "));
}

#[test]
fn external_uris_are_refused_without_touching_the_filesystem() {
    let mut b = triangle_doc();
    let mut doc: serde_json::Value = serde_json::from_slice(&b.to_gltf()).unwrap();
    doc["buffers"][0]["uri"] = json!("/etc/passwd");
    let e = load(&serde_json::to_vec(&doc).unwrap())
        .unwrap_err()
        .to_string();
    assert_eq!(
        e,
        "buffers[0]: external URI \"/etc/passwd\" refused: only data: URIs and the GLB binary chunk are read"
    );
    b.json_mut()["images"] = json!([{"uri": "https://example.invalid/t.png"}]);
    assert!(error_of(&b).starts_with("images[0]: external URI"));
}

#[test]
fn gltf_with_embedded_data_uri_imports_like_the_glb() {
    let b = triangle_doc();
    let a = load(&b.to_gltf()).unwrap();
    let c = load(&b.to_glb()).unwrap();
    assert_eq!(a.triangles, c.triangles);
}

#[test]
fn unsupported_required_extensions_are_refused_by_name() {
    let mut b = triangle_doc();
    // Meshopt's successor, whose newer vertex codec the decoder here does not read.
    b.json_mut()["extensionsRequired"] = json!(["KHR_meshopt_compression"]);
    assert_eq!(
        error_of(&b),
        "extensionsRequired: KHR_meshopt_compression is not supported"
    );
    // Decoded ones are accepted (a file that requires them without using them is plain).
    b.json_mut()["extensionsRequired"] =
        json!(["KHR_draco_mesh_compression", "EXT_meshopt_compression"]);
    assert!(load_glb(&b).is_ok());
    b.json_mut()["extensionsRequired"] = json!(["KHR_texture_transform"]);
    assert!(load_glb(&b).is_ok());
}

#[test]
fn node_cycles_are_refused() {
    let mut b = triangle_doc();
    b.json_mut()["nodes"][0]["children"] = json!([0]);
    assert_eq!(
        error_of(&b),
        "nodes[0]: appears twice in the scene's hierarchy (a cycle, or two parents)"
    );
}

#[test]
fn limits_on_size_and_triangles_are_enforced_before_reading() {
    let b = triangle_doc();
    let glb = b.to_glb();
    let tiny = ImportLimits {
        max_bytes: 10,
        ..Default::default()
    };
    assert!(import(&glb, &tiny)
        .unwrap_err()
        .to_string()
        .contains("more than the limit of 10 bytes"));
    let none = ImportLimits {
        max_triangles: 0,
        ..Default::default()
    };
    assert_eq!(
        import(&glb, &none).unwrap_err().to_string(),
        "meshes[0].primitives[0]: the scene would have more than 0 triangles"
    );
}

#[test]
fn degenerate_triangles_are_dropped_and_counted() {
    let pos = [
        [0.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
        [0.0, 1.0, 0.0],
        [2.0, 0.0, 0.0],
        [1.0, 0.0, 0.0],
    ];
    // A good triangle, a repeated index, collinear corners, two coincident positions.
    let idx = [0, 1, 2, 0, 0, 1, 0, 1, 3, 1, 4, 2];
    let (mut b, mesh) = mesh_doc(&pos, Some(&idx), 4);
    let n = b.push("nodes", json!({"mesh": mesh}));
    // The same mesh flattened to nothing by a zero scale.
    let flat = b.push("nodes", json!({"mesh": mesh, "scale": [1, 0, 1]}));
    b.set_scene(&[n, flat]);
    let scene = load_glb(&b).unwrap();
    assert_eq!(scene.triangles.len(), 1);
    assert_eq!(scene.dropped.repeated_index, 2);
    // Two in the first node; in the flattened one the good triangle too.
    assert_eq!(scene.dropped.zero_area, 2 + 3);
    assert_eq!(
        scene.surfaces.len(),
        1,
        "a surface with no triangle left is not kept"
    );
}

#[test]
fn sparse_accessors_substitute_values() {
    // Khronos' SimpleSparseAccessor displaces some vertices through a sparse accessor; the
    // reference reader (the gltf crate's) applies the same substitution.
    let bytes = std::fs::read("tests/data/khronos/SimpleSparseAccessor.gltf").unwrap();
    let ours = load(&bytes).unwrap();
    let reference = reference_triangles(&bytes);
    assert_eq!(ours.triangles.len(), reference.len());
    // The accessor declares max y = 4, reached only by the substituted vertices (the base
    // grid's y is at most 1).
    assert_eq!(ours.bounds().max.y, 4.0);
    for (t, r) in ours.triangles.iter().zip(&reference) {
        for (a, b) in t.vertices.iter().zip(r) {
            assert!(close(*a, *b, 1e-9));
        }
    }
}

#[test]
fn a_dangling_position_reference_is_an_error_not_a_panic() {
    // Found by tests/malformed.rs: gltf-json's validation indexed `accessors` with it.
    let mut b = triangle_doc();
    b.json_mut()["meshes"][0]["primitives"][0]["attributes"]["POSITION"] = json!(99);
    assert_eq!(
        error_of(&b),
        "meshes[0].primitives[0].attributes.POSITION: accessors[99] does not exist"
    );
}
