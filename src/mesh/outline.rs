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
            let corners: Vec<DVec3> = walk.iter().map(|&v| positions[v as usize]).collect();
            push_loop(straightened(&corners).into_iter(), loops, points);
        }
    }
    Span {
        first,
        count: loops.len() as u32 - first,
    }
}

/// A loop corner whose edges run on in the same direction to within this sine is not a
/// corner: the loop goes straight through it. The contour integral of a straight edge is the
/// sum of its pieces' (one plane through the eye holds them all, and their angles add), so
/// dropping the corner changes a closed form by rounding only; at a sine of 1e-12 the bend
/// it removes moves the integral by ~1e-12 of the edge's part, far below every tolerance,
/// and far above the rounding of the cross product of two edges (~1e-16 of their lengths).
/// A cluster of small faces has long straight runs of boundary (a floor tiled in squares,
/// a column's facet strips): a quarter of the dense level's outline corners.
const STRAIGHT_SINE: f64 = 1e-12;

/// `corners` without the ones the loop passes straight through (see [`STRAIGHT_SINE`]);
/// unchanged when every corner bends, when there are fewer than 4, or when none bends.
fn straightened(corners: &[DVec3]) -> Vec<DVec3> {
    let k = corners.len();
    if k < 4 {
        return corners.to_vec();
    }
    let straight = |a: DVec3, b: DVec3, c: DVec3| {
        let (u, v) = (b - a, c - b);
        u.dot(v) > 0.0 && u.cross(v).length() <= STRAIGHT_SINE * u.length() * v.length()
    };
    // Start at a true corner, so that each corner is judged against the corners kept
    // before it and the next one (a run of straight corners goes on from the last bend).
    let Some(start) =
        (0..k).find(|&i| !straight(corners[(i + k - 1) % k], corners[i], corners[(i + 1) % k]))
    else {
        return corners.to_vec();
    };
    let mut kept = vec![corners[start]];
    for step in 1..k {
        let (at, next) = (corners[(start + step) % k], corners[(start + step + 1) % k]);
        let last = *kept.last().expect("the start is kept");
        if !straight(last, at, next) {
            kept.push(at);
        }
    }
    if kept.len() < 3 {
        return corners.to_vec();
    }
    kept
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
        assert_eq!(
            l.len(),
            4,
            "a 3 × 3 grid's 12 boundary edges make 4 straight sides"
        );
        assert!((signed_area(l) - 9.0).abs() < 1e-12);
    }

    #[test]
    fn straight_runs_lose_their_corners_and_bends_keep_theirs() {
        // An L of three squares: 8 boundary edges, 6 corners where it bends.
        let (positions, faces) = grid(2, &[(1, 1)]);
        let (mut loops, mut points) = (Vec::new(), Vec::new());
        boundary(&faces, &positions, &mut loops, &mut points);
        let l = &points[loops[0].range()];
        assert_eq!(l.len(), 6, "{l:?}");
        assert!((signed_area(l) - 3.0).abs() < 1e-12);
        // A bend far below a degree is kept; a straight loop of collinear points is left as
        // it is (it has no corner to start from).
        let bent = [
            DVec3::ZERO,
            DVec3::new(1.0, 1e-6, 0.0),
            DVec3::new(2.0, 0.0, 0.0),
            DVec3::new(1.0, 1.0, 0.0),
        ];
        assert_eq!(straightened(&bent).len(), 4);
        let line = [DVec3::ZERO, DVec3::X, DVec3::X * 2.0, DVec3::X * 3.0];
        assert_eq!(straightened(&line).len(), 4);
        // And the factor to the region is the same through either outline.
        let x = DVec3::new(0.7, 0.4, 1.3);
        let full: Vec<DVec3> = [
            (0, 0),
            (1, 0),
            (2, 0),
            (2, 1),
            (1, 1),
            (1, 2),
            (0, 2),
            (0, 1),
        ]
        .map(|(a, b)| DVec3::new(a as f64, b as f64, 0.0))
        .to_vec();
        let f = |poly: &[DVec3]| {
            crate::geometry::point_to_outline(x, -DVec3::Z, [poly].into_iter(), &mut Vec::new())
        };
        let (a, b) = (f(&full), f(&straightened(&full)));
        assert!(
            straightened(&full).len() == 6 && (a - b).abs() <= 1e-15 * a.abs(),
            "{a} {b}"
        );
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
