//! Contact (D0) lines: where one surface touches or passes through another (a crate standing
//! on the floor, a column through a slab, a partition wall on a floor), light jumps: the
//! floor under the crate is black, beside it lit. A patch or an element that straddles such
//! a line averages the two, and shoots the average from points beside a receiver that sees
//! only one of them (Baum, Mann, Smith, Winget 1991; Lischinski, Tampieri, Greenberg 1992).
//!
//! **Finding them.** For every triangle `B`, every other triangle `A` whose box meets `B`'s
//! (a uniform grid finds them) is intersected with it: `A`'s section by `B`'s plane (an edge
//! of `A` lying in it, or the segment where `A` crosses it) overlapped, along the two planes'
//! line, with `B`'s section by `A`'s plane. What remains inside `B` is a contact line on `B`.
//! A line along `B`'s own edge (a wall meeting the floor at the floor's edge, two faces of
//! one mesh) cuts nothing and is not one.
//!
//! **Conforming to them.** A triangle `B` cut into patches is bisected as any triangle is, and each patch a
//! line crosses is triangulated with the lines clipped to it as constraints (a constrained
//! Delaunay triangulation, `spade`, with crossing lines split where they cross) ([`Contacts::cut`]);
//! each piece is a patch, bisected into elements. The pieces' corners are the points the
//! intersection computed, never recomputed from the 2D triangulation (only a crossing of two
//! lines is), and where a line crosses an edge (of `B`, or of a patch) the point is computed
//! from that edge alone, in a canonical order of its ends: the neighbour across the edge,
//! crossed by the same line, gets the bit-identical point, so the two meshes weld there as
//! bisection's midpoints do. Patches no line crosses stay as bisection made them.
//!
//! **Clusters apart.** A triangle small enough to be clustered (`mesh::cluster`) is not cut:
//! a dense input comes back with its own triangles. Its lines instead keep clusters from
//! growing across them ([`Contacts::apart`]): the units of a surface are joined into the
//! regions clusters grow in only where no line lies between them, so the floor under a crate
//! and the floor around it are clustered apart, a unit the line runs through on the side of
//! its centroid.
//!
//! **Both sides.** The mesh records which of its edges lie on a contact line
//! ([`super::Mesh::contact_sectors`]): the bake never averages a vertex across one (the lit
//! side's colour is not pulled toward the black under the crate), and adaptive refinement
//! never compares elements across one (the jump is meshed already; halving elements along
//! it would spend them on what is resolved). The pieces inside a solid (under the crate)
//! need no mark of their own: no shooter sees them, so they receive nothing, and a patch
//! whose sample points are all inside a solid shoots from none of them
//! (`solver::shoot::INSIDE_ABSORBED`).

use std::collections::HashMap;

use glam::DVec3;
use rayon::prelude::*;
use spade::{ConstrainedDelaunayTriangulation, HasPosition, Point2, Triangulation};

use crate::geometry::{longest_edge, triangle_area, triangle_normal};
use crate::scene::Scene;

/// A vertex lies on a plane when its distance is within this many f32 roundings of the
/// largest coordinate involved: glTF stores positions as f32, so a crate modelled standing on
/// the floor has its base and the floor equal to within that, and after a node's transform
/// (in f64) within a few of them. Relative to the coordinates, so the same in any unit; far
/// below any gap a scene models (4.8e-7 of the coordinates: 0.5 µm at 1 km).
const ON_PLANE: f64 = 4.0 * f32::EPSILON as f64;

/// The most contact lines one triangle is cut along. A coarse triangle crossed by a dense
/// mesh (a tessellated statue through a slab) has one line per crossing face; beyond this
/// many the triangle is left whole rather than cut into more pieces than meshing bounds
/// (each line adds at most a few pieces, and each crossing of two lines one vertex).
const MAX_LINES: usize = 256;

