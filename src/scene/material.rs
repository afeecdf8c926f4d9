//! glTF PBR materials to diffuse radiosity materials.

use super::{ImportError, Material};

/// Converts `materials[index]`: reflectance = `baseColorFactor.rgb × (1 − metallicFactor)`,
/// emission = `emissiveFactor × KHR_materials_emissive_strength`. Refuses factors that are not
/// finite, reflectance outside [0, 1] and negative emission, naming the field.
pub fn convert(
    m: &gltf::Material<'_>,
    warnings: &mut Vec<String>,
) -> Result<Material, ImportError> {
    let index = m.index().unwrap_or(0);
    let at = format!("materials[{index}]");
    let pbr = m.pbr_metallic_roughness();
    let base = pbr.base_color_factor();
    for (k, &c) in base.iter().enumerate() {
        in_unit(
            c,
            &at,
            &format!("pbrMetallicRoughness.baseColorFactor[{k}]"),
        )?;
    }
    let metallic = pbr.metallic_factor();
    in_unit(metallic, &at, "pbrMetallicRoughness.metallicFactor")?;
    let strength = m.emissive_strength().unwrap_or(1.0);
    non_negative(
        strength,
        &at,
        "extensions.KHR_materials_emissive_strength.emissiveStrength",
    )?;
    let ef = m.emissive_factor();
    for (k, &e) in ef.iter().enumerate() {
        non_negative(e, &at, &format!("emissiveFactor[{k}]"))?;
    }
    let name = m.name().map(str::to_owned);
    let label = name
        .as_deref()
        .map_or(String::new(), |n| format!(" (\"{n}\")"));
    if metallic == 1.0 {
        warnings.push(format!(
            "{at}{label} is fully metallic (metallicFactor 1, the glTF default): it reflects no \
             diffuse light"
        ));
    }
    if pbr.base_color_texture().is_some() || m.emissive_texture().is_some() {
        warnings.push(format!(
            "{at}{label} has textures; only the constant factors are used"
        ));
    }
    let diffuse = 1.0 - metallic as f64;
    Ok(Material {
        gltf_index: m.index(),
        name,
        reflectance: [0, 1, 2].map(|k| base[k] as f64 * diffuse),
        emission: ef.map(|e| e as f64 * strength as f64),
        double_sided: m.double_sided(),
    })
}

fn in_unit(v: f32, at: &str, field: &str) -> Result<(), ImportError> {
    if v.is_finite() && (0.0..=1.0).contains(&v) {
        Ok(())
    } else {
        Err(ImportError::invalid(
            at,
            format!("{field} = {v} is outside [0, 1]"),
        ))
    }
}

fn non_negative(v: f32, at: &str, field: &str) -> Result<(), ImportError> {
    if !v.is_finite() {
        Err(ImportError::invalid(
            at,
            format!("{field} = {v} is not finite"),
        ))
    } else if v < 0.0 {
        Err(ImportError::invalid(
            at,
            format!("{field} = {v} is negative emission"),
        ))
    } else {
        Ok(())
    }
}
