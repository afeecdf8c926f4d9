//! Radiosity at vertices: the area-weighted mean of the faces around each vertex (each
//! carrying its element's radiosity), within one surface and one face side, never across a
//! crease, nor across a contact line (`Mesh::contact_sectors`: the floor beside a crate gets
//! its own vertices along the crate's footprint, not the mean with the black under it). On
//! the boundary those make (and the surface's own edges), where the faces around a vertex
//! all lie on one side of it, the vertex takes a plane fitted to the elements near it
//! instead ([`extrapolated`]). The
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
    // Per baked vertex, the point of the surface it stands for: baked vertices that differ
    // only in their texture coordinates (a seam) are one point, whose light is continuous.
    let mut point_of: Vec<u32> = Vec::new();
    let mut points = 0u32;
    // Per face: its element and its corners' points.
    let mut cornered: Vec<(usize, [u32; 3])> = Vec::with_capacity(elements.len());
    for &i in elements {
        for f in mesh.elements[i].faces() {
            let face = &mesh.faces[f];
            let mut corners = [0u32; 3];
            for (corner, &w) in corners.iter_mut().zip(&face.vertices) {
                let p = mesh.positions[w as usize];
                let uv = texcoord(face.triangle, p);
                let sector = sectors.get(&(w, f as u32)).copied();
                let slots = made.entry(w).or_default();
                let joins = |(n, _, s, _): &&Slot| n.dot(face.normal) >= CREASE_COS && *s == sector;
                let found = slots.iter().filter(joins).find(|(_, t, _, _)| *t == uv);
                let local = match found {
                    Some(&(_, _, _, v)) => v,
                    None => {
                        let v = positions.len() as u32;
                        let point = match slots.iter().find(joins) {
                            Some(&(_, _, _, u)) => point_of[u as usize],
                            None => {
                                points += 1;
                                points - 1
                            }
                        };
                        point_of.push(point);
                        positions.push(p);
                        texcoords.extend(uv);
                        sums.push(([0.0; 3], [0.0; 3], 0.0));
                        slots.push((face.normal, uv, sector, v));
                        v
                    }
                };
                *corner = point_of[local as usize];
                let (l, c, weight) = &mut sums[local as usize];
                for k in 0..3 {
                    l[k] += face.area * values.radiosity[i][k];
                    c[k] += face.area * values.colour[i][k];
                }
                *weight += face.area;
                indices.push(local);
            }
            cornered.push((i, corners));
        }
    }
    // A surface keeps its texture at all its vertices or none.
    if texcoords.len() != positions.len() {
        texcoords.clear();
    }
    let mut radiosity: Vec<[f64; 3]> = sums.iter().map(|(l, _, w)| l.map(|x| x / w)).collect();
    let mut colour: Vec<[f64; 3]> = sums.iter().map(|(_, c, w)| c.map(|x| x / w)).collect();
    let mut at_point: Vec<Vec<u32>> = vec![Vec::new(); points as usize];
    for (v, &point) in point_of.iter().enumerate() {
        at_point[point as usize].push(v as u32);
    }
    for (point, fit) in extrapolated(points as usize, &cornered, mesh, values, |point| {
        positions[at_point[point][0] as usize]
    }) {
        for &v in &at_point[point] {
            radiosity[v as usize] = fit.0;
            colour[v as usize] = fit.1;
        }
    }
    BakedPrimitive {
        surface,
        back,
        radiosity,
        colour,
        positions,
        texcoords,
        indices,
    }
}

/// A fitted point's radiosity and `COLOR_0` value.
type Fitted = ([f64; 3], [f64; 3]);

/// A boundary point's fit is dropped for the plain mean when the element centroids it is
/// fitted to span less than this fraction of their spread in their narrower direction (the
/// smaller eigenvalue of their second moments over the larger): they lie on a line, along
/// which no gradient across it can be read. A ratio of moments, so free of the scene's unit.
const FLAT_SPREAD: f64 = 1e-3;