/// The most box tests the search for contacts makes, and the most pairs whose boxes meet it
/// keeps for the exact test: a scene of many large triangles piled in one place (what no
/// modelled scene is, but a request can be) would otherwise cost the product of their
/// counts in time and in memory. Past either the remaining triangles are left whole; 10⁸
/// tests take about a second, 10⁷ pairs 40 MB.
const MAX_BOX_TESTS: usize = 100_000_000;
const MAX_PAIRS: usize = 10_000_000;

/// The pieces a triangle's triangulation may lose to rounding (slivers thinner than the
/// tolerance, dropped) before it is refused and the triangle left whole: a relative area.
const AREA_SLACK: f64 = 1e-6;

/// Where a triangle `A` touches or crosses a triangle `B`, on `B`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct ContactLine {
    /// The segment's ends, on `B`.
    pub ends: [DVec3; 2],
    /// `A`'s unit normal and a point of its plane, which clips the line to a patch of `B`
    /// ([`Contacts::cut`]).
    pub normal: DVec3,
    pub origin: DVec3,
}

impl ContactLine {
    /// Whether `p` lies on the segment, within `tol`.
    pub fn holds(&self, p: DVec3, tol: f64) -> bool {
        let [a, b] = self.ends;
        let d = b - a;
        let t = ((p - a).dot(d) / d.length_squared()).clamp(0.0, 1.0);
        p.distance(a + d * t) <= tol
    }
}

/// The contact lines of a scene, per scene triangle that has any.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Contacts {
    /// On triangles cut into patches: what [`Contacts::cut`] cuts them along.
    pub lines: HashMap<u32, Vec<ContactLine>>,
    /// On triangles that are clustered: not cut along (a dense input keeps its own
    /// triangles), but no cluster grows across one ([`Contacts::apart`]).
    pub between: HashMap<u32, Vec<ContactLine>>,
}

impl Contacts {
    /// The tolerance a point of triangle `t` is on one of its lines within.
    pub fn tolerance(scene: &Scene, t: u32) -> f64 {
        ON_PLANE * magnitude(&scene.triangles[t as usize].vertices)
    }

    /// Emits the triangles that cover `corners` (a patch of scene triangle `t`) conforming
    /// to `t`'s contact lines, wound like it: `corners` itself where no line crosses it, or
    /// where the triangulation fails (then it is left whole, as without contact meshing).
    pub fn cut<E>(
        &self,
        t: u32,
        corners: [DVec3; 3],
        emit: &mut impl FnMut([DVec3; 3]) -> Result<(), E>,
    ) -> Result<(), E> {
        let Some(lines) = self.lines.get(&t) else {
            return emit(corners);
        };
        let clipped: Vec<ContactLine> = lines.iter().filter_map(|l| clip(l, &corners)).collect();
        match (!clipped.is_empty())
            .then(|| triangulate(&corners, &clipped))
            .flatten()
        {
            Some(pieces) => pieces.into_iter().try_for_each(emit),
            None => emit(corners),
        }
    }

    /// Whether the segment from `p` to `q` (two faces' centroids) crosses a contact line of
    /// one of the scene triangles `triangles`: the faces lie on the two sides of a line, which
    /// a cluster never joins (`mesh::cluster`). The sides are those of the touching surface's
    /// plane, which meets the triangle's along the line; ends included, so that a segment
    /// through a line's end, where two lines of a footprint meet, is across.
    pub fn apart(&self, triangles: impl IntoIterator<Item = u32>, p: DVec3, q: DVec3) -> bool {
        let across = |line: &ContactLine| {
            let side = |x: DVec3| (x - line.origin).dot(line.normal);
            let (sp, sq) = (side(p), side(q));
            if sp * sq > 0.0 || sp == sq {
                return false;
            }
            let x = p + (q - p) * (sp / (sp - sq));
            let [a, b] = line.ends;
            let d = b - a;
            (0.0..=1.0).contains(&((x - a).dot(d) / d.length_squared()))
        };
        triangles
            .into_iter()
            .filter_map(|k| self.between.get(&k))
            .any(|lines| lines.iter().any(across))
    }
}

