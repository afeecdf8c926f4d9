//! glTF PBR materials to diffuse radiosity materials.

use super::images::Loader;
use super::texture::Maps;
use super::{ImportError, Material};

/// Converts `materials[index]`: reflectance = `baseColorFactor.rgb × (1 − metallicFactor)`,
/// emission = `emissiveFactor × KHR_materials_emissive_strength`, each multiplied by its
/// textures (decoded through `loader`; see `texture`). Refuses factors that are not
/// finite, reflectance outside [0, 1] and negative emission, naming the field.
pub fn convert(
    m: &gltf::Material<'_>,
    loader: &mut Loader<'_>,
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
    let base_color = match pbr.base_color_texture() {
        Some(t) => loader.texture_ref(
            &t.texture(),
            t.tex_coord(),
            t.texture_transform(),
            true,
            &format!("{at}.pbrMetallicRoughness.baseColorTexture"),
            warnings,
        )?,
        None => None,
    };
    let metallic_roughness = match pbr.metallic_roughness_texture() {
        Some(t) if metallic > 0.0 => loader.texture_ref(
            &t.texture(),
            t.tex_coord(),
            t.texture_transform(),
            false,
            &format!("{at}.pbrMetallicRoughness.metallicRoughnessTexture"),
            warnings,
        )?,
        // With metallicFactor 0 the texture scales nothing.
        _ => None,
    };
    let emissive = match m.emissive_texture() {
        Some(t) if ef.iter().any(|&e| e > 0.0) && strength > 0.0 => loader.texture_ref(
            &t.texture(),
            t.tex_coord(),
            t.texture_transform(),
            true,
            &format!("{at}.emissiveTexture"),
            warnings,
        )?,
        _ => None,
    };
    let maps =
        (base_color.is_some() || metallic_roughness.is_some() || emissive.is_some()).then(|| {
            Box::new(Maps {
                base_color,
                metallic_roughness,
                emissive,
                base_factor: [0, 1, 2].map(|k| base[k] as f64),
                metallic: metallic as f64,
            })
        });
    let diffuse = 1.0 - metallic as f64;
    Ok(Material {
        gltf_index: m.index(),
        name,
        reflectance: [0, 1, 2].map(|k| base[k] as f64 * diffuse),
        emission: ef.map(|e| e as f64 * strength as f64),
        double_sided: m.double_sided(),
        maps,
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
