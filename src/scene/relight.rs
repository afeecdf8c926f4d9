//! What a relight changes: materials' emission and punctual lights' intensity and colour,
//! named as in the glTF, from the JSON body of `POST /v1/jobs/{id}/relight` (or the CLI's
//! `--set`):
//!
//! ```json
//! {"materials": {"light": {"emission": [17, 12, 4]}},
//!  "lights": {"sun": {"intensity": 5000, "color": [1, 0.9, 0.8]}}}
//! ```
//!
//! Keys are glTF material / light names, or their indices written as strings. `emission` is
//! the emitted radiance in nits (what `emissiveFactor × KHR_materials_emissive_strength`
//! gives); `intensity` is the glTF light intensity (candela, or lux for a directional light)
//! and `color` its linear colour. Anything not named keeps its value; a material that did not
//! emit may start to.

use serde_json::{Map, Value};

use super::Scene;

/// A change that cannot apply, naming the field.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{field}: {message}")]
pub struct ChangeError {
    /// Where in the body: `materials.light.emission[1]`, `lights`, …
    pub field: String,
    pub message: String,
}

fn error(field: impl Into<String>, message: impl Into<String>) -> ChangeError {
    ChangeError {
        field: field.into(),
        message: message.into(),
    }
}

/// Applies `changes` to `scene`; on an error nothing is changed.
pub fn apply_changes(scene: &mut Scene, changes: &Value) -> Result<(), ChangeError> {
    let mut next = scene.clone();
    let top = changes.as_object().ok_or_else(|| {
        error(
            "(body)",
            "expected a JSON object with materials and/or lights",
        )
    })?;
    only(top, "", &["materials", "lights"])?;
    if let Some(m) = top.get("materials") {
        for (name, change) in entries(m, "materials")? {
            let at = format!("materials.{name}");
            let found = named(&next.materials, &at, "material", |mat| {
                mat.name.as_deref() == Some(name.as_str())
                    || mat.gltf_index.is_some_and(|i| i.to_string() == *name)
            })?;
            let fields = object(change, &at)?;
            only(fields, &at, &["emission"])?;
            if let Some(e) = fields.get("emission") {
                let emission = rgb(e, &format!("{at}.emission"))?;
                for k in found {
                    next.materials[k].emission = emission;
                }
            }
        }
    }
    if let Some(l) = top.get("lights") {
        for (name, change) in entries(l, "lights")? {
            let at = format!("lights.{name}");
            let found = named(&next.lights, &at, "punctual light", |light| {
                light.name.as_deref() == Some(name.as_str()) || light.index.to_string() == *name
            })?;
            let fields = object(change, &at)?;
            only(fields, &at, &["intensity", "color"])?;
            let strength = fields
                .get("intensity")
                .map(|v| number(v, &format!("{at}.intensity")))
                .transpose()?;
            let color = fields
                .get("color")
                .map(|v| rgb(v, &format!("{at}.color")))
                .transpose()?;
            for k in found {
                let light = &mut next.lights[k];
                light.strength = strength.unwrap_or(light.strength);
                light.color = color.unwrap_or(light.color);
                light.intensity = light.color.map(|c| c * light.strength);
            }
        }
    }
    *scene = next;
    Ok(())
}

/// The indices of the `items` a change names (`is` says whether an item has the name or
/// index); none is an error at `at`.
fn named<T>(
    items: &[T],
    at: &str,
    what: &str,
    is: impl Fn(&T) -> bool,
) -> Result<Vec<usize>, ChangeError> {
    let found: Vec<usize> = (0..items.len()).filter(|&k| is(&items[k])).collect();
    if found.is_empty() {
        return Err(error(at, format!("no {what} has this name or index")));
    }
    Ok(found)
}

