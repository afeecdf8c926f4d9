//! Scene triangles → patches → elements.

use std::convert::Infallible;

use glam::DVec3;

use super::bisect::bisect;
use super::count::{count, layout};
use super::weld::Welder;
use super::{Element, Mesh, MeshError, MeshParams, Patch};
use crate::geometry::{triangle_area, triangle_centroid, triangle_normal};
use crate::scene::Scene;

/// Meshes every triangle of `scene` at the sizes of `params`. The mesh is counted first
/// ([`count`]): sizes that would pass `params.max_elements` are refused before anything is
/// allocated, and the lists are allocated once at their final length.
pub fn subdivide(scene: &Scene, params: &MeshParams) -> Result<Mesh, MeshError> {
    let counted = count(scene, params)?;
    let mut welder = Welder::with_capacity(counted.vertices as usize);
    let mut patches = Vec::with_capacity(counted.patches as usize);
    let mut elements: Vec<Element> = Vec::with_capacity(counted.elements as usize);
    let (patch_size, element_size) = layout(params);
    for (ti, tri) in scene.triangles.iter().enumerate() {
        // The importer keeps only triangles that have a normal.
        let normal = triangle_normal(&tri.vertices).unwrap_or(DVec3::Z);
        let triangle = ti as u32;
        let first_patch = patches.len();
        // Infallible: the count above has refused what would pass the limit.
        let mut patch_leaf = |corners: [DVec3; 3]| -> Result<(), Infallible> {
            let first = elements.len();
            bisect(
                corners,
                element_size,
                &mut |v: [DVec3; 3]| -> Result<(), Infallible> {
                    elements.push(Element {
                        vertices: v.map(|p| welder.index_of(p)),
                        patch: patches.len() as u32,
                        triangle,
                        area: triangle_area(&v),
                        centroid: triangle_centroid(&v),
                        normal,
                        twin: None,
                    });
                    Ok(())
                },
            )?;
            patches.push(Patch {
                corners,
                triangle,
                first_element: first as u32,
                element_count: (elements.len() - first) as u32,
                area: triangle_area(&corners),
                centroid: triangle_centroid(&corners),
                normal,
            });
            Ok(())
        };
        let Ok(()) = bisect(tri.vertices, patch_size, &mut patch_leaf);
        if scene.material_of(tri).double_sided {
            add_back_faces(&mut patches, &mut elements, first_patch);
        }
    }
    Ok(Mesh {
        positions: welder.positions,
        patches,
        elements,
        params: *params,
    })
}

/// Gives the patches from `first_patch` on (one triangle's) a back face each: the same
/// elements wound the other way, with the normal negated, linked to their front as twins.
fn add_back_faces(patches: &mut Vec<Patch>, elements: &mut Vec<Element>, first_patch: usize) {
    for p in first_patch..patches.len() {
        let front = patches[p];
        let first = elements.len();
        for i in front.elements() {
            let e = elements[i];
            elements[i].twin = Some(elements.len() as u32);
            elements.push(Element {
                vertices: [e.vertices[0], e.vertices[2], e.vertices[1]],
                patch: patches.len() as u32,
                normal: -e.normal,
                twin: Some(i as u32),
                ..e
            });
        }
        let [a, b, c] = front.corners;
        patches.push(Patch {
            corners: [a, c, b],
            first_element: first as u32,
            normal: -front.normal,
            ..front
        });
    }
}
