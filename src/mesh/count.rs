//! Counting the mesh before making it: how many patches, elements and (at most) vertices the
//! sizes give, walked with the same bisection as [`super::subdivide`] but without allocating
//! a leaf, and stopped as soon as the limit is passed, so that an absurd size costs no more
//! than `max_elements` steps and no memory at all.

use super::bisect::{bisect, count_leaves};
use super::{surface_scales, MeshError, MeshParams};
use crate::geometry::triangle_area;
use crate::scene::Scene;

/// What meshing will make.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize)]
pub struct MeshCount {
    /// Shooting patches, both faces of double-sided surfaces counted.
    pub patches: u64,
    /// Receiving elements, both faces counted.
    pub elements: u64,
    /// An upper bound on the welded vertices: a triangle cut into `L` leaves has at most
    /// `L + 2` vertices (Euler's formula for a triangulated disk), before welding across
    /// triangles shares some.
    pub vertices: u64,
}

/// (patch size, element size within a patch): `patch_size = 0` makes every element its own
/// patch; `element_size = 0` makes every triangle one element and one patch.
pub(super) fn layout(params: &MeshParams) -> (f64, f64) {
    match (params.element_size, params.patch_size) {
        (0.0, _) => (0.0, 0.0),
        (e, 0.0) => (e, 0.0),
        (e, p) => (p, e),
    }
}

/// Which count passed the limit, and how far the walk had got.
struct Over {
    patches: bool,
    counted: u64,
    counted_area: f64,
}

impl Over {
    fn new(patches: bool, counted: u64, counted_area: f64) -> Over {
        Over {
            patches,
            counted,
            counted_area,
        }
    }
}

/// Counts the mesh of `scene` at `params`, or says which size makes it too large, with an
/// estimate of the full count (extrapolated from the area counted so far). Triangles cut
/// along contact lines (`mesh::contact`) are counted as their pieces.
pub fn count(scene: &Scene, params: &MeshParams) -> Result<MeshCount, MeshError> {
    count_with(scene, params, &super::subdivide::contacts(scene, params))
}

/// [`count`] with the contacts found already.
pub(super) fn count_with(
    scene: &Scene,
    params: &MeshParams,
    contacts: &super::Contacts,
) -> Result<MeshCount, MeshError> {
    let (scene_patch, scene_element) = layout(params);
    let scales = surface_scales(scene, params);
    let limit = params.max_elements as u64;
    let mut c = MeshCount::default();
    let mut area = 0.0;
    for (ti, tri) in scene.triangles.iter().enumerate() {
        let scale = scales[tri.surface as usize];
        let (patch_size, element_size) = (scene_patch * scale, scene_element * scale);
        let sides: u64 = if scene.material_of(tri).double_sided {
            2
        } else {
            1
        };
        let (mut patches, mut elements, mut tri_area) = (0u64, 0u64, 0.0);
        let mut walk = |p: [glam::DVec3; 3]| {
            patches += 1;
            if c.patches + patches * sides > limit {
                return Err(Over::new(
                    true,
                    c.patches + patches * sides,
                    area + tri_area,
                ));
            }
            let room = (limit - c.elements) / sides - elements;
            let n = count_leaves(p, element_size, room, |_| {});
            elements += n;
            if n > room {
                // Only for the estimate: the area of the leaves this patch got to.
                let mut walked = 0.0;
                count_leaves(p, element_size, room, |l| walked += triangle_area(l));
                let counted = c.elements + elements * sides;
                return Err(Over::new(false, counted, area + tri_area + walked));
            }
            // Bisection keeps area: the patch's leaves cover the patch.
            tri_area += triangle_area(&p);
            Ok(())
        };
        let walked = bisect(tri.vertices, patch_size, &mut |corners| {
            contacts.cut(ti as u32, corners, &mut walk)
        });
        if let Err(over) = walked {
            return Err(too_many(scene, params, over));
        }
        c.patches += patches * sides;
        c.elements += elements * sides;
        c.vertices += elements + 2;
        area += tri_area;
    }
    Ok(c)
}

fn too_many(scene: &Scene, params: &MeshParams, over: Over) -> MeshError {
    let what = if over.patches { "patches" } else { "elements" };
    let (name, value) = if over.patches && params.patch_size_given {
        ("patch_size", params.patch_size)
    } else {
        ("element_size", params.element_size)
    };
    // Leaves of one size have similar areas, so the count grows with the area walked.
    let fraction = (over.counted_area / scene.area()).min(1.0);
    let estimated = over.counted as f64 / fraction;
    MeshError::TooMany {
        name,
        value,
        what,
        estimated: estimated.max(over.counted as f64),
        limit: params.max_elements,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scene::{Material, Surface, Triangle};
    use glam::DVec3;

    fn square(double_sided: bool) -> Scene {
        let [a, b, c, d] = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let triangles = [[a, b, c], [a, c, d]]
            .into_iter()
            .enumerate()
            .map(|(i, vertices)| Triangle {
                vertices,
                surface: 0,
                index: i as u32,
            })
            .collect();
        Scene {
            triangles,
            surfaces: vec![Surface {
                node: 0,
                node_name: "square".into(),
                mesh: 0,
                primitive: 0,
                material: 0,
                mirrored: false,
            }],
            materials: vec![Material {
                double_sided,
                ..Material::gltf_default()
            }],
            ..Default::default()
        }
    }

    fn sizes(element_size: f64, patch_size: f64) -> MeshParams {
        MeshParams::resolve(Some(element_size), Some(patch_size), 1.0).unwrap()
    }

    #[test]
    fn counts_are_exact() {
        // Each right triangle with legs 1 cut to hypotenuse ≤ 1/2 gives 8 leaves (see bisect).
        let c = count(&square(false), &sizes(0.5, 0.0)).unwrap();
        assert_eq!((c.patches, c.elements), (16, 16));
        let c = count(&square(false), &sizes(0.5, 1.5)).unwrap();
        assert_eq!((c.patches, c.elements), (2, 16));
        let c = count(&square(true), &sizes(0.5, 1.5)).unwrap();
        assert_eq!((c.patches, c.elements), (4, 32));
        assert!(c.vertices >= 9);
    }

    #[test]
    fn a_tiny_size_is_refused_with_an_estimate_at_once() {
        let mut p = sizes(1e-300, 0.0);
        p.max_elements = 1000;
        match count(&square(false), &p).unwrap_err() {
            MeshError::TooMany {
                name: "element_size",
                what: "patches",
                estimated,
                limit: 1000,
                ..
            } => assert!(estimated > 1000.0, "{estimated}"),
            e => panic!("{e:?}"),
        }
        let mut p = sizes(0.001, 0.1);
        p.max_elements = 1000;
        match count(&square(false), &p).unwrap_err() {
            MeshError::TooMany {
                name: "element_size",
                what: "elements",
                estimated,
                ..
            } => {
                // 1e6 unit squares' worth of 0.001-edge leaves, within a factor of 2.
                assert!((1e6..8e6).contains(&estimated), "{estimated}")
            }
            e => panic!("{e:?}"),
        }
    }
}
