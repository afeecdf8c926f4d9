//! From a world polygon to covered pixel spans on each face: frame transform, sidedness,
//! clipping to the base half-space and to each face's frustum, projection, scan conversion.

use glam::{DVec2, DVec3};

use super::face::{Face, FACES};
use super::frame::Frame;
use super::raster::{first_centre_at_or_after, spans};
use crate::geometry::clip;

/// A polygon whose plane passes within `EDGE_ON × R` of the apex (R: its farthest vertex) is
/// seen edge-on and covers nothing. Relative, so it is the same at every scale. Below this the
/// polygon subtends less than 1e-9 rad across, far under a pixel at N = 4096 (≈ 5e-4 rad);
/// above f64 rounding of the plane offset (≈ 1e-16 R) by seven orders. It also removes the
/// shooter's own and coplanar polygons, whose offsets are rounding noise.
const EDGE_ON: f64 = 1e-9;

/// Which face of a polygon the apex sees.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Side {
    /// The apex is on the side the polygon's normal points to.
    Front,
    Back,
}

/// Pixels `c0..c1` of row `row` on face `face`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Span {
    pub face: Face,
    pub row: usize,
    pub c0: usize,
    pub c1: usize,
}

/// The pixels a polygon can cover on one face: columns `c0..c1` of rows `r0..r1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct PixelRect {
    pub face: Face,
    pub c0: usize,
    pub c1: usize,
    pub r0: usize,
    pub r1: usize,
}

/// Scratch buffers for projecting one polygon at a time; one per hemicube workspace, reused
/// for every polygon (no allocation once warm).
#[derive(Debug)]
pub struct Projector {
    n: usize,
    /// The prepared polygon, frame-local and clipped to z ≥ 0.
    above: Vec<DVec3>,
    /// Its plane in frame coordinates: `normal · p = offset`.
    normal: DVec3,
    offset: f64,
    /// Absolute rounding of the coordinates (see [`Projector::set_noise`]).
    noise: f64,
    local: Vec<DVec3>,
    a: Vec<DVec3>,
    b: Vec<DVec3>,
    screen: Vec<DVec2>,
    /// Scan-conversion scratch: each row's crossings.
    rows: Vec<[f64; 2]>,
}

impl Projector {
    pub fn new(resolution: usize) -> Projector {
        Projector {
            n: resolution,
            above: Vec::with_capacity(16),
            normal: DVec3::ZERO,
            offset: 0.0,
            noise: 0.0,
            local: Vec::with_capacity(16),
            a: Vec::with_capacity(16),
            b: Vec::with_capacity(16),
            screen: Vec::with_capacity(16),
            rows: Vec::with_capacity(64),
        }
    }

    pub fn resolution(&self) -> usize {
        self.n
    }

    /// Prepares convex polygon `poly` with unit normal `normal` (world coordinates, as the
    /// frame). Returns the side the apex sees, or `None` when nothing of it can cover a pixel:
    /// seen edge-on, or wholly below the base plane.
    /// The absolute rounding of the scene's coordinates (`VisScene::noise`): a polygon whose
    /// plane passes within a few times it of the eye is edge-on too, however far away (a
    /// shooter's coplanar neighbour far from the origin would otherwise show a sliver of its
    /// back or front, by rounding alone).
    pub fn set_noise(&mut self, noise: f64) {
        self.noise = noise;
    }

    pub fn prepare(&mut self, frame: &Frame, poly: &[DVec3], normal: DVec3) -> Option<Side> {
        self.prepare_with(frame, poly, normal, true)
    }

    /// [`prepare`](Self::prepare), with or without its early end for a polygon between pixel
    /// centres (`early`), which must change no span.
    fn prepare_with(
        &mut self,
        frame: &Frame,
        poly: &[DVec3],
        normal: DVec3,
        early: bool,
    ) -> Option<Side> {
        self.local.clear();
        self.local.extend(poly.iter().map(|&p| frame.to_local(p)));
        if self.local.iter().all(|p| p.z <= 0.0) {
            return None;
        }
        if early && self.misses_centres() {
            return None;
        }
        let n = frame.dir_to_local(normal);
        let offset = n.dot(self.local[0]);
        let reach = self
            .local
            .iter()
            .map(|p| p.length_squared())
            .fold(0.0, f64::max)
            .sqrt();
        // Also rejects a NaN offset.
        let edge_on = EDGE_ON * reach + 16.0 * self.noise;
        if offset.abs().partial_cmp(&edge_on) != Some(std::cmp::Ordering::Greater) {
            return None;
        }
        self.normal = n;
        self.offset = offset;
        clip(&self.local, |p| p.z, &mut self.above);
        if self.above.len() < 3 {
            return None;
        }
        // offset = n · (v − apex) < 0 means the apex lies on the normal's side.
        Some(if offset < 0.0 {
            Side::Front
        } else {
            Side::Back
        })
    }

