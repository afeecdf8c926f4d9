//! Polygon elements: where every triangle is its own element (`element_size = 0`), two
//! coplanar triangles of one surface that share an edge and together form a strictly convex
//! quad become one element and one patch. Quads arrive as triangle pairs (every exporter
//! triangulates), and a quad solved as two elements costs twice the rows and twice the
//! polygons per hemicube for the same surface.

use std::collections::HashMap;

use glam::DVec3;

use crate::geometry::{triangle_normal, Aabb};
use crate::scene::Scene;

/// Two faces are coplanar when their unit normals agree to a cosine of 1 − 1e-9 and every
/// corner lies within 1e-9 of their extent of the other's plane: exact coplanarity up to the
/// rounding of a tessellated plane (f32 positions carry ~6e-8 relative), scale-free, and far
/// below any pixel. The visibility scene's merging of an element's faces uses the same test.
pub const COPLANAR: f64 = 1e-9;

/// A corner whose turn is below this relative to its edges' lengths (a sine of 1e-12) is
/// straight: a quad with a straight corner is a triangle with a vertex on one edge, and is not
/// paired (its neighbour across that edge would see a T-junction).
pub const STRAIGHT: f64 = 1e-12;

/// No partner.
pub const NONE: u32 = u32::MAX;

/// Each triangle's partner (or [`NONE`]), greedily in triangle order, the longest shared edge
/// first (a grid quad's diagonal is its triangles' longest edge). `vertices` are the welded
/// vertex indices of each triangle.
pub fn quad_partners(scene: &Scene, vertices: &[[u32; 3]]) -> Vec<u32> {
    let mut by_edge: HashMap<(u32, u32), Vec<u32>> = HashMap::new();
    for (t, v) in vertices.iter().enumerate() {
        for k in 0..3 {
            let (a, b) = (v[k], v[(k + 1) % 3]);
            by_edge
                .entry((a.min(b), a.max(b)))
                .or_default()
                .push(t as u32);
        }
    }
    let mut partner = vec![NONE; vertices.len()];
    for t in 0..vertices.len() {
        if partner[t] != NONE {
            continue;
        }
        let tri = &scene.triangles[t];
        let p = tri.vertices;
        let mut edges: Vec<usize> = (0..3).collect();
        edges.sort_by(|&i, &j| {
            let len = |k: usize| p[k].distance_squared(p[(k + 1) % 3]);
            len(j).total_cmp(&len(i))
        });
        'edges: for k in edges {
            let v = vertices[t];
            let (a, b) = (v[k], v[(k + 1) % 3]);
            for &u in &by_edge[&(a.min(b), a.max(b))] {
                let u = u as usize;
                if u == t || partner[u] != NONE || scene.triangles[u].surface != tri.surface {
                    continue;
                }
                // The other's corner off the shared edge, if it shares it reversed (the
                // same winding).
                let w = vertices[u];
                let Some(j) = (0..3).find(|&j| w[j] == b && w[(j + 1) % 3] == a) else {
                    continue;
                };
                let s = scene.triangles[u].vertices[(j + 2) % 3];
                let quad = [p[k], s, p[(k + 1) % 3], p[(k + 2) % 3]];
                if convex_planar(&quad, &scene.triangles[u].vertices, &p) {
                    partner[t] = u as u32;
                    partner[u] = t as u32;
                    break 'edges;
                }
            }
        }
    }
    partner
}

/// Whether the two triangles are coplanar (see [`COPLANAR`]) and `quad`, their union in
/// order around it, turns the same way, and strictly, at every corner.
fn convex_planar(quad: &[DVec3; 4], a: &[DVec3; 3], b: &[DVec3; 3]) -> bool {
    let (Some(na), Some(nb)) = (triangle_normal(a), triangle_normal(b)) else {
        return false;
    };
    let extent = quad.iter().copied().collect::<Aabb>();
    let tolerance = COPLANAR * (extent.max - extent.min).length();
    if na.dot(nb) < 1.0 - COPLANAR || quad.iter().any(|&q| nb.dot(q - b[0]).abs() > tolerance) {
        return false;
    }
    (0..4).all(|i| {
        let (p, q, r) = (quad[i], quad[(i + 1) % 4], quad[(i + 2) % 4]);
        let (e1, e2) = (q - p, r - q);
        e1.cross(e2).dot(nb) > STRAIGHT * e1.length() * e2.length()
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn only_coplanar_strictly_convex_quads_pair() {
        let p = |x: f64, y: f64, z: f64| DVec3::new(x, y, z);
        let a = [p(0.0, 0.0, 0.0), p(1.0, 0.0, 0.0), p(1.0, 1.0, 0.0)];
        // The square's other half: convex, coplanar.
        let square = [p(0.0, 0.0, 0.0), p(1.0, 1.0, 0.0), p(0.0, 1.0, 0.0)];
        let quad = |b: &[DVec3; 3]| [a[2], b[2], a[0], a[1]];
        assert!(convex_planar(&quad(&square), &square, &a));
        // A dart (reflex corner at the shared edge's end).
        let dart = [p(0.0, 0.0, 0.0), p(1.0, 1.0, 0.0), p(0.9, 0.2, 0.0)];
        assert!(!convex_planar(&quad(&dart), &dart, &a));
        // Folded by 1e-3 out of the plane.
        let folded = [p(0.0, 0.0, 0.0), p(1.0, 1.0, 0.0), p(0.0, 1.0, 1e-3)];
        assert!(!convex_planar(&quad(&folded), &folded, &a));
        // A straight corner: the union is a triangle with a vertex on an edge.
        let straight = [p(0.0, 0.0, 0.0), p(1.0, 1.0, 0.0), p(1.0, 2.0, 0.0)];
        assert!(!convex_planar(&quad(&straight), &straight, &a));
    }
}
