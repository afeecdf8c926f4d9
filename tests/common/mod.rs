//! Fixtures shared by the integration tests: small glTF documents built in code.
#![allow(dead_code)]

use glam::{DMat4, DVec3};
use hemibake::gltf_writer::{add_material, GltfBuilder};
use hemibake::scene::{import, ImportError, ImportLimits, Scene};
use serde_json::json;

/// The unit right triangle in z = 0, facing +z.
pub const TRI: [[f32; 3]; 3] = [[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [0.0, 1.0, 0.0]];

/// A document with one white, non-metallic material and one mesh holding `positions`
/// (indexed by `indices` when given) in `mode`; no nodes yet. Returns the builder and mesh index.
pub fn mesh_doc(
    positions: &[[f32; 3]],
    indices: Option<&[u32]>,
    mode: u32,
) -> (GltfBuilder, usize) {
    let mut b = GltfBuilder::new("hemibake tests");
    add_material(&mut b, "white", [1.0; 3], [0.0; 3], false);
    let pos = b.add_vec3(positions);
    let mut prim = json!({"attributes": {"POSITION": pos}, "material": 0, "mode": mode});
    if let Some(i) = indices {
        prim["indices"] = json!(b.add_indices(i));
    }
    let mesh = b.push("meshes", json!({"primitives": [prim]}));
    (b, mesh)
}

/// One node holding the unit triangle, as the whole scene.
pub fn triangle_doc() -> GltfBuilder {
    let (mut b, mesh) = mesh_doc(&TRI, Some(&[0, 1, 2]), 4);
    let n = b.push("nodes", json!({"name": "tri", "mesh": mesh}));
    b.set_scene(&[n]);
    b
}

pub fn load(bytes: &[u8]) -> Result<Scene, ImportError> {
    import(bytes, &ImportLimits::default())
}

pub fn load_glb(b: &GltfBuilder) -> Result<Scene, ImportError> {
    load(&b.to_glb())
}

/// The import error of `b` as a `.glb`, as text.
pub fn error_of(b: &GltfBuilder) -> String {
    match load_glb(b) {
        Ok(_) => panic!("the import succeeded"),
        Err(e) => e.to_string(),
    }
}

pub fn close(a: DVec3, b: DVec3, tol: f64) -> bool {
    (a - b).length() <= tol
}

/// World-space triangles of a `.gltf` with embedded buffers, read through the `gltf` crate's
/// own reader and transforms: an implementation independent of hemibake's.
pub fn reference_triangles(bytes: &[u8]) -> Vec<[DVec3; 3]> {
    use base64::Engine;
    let g = gltf::Gltf::from_slice(bytes).expect("reference parse");
    let buffers: Vec<Vec<u8>> = g
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Uri(uri) => {
                let data = uri.split_once(',').unwrap().1;
                base64::engine::general_purpose::STANDARD
                    .decode(data)
                    .unwrap()
            }
            gltf::buffer::Source::Bin => g.blob.clone().unwrap(),
        })
        .collect();
    let scene = g
        .default_scene()
        .unwrap_or_else(|| g.scenes().next().unwrap());
    let mut out = Vec::new();
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        // glTF rotations are unit quaternions; files round them (Cameras.gltf's has length
        // 0.99998), so renormalise as hemibake does rather than scale the mesh.
        let (t, r, s) = node.transform().decomposed();
        let q = glam::DQuat::from_array(r.map(|x| x as f64)).normalize();
        let local = DMat4::from_scale_rotation_translation(
            DVec3::from_array(s.map(|x| x as f64)),
            q,
            DVec3::from_array(t.map(|x| x as f64)),
        );
        let world = parent * local;
        if let Some(mesh) = node.mesh() {
            for p in mesh.primitives() {
                let r = p.reader(|b| Some(&buffers[b.index()]));
                let pos: Vec<DVec3> = r
                    .read_positions()
                    .unwrap()
                    .map(|q| {
                        world.transform_point3(DVec3::new(q[0] as f64, q[1] as f64, q[2] as f64))
                    })
                    .collect();
                let idx: Vec<u32> = match r.read_indices() {
                    Some(i) => i.into_u32().collect(),
                    None => (0..pos.len() as u32).collect(),
                };
                let flip = world.determinant() < 0.0;
                for t in idx.chunks_exact(3) {
                    let (a, b, c) = (pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]);
                    out.push(if flip { [a, c, b] } else { [a, b, c] });
                }
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    out
}

