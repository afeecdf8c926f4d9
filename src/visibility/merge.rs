//! Fewer, larger polygons for the hemicube: the coplanar faces of one element (or of one
//! node, where the receivers are nodes) merged into convex polygons.
//!
//! A clustered element of a densely tessellated flat surface (a floor cut into 20 cm cells)
//! holds a hundred faces that are seen as one region and credit one receiver. Drawing them
//! one by one costs a hundred polygons per hemicube; their union, cut into a few convex
//! polygons, covers exactly the same points, so the same pixel centres (a centre on an
//! interior edge was one face's or the other's, and is now the union's: the same receiver).
//! Greedy merging along shared edges, longest first (a grid's diagonals first, which makes
//! squares, then the squares' sides, which makes strips and rectangles, then the strips'
//! shared chains of sides), keeping each union convex; collinear corners off a shared chain
//! are dropped only at the end, so neighbours keep sharing edges.

use std::collections::{BinaryHeap, HashMap};

use glam::{DVec2, DVec3};

// Faces share a plane by `COPLANAR` (relative to each face's size); a corner turning by
// less than `STRAIGHT` is straight: dropped at the end, and allowed within a convex union.
use crate::mesh::{Face, Mesh, COPLANAR, STRAIGHT};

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
    merged_polygons(mesh, faces.iter())
}

/// Any set of faces (seen as one receiver) grouped by plane, each group merged into convex
/// unions; wound like the faces. Faces are sorted into planes through a hash of their
/// rounded plane, so a node's tens of thousands of curved faces cost no quadratic search; a
/// plane that rounding puts into two buckets is merged as two groups (fewer unions, the same
/// region).
pub fn merged_polygons<'a>(
    mesh: &Mesh,
    faces: impl Iterator<Item = &'a Face> + Clone,
) -> Vec<(Vec<DVec3>, DVec3)> {
    let bounds: crate::geometry::Aabb = faces
        .clone()
        .flat_map(|f| f.vertices)
        .map(|w| mesh.positions[w as usize])
        .collect();
    let extent = (bounds.max - bounds.min).length();
    let centre = (bounds.min + bounds.max) / 2.0;
    // Planes: (normal, a point, faces), in order of first appearance.
    let mut planes: Vec<(DVec3, DVec3, Vec<[u32; 3]>)> = Vec::new();
    let mut buckets: HashMap<[i64; 4], Vec<usize>> = HashMap::new();
    for f in faces {
        // Within COPLANAR of the face's own size (not the set's: a hemicube on the face must
        // find the union it is merged into edge-on, as it finds the face itself).
        let [a, b, c] = f.vertices.map(|w| mesh.positions[w as usize]);
        let tolerance = COPLANAR * a.distance(b).max(b.distance(c)).max(c.distance(a));
        let on = |n: DVec3, p: DVec3| {
            f.normal.dot(n) >= 1.0 - COPLANAR
                && f.vertices
                    .iter()
                    .all(|&w| n.dot(mesh.positions[w as usize] - p).abs() <= tolerance)
        };
        // The plane rounded to a grid of `BUCKET` (normal) and `BUCKET × extent` (offset
        // from the faces' centre).
        let offset = f.normal.dot(f.centroid - centre) / extent.max(f64::MIN_POSITIVE);
        let key = [f.normal.x, f.normal.y, f.normal.z, offset].map(|x| (x / BUCKET).round() as i64);
        let bucket = buckets.entry(key).or_default();
        match bucket.iter().find(|&&k| on(planes[k].0, planes[k].1)) {
            Some(&k) => planes[k].2.push(f.vertices),
            None => {
                bucket.push(planes.len());
                planes.push((f.normal, f.centroid, vec![f.vertices]));
            }
        }
    }
    let mut out = Vec::new();
    for (n, _, group) in planes {
        for p in merge(mesh, n, group) {
            // Each polygon's own normal (a face left alone keeps its own, not its plane's,
            // which differs within COPLANAR: enough for a hemicube on the face to see it).
            let normal = newell(&p).normalize_or_zero();
            out.push((p, if normal.dot(n) > 0.0 { normal } else { n }));
        }
    }
    out
}

/// Newell's normal of a polygon (twice its vector area): exact for a planar one, the best
/// fit otherwise.
fn newell(p: &[DVec3]) -> DVec3 {
    let o = p[0];
    (1..p.len().saturating_sub(1))
        .map(|k| (p[k] - o).cross(p[k + 1] - o))
        .sum()
}

