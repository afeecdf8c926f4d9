//! glTF cameras placed by the scene's nodes: where a preview of the bake looks from.

use glam::DVec3;
use serde::Serialize;

use super::model::NodeInfo;

/// A perspective view in world space.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, serde::Deserialize)]
pub struct Camera {
    pub eye: DVec3,
    /// Unit direction it looks along (the node's local −Z in world space).
    pub forward: DVec3,
    /// Unit up (the node's local +Y, made square to `forward`).
    pub up: DVec3,
    /// Vertical field of view, radians.
    pub yfov: f64,
}

/// The perspective cameras the scene's nodes place, in node order. An orthographic camera,
/// or one whose node's transform squashes its axes to nothing, is skipped with a warning
/// (a preview then frames the scene itself).
pub fn placed_cameras(
    doc: &gltf::Document,
    nodes: &[NodeInfo],
    warnings: &mut Vec<String>,
) -> Vec<Camera> {
    let mut out = Vec::new();
    for node in nodes {
        let Some(camera) = doc.nodes().nth(node.index).and_then(|n| n.camera()) else {
            continue;
        };
        let at = format!(
            "cameras[{}] (placed by nodes[{}])",
            camera.index(),
            node.index
        );
        let gltf::camera::Projection::Perspective(p) = camera.projection() else {
            warnings.push(format!(
                "{at} is orthographic: previews frame the scene instead"
            ));
            continue;
        };
        let w = &node.world;
        let eye = w.transform_point3(DVec3::ZERO);
        let forward = w.transform_vector3(DVec3::NEG_Z).normalize_or_zero();
        let up = w.transform_vector3(DVec3::Y);
        // Up made square to forward; a degenerate transform leaves nothing to look along.
        let up = (up - forward * up.dot(forward)).normalize_or_zero();
        let yfov = p.yfov() as f64;
        if forward == DVec3::ZERO
            || up == DVec3::ZERO
            || !eye.is_finite()
            || !(yfov > 0.0 && yfov < std::f64::consts::PI)
        {
            warnings.push(format!(
                "{at} has no usable view (degenerate transform, or yfov outside (0, π)): \
                 previews frame the scene instead"
            ));
            continue;
        }
        out.push(Camera {
            eye,
            forward,
            up,
            yfov,
        });
    }
    out
}