/// The light at the points on the boundary of one baked primitive (a surface's edge, a
/// crease, a contact line), fitted rather than averaged. The mean of the elements around an
/// interior point is right to first order (they surround it), but at the boundary they all
/// lie on one side, so the mean is the light half an element inward: where light falls off
/// toward an edge (a wall under the ceiling that holds the lamp, the floor at a wall) the
/// edge was baked as bright as its elements' middles. Each boundary point instead takes the
/// value at the point of the plane `a + g · (x − p)` fitted, by least squares weighted by
/// area, to the elements within two rings of faces around it (their centroids and values):
/// exact for light that varies linearly, which the mean is not at an edge (Cohen and Wallace
/// 1993, §9.3, extrapolate boundary nodes for the same reason). The fitted value is kept
/// within what the linear extrapolation of the elements used can reach
/// (`[2 min − max, 2 max − min]`, and never below 0), so a shadow's edge beside the boundary
/// does not ring. Returns `(point, (radiosity, colour))` per boundary point that has a fit.
fn extrapolated(
    points: usize,
    faces: &[(usize, [u32; 3])],
    mesh: &Mesh,
    values: &ElementValues<'_>,
    position: impl Fn(usize) -> DVec3,
) -> Vec<(usize, Fitted)> {
    // An edge between two points used by one face only is on the boundary.
    let mut edges: HashMap<(u32, u32), u32> = HashMap::new();
    let mut faces_at: Vec<Vec<u32>> = vec![Vec::new(); points];
    for (f, (_, c)) in faces.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (c[k], c[(k + 1) % 3]);
            *edges.entry((a.min(b), a.max(b))).or_default() += 1;
            faces_at[c[k] as usize].push(f as u32);
        }
    }
    let mut boundary = vec![false; points];
    for (&(a, b), &n) in &edges {
        if n == 1 {
            boundary[a as usize] = true;
            boundary[b as usize] = true;
        }
    }
    let mut out = Vec::new();
    let mut used: Vec<usize> = Vec::new();
    for point in (0..points).filter(|&p| boundary[p]) {
        // The elements of the faces around the point and around those faces' corners.
        used.clear();
        for &f in &faces_at[point] {
            for &c in &faces[f as usize].1 {
                used.extend(faces_at[c as usize].iter().map(|&g| faces[g as usize].0));
            }
        }
        used.sort_unstable();
        used.dedup();
        if let Some(fit) = fit_plane(&used, mesh, values, position(point)) {
            out.push((point, fit));
        }
    }
    out
}