/// The rounding grid of [`merged_polygons`]' plane buckets (relative: normals are unit, and
/// offsets are divided by the faces' extent): far coarser than [`COPLANAR`] (1e-9), so two
/// faces in one plane share a bucket unless one of the plane's coordinates lies within about
/// 1e-9 of a bucket boundary, and far finer than the facet angles of any tessellated curve (a 65k-face sphere's are
/// ~1e-2), so a bucket holds one plane or a few.
const BUCKET: f64 = 1e-4;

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
        let Some((union, shared)) = join(pp, qq, a, b) else {
            continue;
        };
        if !convex(&union, &flat) {
            continue;
        }
        polys[q] = None;
        for (x, y) in shared {
            owner.remove(&(x, y));
            owner.remove(&(y, x));
        }
        for e in 0..union.len() {
            let (x, y) = (union[e], union[(e + 1) % union.len()]);
            owner.insert((x, y), p);
            heap.push((length(x, y).to_bits(), x, y));
        }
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

/// A directed edge between two corners.
type Edge = (u32, u32);

/// The union of `p` (which has the edge `a → b`) and `q` (which has `b → a`), as one loop,
/// and the edges they shared. The shared boundary is the longest chain of edges through
/// `a → b` that both hold (two strips of a grid share a row of cells' sides): `p` from the
/// chain's end round to its start, then `q` strictly between them. Between two convex
/// polygons such a chain is straight, so its inner corners may go. `None` when they share
/// more than that chain's corners (the loop would touch itself).
fn join(p: &[u32], q: &[u32], a: u32, b: u32) -> Option<(Vec<u32>, Vec<Edge>)> {
    let (np, nq) = (p.len(), q.len());
    let pa = p.iter().position(|&x| x == a)?;
    let qb = q.iter().position(|&x| x == b)?;
    // Edges of the chain before a → b and after it; each polygon keeps two corners off it.
    let most = np.min(nq) - 2;
    let mut back = 0;
    while 1 + back < most && p[(pa + np - 1 - back) % np] == q[(qb + 2 + back) % nq] {
        back += 1;
    }
    let mut ahead = 0;
    while 1 + back + ahead < most && p[(pa + 2 + ahead) % np] == q[(qb + nq - 1 - ahead) % nq] {
        ahead += 1;
    }
    let chain = 1 + back + ahead;
    let start = (pa + np - back) % np;
    let shared = (0..chain)
        .map(|k| (p[(start + k) % np], p[(start + k + 1) % np]))
        .collect();
    // In q the chain runs from p's chain end back to its start, which sits at `qs`.
    let qs = (qb + 1 + back) % nq;
    let mut out = Vec::with_capacity(np + nq - 2 * chain);
    for k in 0..=np - chain {
        out.push(p[(start + chain + k) % np]);
    }
    for k in 0..nq - chain - 1 {
        out.push(q[(qs + 1 + k) % nq]);
    }
    let mut seen = out.clone();
    seen.sort_unstable();
    seen.dedup();
    (seen.len() == out.len()).then_some((out, shared))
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

    #[test]
    fn strips_sharing_a_chain_of_edges_join_along_all_of_it() {
        // Two 3 × 1 strips of a grid, one above the other (corners 0..3 and 4..7 along y = 0
        // and 1, 8..11 along y = 2), both counter-clockwise: they share 7 → 6 → 5 → 4.
        let p = [0, 1, 2, 3, 7, 6, 5, 4];
        let q = [4, 5, 6, 7, 11, 10, 9, 8];
        let (union, shared) = join(&p, &q, 6, 5).unwrap();
        assert_eq!(union, [4, 0, 1, 2, 3, 7, 11, 10, 9, 8]);
        assert_eq!(shared, [(7, 6), (6, 5), (5, 4)]);
        // A single shared edge, as before: two squares.
        let (union, shared) = join(&[0, 1, 5, 4], &[1, 2, 6, 5], 1, 5).unwrap();
        assert_eq!(union, [5, 4, 0, 1, 2, 6]);
        assert_eq!(shared, [(1, 5)]);
        // Sharing more than one chain's corners would make a loop that touches itself.
        assert!(join(&[0, 1, 2, 3], &[1, 0, 4, 2, 5], 0, 1).is_none());
    }
}