/// The largest coordinate magnitude of some points: what their rounding is relative to.
fn magnitude(points: &[DVec3]) -> f64 {
    points
        .iter()
        .map(|p| p.abs().max_element())
        .fold(0.0, f64::max)
}

/// Finds the contact lines of a scene, per triangle that has any.
pub fn find(scene: &Scene) -> HashMap<u32, Vec<ContactLine>> {
    let tris = &scene.triangles;
    let candidates: Vec<u32> = (0..tris.len() as u32).collect();
    let boxes: Vec<(DVec3, DVec3)> = tris
        .iter()
        .map(|t| {
            let v = t.vertices;
            (v[0].min(v[1]).min(v[2]), v[0].max(v[1]).max(v[2]))
        })
        .collect();
    let near = overlapping(&boxes, &candidates, MAX_BOX_TESTS, MAX_PAIRS);
    let found: Vec<(u32, Vec<ContactLine>)> = near
        .into_par_iter()
        .filter_map(|(b, others)| {
            let bv = tris[b as usize].vertices;
            let mut lines: Vec<ContactLine> = Vec::new();
            for a in others {
                let av = tris[a as usize].vertices;
                if let Some(line) = line_on(&bv, &av) {
                    if !lines.iter().any(|l| same_segment(l, &line)) {
                        lines.push(line);
                    }
                }
            }
            (!lines.is_empty() && lines.len() <= MAX_LINES).then_some((b, lines))
        })
        .collect();
    found.into_iter().collect()
}

fn same_segment(a: &ContactLine, b: &ContactLine) -> bool {
    a.ends == b.ends || a.ends == [b.ends[1], b.ends[0]]
}

/// The most entries (a box in a cell) the broad phase's grid holds before it is coarsened:
/// 4M entries, 64 MB. A scene's boxes are mostly about the median's size and span a few
/// cells each; only a request of huge overlapping triangles coarsens it, which costs box
/// tests (bounded by `MAX_BOX_TESTS`), not memory.
const MAX_GRID_ENTRIES: u64 = 1 << 22;

/// Candidates whose pairs are found together (in parallel) before the budgets are checked:
/// small enough that the work past a budget stays a fraction of a second.
const CHUNK: usize = 256;