    /// Whether the polygon just transformed (`local`) lies above the base plane inside one
    /// face's cone with a screen box that holds no pixel centre: then [`spans`](Self::spans)
    /// would emit nothing (clipping at the base plane keeps such a polygon's corners as they
    /// are, and [`screen_spans`](Self::screen_spans) takes the same screen points through
    /// [`screen_point`]), and the rest of the set-up is skipped. Most polygons of a finely
    /// tessellated object seen from afar end here.
    fn misses_centres(&self) -> bool {
        let Some(&p0) = self.local.first() else {
            return false;
        };
        if self.local.iter().any(|p| p.z <= 0.0) {
            return false;
        }
        let face = face_of(p0);
        if self.local[1..].iter().any(|&p| face_of(p) != face) {
            return false;
        }
        let (mut lo, mut hi) = (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY));
        for &p in &self.local {
            let Some(s) = screen_point(face, face.view(p), self.n) else {
                return false;
            };
            lo = lo.min(s);
            hi = hi.max(s);
        }
        !holds_centre(lo.x, hi.x) || !holds_centre(lo.y, hi.y)
    }

    /// Calls `emit` with every span the prepared polygon covers, face by face.
    pub fn spans(&mut self, emit: impl FnMut(&Span)) {
        self.spans_unless(|_| false, emit);
    }

    /// [`spans`](Self::spans), unless the polygon lies in one face's cone and `hidden` says
    /// that every pixel of the rectangle it can cover there is occupied: then it emits
    /// nothing. The rectangle holds the pixel centres of the polygon's screen box, so every
    /// pixel a span would cover is in it. `hidden` is asked once at most, before the scan
    /// conversion, and only for a polygon on one face, so a polygon is either drawn whole or
    /// not at all.
    pub fn spans_unless(
        &mut self,
        hidden: impl FnOnce(PixelRect) -> bool,
        mut emit: impl FnMut(&Span),
    ) {
        // Each face sees a convex cone: when every corner lies in one, so does the polygon,
        // and the other four faces need no work (the common case for small polygons).
        let first = face_of(self.above[0]);
        if self.above[1..].iter().all(|&p| face_of(p) == first) {
            // Inside one face's closed cone is inside its frustum: no clipping to do.
            self.a.clear();
            self.a.extend(self.above.iter().map(|&p| first.view(p)));
            self.screen_spans(first, hidden, &mut emit);
            return;
        }
        for face in FACES {
            self.face_spans(face, &mut emit);
        }
    }

    /// Inverse depth `1 / d` (d along the face's axis) at pixel centres, as an affine function
    /// of pixel coordinates: `w = k.x · (col + ½) + k.y · (row + ½) + k.z`.
    pub fn inverse_depth(&self, face: Face) -> DVec3 {
        let m = face.view(self.normal) / self.offset;
        let s = 2.0 / self.n as f64;
        // a = s·col − 1; b = s·row − 1 (top) or s·row (sides).
        let b0 = if face.is_top() { -1.0 } else { 0.0 };
        DVec3::new(m.x * s, m.y * s, m.z - m.x + m.y * b0)
    }

    fn face_spans(&mut self, face: Face, emit: &mut impl FnMut(&Span)) {
        self.a.clear();
        self.a.extend(self.above.iter().map(|&p| face.view(p)));
        // Frustum: |a| ≤ d, and b ≤ d; the top also needs b ≥ −d (sides have b = z ≥ 0).
        let used = if face.is_top() { 4 } else { 3 };
        for k in 0..used {
            // Written out, not as function pointers, so that each inlines.
            let plane = |v: DVec3| match k {
                0 => v.z - v.x,
                1 => v.z + v.x,
                2 => v.z - v.y,
                _ => v.z + v.y,
            };
            if self.a.iter().all(|&v| plane(v) >= 0.0) {
                continue;
            }
            if self.a.iter().all(|&v| plane(v) < 0.0) {
                return;
            }
            clip(&self.a, plane, &mut self.b);
            std::mem::swap(&mut self.a, &mut self.b);
        }
        self.screen_spans(face, |_| false, emit);
    }

    /// Projects the face-local polygon in `self.a` (inside the face's frustum) to pixels and
    /// emits its spans.
    fn screen_spans(
        &mut self,
        face: Face,
        hidden: impl FnOnce(PixelRect) -> bool,
        emit: &mut impl FnMut(&Span),
    ) {
        let n = self.n;
        if self.a.len() < 3 {
            return;
        }
        let rows = face.rows(n);
        self.screen.clear();
        for &v in &self.a {
            let Some(s) = screen_point(face, v, n) else {
                return;
            };
            self.screen.push(s);
        }
        // A polygon whose box holds no pixel centre covers nothing (most small polygons,
        // seen from afar): done before the scan conversion's edge set-up.
        let (lo, hi) = self.screen.iter().fold(
            (DVec2::splat(f64::INFINITY), DVec2::splat(f64::NEG_INFINITY)),
            |(lo, hi), &p| (lo.min(p), hi.max(p)),
        );
        if !holds_centre(lo.x, hi.x) || !holds_centre(lo.y, hi.y) {
            return;
        }
        // The pixels whose centres the box holds: the scan conversion's rows and each row's
        // crossings lie inside the box, and it rounds them to centres the same way.
        let rect = PixelRect {
            face,
            c0: first_centre_at_or_after(lo.x, n),
            c1: first_centre_at_or_after(hi.x, n),
            r0: first_centre_at_or_after(lo.y, rows),
            r1: first_centre_at_or_after(hi.y, rows),
        };
        if rect.c0 < rect.c1 && rect.r0 < rect.r1 && hidden(rect) {
            return;
        }
        spans(&self.screen, n, rows, &mut self.rows, |row, c0, c1| {
            emit(&Span { face, row, c0, c1 })
        });
    }
}

