//! Radiosity at vertices: the area-weighted mean of the faces around each vertex (each
//! carrying its element's radiosity), within one surface and one face side, never across a
//! crease, nor across a contact line (`Mesh::contact_sectors`: the floor beside a crate gets
//! its own vertices along the crate's footprint, not the mean with the black under it). The
//! baked triangles are the mesh's faces: where the input was dense enough to be clustered,
//! its own triangles and vertices.

use std::collections::HashMap;

use glam::DVec3;

use crate::mesh::Mesh;

/// Elements meeting at a vertex blend only if their normals are within 30° (cos 30° ≈
/// 0.866): flat and gently curved surfaces shade smoothly, while box edges, wall corners
/// and other creases keep the light of each side.
const CREASE_COS: f64 = 0.866_025_403_784_438_6;

/// One primitive of the baked file: a surface's front (or, for a double-sided surface, its
/// back) as an indexed triangle mesh with radiosity per vertex.
#[derive(Clone, Debug, PartialEq)]
pub struct BakedPrimitive {
    /// Index into the scene's surfaces.
    pub surface: usize,
    /// The back face of a double-sided surface.
    pub back: bool,
    /// World-space positions.
    pub positions: Vec<DVec3>,
    pub radiosity: Vec<[f64; 3]>,
    /// What `COLOR_0` carries (before exposure): the radiosity, or on a textured surface the
    /// light alone, which its texture multiplies back into radiosity.
    pub colour: Vec<[f64; 3]>,
    /// Texture coordinates per vertex, where the surface's texture is kept; else empty.
    pub texcoords: Vec<[f64; 2]>,
    /// Triangles, wound counter-clockwise seen from the face's front.
    pub indices: Vec<u32>,
}

/// Per element, what the baked vertices average: radiosity and the `COLOR_0` value (equal on
/// an untextured surface).
pub struct ElementValues<'a> {
    pub radiosity: &'a [[f64; 3]],
    pub colour: &'a [[f64; 3]],
}

/// The texture coordinates of a point of a face's source triangle (`None`: the surface keeps
/// no texture).
pub type Texcoord<'a> = &'a dyn Fn(u32, DVec3) -> Option<[f64; 2]>;

/// The baked primitives of every surface, in surface order (front before back). Where
/// `texcoord` gives coordinates, vertices that differ in them (a seam) are not shared.
pub fn bake_vertices(
    surfaces: usize,
    element_surface: &[usize],
    mesh: &Mesh,
    values: &ElementValues<'_>,
    texcoord: Texcoord<'_>,
) -> Vec<BakedPrimitive> {
    let sectors = mesh.contact_sectors();
    // Elements of each (surface, side), in element order.
    let mut groups: Vec<Vec<usize>> = vec![Vec::new(); 2 * surfaces];
    for (i, e) in mesh.elements.iter().enumerate() {
        let back = e.twin.is_some_and(|t| (t as usize) < i);
        groups[2 * element_surface[i] + back as usize].push(i);
    }
    groups
        .into_iter()
        .enumerate()
        .filter(|(_, g)| !g.is_empty())
        .map(|(k, g)| bake_group(k / 2, k % 2 == 1, &g, mesh, &sectors, values, texcoord))
        .collect()
}