/// For each candidate, the other triangles whose boxes meet its box (grown by the on-plane
/// tolerance), stopped once past `max_tests` box tests or `max_pairs` pairs, candidates
/// taken in order.
///
/// A uniform grid: the cell is the median box's largest side (never finer than 2⁻²⁰ of the
/// scene, so a cell's coordinates fit in 21 bits; coarsened past [`MAX_GRID_ENTRIES`]), every
/// box listed in each cell it spans, a candidate tested against the boxes of its cells. A
/// pair meeting in several cells is taken in one: the cell of the low corner of the two
/// boxes' common part. A sweep along one axis would test every box of a slab across the
/// scene (a dense floor's whole width), which with every triangle a candidate costs the
/// product of the counts.
fn overlapping(
    boxes: &[(DVec3, DVec3)],
    candidates: &[u32],
    max_tests: usize,
    max_pairs: usize,
) -> Vec<(u32, Vec<u32>)> {
    let grown: Vec<(DVec3, DVec3)> = boxes
        .iter()
        .map(|&(lo, hi)| {
            let tol = ON_PLANE * lo.abs().max(hi.abs()).max_element();
            (lo - DVec3::splat(tol), hi + DVec3::splat(tol))
        })
        .collect();
    if grown.is_empty() {
        return Vec::new();
    }
    let (min, max) = grown
        .iter()
        .fold((grown[0].0, grown[0].1), |(a, b), &(lo, hi)| {
            (a.min(lo), b.max(hi))
        });
    let extent = (max - min).max_element().max(f64::MIN_POSITIVE);
    let mut sides: Vec<f64> = grown
        .iter()
        .map(|(lo, hi)| (*hi - *lo).max_element())
        .collect();
    let middle = sides.len() / 2;
    let median = *sides.select_nth_unstable_by(middle, f64::total_cmp).1;
    const FINEST: f64 = 1.0 / (1u64 << 20) as f64;
    const LAST: u64 = (1 << 21) - 1;
    let mut cell = median.max(extent * FINEST);
    let span = |(lo, hi): (DVec3, DVec3), cell: f64| {
        let at = |p: DVec3| {
            let c = ((p - min) / cell).floor();
            [c.x, c.y, c.z].map(|x| (x.max(0.0) as u64).min(LAST))
        };
        (at(lo), at(hi))
    };
    let entries = |cell: f64| {
        grown.iter().fold(0u64, |n, &b| {
            let (lo, hi) = span(b, cell);
            (0..3)
                .fold(1u64, |k, i| k.saturating_mul(hi[i] - lo[i] + 1))
                .saturating_add(n)
        })
    };
    // Past the scene's extent every box spans at most 8 cells: the loop ends.
    while cell < extent && entries(cell) > MAX_GRID_ENTRIES.max(8 * grown.len() as u64) {
        cell *= 2.0;
    }
    let key = |c: [u64; 3]| (c[0] << 42) | (c[1] << 21) | c[2];
    let mut grid: Vec<(u64, u32)> = Vec::new();
    for (i, &b) in grown.iter().enumerate() {
        let (lo, hi) = span(b, cell);
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    grid.push((key([x, y, z]), i as u32));
                }
            }
        }
    }
    grid.par_sort_unstable();
    // One candidate's meeting boxes and the box tests it took (stopped past `max_tests`).
    let meeting = |b: u32| -> (usize, Vec<u32>) {
        let (blo, bhi) = grown[b as usize];
        let (lo, hi) = span(grown[b as usize], cell);
        let (mut tests, mut list) = (0usize, Vec::new());
        for x in lo[0]..=hi[0] {
            for y in lo[1]..=hi[1] {
                for z in lo[2]..=hi[2] {
                    let k = key([x, y, z]);
                    let first = grid.partition_point(|e| e.0 < k);
                    for &(_, a) in grid[first..].iter().take_while(|e| e.0 == k) {
                        tests += 1;
                        let (alo, ahi) = grown[a as usize];
                        if a == b || !(alo.cmple(bhi).all() && ahi.cmpge(blo).all()) {
                            continue;
                        }
                        let (corner, _) = span((alo.max(blo), alo.max(blo)), cell);
                        if corner == [x, y, z] {
                            list.push(a);
                        }
                    }
                    if tests > max_tests {
                        return (tests, list);
                    }
                }
            }
        }
        list.sort_unstable();
        (tests, list)
    };
    let mut out = Vec::new();
    let (mut tests, mut pairs) = (0usize, 0usize);
    for chunk in candidates.chunks(CHUNK) {
        let found: Vec<(usize, Vec<u32>)> = chunk.par_iter().map(|&b| meeting(b)).collect();
        for (&b, (t, list)) in chunk.iter().zip(found) {
            tests = tests.saturating_add(t);
            if tests > max_tests || pairs > max_pairs {
                out.sort_by_key(|(b, _): &(u32, Vec<u32>)| *b);
                return out;
            }
            pairs += list.len();
            if !list.is_empty() {
                out.push((b, list));
            }
        }
    }
    out.sort_by_key(|(b, _)| *b);
    out
}

/// A triangle's plane: unit normal and a point.
fn plane(v: &[DVec3; 3]) -> Option<(DVec3, DVec3)> {
    triangle_normal(v).map(|n| (n, v[0]))
}

/// Signed distances of `v`'s corners to a plane, with those within `tol` made exactly 0.
fn sides(v: &[DVec3; 3], (n, o): (DVec3, DVec3), tol: f64) -> [f64; 3] {
    v.map(|p| {
        let d = (p - o).dot(n);
        if d.abs() <= tol {
            0.0
        } else {
            d
        }
    })
}