/// Refuses a key of `fields` (at `at`) that is not one of `allowed`.
fn only(fields: &Map<String, Value>, at: &str, allowed: &[&str]) -> Result<(), ChangeError> {
    match fields.keys().find(|k| !allowed.contains(&k.as_str())) {
        None => Ok(()),
        Some(key) => Err(error(
            if at.is_empty() {
                key.clone()
            } else {
                format!("{at}.{key}")
            },
            format!("unknown field: expected {}", allowed.join(" or ")),
        )),
    }
}

fn entries<'a>(v: &'a Value, at: &str) -> Result<&'a Map<String, Value>, ChangeError> {
    v.as_object()
        .ok_or_else(|| error(at, "expected an object keyed by name or index"))
}

fn object<'a>(v: &'a Value, at: &str) -> Result<&'a Map<String, Value>, ChangeError> {
    v.as_object().ok_or_else(|| error(at, "expected an object"))
}

fn number(v: &Value, at: &str) -> Result<f64, ChangeError> {
    match v.as_f64() {
        Some(x) if x.is_finite() && x >= 0.0 => Ok(x),
        _ => Err(error(at, format!("{v} is not a finite number ≥ 0"))),
    }
}

fn rgb(v: &Value, at: &str) -> Result<[f64; 3], ChangeError> {
    let list = v
        .as_array()
        .filter(|a| a.len() == 3)
        .ok_or_else(|| error(at, "expected three numbers [r, g, b]"))?;
    let mut out = [0.0; 3];
    for (c, x) in list.iter().enumerate() {
        out[c] = number(x, &format!("{at}[{c}]"))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;
    use serde_json::json;

    fn cornell() -> Scene {
        super::super::import(&crate::scenes::cornell_box().to_glb(), &Default::default()).unwrap()
    }

    #[test]
    fn names_and_indices_change_only_what_they_name() {
        let mut scene = cornell();
        let before = scene.clone();
        let light = scene
            .materials
            .iter()
            .position(|m| m.name.as_deref() == Some("light"))
            .unwrap();
        apply_changes(
            &mut scene,
            &json!({"materials": {"light": {"emission": [17, 12, 4]}, "0": {"emission": [1, 0, 0]}}}),
        )
        .unwrap();
        assert_eq!(scene.materials[light].emission, [17.0, 12.0, 4.0]);
        let zero = scene
            .materials
            .iter()
            .position(|m| m.gltf_index == Some(0))
            .unwrap();
        assert_eq!(scene.materials[zero].emission, [1.0, 0.0, 0.0]);
        for (k, (a, b)) in scene.materials.iter().zip(&before.materials).enumerate() {
            if k != light && k != zero {
                assert_eq!(a, b);
            }
            assert_eq!(a.reflectance, b.reflectance);
        }
    }

    #[test]
    fn what_cannot_apply_is_named_and_changes_nothing() {
        let mut scene = cornell();
        let before = scene.clone();
        let cases = [
            (json!([1]), "(body)"),
            (json!({"material": {}}), "material"),
            (
                json!({"materials": {"nothing": {"emission": [1, 1, 1]}}}),
                "materials.nothing",
            ),
            (
                json!({"materials": {"light": {"emission": [1, -1, 1]}}}),
                "materials.light.emission[1]",
            ),
            (
                json!({"materials": {"light": {"emission": [1, 1]}}}),
                "materials.light.emission",
            ),
            (
                json!({"materials": {"light": {"emissive": [1, 1, 1]}}}),
                "materials.light.emissive",
            ),
            (json!({"lights": {"sun": {"intensity": 1}}}), "lights.sun"),
            (
                json!({"materials": {"light": {"emission": [1, 1, 1]}}, "lights": {"sun": {}}}),
                "lights.sun",
            ),
        ];
        for (body, field) in cases {
            let e = apply_changes(&mut scene, &body).unwrap_err();
            assert_eq!(e.field, field, "{body}: {e}");
            assert_eq!(
                scene.materials, before.materials,
                "{body} changed the scene"
            );
        }
    }
}