fn bake_group(
    surface: usize,
    back: bool,
    elements: &[usize],
    mesh: &Mesh,
    sectors: &HashMap<(u32, u32), u32>,
    values: &ElementValues<'_>,
    texcoord: Texcoord<'_>,
) -> BakedPrimitive {
    // Per welded vertex: the baked vertices made for it so far, with their normals, texture
    // coordinates and, on a contact line, the side of it (the faces' sector there).
    type Slot = (DVec3, Option<[f64; 2]>, Option<u32>, u32);
    let mut made: HashMap<u32, Vec<Slot>> = HashMap::new();
    let mut positions = Vec::new();
    let mut texcoords = Vec::new();
    let mut sums: Vec<([f64; 3], [f64; 3], f64)> = Vec::new();
    let mut indices = Vec::with_capacity(elements.len() * 3);
    for &i in elements {
        for f in mesh.elements[i].faces() {
            let face = &mesh.faces[f];
            for &w in &face.vertices {
                let p = mesh.positions[w as usize];
                let uv = texcoord(face.triangle, p);
                let sector = sectors.get(&(w, f as u32)).copied();
                let slots = made.entry(w).or_default();
                let found = slots.iter().find(|(n, t, s, _)| {
                    n.dot(face.normal) >= CREASE_COS && *t == uv && *s == sector
                });
                let local = match found {
                    Some(&(_, _, _, v)) => v,
                    None => {
                        let v = positions.len() as u32;
                        positions.push(p);
                        texcoords.extend(uv);
                        sums.push(([0.0; 3], [0.0; 3], 0.0));
                        slots.push((face.normal, uv, sector, v));
                        v
                    }
                };
                let (l, c, weight) = &mut sums[local as usize];
                for k in 0..3 {
                    l[k] += face.area * values.radiosity[i][k];
                    c[k] += face.area * values.colour[i][k];
                }
                *weight += face.area;
                indices.push(local);
            }
        }
    }
    // A surface keeps its texture at all its vertices or none.
    if texcoords.len() != positions.len() {
        texcoords.clear();
    }
    BakedPrimitive {
        surface,
        back,
        radiosity: sums.iter().map(|(l, _, w)| l.map(|x| x / w)).collect(),
        colour: sums.iter().map(|(_, c, w)| c.map(|x| x / w)).collect(),
        positions,
        texcoords,
        indices,
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{subdivide, MeshParams};
    use crate::scene::{Material, Scene, Surface, Triangle};

    /// Two triangles of one surface sharing the edge (0,0,0)–(1,0,0), the second folded up by
    /// `fold` radians.
    fn folded(fold: f64) -> (Scene, Mesh) {
        let (s, c) = fold.sin_cos();
        let a = [DVec3::ZERO, DVec3::X, DVec3::new(0.5, -1.0, 0.0)];
        let b = [DVec3::X, DVec3::ZERO, DVec3::new(0.5, c, s)];
        let tri = |vertices, index| Triangle {
            vertices,
            surface: 0,
            index,
        };
        let scene = Scene {
            triangles: vec![tri(a, 0), tri(b, 1)],
            surfaces: vec![Surface {
                node: 0,
                node_name: "n".into(),
                mesh: 0,
                primitive: 0,
                material: 0,
                mirrored: false,
            }],
            materials: vec![Material::gltf_default()],
            ..Default::default()
        };
        let mesh = subdivide(&scene, &MeshParams::resolve(Some(0.0), None, 1.0).unwrap()).unwrap();
        (scene, mesh)
    }

    fn values(radiosity: &[[f64; 3]]) -> ElementValues<'_> {
        ElementValues {
            radiosity,
            colour: radiosity,
        }
    }

    #[test]
    fn coplanar_elements_share_vertices_and_average_by_area() {
        let (_, mesh) = folded(0.0);
        let radiosity = [[1.0; 3], [3.0; 3]];
        let p = &bake_vertices(1, &[0, 0], &mesh, &values(&radiosity), &|_, _| None)[0];
        assert_eq!(p.positions.len(), 4);
        // The two shared vertices get the area-weighted mean (equal areas: 2).
        let shared: Vec<f64> = p
            .positions
            .iter()
            .zip(&p.radiosity)
            .filter(|(q, _)| q.y == 0.0)
            .map(|(_, l)| l[0])
            .collect();
        assert_eq!(shared, vec![2.0, 2.0]);
    }

    #[test]
    fn a_crease_is_never_blended_across() {
        let (_, mesh) = folded(std::f64::consts::FRAC_PI_2);
        let radiosity = [[1.0; 3], [3.0; 3]];
        let p = &bake_vertices(1, &[0, 0], &mesh, &values(&radiosity), &|_, _| None)[0];
        assert_eq!(p.positions.len(), 6);
        assert!(
            p.radiosity[..3].iter().all(|l| l[0] == 1.0)
                && p.radiosity[3..].iter().all(|l| l[0] == 3.0)
        );
        // A gentle fold (10°) still blends.
        let (_, mesh) = folded(10f64.to_radians());
        assert_eq!(
            bake_vertices(1, &[0, 0], &mesh, &values(&radiosity), &|_, _| None)[0]
                .positions
                .len(),
            4
        );
    }
}