/// The value at `p` of the weighted least-squares plane through the elements' centroids and
/// values (radiosity, colour), or `None` where the centroids lie on a line ([`FLAT_SPREAD`]).
fn fit_plane(used: &[usize], mesh: &Mesh, values: &ElementValues<'_>, p: DVec3) -> Option<Fitted> {
    if used.len() < 3 {
        return None;
    }
    // The tangent plane: the area-weighted mean normal of the elements used.
    let normal = used
        .iter()
        .map(|&i| mesh.elements[i].normal * mesh.elements[i].area)
        .sum::<DVec3>()
        .try_normalize()?;
    let (u, v) = normal.any_orthonormal_pair();
    // Per element its six values: radiosity, then colour.
    let sample = |i: usize| {
        let (r, c) = (values.radiosity[i], values.colour[i]);
        [r[0], r[1], r[2], c[0], c[1], c[2]]
    };
    // Moments about p of (1, x, y), x and y the centroids' coordinates in the plane, and
    // the values' range.
    let mut m = [[0.0f64; 3]; 3];
    let mut rhs = [[0.0f64; 6]; 3];
    let (mut lo, mut hi) = ([f64::INFINITY; 6], [f64::NEG_INFINITY; 6]);
    for &i in used {
        let e = &mesh.elements[i];
        let d = e.centroid - p;
        let basis = [1.0, d.dot(u), d.dot(v)];
        let x = sample(i);
        for r in 0..3 {
            for c in 0..3 {
                m[r][c] += e.area * basis[r] * basis[c];
            }
            for k in 0..6 {
                rhs[r][k] += e.area * basis[r] * x[k];
            }
        }
        for k in 0..6 {
            lo[k] = lo[k].min(x[k]);
            hi[k] = hi[k].max(x[k]);
        }
    }
    // The centroids' spread about their mean, in the plane: its two eigenvalues.
    let w = m[0][0];
    let (mx, my) = (m[0][1] / w, m[0][2] / w);
    let (sxx, syy, sxy) = (
        m[1][1] / w - mx * mx,
        m[2][2] / w - my * my,
        m[1][2] / w - mx * my,
    );
    let half_trace = 0.5 * (sxx + syy);
    let root = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
    let (small, large) = (half_trace - root, half_trace + root);
    if !(large > 0.0 && small > FLAT_SPREAD * large) {
        return None;
    }
    let inverse = glam::DMat3::from_cols_array_2d(&m).inverse();
    let fitted: [f64; 6] = std::array::from_fn(|k| {
        // The plane's value at p is its constant term (the moments are about p), kept
        // within the linear extrapolation of the values used, and never negative.
        let a = (inverse * DVec3::new(rhs[0][k], rhs[1][k], rhs[2][k])).x;
        a.clamp((2.0 * lo[k] - hi[k]).max(0.0), 2.0 * hi[k] - lo[k])
    });
    Some((
        [fitted[0], fitted[1], fitted[2]],
        [fitted[3], fitted[4], fitted[5]],
    ))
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
        meshed([a, b], MeshParams::resolve(Some(0.0), None, 1.0).unwrap())
    }

    /// Two triangles of one surface (the default material), meshed with `params`.
    fn meshed(triangles: [[DVec3; 3]; 2], params: MeshParams) -> (Scene, Mesh) {
        let scene = Scene {
            triangles: (0..2)
                .map(|i| Triangle {
                    vertices: triangles[i],
                    surface: 0,
                    index: i as u32,
                })
                .collect(),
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
        let mesh = subdivide(&scene, &params).unwrap();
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

    /// A unit square in z = 0 of two triangles, meshed into elements of `size`.
    fn square(size: f64) -> (Scene, Mesh) {
        let (a, b, c, d) = (DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y);
        let params = MeshParams::resolve(Some(size), Some(size), 1.0).unwrap();
        meshed([[a, b, c], [a, c, d]], params)
    }

    /// Light that varies linearly across the square: the baked colour at every point of its
    /// edge is the light there (the fit is exact for it), where the mean of the elements
    /// beside the edge would have baked the light half an element inward.
    #[test]
    fn the_edge_bakes_the_light_at_the_edge() {
        let (_, mesh) = square(0.125);
        let light = |p: DVec3| 1.0 + 2.0 * p.x + 0.5 * p.y;
        let radiosity: Vec<[f64; 3]> = mesh
            .elements
            .iter()
            .map(|e| [light(e.centroid); 3])
            .collect();
        let surface = vec![0; mesh.elements.len()];
        let p = &bake_vertices(1, &surface, &mesh, &values(&radiosity), &|_, _| None)[0];
        let on_edge = |q: &DVec3| q.x.min(q.y).min(1.0 - q.x).min(1.0 - q.y) < 1e-12;
        let edge: Vec<usize> = (0..p.positions.len())
            .filter(|&v| on_edge(&p.positions[v]))
            .collect();
        assert!(edge.len() >= 32, "{} points on the edge", edge.len());
        for &v in &edge {
            let (q, l) = (p.positions[v], p.radiosity[v][0]);
            assert!((l - light(q)).abs() < 1e-9, "{q}: {l} against {}", light(q));
        }
        // The corner at the origin: the mean of its elements would be above 1.
        let corner = edge
            .iter()
            .find(|&&v| p.positions[v] == DVec3::ZERO)
            .unwrap();
        assert!((p.radiosity[*corner][0] - 1.0).abs() < 1e-9);
    }

    /// A dark band along one edge (a shadow there): the fit does not ring below black, nor
    /// past what extrapolating the elements it used could reach.
    #[test]
    fn a_shadow_at_the_edge_is_never_baked_below_black() {
        let (_, mesh) = square(0.125);
        let radiosity: Vec<[f64; 3]> = mesh
            .elements
            .iter()
            .map(|e| [if e.centroid.x < 0.1 { 0.0 } else { 1.0 }; 3])
            .collect();
        let surface = vec![0; mesh.elements.len()];
        let p = &bake_vertices(1, &surface, &mesh, &values(&radiosity), &|_, _| None)[0];
        assert!(p.radiosity.iter().all(|l| (0.0..=2.0).contains(&l[0])));
        // Where the light is uniform the edge bakes it as it is.
        for (q, l) in p.positions.iter().zip(&p.radiosity) {
            if q.x > 0.5 {
                assert!((l[0] - 1.0).abs() < 1e-12, "{q}: {}", l[0]);
            }
        }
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
