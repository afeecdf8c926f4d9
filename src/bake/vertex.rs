//! Radiosity at vertices: the area-weighted mean of the faces around each vertex (each
//! carrying its element's radiosity), within one surface and one face side, never across a
//! crease, nor across a contact line (`Mesh::contact_sectors`: the floor beside a crate gets
//! its own vertices along the crate's footprint, not the mean with the black under it). On
//! the boundary those make (and the surface's own edges), where the faces around a vertex
//! all lie on one side of it, and wherever the light is smooth inside, the vertex takes a
//! quadratic fitted to the elements near it instead ([`fitted`]), and each channel of a
//! surface's vertices is then scaled so that its triangles carry the elements' light
//! ([`Carried`]). The baked triangles are the mesh's faces: where the input was dense enough
//! to be clustered, its own triangles and vertices.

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
    /// The mesh face each triangle is.
    pub faces: Vec<u32>,
}

/// Per element, what the baked vertices average: radiosity and the `COLOR_0` value (equal on
/// an untextured surface).
pub struct ElementValues<'a> {
    pub radiosity: &'a [[f64; 3]],
    pub colour: &'a [[f64; 3]],
}

/// The baked light at the corners of every face of a mesh, as [`bake_vertices`] bakes it:
/// face `f`'s corner `c` (in `Face::vertices` order) has `radiosity[corners[f][c]]` and
/// `colour[corners[f][c]]`. What the kept asset's vertices average where the input's
/// vertices are not the elements' (`bake::asset`).
pub struct CornerValues {
    pub corners: Vec<[u32; 3]>,
    pub radiosity: Vec<[f64; 3]>,
    pub colour: Vec<[f64; 3]>,
    /// The sides of the mesh's contact lines (`Mesh::contact_sectors`), where the values of
    /// one vertex differ by side: a baked vertex there is one per side.
    pub sectors: HashMap<(u32, u32), u32>,
}

/// [`CornerValues`] of `mesh` (arguments as [`bake_vertices`]'s, without texture seams).
pub fn corner_values(
    surfaces: usize,
    element_surface: &[usize],
    mesh: &Mesh,
    values: &ElementValues<'_>,
) -> CornerValues {
    let mut out = CornerValues {
        corners: vec![[0; 3]; mesh.faces.len()],
        radiosity: Vec::new(),
        colour: Vec::new(),
        sectors: mesh.contact_sectors(),
    };
    let baked = baked_with(
        surfaces,
        element_surface,
        mesh,
        values,
        &|_, _| None,
        &out.sectors,
    );
    for p in baked {
        let base = out.radiosity.len() as u32;
        for (k, &f) in p.faces.iter().enumerate() {
            out.corners[f as usize] = std::array::from_fn(|c| base + p.indices[3 * k + c]);
        }
        out.radiosity.extend(p.radiosity);
        out.colour.extend(p.colour);
    }
    out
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
    baked_with(surfaces, element_surface, mesh, values, texcoord, &sectors)
}