/// Where the edge `p`–`q` (distances `dp`, `dq` of opposite signs) crosses the plane,
/// computed from the ends in a canonical order, so that both triangles sharing the edge get
/// the same point.
fn crossing((p, dp): (DVec3, f64), (q, dq): (DVec3, f64)) -> DVec3 {
    let ((p, dp), (q, dq)) = if (p.x, p.y, p.z) <= (q.x, q.y, q.z) {
        ((p, dp), (q, dq))
    } else {
        ((q, dq), (p, dp))
    };
    p + (q - p) * (dp / (dp - dq))
}

/// The segment where `v` meets a plane, given its corners' distances `d`: an edge lying in
/// it, a corner in it and the crossing of the opposite edge, or two crossings. `None` where
/// it only touches at a corner, lies in the plane, or misses it. Also says whether the
/// segment is one of `v`'s edges.
fn section(v: &[DVec3; 3], d: [f64; 3]) -> Option<([DVec3; 2], bool)> {
    let zeros = d.iter().filter(|x| **x == 0.0).count();
    match zeros {
        3 => None,
        2 => {
            let k = d.iter().position(|x| *x != 0.0)?;
            Some(([v[(k + 1) % 3], v[(k + 2) % 3]], true))
        }
        1 => {
            let k = d.iter().position(|x| *x == 0.0)?;
            let (i, j) = ((k + 1) % 3, (k + 2) % 3);
            (d[i] * d[j] < 0.0).then(|| ([v[k], crossing((v[i], d[i]), (v[j], d[j]))], false))
        }
        _ => {
            let mut points = Vec::with_capacity(2);
            for i in 0..3 {
                let j = (i + 1) % 3;
                if d[i] * d[j] < 0.0 {
                    points.push(crossing((v[i], d[i]), (v[j], d[j])));
                }
            }
            (points.len() == 2).then(|| ([points[0], points[1]], false))
        }
    }
}

/// The contact line of triangle `a` on triangle `b`, if there is one inside `b`.
fn line_on(b: &[DVec3; 3], a: &[DVec3; 3]) -> Option<ContactLine> {
    let (pb, pa) = (plane(b)?, plane(a)?);
    let tol = ON_PLANE * magnitude(b).max(magnitude(a));
    // `a`'s section by `b`'s plane, and `b`'s by `a`'s.
    let (on_b, _) = section(a, sides(a, pb, tol))?;
    let (on_a, along_edge) = section(b, sides(b, pa, tol))?;
    if along_edge {
        // The planes meet along `b`'s own edge: nothing of `b` to cut.
        return None;
    }
    let dir = pa.0.cross(pb.0);
    if dir.length() <= f64::EPSILON.sqrt() {
        return None;
    }
    Some(ContactLine {
        ends: overlap(on_b, on_a, dir, tol)?,
        normal: pa.0,
        origin: pa.1,
    })
}

/// The common part of two segments on one line of direction `dir`, its ends taken from the
/// segments' own (never recomputed); `None` where it is no longer than `tol`.
fn overlap(s: [DVec3; 2], x: [DVec3; 2], dir: DVec3, tol: f64) -> Option<[DVec3; 2]> {
    let t = |p: DVec3| p.dot(dir);
    let order = |s: [DVec3; 2]| if t(s[0]) <= t(s[1]) { s } else { [s[1], s[0]] };
    let (s, x) = (order(s), order(x));
    let lo = if t(s[0]) >= t(x[0]) { s[0] } else { x[0] };
    let hi = if t(s[1]) <= t(x[1]) { s[1] } else { x[1] };
    (t(hi) > t(lo) && hi.distance(lo) > tol).then_some([lo, hi])
}

