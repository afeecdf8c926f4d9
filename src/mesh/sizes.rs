//! Mesh sizes per object: the element and patch sizes follow the whole scene's diagonal, so a
//! small object (a 0.6 m crate in a 30 m hall) would get one element per face and no shadow
//! or gradient on it at all. With `object_elements = k`, every glTF node's surfaces are meshed
//! at most at its own bounding-box diagonal / k, and never finer than the scene's sizes / 8.

use glam::DVec3;

use super::MeshParams;
use crate::scene::Scene;

/// How much finer than the scene's sizes an object's may be: a cap on what one small object
/// costs (at most 8² = 64 times the elements of its area at the scene's size), so that a scene
/// of many small props stays within reach of the element limit.
pub const MAX_REFINEMENT: f64 = 8.0;

/// The factor (in `[1 / MAX_REFINEMENT, 1]`) by which each surface's sizes are scaled: 1
/// everywhere when `object_elements` is 0 or the element size is 0.
pub fn surface_scales(scene: &Scene, params: &MeshParams) -> Vec<f64> {
    let mut scales = vec![1.0; scene.surfaces.len()];
    let k = params.object_elements;
    if k <= 0.0 || params.element_size <= 0.0 {
        return scales;
    }
    // Bounds per glTF node, over every primitive it places.
    let nodes = scene
        .surfaces
        .iter()
        .map(|s| s.node)
        .max()
        .map_or(0, |n| n + 1);
    let mut bounds = vec![(DVec3::INFINITY, DVec3::NEG_INFINITY); nodes];
    for t in &scene.triangles {
        let b = &mut bounds[scene.surfaces[t.surface as usize].node];
        for v in t.vertices {
            b.0 = b.0.min(v);
            b.1 = b.1.max(v);
        }
    }
    for (scale, surface) in scales.iter_mut().zip(&scene.surfaces) {
        let (lo, hi) = bounds[surface.node];
        if lo.x <= hi.x {
            let wanted = lo.distance(hi) / k;
            *scale = (wanted / params.element_size).clamp(1.0 / MAX_REFINEMENT, 1.0);
        }
    }
    scales
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenes::{Facing, SceneSpec};

    /// A 10 m square floor ("room") and a 0.6 m square ("crate") above it.
    fn two_squares() -> Scene {
        let mut s = SceneSpec::default();
        let white = s.material("white", [0.5; 3], [0.0; 3]);
        let up = Facing::Toward([0.0, 100.0, 0.0]);
        let square = |lo: f64, side: f64, y: f64| {
            [
                [lo, y, lo],
                [lo + side, y, lo],
                [lo + side, y, lo + side],
                [lo, y, lo + side],
            ]
        };
        s.quads("room", &[square(0.0, 10.0, 0.0)], white, up);
        s.quads("crate", &[square(1.0, 0.6, 1.0)], white, up);
        crate::scene::import(&s.to_glb(), &Default::default()).unwrap()
    }

    fn params(element_size: f64, object_elements: f64) -> MeshParams {
        MeshParams {
            object_elements,
            ..MeshParams::resolve(Some(element_size), None, 1.0).unwrap()
        }
    }

    #[test]
    fn a_small_node_gets_its_own_diagonal_over_k_within_the_refinement_cap() {
        let scene = two_squares();
        let crate_surface = |scales: &[f64]| {
            let i = scene.surfaces.iter().position(|s| s.node_name == "crate");
            scales[i.unwrap()]
        };
        let room = |scales: &[f64]| {
            let i = scene.surfaces.iter().position(|s| s.node_name == "room");
            scales[i.unwrap()]
        };
        // The crate's diagonal is 0.6·√2 ≈ 0.85; at k = 4 it wants 0.21 of a 1.0 element.
        let s = surface_scales(&scene, &params(1.0, 4.0));
        // (The glb stores f32 positions.)
        assert!((crate_surface(&s) - 0.6 * 2f64.sqrt() / 4.0).abs() < 1e-6);
        // The room's own diagonal / 4 exceeds the scene's element size: unchanged.
        assert_eq!(room(&s), 1.0);
        // Never finer than 1/8 of the scene's size.
        let s = surface_scales(&scene, &params(1.0, 100.0));
        assert_eq!(crate_surface(&s), 1.0 / MAX_REFINEMENT);
        // Off at 0, and where elements are the triangles.
        assert!(surface_scales(&scene, &params(1.0, 0.0))
            .iter()
            .all(|&x| x == 1.0));
        assert!(surface_scales(&scene, &params(0.0, 4.0))
            .iter()
            .all(|&x| x == 1.0));
    }
}