/// Form factors between glTF nodes (area-weighted aggregation of element rows), by name.
pub struct NodeFactors {
    pub names: Vec<String>,
    pub matrix: Vec<Vec<f64>>,
    pub elements: hemibake::visibility::FormFactorMatrix,
    pub mesh: hemibake::mesh::Mesh,
    pub scene: Scene,
}

impl NodeFactors {
    pub fn get(&self, from: &str, to: &str) -> f64 {
        let a = self.names.iter().position(|n| n == from).unwrap();
        let b = self.names.iter().position(|n| n == to).unwrap();
        self.matrix[a][b]
    }
}

/// Computes element form factors of `spec` (elements ≤ `element_size`, each its own patch)
/// with `method` at resolution `n`, and aggregates them per node. Only rows of elements of the
/// nodes in `from` are computed (all when empty).
pub fn node_factors(
    spec: &hemibake::scenes::SceneSpec,
    method: hemibake::params::Method,
    n: usize,
    element_size: f64,
    from: &[&str],
) -> NodeFactors {
    use hemibake::mesh::{subdivide, MeshParams};
    use hemibake::visibility::{element_rows, VisScene};
    let scene = load(&spec.to_glb()).unwrap();
    let params = MeshParams::resolve(Some(element_size), Some(0.0), 1.0).unwrap();
    let mesh = subdivide(&scene, &params).unwrap();
    let vis = VisScene::new(&mesh, Default::default());
    let table = std::sync::Arc::new(hemibake::hemicube::DeltaTable::new(n));
    let workspaces = hemibake::visibility::Workspaces::new(method, table, mesh.elements.len());
    let node_of = |e: usize| {
        let t = &scene.triangles[mesh.elements[e].triangle as usize];
        scene.surfaces[t.surface as usize].node_name.clone()
    };
    let selected = |e: usize| from.is_empty() || from.contains(&node_of(e).as_str());
    let elements = element_rows(&mesh, &vis, &workspaces, &selected, &|_| {});
    assert!(
        workspaces.created() <= rayon::current_num_threads(),
        "one workspace per worker"
    );
    let mut names: Vec<String> = Vec::new();
    for e in 0..mesh.elements.len() {
        let n = node_of(e);
        if !names.contains(&n) {
            names.push(n);
        }
    }
    let idx = |e: usize| names.iter().position(|n| *n == node_of(e)).unwrap();
    let k = names.len();
    let mut num = vec![vec![0.0; k]; k];
    let mut area = vec![0.0; k];
    for i in 0..mesh.elements.len() {
        let a = mesh.elements[i].area;
        area[idx(i)] += a;
        for (j, f) in elements.row(i) {
            num[idx(i)][idx(j)] += a * f;
        }
    }
    let matrix = (0..k)
        .map(|a| (0..k).map(|b| num[a][b] / area[a]).collect())
        .collect();
    NodeFactors {
        names,
        matrix,
        elements,
        mesh,
        scene,
    }
}

/// A validator for one of the contract's JSON Schemas in `api/schemas/` (e.g.
/// `"solution"`), with the others registered so that their `$ref`s resolve offline.
pub fn schema_validator(name: &str) -> jsonschema::Validator {
    let base = "https://hemibake.invalid/";
    let read = |n: &str| -> serde_json::Value {
        serde_json::from_slice(&std::fs::read(format!("api/schemas/{n}.schema.json")).unwrap())
            .unwrap()
    };
    let mut options = jsonschema::options().with_base_uri(base);
    for other in ["plan", "stats", "job", "solution"] {
        let resource = jsonschema::Resource::from_contents(read(other));
        options = options.with_resource(format!("{base}hemibake/{other}.schema.json"), resource);
    }
    options.build(&read(name)).unwrap()
}

/// Panics with every schema violation of `doc`.
pub fn assert_valid(validator: &jsonschema::Validator, doc: &serde_json::Value) {
    let errors: Vec<String> = validator
        .iter_errors(doc)
        .map(|e| format!("{} at {}", e, e.instance_path()))
        .collect();
    assert!(errors.is_empty(), "schema violations: {errors:#?}");
}