/// The part of `line` inside the triangle `p` (in its plane): where it crosses `p`'s edges,
/// the point computed from the edge alone ([`crossing`]), so that the patch across the edge,
/// crossed by the same line, gets the same point. `None` where the line misses `p`, or runs
/// along one of its edges (which is a cut already).
fn clip(line: &ContactLine, p: &[DVec3; 3]) -> Option<ContactLine> {
    let tol = ON_PLANE * magnitude(p).max(magnitude(&line.ends));
    let (on_a, along_edge) = section(p, sides(p, (line.normal, line.origin), tol))?;
    if along_edge {
        return None;
    }
    let dir = line.ends[1] - line.ends[0];
    Some(ContactLine {
        ends: overlap(line.ends, on_a, dir, tol)?,
        ..*line
    })
}

/// A vertex of the triangulation: its place in `b`'s plane and the 3D point it stands for.
#[derive(Clone, Copy, Debug)]
struct Vertex {
    xy: Point2<f64>,
    at: DVec3,
}

impl HasPosition for Vertex {
    type Scalar = f64;
    fn position(&self) -> Point2<f64> {
        self.xy
    }
}

/// `b` triangulated with `lines` as constraints, wound like `b`; `None` where the
/// triangulation fails or loses area (the triangle is then left whole).
fn triangulate(b: &[DVec3; 3], lines: &[ContactLine]) -> Option<Vec<[DVec3; 3]>> {
    let n = triangle_normal(b)?;
    let u = (b[1] - b[0]).normalize();
    let w = n.cross(u);
    let o = b[0];
    let to_2d = |p: DVec3| Point2::new((p - o).dot(u), (p - o).dot(w));
    let tol = ON_PLANE * magnitude(b);
    let mut cdt: ConstrainedDelaunayTriangulation<Vertex> = ConstrainedDelaunayTriangulation::new();
    let mut placed: Vec<(DVec3, spade::handles::FixedVertexHandle)> = Vec::new();
    let mut place = |cdt: &mut ConstrainedDelaunayTriangulation<Vertex>, p: DVec3| {
        // A point within the tolerance of one placed is that one (a line's end on a corner of
        // `b`, two lines ending together): no sliver between them.
        if let Some(&(_, h)) = placed.iter().find(|(q, _)| q.distance(p) <= tol) {
            return Some(h);
        }
        let h = cdt
            .insert(Vertex {
                xy: to_2d(p),
                at: p,
            })
            .ok()?;
        placed.push((p, h));
        Some(h)
    };
    for &c in b {
        place(&mut cdt, c)?;
    }
    for line in lines {
        let (h0, h1) = (
            place(&mut cdt, line.ends[0])?,
            place(&mut cdt, line.ends[1])?,
        );
        if h0 != h1 {
            cdt.add_constraint_and_split(h0, h1, |xy| Vertex {
                xy,
                at: o + u * xy.x + w * xy.y,
            });
        }
    }
    let area = triangle_area(b);
    let longest = longest_edge(b);
    let mut pieces = Vec::with_capacity(cdt.num_inner_faces());
    let mut covered = 0.0;
    for f in cdt.inner_faces() {
        let piece = f.vertices().map(|v| v.data().at);
        let a = triangle_area(&piece);
        // A sliver no thicker than the tolerance (a line's end a rounding off `b`'s edge).
        if a <= tol * longest {
            continue;
        }
        if triangle_normal(&piece).is_none_or(|m| m.dot(n) <= 0.0) {
            return None;
        }
        covered += a;
        pieces.push(piece);
    }
    ((covered - area).abs() <= AREA_SLACK * area).then_some(pieces)
}

#[cfg(test)]
mod tests {
    use super::*;
    use std::convert::Infallible;

    fn v(x: f64, y: f64, z: f64) -> DVec3 {
        DVec3::new(x, y, z)
    }

