//! The outline of a set of faces: the closed loops of its boundary edges.
//!
//! A closed-form factor to a region depends only on its boundary (Stokes' theorem, the
//! contour integral of `geometry::point_to_outline`), so a cluster of many faces is seen
//! through its outline at the cost of its boundary edges, not of its faces.

use std::collections::HashMap;

use glam::DVec3;

use super::model::Span;

/// Appends the boundary loops of `faces` (welded vertex indices, consistently wound) to
/// `loops` / `points` and returns their range in `loops`.
///
/// A directed edge `a → b` is interior when some other face has `b → a`; the edges left over
/// have as many edges in as out at every vertex (each face is a cycle, and cancelling an edge
/// pair removes one in and one out at both ends), so they always chain into closed loops. A
/// region with holes gets one loop per hole, wound the other way, so the signed contour
/// integrals subtract; a pinch vertex may split or join loops, which changes no integral.
pub(super) fn boundary(
    faces: &[[u32; 3]],
    positions: &[DVec3],
    loops: &mut Vec<Span>,
    points: &mut Vec<DVec3>,
) -> Span {
    let first = loops.len() as u32;
    if let [f] = faces {
        push_loop(f.iter().map(|&v| positions[v as usize]), loops, points);
        return Span { first, count: 1 };
    }
    // Multiplicity of each directed edge not cancelled so far, and the edges in the order
    // they appeared (for a deterministic walk).
    let mut open: HashMap<(u32, u32), u32> = HashMap::with_capacity(faces.len() * 3);
    let mut order = Vec::with_capacity(faces.len() * 3);
    for f in faces {
        for k in 0..3 {
            let (a, b) = (f[k], f[(k + 1) % 3]);
            match open.get_mut(&(b, a)) {
                Some(n) if *n > 0 => *n -= 1,
                _ => {
                    *open.entry((a, b)).or_insert(0) += 1;
                    order.push((a, b));
                }
            }
        }
    }
    let mut outgoing: HashMap<u32, Vec<u32>> = HashMap::new();
    let mut starts = Vec::new();
    for &(a, b) in &order {
        let n = open
            .get_mut(&(a, b))
            .expect("every ordered edge was counted");
        if *n > 0 {
            *n -= 1;
            outgoing.entry(a).or_default().push(b);
            starts.push(a);
        }
    }
    for v in &mut outgoing.values_mut() {
        // Popped from the end: reverse so the first edge in is the first edge walked.
        v.reverse();
    }
    for start in starts {
        let mut walk = Vec::new();
        let mut at = start;
        while let Some(next) = outgoing.get_mut(&at).and_then(Vec::pop) {
            walk.push(at);
            at = next;
            if at == start {
                break;
            }
        }
        if walk.len() >= 3 {
            push_loop(walk.iter().map(|&v| positions[v as usize]), loops, points);
        }
    }
    Span {
        first,
        count: loops.len() as u32 - first,
    }
}

fn push_loop(corners: impl Iterator<Item = DVec3>, loops: &mut Vec<Span>, points: &mut Vec<DVec3>) {
    let first = points.len() as u32;
    points.extend(corners);
    loops.push(Span {
        first,
        count: points.len() as u32 - first,
    });
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A grid of `n × n` unit squares (two triangles each), counter-clockwise from +z.
    fn grid(n: u32, skip: &[(u32, u32)]) -> (Vec<DVec3>, Vec<[u32; 3]>) {
        let id = |i: u32, j: u32| i * (n + 1) + j;
        let positions = (0..=n)
            .flat_map(|i| (0..=n).map(move |j| DVec3::new(j as f64, i as f64, 0.0)))
            .collect();
        let mut faces = Vec::new();
        for i in 0..n {
            for j in 0..n {
                if skip.contains(&(i, j)) {
                    continue;
                }
                let (a, b, c, d) = (id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
                faces.push([a, b, c]);
                faces.push([a, c, d]);
            }
        }
        (positions, faces)
    }

    /// Twice the signed area of a loop in the xy plane (shoelace).
    fn signed_area(points: &[DVec3]) -> f64 {
        (0..points.len())
            .map(|k| {
                let (a, b) = (points[k], points[(k + 1) % points.len()]);
                a.x * b.y - b.x * a.y
            })
            .sum::<f64>()
            / 2.0
    }

    #[test]
    fn a_grid_has_one_loop_around_it_wound_like_its_faces() {
        let (positions, faces) = grid(3, &[]);
        let (mut loops, mut points) = (Vec::new(), Vec::new());
        let span = boundary(&faces, &positions, &mut loops, &mut points);
        assert_eq!(span.count, 1);
        let l = &points[loops[0].range()];
        assert_eq!(l.len(), 12, "the boundary of a 3 × 3 grid has 12 edges");
        assert!((signed_area(l) - 9.0).abs() < 1e-12);
    }

    #[test]
    fn a_hole_is_a_second_loop_wound_the_other_way() {
        let (positions, faces) = grid(3, &[(1, 1)]);
        let (mut loops, mut points) = (Vec::new(), Vec::new());
        let span = boundary(&faces, &positions, &mut loops, &mut points);
        assert_eq!(span.count, 2);
        let total: f64 = loops[span.range()]
            .iter()
            .map(|l| signed_area(&points[l.range()]))
            .sum();
        assert!((total - 8.0).abs() < 1e-12, "{total}");
    }

    #[test]
    fn one_face_is_its_own_loop() {
        let (positions, faces) = grid(1, &[]);
        let (mut loops, mut points) = (Vec::new(), Vec::new());
        boundary(&faces[..1], &positions, &mut loops, &mut points);
        assert_eq!(points, faces[0].map(|v| positions[v as usize]).to_vec());
    }
}