/// Solves `spec` with the parameters given as `name = value` pairs.
pub fn solve_spec(
    spec: &hemibake::scenes::SceneSpec,
    pairs: &[(&str, &str)],
) -> (Scene, hemibake::solver::Solved) {
    solve_glb(&spec.to_glb(), pairs)
}

/// `base` with `extra` after it: a setting one or two parameters away from another (a
/// name in both is refused when the pairs are read, so `extra` only adds).
pub fn with_pairs<'a>(
    base: &[(&'a str, &'a str)],
    extra: &[(&'a str, &'a str)],
) -> Vec<(&'a str, &'a str)> {
    base.iter().chain(extra).copied().collect()
}

/// Imports `glb` and solves it with the parameters given as `name = value` pairs.
pub fn solve_glb(glb: &[u8], pairs: &[(&str, &str)]) -> (Scene, hemibake::solver::Solved) {
    let scene = load(glb).unwrap();
    let params = hemibake::params::RawParams::from_pairs(pairs.iter().copied())
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let solved = hemibake::solver::solve(&scene, &params, &Default::default()).unwrap();
    (scene, solved)
}

/// Area-weighted mean radiosity of the elements of node `name`.
pub fn node_mean(scene: &Scene, solved: &hemibake::solver::Solved, name: &str) -> [f64; 3] {
    let (mut sum, mut area) = ([0.0; 3], 0.0);
    for (e, l) in solved.mesh.elements.iter().zip(&solved.solution.radiosity) {
        let t = &scene.triangles[e.triangle as usize];
        if scene.surfaces[t.surface as usize].node_name == name {
            area += e.area;
            for c in 0..3 {
                sum[c] += e.area * l[c];
            }
        }
    }
    sum.map(|s| s / area)
}

pub mod doc;

#[cfg(feature = "server")]
pub mod binary;
pub mod server;

/// The worst relative difference between two solution JSONs' `radiosity` where the second
/// exceeds 1e-3 of its brightest (panics unless both hold the same number of elements).
pub fn worst_radiosity_difference(a: &serde_json::Value, b: &serde_json::Value) -> f64 {
    let flat = |v: &serde_json::Value| -> Vec<f64> {
        v["radiosity"]
            .as_array()
            .expect("radiosity")
            .iter()
            .flat_map(|e| e.as_array().unwrap().iter().map(|x| x.as_f64().unwrap()))
            .collect()
    };
    let (a, b) = (flat(a), flat(b));
    assert!(!b.is_empty());
    assert_eq!(a.len(), b.len());
    let brightest = b.iter().fold(0.0f64, |m, &v| m.max(v));
    a.iter()
        .zip(&b)
        .filter(|(_, &y)| y > 1e-3 * brightest)
        .map(|(x, y)| (x - y).abs() / y)
        .fold(0.0, f64::max)
}

/// A .glb's JSON chunk (with its padding) and binary chunk.
pub fn glb_chunks(glb: &[u8]) -> (&[u8], &[u8]) {
    let len = |at: usize| u32::from_le_bytes(glb[at..at + 4].try_into().unwrap()) as usize;
    let json_end = 20 + len(12);
    let bin = &glb[json_end + 8..json_end + 8 + len(json_end)];
    (&glb[20..json_end], bin)
}

/// A .glb as a .gltf whose buffer is the file `uri` (returned with the buffer's bytes).
pub fn separate(glb: &[u8], uri: &str) -> (Vec<u8>, Vec<u8>) {
    use serde_json::Value;
    let (json, bin) = glb_chunks(glb);
    let mut doc: Value = serde_json::from_slice(json).unwrap();
    doc["buffers"][0]["uri"] = Value::from(uri);
    (serde_json::to_vec(&doc).unwrap(), bin.to_vec())
}