    #[test]
    fn the_broad_phase_finds_every_meeting_pair_once_and_stops_at_its_budget() {
        // A row of unit boxes along x, each meeting its neighbours, and a pile of 50 equal
        // boxes elsewhere: every candidate meets every other of the pile.
        let mut boxes: Vec<(DVec3, DVec3)> = (0..20)
            .map(|i| (v(i as f64, 0.0, 0.0), v(i as f64 + 1.0, 1.0, 1.0)))
            .collect();
        boxes.extend((0..50).map(|_| (v(100.0, 0.0, 0.0), v(101.0, 1.0, 1.0))));
        let all: Vec<u32> = (0..boxes.len() as u32).collect();
        let near = overlapping(&boxes, &all, usize::MAX, usize::MAX);
        let of = |b: u32| &near.iter().find(|(c, _)| *c == b).unwrap().1;
        let mut five = of(5).clone();
        five.sort();
        assert_eq!(five, [4, 6]);
        assert_eq!(of(30).len(), 49);
        let pairs = |n: &[(u32, Vec<u32>)]| n.iter().map(|(_, l)| l.len()).sum::<usize>();
        assert_eq!(pairs(&near), 2 * 19 + 50 * 49);
        // Budgets stop the search: a few hundred pairs (and one candidate's more), or tests.
        let cut = overlapping(&boxes, &all, usize::MAX, 300);
        assert!(pairs(&cut) <= 300 + 49, "{}", pairs(&cut));
        let cut = overlapping(&boxes, &all, 100, usize::MAX);
        assert!(pairs(&cut) <= 100, "{}", pairs(&cut));
    }

    #[test]
    fn a_face_standing_on_a_triangle_is_a_line_inside_it() {
        let floor = [v(0.0, 0.0, 0.0), v(4.0, 0.0, 0.0), v(0.0, 0.0, -4.0)];
        // A vertical face whose bottom edge lies on the floor, inside it.
        let side = [v(1.0, 0.0, -1.0), v(2.0, 0.0, -1.0), v(1.0, 1.0, -1.0)];
        let line = line_on(&floor, &side).unwrap();
        let mut ends = line.ends;
        ends.sort_by(|a, b| a.x.total_cmp(&b.x));
        assert_eq!(ends, [v(1.0, 0.0, -1.0), v(2.0, 0.0, -1.0)]);
        // The floor does not cut the face: their planes meet along its edge.
        assert_eq!(line_on(&side, &floor), None);
        // Lifted off the floor by more than the tolerance, it touches nothing.
        let lifted = side.map(|p| p + v(0.0, 1e-4, 0.0));
        assert_eq!(line_on(&floor, &lifted), None);
    }

    #[test]
    fn a_face_through_a_triangle_is_cut_to_the_triangle() {
        let floor = [v(0.0, 0.0, 0.0), v(4.0, 0.0, 0.0), v(0.0, 0.0, -4.0)];
        // A vertical face through the floor and past its hypotenuse.
        let wall = [v(-1.0, -1.0, -1.0), v(6.0, -1.0, -1.0), v(-1.0, 2.0, -1.0)];
        let line = line_on(&floor, &wall).unwrap();
        let mut ends = line.ends;
        ends.sort_by(|a, b| a.x.total_cmp(&b.x));
        // From the floor's edge x = 0 to its hypotenuse x − z = 4 at z = −1.
        assert!(ends[0].distance(v(0.0, 0.0, -1.0)) < 1e-12, "{ends:?}");
        assert!(ends[1].distance(v(3.0, 0.0, -1.0)) < 1e-12, "{ends:?}");
    }

