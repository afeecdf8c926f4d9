//! Fewer, larger polygons for the hemicube: the coplanar faces of one element merged into
//! convex polygons.
//!
//! A clustered element of a densely tessellated flat surface (a floor cut into 20 cm cells)
//! holds a hundred faces that are seen as one region and credit one receiver. Drawing them
//! one by one costs a hundred polygons per hemicube; their union, cut into a few convex
//! polygons, covers exactly the same points, so the same pixel centres (a centre on an
//! interior edge was one face's or the other's, and is now the union's: the same receiver).
//! Greedy merging along shared edges, longest first (a grid's diagonals first, which makes
//! squares, then the squares' sides, which makes strips and rectangles), keeping each union
//! convex; collinear corners are dropped only at the end, so neighbours keep sharing edges.

use std::collections::{BinaryHeap, HashMap};

use glam::{DVec2, DVec3};

// Faces share a plane by `COPLANAR` (relative to the element's extent); a corner turning by
// less than `STRAIGHT` is straight: dropped at the end, and allowed within a convex union.
use crate::mesh::{Mesh, COPLANAR, STRAIGHT};

/// Element `i`'s polygons with their unit normals: its faces, grouped by plane, each group
/// merged into convex unions (a flat cluster becomes a few polygons, a cylinder's cluster one
/// strip per facet column, a sphere's quads their two triangles' union); wound like the faces.
pub fn element_polygons(mesh: &Mesh, i: usize) -> Vec<(Vec<DVec3>, DVec3)> {
    let faces = mesh.faces_of(i);
    if faces.len() == 1 {
        return vec![(
            mesh.face_corners(mesh.elements[i].first_face as usize)
                .to_vec(),
            faces[0].normal,
        )];
    }
    let bounds: crate::geometry::Aabb = faces
        .iter()
        .flat_map(|f| f.vertices)
        .map(|w| mesh.positions[w as usize])
        .collect();
    let tolerance = COPLANAR * (bounds.max - bounds.min).length();
    // Planes: (normal, a point, faces), in order of first appearance.
    let mut planes: Vec<(DVec3, DVec3, Vec<[u32; 3]>)> = Vec::new();
    for f in faces {
        let on = |n: DVec3, p: DVec3| {
            f.normal.dot(n) >= 1.0 - COPLANAR
                && f.vertices
                    .iter()
                    .all(|&w| n.dot(mesh.positions[w as usize] - p).abs() <= tolerance)
        };
        match planes.iter_mut().find(|(n, p, _)| on(*n, *p)) {
            Some(plane) => plane.2.push(f.vertices),
            None => planes.push((f.normal, f.centroid, vec![f.vertices])),
        }
    }
    let mut out = Vec::new();
    for (n, _, group) in planes {
        for p in merge(mesh, n, group) {
            out.push((p, n));
        }
    }
    out
}

/// Greedy convex merging of coplanar faces with normal `n` (see the module documentation).
fn merge(mesh: &Mesh, n: DVec3, faces: Vec<[u32; 3]>) -> Vec<Vec<DVec3>> {
    let at = |w: u32| mesh.positions[w as usize];
    if faces.len() == 1 {
        return vec![faces[0].map(at).to_vec()];
    }
    let u = n.any_orthonormal_vector();
    let v = n.cross(u);
    let flat = |w: u32| {
        let p = at(w);
        DVec2::new(u.dot(p), v.dot(p))
    };
    let mut polys: Vec<Option<Vec<u32>>> = faces.iter().map(|f| Some(f.to_vec())).collect();
    // Directed edge → the polygon that has it.
    let mut owner: HashMap<(u32, u32), usize> = HashMap::new();
    let mut heap = BinaryHeap::new();
    let length = |a: u32, b: u32| at(a).distance(at(b));
    for (k, f) in faces.iter().enumerate() {
        for e in 0..3 {
            let (a, b) = (f[e], f[(e + 1) % 3]);
            owner.insert((a, b), k);
            heap.push((length(a, b).to_bits(), a, b));
        }
    }
    while let Some((_, a, b)) = heap.pop() {
        let (Some(&p), Some(&q)) = (owner.get(&(a, b)), owner.get(&(b, a))) else {
            continue;
        };
        if p == q {
            continue;
        }
        let (Some(pp), Some(qq)) = (&polys[p], &polys[q]) else {
            continue;
        };
        let Some(union) = join(pp, qq, a, b) else {
            continue;
        };
        if !convex(&union, &flat) {
            continue;
        }
        polys[q] = None;
        for e in 0..union.len() {
            let (x, y) = (union[e], union[(e + 1) % union.len()]);
            owner.insert((x, y), p);
            heap.push((length(x, y).to_bits(), x, y));
        }
        owner.remove(&(a, b));
        owner.remove(&(b, a));
        polys[p] = Some(union);
    }
    polys
        .into_iter()
        .flatten()
        .map(|p| {
            let kept: Vec<u32> = (0..p.len())
                .filter(|&k| {
                    let (a, b, c) = (p[(k + p.len() - 1) % p.len()], p[k], p[(k + 1) % p.len()]);
                    turn(flat(a), flat(b), flat(c)).abs() > STRAIGHT
                })
                .map(|k| p[k])
                .collect();
            kept.iter().map(|&w| at(w)).collect()
        })
        .collect()
}