/// A point in `face`'s view (`v.z` its depth) in pixel coordinates, clamped to the face; `None`
/// at or behind the eye plane (or not finite).
#[inline]
fn screen_point(face: Face, v: DVec3, n: usize) -> Option<DVec2> {
    let inv = 1.0 / v.z;
    if !inv.is_finite() || inv <= 0.0 {
        return None;
    }
    let half = n as f64 / 2.0;
    let b_shift = if face.is_top() { 1.0 } else { 0.0 };
    let col = ((v.x * inv + 1.0) * half).clamp(0.0, n as f64);
    let row = ((v.y * inv + b_shift) * half).clamp(0.0, face.rows(n) as f64);
    Some(DVec2::new(col, row))
}

/// Whether `[lo, hi]` (pixel coordinates ≥ 0) holds a pixel centre `c + ½`: whether the last
/// centre at or before `hi` is at or after `lo`. `hi + ½ ≥ ½`, so truncating it is its floor
/// (no library `floor` call in the hot path).
#[inline]
pub fn holds_centre(lo: f64, hi: f64) -> bool {
    let last = (hi + 0.5) as i64 - 1;
    last as f64 + 0.5 >= lo
}

/// The face whose (closed) cone holds a frame-local point with z ≥ 0.
#[inline]
pub fn face_of(p: DVec3) -> Face {
    let (ax, ay) = (p.x.abs(), p.y.abs());
    if p.z >= ax && p.z >= ay {
        Face::Top
    } else if ax >= ay {
        if p.x > 0.0 {
            Face::PosX
        } else {
            Face::NegX
        }
    } else if p.y > 0.0 {
        Face::PosY
    } else {
        Face::NegY
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hemicube::DeltaTable;

    /// `count` seeded triangles around `frame`'s apex (some across face edges and below the
    /// base plane), 1 to 4 away, alternately of about `sizes[0]` and `sizes[1]` across, with
    /// their index and unit normal (degenerate ones left out).
    fn seeded_triangles(
        frame: &Frame,
        seed: u64,
        count: usize,
        sizes: [f64; 2],
    ) -> impl Iterator<Item = (usize, [DVec3; 3], DVec3)> + '_ {
        let mut counter = seed;
        let mut next = move || {
            counter += 1;
            (crate::solver::splitmix(counter) >> 11) as f64 / (1u64 << 53) as f64
        };
        (0..count).filter_map(move |k| {
            let dir = DVec3::new(next() - 0.5, next() - 0.5, next() - 0.3).normalize();
            let size = sizes[k % 2] * (0.2 + next());
            let at = frame.apex + dir * (1.0 + 3.0 * next());
            let jitter = |r: f64, s: f64| DVec3::new(r - 0.5, s - 0.5, r * s - 0.25) * size;
            let tri = [at, at + jitter(next(), next()), at + jitter(next(), next())];
            let normal = (tri[1] - tri[0]).cross(tri[2] - tri[0]).try_normalize()?;
            Some((k, tri, normal))
        })
    }

    /// The early end for polygons between pixel centres drops only polygons that cover
    /// nothing: seeded small triangles all around the hemisphere (and some across face
    /// edges and the base plane) give the same spans with it as without.
    #[test]
    fn polygons_ended_early_cover_no_pixel() {
        let n = 32;
        let frame = Frame::new(DVec3::new(0.2, -0.1, 0.3), DVec3::new(0.1, 0.3, 0.9), 0.3);
        let (mut p, mut q) = (Projector::new(n), Projector::new(n));
        let (mut ended, mut drawn) = (0, 0);
        for (k, tri, normal) in seeded_triangles(&frame, 0, 20_000, [0.002, 0.5]) {
            let collect = |pr: &mut Projector, early: bool| {
                let side = pr.prepare_with(&frame, &tri, normal, early);
                let mut spans = Vec::new();
                if side.is_some() {
                    pr.spans(|s| spans.push(*s));
                }
                (side, spans)
            };
            let (with, without) = (collect(&mut p, true), collect(&mut q, false));
            assert_eq!(with.1, without.1, "triangle {k}: {tri:?}");
            if with.0.is_none() && without.0.is_some() {
                ended += 1;
            }
            drawn += usize::from(!with.1.is_empty());
        }
        assert!(
            ended > 1000 && drawn > 1000,
            "{ended} ended early, {drawn} drawn"
        );
    }

    /// The rectangle [`Projector::spans_unless`] asks about holds every span the polygon
    /// covers (so a polygon skipped on an occupied rectangle had no free pixel), it is asked
    /// only about polygons on one face, and a polygon it calls hidden emits nothing.
    #[test]
    fn the_rectangle_asked_about_holds_every_covered_pixel() {
        let n = 64;
        let frame = Frame::new(DVec3::new(0.1, 0.2, -0.3), DVec3::new(-0.2, 0.1, 0.95), 0.7);
        let mut p = Projector::new(n);
        let (mut asked, mut one_face) = (0, 0);
        for (k, tri, normal) in seeded_triangles(&frame, 7, 5_000, [0.05, 1.5]) {
            if p.prepare(&frame, &tri, normal).is_none() {
                continue;
            }
            let mut all = Vec::new();
            p.spans(|s| all.push(*s));
            let faces: std::collections::BTreeSet<_> = all.iter().map(|s| s.face.index()).collect();
            let mut rect = None;
            let mut drawn = Vec::new();
            p.spans_unless(
                |r| {
                    rect = Some(r);
                    false
                },
                |s| drawn.push(*s),
            );
            assert_eq!(drawn, all, "triangle {k}");
            if let Some(r) = rect {
                asked += 1;
                assert!(faces.len() <= 1, "asked about a polygon on {faces:?}");
                for s in &all {
                    assert_eq!(s.face, r.face, "{s:?} {r:?}");
                    assert!(r.r0 <= s.row && s.row < r.r1, "{s:?} outside {r:?}");
                    assert!(r.c0 <= s.c0 && s.c1 <= r.c1, "{s:?} outside {r:?}");
                }
                let mut none = Vec::new();
                p.spans_unless(|_| true, |s| none.push(*s));
                assert!(none.is_empty());
            }
            one_face += usize::from(faces.len() == 1);
        }
        assert!(
            asked > 1000 && one_face > asked / 2,
            "{asked} asked, {one_face} on one face"
        );
    }

    /// Sum of delta form factors a polygon covers (no occlusion).
    fn covered(poly: &[DVec3], normal: DVec3, n: usize) -> (Option<Side>, f64) {
        let frame = Frame::new(DVec3::ZERO, DVec3::Z, 0.0);
        let table = DeltaTable::new(n);
        let mut p = Projector::new(n);
        let side = p.prepare(&frame, poly, normal);
        let mut sum = 0.0;
        if side.is_some() {
            p.spans(|s| {
                let pre = table.row_prefix(s.face.is_top(), s.row);
                sum += pre[s.c1] - pre[s.c0];
            });
        }
        (side, sum)
    }

    #[test]
    fn a_box_holds_a_centre_exactly_when_one_lies_in_it() {
        for (lo, hi, want) in [
            (0.0, 0.4, false),
            (0.0, 0.5, true),
            (0.5, 0.5, true),
            (0.51, 1.49, false),
            (1.2, 1.6, true),
            (3.7, 4.4, false),
            (3.7, 4.5, true),
        ] {
            assert_eq!(holds_centre(lo, hi), want, "[{lo}, {hi}]");
        }
    }

    #[test]
    fn a_huge_ceiling_covers_the_top_face_and_half_of_each_side() {
        // A plane z = 1 extending far: sees everything above a horizon just under 90°.
        let k = 1e6;
        let ceiling = [
            DVec3::new(-k, -k, 1.0),
            DVec3::new(-k, k, 1.0),
            DVec3::new(k, k, 1.0),
            DVec3::new(k, -k, 1.0),
        ];
        let (side, sum) = covered(&ceiling, -DVec3::Z, 64);
        assert_eq!(side, Some(Side::Front));
        assert!((sum - 1.0).abs() < 1e-9, "{sum}");
    }

    #[test]
    fn polygons_seen_from_behind_say_so() {
        let ceiling = [
            DVec3::new(-1.0, -1.0, 1.0),
            DVec3::new(1.0, -1.0, 1.0),
            DVec3::new(0.0, 1.0, 1.0),
        ];
        assert_eq!(covered(&ceiling, DVec3::Z, 16).0, Some(Side::Back));
    }

    #[test]
    fn polygons_below_or_edge_on_cover_nothing() {
        let below = [
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, -1.0),
            DVec3::new(0.0, 1.0, -2.0),
        ];
        assert_eq!(covered(&below, DVec3::Z, 16).0, None);
        // The shooter's own plane, with rounding noise in z.
        let own = [
            DVec3::new(-1.0, -1.0, 1e-17),
            DVec3::new(1.0, -1.0, -1e-17),
            DVec3::new(0.0, 1.0, 0.0),
        ];
        assert_eq!(covered(&own, DVec3::Z, 16).0, None);
        // A wall through the apex.
        let wall = [
            DVec3::new(0.0, -1.0, 0.0),
            DVec3::new(0.0, 1.0, 0.0),
            DVec3::new(0.0, 0.0, 1.0),
        ];
        assert_eq!(covered(&wall, DVec3::X, 16).0, None);
    }

    #[test]
    fn a_polygon_crossing_the_base_plane_is_clipped_at_the_horizon() {
        // The wall x = 1 from z = −5 up to z = Z, nearly infinite in y. Only z ≥ 0 is seen:
        // integrating z / (π r⁴) over y and then z ∈ [0, Z] gives F = ½ (1 − 1/√(1 + Z²)).
        // With Z = 10⁶ every boundary of its image lies on pixel edges (a = 0 to within 1e-6),
        // so the pixel sum must match to about 1e-6.
        let k = 1e6;
        let wall = [
            DVec3::new(1.0, -k, -5.0),
            DVec3::new(1.0, k, -5.0),
            DVec3::new(1.0, k, k),
            DVec3::new(1.0, -k, k),
        ];
        let exact = 0.5 * (1.0 - 1.0 / (1.0 + k * k).sqrt());
        for n in [16, 64, 256] {
            let (side, sum) = covered(&wall, -DVec3::X, n);
            assert_eq!(side, Some(Side::Front));
            assert!((sum - exact).abs() < 1e-5, "N = {n}: {sum} vs {exact}");
        }
    }
}
