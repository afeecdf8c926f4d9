//! `KHR_lights_punctual`: point, spot and directional lights placed by the scene's nodes, in
//! glTF's units (point and spot: luminous intensity in candela; directional: illuminance in
//! lux at normal incidence).

use glam::{DMat4, DVec3};
use serde::Serialize;

use super::model::NodeInfo;
use super::ImportError;

/// What kind of punctual light, with its cone for a spot.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
#[serde(tag = "type", rename_all = "lowercase")]
pub enum LightKind {
    /// Radiates equally in every direction from a point.
    Point,
    /// A point radiating within a cone about `direction`: full intensity inside
    /// `inner_cone_angle`, none beyond `outer_cone_angle` (radians from the axis).
    Spot {
        inner_cone_angle: f64,
        outer_cone_angle: f64,
    },
    /// Parallel light travelling along `direction`, from infinitely far away.
    Directional,
}

/// A punctual light in world space.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct Light {
    /// `extensions.KHR_lights_punctual.lights[index]`.
    pub index: usize,
    pub name: Option<String>,
    /// The glTF node that places it.
    pub node: usize,
    pub kind: LightKind,
    /// Linear RGB colour × intensity: candela (point, spot) or lux (directional) per channel.
    pub intensity: [f64; 3],
    /// The glTF `color` and `intensity` whose product `intensity` is (kept apart so that
    /// a relight can change one and keep the other).
    pub color: [f64; 3],
    pub strength: f64,
    /// Distance beyond which the light is treated as reaching nothing; `None` = unlimited.
    pub range: Option<f64>,
    /// The node's origin in world space (unused by directional lights).
    pub position: DVec3,
    /// Unit direction the light shines in: the node's local −Z in world space.
    pub direction: DVec3,
}

fn at(i: usize) -> String {
    format!("extensions.KHR_lights_punctual.lights[{i}]")
}

fn finite_non_negative(i: usize, what: &str, v: f64) -> Result<f64, ImportError> {
    if v.is_finite() && v >= 0.0 {
        Ok(v)
    } else {
        Err(ImportError::invalid(
            at(i),
            format!("{what} = {v} must be a finite number ≥ 0"),
        ))
    }
}

/// The lights the placed `nodes` carry.
pub fn placed_lights(doc: &gltf::Document, nodes: &[NodeInfo]) -> Result<Vec<Light>, ImportError> {
    let Some(lights) = doc.lights() else {
        return Ok(Vec::new());
    };
    let lights: Vec<_> = lights.collect();
    let mut out = Vec::new();
    for node in nodes {
        let json = &doc.as_json().nodes[node.index];
        let Some(index) = json
            .extensions
            .as_ref()
            .and_then(|e| e.khr_lights_punctual.as_ref())
            .map(|l| l.light.value())
        else {
            continue;
        };
        let light = lights.get(index).ok_or_else(|| {
            ImportError::invalid(
                format!("nodes[{}].extensions.KHR_lights_punctual.light", node.index),
                format!("light {index} does not exist"),
            )
        })?;
        out.push(convert(light, node.index, &node.world)?);
    }
    Ok(out)
}

fn convert(
    light: &gltf::khr_lights_punctual::Light<'_>,
    node: usize,
    world: &DMat4,
) -> Result<Light, ImportError> {
    use gltf::khr_lights_punctual::Kind;
    let i = light.index();
    let intensity = finite_non_negative(i, "intensity", light.intensity() as f64)?;
    let (mut rgb, mut color) = ([0.0; 3], [0.0; 3]);
    for (c, &v) in light.color().iter().enumerate() {
        color[c] = finite_non_negative(i, &format!("color[{c}]"), v as f64)?;
        rgb[c] = color[c] * intensity;
    }
    let range = match light.range() {
        None => None,
        Some(r) if r.is_finite() && r > 0.0 => Some(r as f64),
        Some(r) => {
            return Err(ImportError::invalid(
                at(i),
                format!("range = {r} must be a finite number > 0"),
            ))
        }
    };
    let kind = match light.kind() {
        Kind::Point => LightKind::Point,
        Kind::Directional => LightKind::Directional,
        Kind::Spot {
            inner_cone_angle,
            outer_cone_angle,
        } => {
            let (inner, outer) = (inner_cone_angle as f64, outer_cone_angle as f64);
            let half_pi = std::f64::consts::FRAC_PI_2;
            if !(inner >= 0.0 && inner < outer && outer <= half_pi) {
                return Err(ImportError::invalid(
                    at(i),
                    format!(
                        "spot cone angles inner = {inner}, outer = {outer} must satisfy \
                         0 ≤ inner < outer ≤ π/2"
                    ),
                ));
            }
            LightKind::Spot {
                inner_cone_angle: inner,
                outer_cone_angle: outer,
            }
        }
    };
    let position = world.transform_point3(DVec3::ZERO);
    let direction = world.transform_vector3(DVec3::NEG_Z);
    if !(position.is_finite() && direction.length() > 0.0 && direction.is_finite()) {
        return Err(ImportError::invalid(
            format!("nodes[{node}]"),
            "the transform of a light's node is degenerate (no direction)",
        ));
    }
    Ok(Light {
        index: i,
        name: light.name().map(str::to_string),
        node,
        kind,
        intensity: rgb,
        color,
        strength: intensity,
        range,
        position,
        direction: direction.normalize(),
    })
}