/// The union of `p` (which has the edge `a → b`) and `q` (which has `b → a`), as one loop:
/// `p` from `b` round to `a`, then `q` from `a` round to `b` (each shared corner once).
/// `None` when they share more than that edge's corners (the loop would touch itself).
fn join(p: &[u32], q: &[u32], a: u32, b: u32) -> Option<Vec<u32>> {
    let pb = p.iter().position(|&x| x == b)?;
    let qa = q.iter().position(|&x| x == a)?;
    let mut out = Vec::with_capacity(p.len() + q.len() - 2);
    for k in 0..p.len() - 1 {
        out.push(p[(pb + k) % p.len()]);
    }
    for k in 0..q.len() - 1 {
        out.push(q[(qa + k) % q.len()]);
    }
    let mut seen = out.clone();
    seen.sort_unstable();
    seen.dedup();
    (seen.len() == out.len()).then_some(out)
}

/// Twice the signed area of the corner `a, b, c`, over its edges' lengths (its sine).
fn turn(a: DVec2, b: DVec2, c: DVec2) -> f64 {
    let (e, f) = (b - a, c - b);
    let len = e.length() * f.length();
    if len == 0.0 {
        0.0
    } else {
        e.perp_dot(f) / len
    }
}

/// Whether a loop turns one way only (straight corners allowed).
fn convex(p: &[u32], flat: &impl Fn(u32) -> DVec2) -> bool {
    let k = p.len();
    let turns: Vec<f64> = (0..k)
        .map(|i| turn(flat(p[(i + k - 1) % k]), flat(p[i]), flat(p[(i + 1) % k])))
        .collect();
    let sign = turns
        .iter()
        .copied()
        .find(|t| t.abs() > STRAIGHT)
        .unwrap_or(0.0)
        .signum();
    turns
        .iter()
        .all(|t| t.abs() <= STRAIGHT || t.signum() == sign)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::geometry::point_to_polygon;
    use crate::mesh::{subdivide, MeshParams};

    /// The perpendicular squares cut into 24 × 24 cells each, clustered at 0.25.
    fn mesh() -> Mesh {
        let spec = crate::scenes::perpendicular_squares().gridded(|_, _| (24, 24));
        let scene = crate::scene::import(&spec.to_glb(), &Default::default()).unwrap();
        subdivide(
            &scene,
            &MeshParams::resolve(Some(0.25), Some(0.5), 1.0).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn merged_polygons_are_convex_fewer_and_cover_the_element_exactly() {
        let mesh = mesh();
        let (mut faces, mut polygons) = (0, 0);
        let mut s = Vec::new();
        let eye = DVec3::new(0.7, 0.6, 0.8);
        for (i, e) in mesh.elements.iter().enumerate() {
            let pieces = element_polygons(&mesh, i);
            faces += e.face_count as usize;
            polygons += pieces.len();
            let area: f64 = pieces
                .iter()
                .map(|(p, n)| {
                    (1..p.len() - 1)
                        .map(|k| (p[k] - p[0]).cross(p[k + 1] - p[0]).dot(*n) / 2.0)
                        .sum::<f64>()
                })
                .sum();
            assert!(
                (area - e.area).abs() < 1e-12 * e.area,
                "{area} vs {}",
                e.area
            );
            for (p, n) in &pieces {
                let k = p.len();
                for j in 0..k {
                    let (a, b, c) = (p[j], p[(j + 1) % k], p[(j + 2) % k]);
                    assert!(
                        (b - a).cross(c - b).dot(*n) > 0.0,
                        "convex, no straight corner"
                    );
                }
            }
            // The same region: the same closed-form factor from a point that sees it.
            let n = (e.centroid - eye).normalize();
            let of_faces: f64 = e
                .faces()
                .map(|f| point_to_polygon(eye, n, &mesh.face_corners(f), &mut s))
                .sum();
            let of_pieces: f64 = pieces
                .iter()
                .map(|(p, _)| point_to_polygon(eye, n, p, &mut s))
                .sum();
            assert!(
                (of_faces - of_pieces).abs() < 1e-12,
                "{of_faces} vs {of_pieces}"
            );
        }
        // Measured: 2,304 faces in 585 convex polygons.
        assert!(polygons * 3 < faces, "{faces} faces, {polygons} polygons");
    }
}