/// [`bake_vertices`] with the mesh's contact sectors found already.
fn baked_with(
    surfaces: usize,
    element_surface: &[usize],
    mesh: &Mesh,
    values: &ElementValues<'_>,
    texcoord: Texcoord<'_>,
    sectors: &HashMap<(u32, u32), u32>,
) -> Vec<BakedPrimitive> {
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
        .map(|(k, g)| bake_group(k / 2, k % 2 == 1, &g, mesh, sectors, values, texcoord))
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
    let mut faces = Vec::with_capacity(elements.len());
    for &i in elements {
        for f in mesh.elements[i].faces() {
            faces.push(f as u32);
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
    for (point, fit) in fitted(points as usize, &cornered, mesh, values, |point| {
        positions[at_point[point][0] as usize]
    }) {
        for &v in &at_point[point] {
            radiosity[v as usize] = fit.0;
            colour[v as usize] = fit.1;
        }
    }
    let mut carried = Carried::default();
    for ((&f, &(e, _)), t) in faces.iter().zip(&cornered).zip(indices.chunks_exact(3)) {
        let corner = |v: u32| [radiosity[v as usize], colour[v as usize]];
        let element = [values.radiosity[e], values.colour[e]];
        carried.add(
            mesh.faces[f as usize].area,
            element,
            [t[0], t[1], t[2]].map(corner),
        );
    }
    carried.conserve(&mut radiosity, &mut colour);
    BakedPrimitive {
        surface,
        back,
        radiosity,
        colour,
        positions,
        texcoords,
        indices,
        faces,
    }
}

/// What a primitive's vertex values carry over its triangles against what its elements do,
/// per channel (radiosity, then colour): each triangle's area times the mean of its corners
/// (what linear interpolation integrates to), against each face's area times its element's
/// value. Add triangles with [`Carried::add`]; [`Carried::conserve`] scales the values.
#[derive(Default)]
pub(crate) struct Carried {
    want: [f64; 6],
    got: [f64; 6],
}

impl Carried {
    /// A triangle of `area` whose corners have `corners`' values, lying on an element whose
    /// values are `element`.
    pub fn add(&mut self, area: f64, element: [[f64; 3]; 2], corners: [[[f64; 3]; 2]; 3]) {
        for c in 0..6 {
            let (side, k) = (c / 3, c % 3);
            self.want[c] += area * element[side][k];
            self.got[c] +=
                area * (corners[0][side][k] + corners[1][side][k] + corners[2][side][k]) / 3.0;
        }
    }

    /// Scales each channel of `radiosity` and `colour` so that the triangles added carry the
    /// elements' light: the fit moves light between neighbouring triangles, and the surface
    /// keeps its total, as the area mean did by construction. Measured on the Cornell box at
    /// `medium` (as baked, against the path-traced probes): uniform h 1.92% → 1.87%, h/2
    /// 1.39% → 1.36%, two refinement passes at contrast 0.3 1.37% → 1.31%. A channel that
    /// carries nothing is left as it is.
    pub fn conserve(&self, radiosity: &mut [[f64; 3]], colour: &mut [[f64; 3]]) {
        for c in 0..6 {
            if !(self.got[c] > 0.0 && self.want[c] >= 0.0) {
                continue;
            }
            let k = self.want[c] / self.got[c];
            let values = if c < 3 { &mut *radiosity } else { &mut *colour };
            values.iter_mut().for_each(|x| x[c % 3] *= k);
        }
    }
}

/// A fitted point's radiosity and `COLOR_0` value.
type Fitted = ([f64; 3], [f64; 3]);

/// A boundary point's plane is dropped for the plain mean when the element centroids it is
/// fitted to span less than this fraction of their spread in their narrower direction (the
/// smaller eigenvalue of their second moments over the larger): they lie on a line, along
/// which no gradient across it can be read. A ratio of moments, so free of the scene's unit.
const FLAT_SPREAD: f64 = 1e-3;

/// A point where more faces than this meet (the hub of a fan: a disk or a cylinder's cap
/// cut into slivers from its centre, a sphere's pole) gives the second ring of the points
/// around it every k-th of its faces, at most this many and spread around it, and its own
/// fit takes its first ring alone: those faces are already more than a fit needs, and
/// walking all of them for each of their corners cost the square of the hub's faces (a disk
/// of 10⁴ slivers baked in 13 s, of 4 · 10⁴ in over 5 minutes; now 0.5 and 2.2 s).
/// Bisection meshes meet at most about 8 faces at a point, and an input's own vertices
/// rarely more than a dozen; a fan's hub and a UV sphere's pole meet as many as their
/// segments, and a sphere of more than 64 has its poles' rings sampled.
const HUB: usize = 64;

/// A quadratic has six coefficients; it is fitted only to at least this many elements, so
/// that it is a fit (two to spare) and not an interpolation of exactly as many values.
const QUADRATIC_MIN: usize = 8;

/// The quadratic is dropped when a pivot of its normal equations falls below this. The
/// coordinates are scaled by the centroids' RMS distance from the point, so the moments are
/// of order 1 whatever the scene's unit and the element size; a pivot of 1e-6 means the
/// centroids fix one of the six coefficients a million times worse than the constant
/// (they lie near a line or a conic through which no curvature across can be read).
const PIVOT_MIN: f64 = 1e-6;

/// The quadratic is dropped when its area-weighted RMS residual exceeds this fraction of
/// the range of the values it was fitted to, in any channel: the light is not smooth over
/// the two rings (a shadow's edge, a penumbra's kink), where a quadratic overshoots.
/// Chosen on the Cornell box against the path-traced probes at `medium` (as baked, h / h/2 /
/// one refinement pass at contrast 0.42): 0.1 and 0.3 give within 0.03 points of 0.2, which
/// is the middle; the limiters below bound what is left.
const SMOOTH_RESIDUAL: f64 = 0.2;

/// The light at each point of one baked primitive, fitted rather than averaged where the
/// elements around it say more than their mean. At an interior point the mean of the
/// elements around it is right to first order only where they surround it evenly, and it
/// flattens curvature; at the boundary (a surface's edge, a crease, a contact line) they all
/// lie on one side, so the mean is the light half an element inward: where light falls off
/// toward an edge (a wall under the ceiling that holds the lamp, the floor at a wall) the
/// edge was baked as bright as its elements' middles. Each point takes the value at the
/// point of the quadratic fitted by least squares, weighted by area, to the elements within
/// two rings of faces around it (their centroids and values): exact for light that varies
/// quadratically, which the mean is nowhere near an edge (Cohen and Wallace 1993, §9.3,
/// extrapolate boundary nodes for the same reason). Where the quadratic is not determined
/// or does not fit ([`QUADRATIC_MIN`], [`PIVOT_MIN`], [`SMOOTH_RESIDUAL`]), an interior point
/// keeps its mean and a boundary point takes the fitted plane. Limiters keep the fit from
/// ringing at a shadow's edge: an interior point stays within the values of the elements
/// that touch it (as the mean does), a boundary point within what the linear extrapolation
/// of the elements used can reach (`[2 min − max, 2 max − min]`), and never below 0.
/// Returns `(point, (radiosity, colour))` per point that has a fit.
fn fitted(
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
    let sample = |i: usize| {
        let (r, c) = (values.radiosity[i], values.colour[i]);
        [r[0], r[1], r[2], c[0], c[1], c[2]]
    };
    let mut out = Vec::new();
    let mut used: Vec<usize> = Vec::new();
    for point in 0..points {
        // The elements of the faces around the point and around those faces' corners (but
        // a hub's: [`HUB`]).
        used.clear();
        let ring = &faces_at[point];
        let hub = ring.len() > HUB;
        for &f in ring {
            used.push(faces[f as usize].0);
            if hub {
                continue;
            }
            for &c in &faces[f as usize].1 {
                let around = &faces_at[c as usize];
                let every = around.len().div_ceil(HUB);
                used.extend(around.iter().step_by(every).map(|&g| faces[g as usize].0));
            }
        }
        used.sort_unstable();
        used.dedup();
        let Some(moments) = Moments::about(&used, mesh, position(point), &sample) else {
            continue;
        };
        let fit: Option<[f64; 6]> = if boundary[point] {
            let (lo, hi) = (moments.lo, moments.hi);
            let limit =
                |k: usize, a: f64| a.clamp((2.0 * lo[k] - hi[k]).max(0.0), 2.0 * hi[k] - lo[k]);
            moments
                .quadratic(&used, mesh, &sample)
                .or_else(|| moments.plane())
                .map(|a| std::array::from_fn(|k| limit(k, a[k])))
        } else {
            // The values of the elements whose faces meet at the point.
            let (mut lo, mut hi) = ([f64::INFINITY; 6], [f64::NEG_INFINITY; 6]);
            for &f in &faces_at[point] {
                let x = sample(faces[f as usize].0);
                for k in 0..6 {
                    lo[k] = lo[k].min(x[k]);
                    hi[k] = hi[k].max(x[k]);
                }
            }
            moments
                .quadratic(&used, mesh, &sample)
                .map(|a: [f64; 6]| std::array::from_fn(|k| a[k].clamp(lo[k], hi[k])))
        };
        if let Some(a) = fit {
            out.push((point, ([a[0], a[1], a[2]], [a[3], a[4], a[5]])));
        }
    }
    out
}

/// The area-weighted moments about a point `p` of the quadratic basis
/// `(1, x, y, x², xy, y²)`, `x` and `y` the elements' centroids in their mean tangent plane
/// scaled by their RMS distance from `p`, against the elements' six values (radiosity, then
/// colour); and the values' range. The plane's moments are the leading 3 × 3 block.
struct Moments {
    /// Tangent directions, divided by the scale.
    u: DVec3,
    v: DVec3,
    p: DVec3,
    m: [[f64; 6]; 6],
    rhs: [[f64; 6]; 6],
    lo: [f64; 6],
    hi: [f64; 6],
    /// The elements' area.
    area: f64,
}

impl Moments {
    fn about(
        used: &[usize],
        mesh: &Mesh,
        p: DVec3,
        sample: &impl Fn(usize) -> [f64; 6],
    ) -> Option<Moments> {
        if used.len() < 3 {
            return None;
        }
        let elements = || used.iter().map(|&i| &mesh.elements[i]);
        // The tangent plane: the area-weighted mean normal of the elements used.
        let normal = elements()
            .map(|e| e.normal * e.area)
            .sum::<DVec3>()
            .try_normalize()?;
        let area: f64 = elements().map(|e| e.area).sum();
        let spread: f64 = elements()
            .map(|e| e.area * (e.centroid - p).length_squared())
            .sum();
        let scale = (spread / area).sqrt();
        if scale.is_nan() || scale <= 0.0 {
            return None;
        }
        let (u, v) = normal.any_orthonormal_pair();
        let mut moments = Moments {
            u: u / scale,
            v: v / scale,
            p,
            m: [[0.0; 6]; 6],
            rhs: [[0.0; 6]; 6],
            lo: [f64::INFINITY; 6],
            hi: [f64::NEG_INFINITY; 6],
            area,
        };
        for &i in used {
            let e = &mesh.elements[i];
            let basis = moments.basis(e.centroid);
            let x = sample(i);
            let w = e.area / area;
            for r in 0..6 {
                for c in 0..6 {
                    moments.m[r][c] += w * basis[r] * basis[c];
                }
                for k in 0..6 {
                    moments.rhs[r][k] += w * basis[r] * x[k];
                }
            }
            for k in 0..6 {
                moments.lo[k] = moments.lo[k].min(x[k]);
                moments.hi[k] = moments.hi[k].max(x[k]);
            }
        }
        Some(moments)
    }

    fn basis(&self, q: DVec3) -> [f64; 6] {
        let d = q - self.p;
        let (x, y) = (d.dot(self.u), d.dot(self.v));
        [1.0, x, y, x * x, x * y, y * y]
    }

    /// The fitted quadratic's value at `p` (its constant term), or `None` where it is not
    /// determined or does not fit ([`QUADRATIC_MIN`], [`PIVOT_MIN`], [`SMOOTH_RESIDUAL`]).
    fn quadratic(
        &self,
        used: &[usize],
        mesh: &Mesh,
        sample: &impl Fn(usize) -> [f64; 6],
    ) -> Option<[f64; 6]> {
        if used.len() < QUADRATIC_MIN {
            return None;
        }
        let coefficients = solve(self.m, self.rhs)?;
        let mut residual = [0.0f64; 6];
        for &i in used {
            let e = &mesh.elements[i];
            let basis = self.basis(e.centroid);
            let x = sample(i);
            for k in 0..6 {
                let f: f64 = (0..6).map(|r| basis[r] * coefficients[r][k]).sum();
                residual[k] += e.area / self.area * (x[k] - f).powi(2);
            }
        }
        (0..6)
            .all(|k| residual[k].sqrt() <= SMOOTH_RESIDUAL * (self.hi[k] - self.lo[k]))
            .then(|| coefficients[0])
    }

    /// The fitted plane's value at `p`, or `None` where the centroids lie on a line
    /// ([`FLAT_SPREAD`]).
    fn plane(&self) -> Option<[f64; 6]> {
        let m = &self.m;
        // The centroids' spread about their mean, in the plane: its two eigenvalues.
        let (mx, my) = (m[0][1], m[0][2]);
        let (sxx, syy, sxy) = (m[1][1] - mx * mx, m[2][2] - my * my, m[1][2] - mx * my);
        let half_trace = 0.5 * (sxx + syy);
        let root = (0.25 * (sxx - syy).powi(2) + sxy * sxy).sqrt();
        let (small, large) = (half_trace - root, half_trace + root);
        if !(large > 0.0 && small > FLAT_SPREAD * large) {
            return None;
        }
        let block = std::array::from_fn(|r| std::array::from_fn(|c| m[r][c]));
        let rhs = std::array::from_fn(|r| self.rhs[r]);
        Some(solve::<3>(block, rhs)?[0])
    }
}

/// Solves `m · x = rhs` for six right-hand sides by Gaussian elimination with partial
/// pivoting; `None` when a pivot falls below [`PIVOT_MIN`] (the moments are of order 1).
fn solve<const N: usize>(mut m: [[f64; N]; N], mut rhs: [[f64; 6]; N]) -> Option<[[f64; 6]; N]> {
    for col in 0..N {
        let pivot = (col..N).max_by(|&a, &b| m[a][col].abs().total_cmp(&m[b][col].abs()))?;
        let size = m[pivot][col].abs();
        if size.is_nan() || size < PIVOT_MIN {
            return None;
        }
        m.swap(col, pivot);
        rhs.swap(col, pivot);
        for row in col + 1..N {
            let f = m[row][col] / m[col][col];
            for c in col..N {
                m[row][c] -= f * m[col][c];
            }
            for k in 0..6 {
                rhs[row][k] -= f * rhs[col][k];
            }
        }
    }
    let mut x = [[0.0; 6]; N];
    for row in (0..N).rev() {
        for k in 0..6 {
            let tail: f64 = (row + 1..N).map(|c| m[row][c] * x[c][k]).sum();
            x[row][k] = (rhs[row][k] - tail) / m[row][row];
        }
    }
    Some(x)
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
        meshed(&[a, b], MeshParams::resolve(Some(0.0), None, 1.0).unwrap())
    }

    /// Triangles of one surface (the default material), meshed with `params`.
    fn meshed(triangles: &[[DVec3; 3]], params: MeshParams) -> (Scene, Mesh) {
        let scene = Scene {
            triangles: (0..triangles.len())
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
        meshed(&[[a, b, c], [a, c, d]], params)
    }

    /// The square of [`square`] meshed into elements of 0.125, each element's radiosity
    /// `light` at its centroid, baked.
    fn baked_square(light: impl Fn(DVec3) -> f64) -> BakedPrimitive {
        lit_square(light).2
    }

    /// [`baked_square`], with the mesh and the elements' radiosity.
    fn lit_square(light: impl Fn(DVec3) -> f64) -> (Mesh, Vec<[f64; 3]>, BakedPrimitive) {
        let (_, mesh) = square(0.125);
        let radiosity: Vec<[f64; 3]> = mesh
            .elements
            .iter()
            .map(|e| [light(e.centroid); 3])
            .collect();
        let surface = vec![0; mesh.elements.len()];
        let p = bake_vertices(1, &surface, &mesh, &values(&radiosity), &|_, _| None).remove(0);
        (mesh, radiosity, p)
    }

    /// Light that varies linearly across the square: the baked colour at every point of its
    /// edge is the light there (the fit is exact for it), where the mean of the elements
    /// beside the edge would have baked the light half an element inward.
    #[test]
    fn the_edge_bakes_the_light_at_the_edge() {
        let light = |p: DVec3| 1.0 + 2.0 * p.x + 0.5 * p.y;
        let p = &baked_square(light);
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

    /// Light that varies quadratically across the square (curving both ways, monotone over
    /// it, so no point's value lies outside its elements'): every point, inside and on the
    /// edge, bakes the light there (up to the surface's one conserving factor), where the
    /// mean of the elements around an interior point flattens the curvature by a fraction
    /// of an element's squared size.
    #[test]
    fn quadratic_light_is_baked_exactly_inside_and_at_the_edge() {
        let light = |p: DVec3| {
            1.0 + 2.0 * p.x + 0.5 * p.y + 0.8 * p.x * p.x + 0.3 * p.x * p.y - 0.2 * p.y * p.y
        };
        let p = &baked_square(light);
        let inside = p
            .positions
            .iter()
            .filter(|q| q.x.min(q.y).min(1.0 - q.x).min(1.0 - q.y) > 1e-12)
            .count();
        assert!(inside >= 16, "{inside} interior points");
        // Exact up to the one factor that keeps the surface's total (`Carried`): the
        // interpolated quadratic integrates to a little more than the centroids' values.
        let k = scale_of(p, |q| Some(light(q)));
        assert!((k - 1.0).abs() < 1e-3, "scaled by {k}");
    }

    /// The one factor by which every point of `p` bakes `expected` (where it says), to 1e-9.
    fn scale_of(p: &BakedPrimitive, expected: impl Fn(DVec3) -> Option<f64>) -> f64 {
        let ratios: Vec<(DVec3, f64)> = p
            .positions
            .iter()
            .zip(&p.radiosity)
            .filter_map(|(q, l)| Some((*q, l[0] / expected(*q)?)))
            .collect();
        let k = ratios[0].1;
        for (q, r) in &ratios {
            assert!(
                (r - k).abs() < 1e-9 * k,
                "{q}: {r} times the light, not {k}"
            );
        }
        k
    }

    /// Whatever the fit does, the baked triangles carry the elements' light: each
    /// triangle's area times the mean of its corners sums to the faces' areas times their
    /// elements' values, per surface.
    #[test]
    fn the_baked_triangles_carry_the_elements_light() {
        let lights: [&dyn Fn(DVec3) -> f64; 3] = [
            &|q| 1.0 + q.x * q.x + 3.0 * q.y * q.y * q.y,
            &|q| if q.x < 0.45 { 0.25 } else { 1.0 },
            &|q| if q.x < 0.1 { 0.0 } else { 1.0 },
        ];
        for light in lights {
            let (mesh, radiosity, p) = &lit_square(light);
            let want: f64 = mesh
                .elements
                .iter()
                .zip(radiosity)
                .map(|(e, l)| e.area * l[0])
                .sum();
            let got: f64 = p
                .faces
                .iter()
                .zip(p.indices.chunks_exact(3))
                .map(|(&f, t)| {
                    let mean = t.iter().map(|&v| p.radiosity[v as usize][0]).sum::<f64>() / 3.0;
                    mesh.faces[f as usize].area * mean
                })
                .sum();
            assert!((got - want).abs() < 1e-12 * want, "{got} against {want}");
        }
    }

    /// A step of light across the middle of the square (a shadow's edge inside a surface):
    /// no point rings past the two levels, and points away from the step bake the level of
    /// their side exactly (up to the surface's one conserving factor).
    #[test]
    fn a_shadow_inside_a_surface_does_not_ring() {
        let p = &baked_square(|q| if q.x < 0.45 { 0.25 } else { 1.0 });
        // Away from the step each side bakes its level (times the surface's one factor).
        let level =
            |q: DVec3| ((q.x - 0.45).abs() > 0.3).then_some(if q.x < 0.45 { 0.25 } else { 1.0 });
        let k = scale_of(p, level);
        assert!((k - 1.0).abs() < 0.02, "scaled by {k}");
        for (q, l) in p.positions.iter().zip(&p.radiosity) {
            let inside = q.x.min(q.y).min(1.0 - q.x).min(1.0 - q.y) > 1e-12;
            if inside {
                assert!((0.25 * k..=k).contains(&l[0]), "{q}: {}", l[0]);
            }
        }
    }

    /// A dark band along one edge (a shadow there): the fit does not ring below black, nor
    /// past what extrapolating the elements it used could reach.
    #[test]
    fn a_shadow_at_the_edge_is_never_baked_below_black() {
        let p = &baked_square(|q| if q.x < 0.1 { 0.0 } else { 1.0 });
        // Where the light is uniform the edge bakes it as it is (times the one factor).
        let k = scale_of(p, |q| (q.x > 0.5).then_some(1.0));
        assert!((k - 1.0).abs() < 0.05, "scaled by {k}");
        assert!(p.radiosity.iter().all(|l| (0.0..=2.0 * k).contains(&l[0])));
    }

    /// A disk cut into a fan of 256 slivers from its centre, each its own element, lit
    /// linearly: the hub (more faces than [`HUB`]) is fitted from its first ring alone and
    /// its neighbours from a sample of its faces, and every point still bakes the light
    /// there.
    #[test]
    fn the_hub_of_a_fan_bakes_the_light_there() {
        let n = 256;
        let rim = |k: usize| {
            let a = std::f64::consts::TAU * (k % n) as f64 / n as f64;
            DVec3::new(a.cos(), a.sin(), 0.0)
        };
        let fan: Vec<[DVec3; 3]> = (0..n).map(|k| [DVec3::ZERO, rim(k), rim(k + 1)]).collect();
        let (_, mesh) = meshed(&fan, MeshParams::resolve(Some(0.0), None, 1.0).unwrap());
        assert_eq!(mesh.elements.len(), n);
        // Positive over the disk (at least 3 − √5).
        let light = |q: DVec3| 3.0 + q.x + 2.0 * q.y;
        let radiosity: Vec<[f64; 3]> = mesh
            .elements
            .iter()
            .map(|e| [light(e.centroid); 3])
            .collect();
        let surface = vec![0; n];
        let p = &bake_vertices(1, &surface, &mesh, &values(&radiosity), &|_, _| None)[0];
        assert_eq!(p.positions.len(), n + 1);
        for (q, l) in p.positions.iter().zip(&p.radiosity) {
            let want = light(*q);
            assert!((l[0] - want).abs() < 1e-9, "{q}: {} against {want}", l[0]);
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