    #[test]
    fn pieces_cover_the_triangle_keep_its_winding_and_conform_to_the_lines() {
        let floor = [v(0.0, 0.0, 0.0), v(4.0, 0.0, 0.0), v(0.0, 0.0, -4.0)];
        let n = triangle_normal(&floor).unwrap();
        // A crate's footprint (four sides) and a line through it.
        let lines: Vec<ContactLine> = [
            (v(1.0, 0.0, -1.0), v(2.0, 0.0, -1.0)),
            (v(2.0, 0.0, -1.0), v(2.0, 0.0, -2.0)),
            (v(2.0, 0.0, -2.0), v(1.0, 0.0, -2.0)),
            (v(1.0, 0.0, -2.0), v(1.0, 0.0, -1.0)),
            (v(0.0, 0.0, -1.5), v(2.5, 0.0, -1.5)),
        ]
        .iter()
        .map(|&(a, b)| ContactLine {
            ends: [a, b],
            normal: (b - a).cross(DVec3::Y).normalize(),
            origin: a,
        })
        .collect();
        let pieces = triangulate(&floor, &lines).unwrap();
        let area: f64 = pieces.iter().map(triangle_area).sum();
        assert!((area - triangle_area(&floor)).abs() < 1e-12);
        for p in &pieces {
            assert!(triangle_normal(p).unwrap().dot(n) > 0.999_999);
        }
        // No piece straddles a line: no point of a segment lies strictly inside a piece.
        let strictly_inside = |q: DVec3, p: &[DVec3; 3]| {
            (0..3).all(|i| (p[(i + 1) % 3] - p[i]).cross(q - p[i]).dot(n) > 1e-9)
        };
        for l in &lines {
            for k in 1..20 {
                let q = l.ends[0].lerp(l.ends[1], k as f64 / 20.0);
                assert!(!pieces.iter().any(|p| strictly_inside(q, p)), "{q}");
            }
        }
        // The crossing of the last line with two sides of the footprint is a vertex.
        let has = |q: DVec3| pieces.iter().flatten().any(|p| p.distance(q) < 1e-12);
        assert!(has(v(1.0, 0.0, -1.5)) && has(v(2.0, 0.0, -1.5)));
    }

    #[test]
    fn neighbours_crossed_by_one_line_get_the_same_point_on_their_edge() {
        // Two floor triangles sharing the diagonal (0,0,0)–(4,0,−4), wound alike.
        let t1 = [v(0.0, 0.0, 0.0), v(4.0, 0.0, 0.0), v(4.0, 0.0, -4.0)];
        let t2 = [v(0.0, 0.0, 0.0), v(4.0, 0.0, -4.0), v(0.0, 0.0, -4.0)];
        // A wall crossing the diagonal at an irrational point, and both triangles through.
        let wall = [v(-3.1, -1.0, -6.0), v(7.1, -1.0, 2.7), v(-3.1, 9.0, -6.0)];
        let (l1, l2) = (line_on(&t1, &wall).unwrap(), line_on(&t2, &wall).unwrap());
        let shared = l1.ends.iter().find(|p| l2.ends.contains(p));
        assert!(shared.is_some(), "{l1:?} {l2:?}");
        // So do two patches of one triangle the line crosses, each clipping it to itself:
        // t1's halves across the edge from its corner (4,0,−4) to its first edge's midpoint.
        let m = (t1[0] + t1[1]) * 0.5;
        let (p1, p2) = ([t1[0], m, t1[2]], [m, t1[1], t1[2]]);
        let (c1, c2) = (clip(&l1, &p1).unwrap(), clip(&l1, &p2).unwrap());
        assert!(c1.ends.iter().any(|p| c2.ends.contains(p)), "{c1:?} {c2:?}");
        let pieces = Contacts {
            lines: [(0, vec![l1])].into(),
            ..Default::default()
        };
        let mut cut = Vec::new();
        let Ok(()) = pieces.cut(0, p1, &mut |t| -> Result<(), Infallible> {
            cut.push(t);
            Ok(())
        });
        assert!(cut.len() >= 2);
        let area: f64 = cut.iter().map(triangle_area).sum();
        assert!((area - triangle_area(&p1)).abs() < 1e-12 * area);
        // A triangle no line crosses is itself.
        let mut whole = Vec::new();
        let Ok(()) = pieces.cut(1, p1, &mut |t| -> Result<(), Infallible> {
            whole.push(t);
            Ok(())
        });
        assert_eq!(whole, [p1]);
    }
}
