//! The baked glTF 2.0 binary: the input's nodes (names, hierarchy, transforms as written),
//! each with a mesh of its surfaces' elements carrying `COLOR_0` (radiosity × exposure,
//! clamped to [0, 1]) and `_RADIOSITY` (unclamped linear radiance), under unlit materials.

use glam::DVec3;
use serde_json::{json, Value};

use super::vertex::BakedPrimitive;
use crate::gltf_writer::GltfBuilder;
use crate::scene::{LocalTransform, Scene};

/// Writes the baked file. `extras` becomes `asset.extras.hemibake`.
pub fn write_glb(
    scene: &Scene,
    primitives: &[BakedPrimitive],
    exposure: f64,
    extras: Value,
) -> Vec<u8> {
    let mut b = GltfBuilder::new(concat!("hemibake ", env!("CARGO_PKG_VERSION")));
    b.json_mut()["asset"]["extras"] = json!({ "hemibake": extras });
    b.use_extension("KHR_materials_unlit");
    let materials: Vec<usize> = scene
        .materials
        .iter()
        .map(|m| {
            let name = m.name.clone().unwrap_or_else(|| match m.gltf_index {
                Some(i) => format!("material{i}"),
                None => "default".into(),
            });
            b.push(
                "materials",
                json!({"name": name, "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                       "metallicFactor": 0.0, "roughnessFactor": 1.0},
                       "extensions": {"KHR_materials_unlit": {}}}),
            )
        })
        .collect();
    let index_of = |gltf_node: usize| scene.nodes.iter().position(|n| n.index == gltf_node);
    let mut nodes: Vec<Value> = scene.nodes.iter().map(node_json).collect();
    for (k, node) in scene.nodes.iter().enumerate() {
        let mut prims = Vec::new();
        let inverse = node.world.inverse();
        for p in primitives
            .iter()
            .filter(|p| scene.surfaces[p.surface].node == node.index)
        {
            let surface = &scene.surfaces[p.surface];
            let local: Vec<[f32; 3]> = p
                .positions
                .iter()
                .map(|&w| to_f32(inverse.transform_point3(w)))
                .collect();
            let colour: Vec<[f32; 3]> = p
                .radiosity
                .iter()
                .map(|l| l.map(|c| (c * exposure).clamp(0.0, 1.0) as f32))
                .collect();
            let raw: Vec<[f32; 3]> = p.radiosity.iter().map(|l| l.map(|c| c as f32)).collect();
            let mut indices = p.indices.clone();
            // A mirrored node renders clockwise triangles as front faces (glTF 2.0 §3.7.4).
            if surface.mirrored {
                indices.chunks_exact_mut(3).for_each(|t| t.swap(1, 2));
            }
            let position = b.add_vec3(&local);
            let colour = b.add_vec3(&colour);
            let raw = b.add_vec3(&raw);
            let indices = b.add_indices(&indices);
            prims.push(
                json!({"attributes": {"POSITION": position, "COLOR_0": colour, "_RADIOSITY": raw},
                              "indices": indices, "material": materials[surface.material]}),
            );
        }
        if !prims.is_empty() {
            let mesh = b.push("meshes", json!({"name": node.name, "primitives": prims}));
            nodes[k]["mesh"] = json!(mesh);
        }
        let children: Vec<usize> = (0..scene.nodes.len())
            .filter(|&c| scene.nodes[c].parent == Some(node.index))
            .collect();
        if !children.is_empty() {
            nodes[k]["children"] = json!(children);
        }
    }
    let roots: Vec<usize> = scene
        .nodes
        .iter()
        .enumerate()
        .filter(|(_, n)| n.parent.and_then(index_of).is_none())
        .map(|(k, _)| k)
        .collect();
    b.json_mut()["nodes"] = Value::Array(nodes);
    b.set_scene(&roots);
    b.to_glb()
}

fn to_f32(p: DVec3) -> [f32; 3] {
    [p.x as f32, p.y as f32, p.z as f32]
}

fn node_json(n: &crate::scene::NodeInfo) -> Value {
    let mut v = json!({"name": n.name});
    match &n.local {
        LocalTransform::Matrix(m) => v["matrix"] = json!(m),
        LocalTransform::Trs {
            translation,
            rotation,
            scale,
        } => {
            if let Some(t) = translation {
                v["translation"] = json!(t);
            }
            if let Some(r) = rotation {
                v["rotation"] = json!(r);
            }
            if let Some(s) = scale {
                v["scale"] = json!(s);
            }
        }
    }
    v
}
