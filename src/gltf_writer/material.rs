//! A radiosity material as a glTF PBR material.

use serde_json::{json, Value};

use super::GltfBuilder;

/// Adds a material whose import gives back `reflectance` and `emission`: base colour =
/// reflectance, metallic 0, and emission split into `emissiveFactor` (at most 1, as the
/// specification requires) times `KHR_materials_emissive_strength` when it exceeds 1.
/// Returns the material's index.
pub fn add_material(
    b: &mut GltfBuilder,
    name: &str,
    reflectance: [f64; 3],
    emission: [f64; 3],
    double_sided: bool,
) -> usize {
    let strength = emission.iter().cloned().fold(0.0, f64::max);
    let mut m: Value = json!({
        "name": name,
        "pbrMetallicRoughness": {
            "baseColorFactor": [reflectance[0], reflectance[1], reflectance[2], 1.0],
            "metallicFactor": 0.0,
            "roughnessFactor": 1.0
        },
        "doubleSided": double_sided
    });
    if strength > 0.0 {
        let scale = strength.max(1.0);
        m["emissiveFactor"] = json!(emission.map(|e| e / scale));
        if scale > 1.0 {
            m["extensions"] =
                json!({"KHR_materials_emissive_strength": {"emissiveStrength": scale}});
            b.use_extension("KHR_materials_emissive_strength");
        }
    }
    b.push("materials", m)
}
