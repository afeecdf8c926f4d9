//! The baked glTF 2.0 binary: the input's nodes (names, hierarchy, transforms as written),
//! each with a mesh of its surfaces' elements carrying `COLOR_0` (radiosity × exposure,
//! clamped to [0, 1]) and `_RADIOSITY` (unclamped linear radiance), under unlit materials.
//! A surface that keeps its base colour texture ([`Scene::kept_map`]) carries `TEXCOORD_0`
//! (its coordinates with any `KHR_texture_transform` applied) under an unlit material with
//! its base colour factor and texture (written back as an sRGB PNG from the decoded image,
//! with its sampler's wrap modes), and its `COLOR_0` is the light alone: base colour ×
//! texture × `COLOR_0` shows the radiosity × exposure.

use glam::DVec3;
use serde_json::{json, Value};

use super::vertex::BakedPrimitive;
use crate::gltf_writer::GltfBuilder;
use crate::scene::texture::{linear_to_srgb, TextureRef, Wrap};
use crate::scene::{LocalTransform, Scene};

/// The textured unlit materials of a baked file, made on first use.
struct Textured {
    /// By scene material: its textured material.
    materials: std::collections::HashMap<usize, usize>,
    /// By scene texture: its image.
    images: std::collections::HashMap<usize, usize>,
}

impl Textured {
    fn material(&mut self, b: &mut GltfBuilder, scene: &Scene, m: usize, r: &TextureRef) -> usize {
        if let Some(&k) = self.materials.get(&m) {
            return k;
        }
        let image = *self.images.entry(r.texture).or_insert_with(|| {
            let png = srgb_png(&scene.textures[r.texture].levels[0]);
            let view = b.add_view(&png, None);
            b.push(
                "images",
                json!({"bufferView": view, "mimeType": "image/png"}),
            )
        });
        let wrap = |w: Wrap| match w {
            Wrap::Repeat => 10497,
            Wrap::Clamp => 33071,
            Wrap::Mirror => 33648,
        };
        let sampler = b.push(
            "samplers",
            json!({"wrapS": wrap(r.wrap[0]), "wrapT": wrap(r.wrap[1])}),
        );
        let texture = b.push("textures", json!({"source": image, "sampler": sampler}));
        let material = &scene.materials[m];
        let f = material
            .maps
            .as_deref()
            .map_or(material.reflectance, |maps| maps.base_factor);
        let k = b.push(
            "materials",
            json!({"name": format!("{} (textured)", material_name(material)),
                   "pbrMetallicRoughness": {"baseColorFactor": [f[0], f[1], f[2], 1.0],
                       "baseColorTexture": {"index": texture},
                       "metallicFactor": 0.0, "roughnessFactor": 1.0},
                   "extensions": {"KHR_materials_unlit": {}}}),
        );
        self.materials.insert(m, k);
        k
    }
}

fn material_name(m: &crate::scene::Material) -> String {
    m.name.clone().unwrap_or_else(|| match m.gltf_index {
        Some(i) => format!("material{i}"),
        None => "default".into(),
    })
}

/// A decoded (linear) texture level as an 8-bit sRGB PNG.
fn srgb_png(level: &crate::scene::texture::Level) -> Vec<u8> {
    let bytes: Vec<u8> = level
        .texels
        .iter()
        .flat_map(|t| t.map(|c| (linear_to_srgb(c as f64) * 255.0).round() as u8))
        .collect();
    let img = image::RgbImage::from_raw(level.width as u32, level.height as u32, bytes)
        .expect("a level holds width × height texels");
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .expect("PNG encoding into memory does not fail");
    out
}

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
            let name = material_name(m);
            b.push(
                "materials",
                json!({"name": name, "pbrMetallicRoughness": {"baseColorFactor": [1.0, 1.0, 1.0, 1.0],
                       "metallicFactor": 0.0, "roughnessFactor": 1.0},
                       "extensions": {"KHR_materials_unlit": {}}}),
            )
        })
        .collect();
    let mut textured = Textured {
        materials: Default::default(),
        images: Default::default(),
    };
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
                .colour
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
            let mut prim = json!({"attributes": {"POSITION": position, "COLOR_0": colour,
                                  "_RADIOSITY": raw},
                                  "indices": indices, "material": materials[surface.material]});
            if let Some(r) = scene
                .kept_map(p.surface)
                .filter(|_| !p.texcoords.is_empty())
            {
                let uv: Vec<u8> = p
                    .texcoords
                    .iter()
                    .flat_map(|t| t.iter().flat_map(|&c| (c as f32).to_le_bytes()))
                    .collect();
                let view = b.add_view(&uv, Some(34962));
                let accessor = b.push(
                    "accessors",
                    json!({"bufferView": view, "componentType": 5126,
                           "count": p.texcoords.len(), "type": "VEC2"}),
                );
                prim["attributes"]["TEXCOORD_0"] = json!(accessor);
                prim["material"] = json!(textured.material(&mut b, scene, surface.material, r));
            }
            prims.push(prim);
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