/// Every triangle of `a` has a twin in `b` within `tol`, corner for corner up to a rotation
/// of its corners, each twin used once (a multiset match: packers reorder triangles and
/// vertices).
pub fn twin_triangles(
    name: &str,
    a: &hemibake::scene::Scene,
    b: &hemibake::scene::Scene,
    tol: f64,
) {
    assert_eq!(
        a.triangles.len(),
        b.triangles.len(),
        "{name}: triangle count"
    );
    let mut used = vec![false; b.triangles.len()];
    for t in &a.triangles {
        let twin = (0..b.triangles.len()).find(|&j| {
            !used[j]
                && (0..3).any(|r| {
                    (0..3).all(|k| close(t.vertices[k], b.triangles[j].vertices[(k + r) % 3], tol))
                })
        });
        let j = twin.unwrap_or_else(|| panic!("{name}: {:?} has no twin", t.vertices));
        used[j] = true;
    }
}

/// Khronos' TextureCoordinateTest (embedded `data:` URIs) made dielectric, with its top-left
/// quad emitting its texture (so that a bake shows whether the image was read).
pub fn glowing_texture_test() -> serde_json::Value {
    let bytes = std::fs::read("tests/data/khronos/TextureCoordinateTest.gltf").unwrap();
    let mut doc: serde_json::Value = serde_json::from_slice(&bytes).unwrap();
    for m in doc["materials"].as_array_mut().unwrap() {
        m["pbrMetallicRoughness"]["metallicFactor"] = json!(0.0);
        if m["name"] == "TopLeftMaterial" {
            m["emissiveFactor"] = json!([1.0, 1.0, 1.0]);
            m["emissiveTexture"] = json!({"index": 0});
        }
    }
    doc
}

fn data_uri(uri: &str) -> Vec<u8> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD
        .decode(uri.split_once(',').unwrap().1)
        .unwrap()
}

/// A `.gltf` whose one buffer and images are `data:` URIs as a `.glb`: the buffer becomes the
/// binary chunk and each image a buffer view appended to it.
pub fn embedded_to_glb(doc: &serde_json::Value) -> Vec<u8> {
    let mut doc = doc.clone();
    let mut bin = data_uri(doc["buffers"][0]["uri"].as_str().unwrap());
    doc["buffers"][0].as_object_mut().unwrap().remove("uri");
    let images: Vec<Vec<u8>> = doc["images"]
        .as_array()
        .unwrap()
        .iter()
        .map(|i| data_uri(i["uri"].as_str().unwrap()))
        .collect();
    for (k, image) in images.iter().enumerate() {
        while !bin.len().is_multiple_of(4) {
            bin.push(0);
        }
        let views = doc["bufferViews"].as_array_mut().unwrap();
        views.push(json!({"buffer": 0, "byteOffset": bin.len(), "byteLength": image.len()}));
        let view = views.len() - 1;
        bin.extend_from_slice(image);
        doc["images"][k] = json!({"bufferView": view, "mimeType": "image/png"});
    }
    doc["buffers"][0]["byteLength"] = json!(bin.len());
    hemibake::gltf_writer::glb(&doc, &bin)
}

/// A `.gltf` whose one buffer and images are `data:` URIs as Blender's "glTF Separate" writes
/// it: the `.gltf` naming `bin` and `images[i]` by `image(i)`, and those files' bytes.
pub fn embedded_to_separate(
    doc: &serde_json::Value,
    bin: &str,
    image: impl Fn(usize) -> String,
) -> (Vec<u8>, Vec<(String, Vec<u8>)>) {
    let mut doc = doc.clone();
    let mut files = vec![(
        bin.to_string(),
        data_uri(doc["buffers"][0]["uri"].as_str().unwrap()),
    )];
    doc["buffers"][0]["uri"] = json!(bin);
    for (k, i) in doc["images"].as_array_mut().unwrap().iter_mut().enumerate() {
        files.push((image(k), data_uri(i["uri"].as_str().unwrap())));
        i["uri"] = json!(image(k));
    }
    (serde_json::to_vec(&doc).unwrap(), files)
}

/// CRC-32 (ISO-HDLC, as PNG's chunks use), bit by bit.
pub fn crc32(bytes: &[u8]) -> u32 {
    let mut c = !0u32;
    for &b in bytes {
        c ^= b as u32;
        for _ in 0..8 {
            c = if c & 1 != 0 {
                0xEDB8_8320 ^ (c >> 1)
            } else {
                c >> 1
            };
        }
    }
    !c
}
