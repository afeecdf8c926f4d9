//! Hierarchical occlusion culling for the bit buffer: a coarse level of the coverage mask, and
//! the test that skips a BSP subtree whose projection falls wholly on occupied pixels
//! (Greene, "Hierarchical Polygon Tiling with Coverage Masks", 1996). Exact: a subtree is
//! skipped only when every pixel any of its polygons could cover is occupied already, so the
//! form factors are those of the full traversal, bit for bit.

use glam::DVec3;

use super::bitbuffer::ones;
use crate::geometry::Aabb;
use crate::hemicube::{face_of, holds_centre, Face, Frame, FACES};

/// Rows per band of the coarse level.
pub const BAND: usize = 8;

/// Per face, one word per band of [`BAND`] rows: bit `w` is set when word `w` of every row of
/// the band is full (all 64 pixels occupied). One word covers a band of rows up to N = 4096
/// (64 words a row).
#[derive(Debug)]
pub struct Coarse {
    bands: [Vec<u64>; 5],
    /// Per face, band and word (64 to a band): how many of the band's rows have that word
    /// full. Words only fill up within a hemicube, so the count reaching the band's rows sets
    /// the band's bit, without reading the other rows again.
    full: [Vec<u8>; 5],
    /// The resolution (a face's row count, without dividing its words by their row length).
    n: usize,
}

/// A rectangle of pixels on one face: columns `c0..=c1`, rows `r0..=r1`.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct Rect {
    pub c0: usize,
    pub c1: usize,
    pub r0: usize,
    pub r1: usize,
}

impl Coarse {
    pub fn new(n: usize) -> Coarse {
        Coarse {
            bands: FACES.map(|f| vec![0; f.rows(n).div_ceil(BAND)]),
            full: FACES.map(|f| vec![0; f.rows(n).div_ceil(BAND) * 64]),
            n,
        }
    }

    /// The band words of `face` (tests).
    #[cfg(test)]
    pub fn bands(&self, face: Face) -> &[u64] {
        &self.bands[face.index()]
    }

    pub fn clear(&mut self) {
        self.bands.iter_mut().for_each(|b| b.fill(0));
        self.full.iter_mut().for_each(|c| c.fill(0));
    }

    /// After marking `row` on `face`: the words `w0 + k` for each bit `k` of `filled` have
    /// just become full there (they were not before). Sets the bits of the band's words that
    /// are now full in every row of the band.
    #[inline]
    pub fn filled(&mut self, face: Face, row: usize, w0: usize, mut filled: u64) {
        let band = row / BAND;
        let rows = face.rows(self.n);
        let band_rows = (rows - band * BAND).min(BAND) as u8;
        let (counts, bits) = (
            &mut self.full[face.index()][band * 64..band * 64 + 64],
            &mut self.bands[face.index()][band],
        );
        while filled != 0 {
            let w = w0 + filled.trailing_zeros() as usize;
            filled &= filled - 1;
            counts[w] += 1;
            if counts[w] == band_rows {
                *bits |= 1 << w;
            }
        }
    }

    /// Whether every pixel of `rect` on `face` is occupied: whole bands and words from the
    /// coarse level, the ragged edges from the fine mask.
    pub fn full(&self, face: Face, words: &[u64], wpr: usize, rect: Rect) -> bool {
        let bands = &self.bands[face.index()];
        let (w0, w1) = (rect.c0 / 64, rect.c1 / 64);
        let mut row = rect.r0;
        while row <= rect.r1 {
            let band = row / BAND;
            let band_end = (band + 1) * BAND - 1;
            if row.is_multiple_of(BAND) && band_end <= rect.r1 {
                // A whole band: its coarse bits answer for the words it needs.
                let need = ones_between(w0, w1);
                if bands[band] & need == need {
                    row = band_end + 1;
                    continue;
                }
            }
            if !row_full(&words[row * wpr..(row + 1) * wpr], rect.c0, rect.c1) {
                return false;
            }
            row += 1;
        }
        true
    }
}

/// Bits `w0..=w1` set.
#[inline]
fn ones_between(w0: usize, w1: usize) -> u64 {
    ones(w0 as u32, (w1 - w0 + 1) as u32)
}

/// Whether columns `c0..=c1` of one row are all occupied (none when `c0 > c1`).
#[inline]
pub fn row_full(row: &[u64], c0: usize, c1: usize) -> bool {
    if c0 > c1 {
        return true;
    }
    let (w0, w1) = (c0 / 64, c1 / 64);
    (w0..=w1).all(|w| {
        let lo = if w == w0 { c0 % 64 } else { 0 };
        let hi = if w == w1 { c1 % 64 } else { 63 };
        let mask = ones_between(lo, hi);
        row[w] & mask == mask
    })
}

/// What a box can cover on one face: its bounding rectangle, and the projected corners, whose
/// convex hull bounds it row by row.
#[derive(Clone, Copy, Debug)]
pub struct Footprint {
    pub rect: Rect,
    corners: [(f64, f64); 8],
    n: usize,
    /// The face's rows.
    rows: usize,
}

impl Footprint {
    /// Whether every projected corner that falls on the face is on a pixel `occupied` says
    /// is. Such a pixel is in the rectangle and in its row's hull extent (the corner is in
    /// the hull), so both tests of hidden read it: a free one answers before either (most
    /// boxes whose centre is hidden and that are not, at a few bits instead of the hull).
    pub fn corners_occupied(&self, mut occupied: impl FnMut(usize, usize) -> bool) -> bool {
        self.corners.iter().all(|&(col, row)| {
            !(col >= 0.0 && row >= 0.0 && col < self.n as f64 && row < self.rows as f64)
                || occupied(col as usize, row as usize)
        })
    }

    /// Whether `full(row, c0, c1)` holds for every row of the rectangle, each row taken from
    /// the hull's extent over that row widened by a pixel each way (so any polygon inside the
    /// box, rounded as it is rasterized, covers no pixel outside it). Stops at the first row
    /// that is not full.
    pub fn rows(&self, mut full: impl FnMut(usize, usize, usize) -> bool) -> bool {
        let (points, len) = hull(&self.corners);
        // Each edge a–b with the reciprocal of its rise, taken once for all rows (a division
        // per edge and row otherwise); 0 for a level edge.
        let mut edges = [((0.0, 0.0), (0.0, 0.0), 0.0); 17];
        for k in 0..len {
            let (a, b) = (points[k], points[(k + 1) % len]);
            let inv = if a.1 == b.1 { 0.0 } else { 1.0 / (b.1 - a.1) };
            edges[k] = (a, b, inv);
        }
        let edges = &edges[..len];
        for row in self.rect.r0..=self.rect.r1 {
            let (y0, y1) = (row as f64 - 1.0, row as f64 + 2.0);
            let (mut lo, mut hi) = (f64::INFINITY, -f64::INFINITY);
            for &(a, b, inv) in edges {
                // The part of edge a–b within the band y0..y1 (rounded differently from a
                // division by the rise: ~1e-16 of a pixel, against the pixel of widening
                // below).
                let (ya, yb) = (a.1, b.1);
                let (t0, t1) = if ya == yb {
                    if ya < y0 || ya > y1 {
                        continue;
                    }
                    (0.0, 1.0)
                } else {
                    let (mut t0, mut t1) = ((y0 - ya) * inv, (y1 - ya) * inv);
                    if t0 > t1 {
                        std::mem::swap(&mut t0, &mut t1);
                    }
                    (t0.max(0.0), t1.min(1.0))
                };
                if t0 > t1 {
                    continue;
                }
                for t in [t0, t1] {
                    let x = a.0 + t * (b.0 - a.0);
                    lo = lo.min(x);
                    hi = hi.max(x);
                }
            }
            if lo > hi {
                continue;
            }
            let n = self.n as f64;
            let c0 = (lo - 1.5).floor().clamp(0.0, n - 1.0) as usize;
            let c1 = (hi + 0.5).ceil().clamp(0.0, n - 1.0) as usize;
            if hi < 0.0 || lo > n {
                continue;
            }
            if !full(row, c0.max(self.rect.c0), c1.min(self.rect.c1)) {
                return false;
            }
        }
        true
    }
}

/// The convex hull of 8 points, counter-clockwise (Andrew's monotone chain), in a fixed
/// array (no allocation per test): the points and the hull's length.
fn hull(points: &[(f64, f64); 8]) -> ([(f64, f64); 17], usize) {
    let mut p = *points;
    p.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| {
        (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0)
    };
    let mut h = [(0.0, 0.0); 17];
    let mut len = 0;
    for pass in 0..2 {
        let start = len;
        for k in 0..8 {
            let q = if pass == 0 { p[k] } else { p[7 - k] };
            while len >= start + 2 && cross(h[len - 2], h[len - 1], q) <= 0.0 {
                len -= 1;
            }
            h[len] = q;
            len += 1;
        }
        len -= 1;
    }
    if len == 0 {
        h[0] = p[0];
        len = 1;
    }
    (h, len)
}

/// Whether `full` holds for the footprint of the box on every face it can reach: stops at the
/// first face where it does not, or that cannot be bounded (see [`face_footprint`]).
pub fn box_hidden(
    frame: &Frame,
    bounds: &Aabb,
    n: usize,
    mut full: impl FnMut(Face, &Footprint) -> bool,
) -> bool {
    let corners = box_corners(frame, bounds);
    FACES
        .iter()
        .all(|&face| match face_footprint(face, &corners, n) {
            Err(()) => false,
            Ok(None) => true,
            Ok(Some(f)) => full(face, &f),
        })
}

/// A point in `face`'s view (depth `v.z > 0`) in the face's pixel coordinates (column, row),
/// unclamped: the arithmetic every box test here shares.
#[inline]
fn face_coords(face: Face, v: DVec3, n: usize) -> (f64, f64) {
    let half = n as f64 / 2.0;
    let b_shift = if face.is_top() { 1.0 } else { 0.0 };
    ((v.x / v.z + 1.0) * half, (v.y / v.z + b_shift) * half)
}

/// The pixel (face, column, row) the centre of a box projects into, if it lies above the
/// frame's plane. Every pixel a box's footprint holds on any face is read by [`box_hidden`]
/// before it can say hidden (the footprint's rectangle and each row's hull extent are widened
/// by a pixel beyond the projected corners, and the centre projects inside their hull), so a
/// free pixel here means the box is not hidden: a test of one bit that answers most tests (a
/// subtree is tested where it is likely to be seen, and most are) before the corners are
/// projected.
pub fn centre_pixel(frame: &Frame, bounds: &Aabb, n: usize) -> Option<(Face, usize, usize)> {
    let c = frame.to_local((bounds.min + bounds.max) / 2.0);
    if c.z.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let face = face_of(c);
    let v = face.view(c);
    if v.z.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let (col, row) = face_coords(face, v, n);
    let col = col.clamp(0.0, n as f64 - 1.0);
    let row = row.clamp(0.0, face.rows(n) as f64 - 1.0);
    Some((face, col as usize, row as usize))
}

/// Margin, in pixels, by which a box's projection must miss every pixel centre before
/// [`between_centres`] says so: its corners and the polygons inside it are projected by the
/// same arithmetic, so they differ by rounding (~1e-13 pixel at N = 4096), far below this.
const CENTRE_MARGIN: f64 = 1e-6;

/// Whether a box, seen from the frame, lies in one face's cone and projects between pixel
/// centres (its projection's bounding rectangle holds none): then nothing in it covers a
/// pixel, visible or hidden, and skipping it changes nothing at all. Most subtrees of a
/// finely tessellated object seen from afar are like this. Boxes wider than `max_angle`
/// (radians, over the distance) are not tried: they cannot miss.
pub fn between_centres(frame: &Frame, bounds: &Aabb, n: usize, max_angle: f64) -> bool {
    let size = (bounds.max - bounds.min).length();
    let centre = (bounds.max + bounds.min) / 2.0;
    let reach = centre.distance(frame.apex) - size / 2.0;
    // `reach > 0` is false for NaN too.
    if reach.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) || size > max_angle * reach {
        return false;
    }
    let corners = box_corners(frame, bounds);
    if corners.iter().any(|p| p.z <= 0.0) {
        return false;
    }
    let face = face_of(corners[0]);
    if corners[1..].iter().any(|&p| face_of(p) != face) {
        return false;
    }
    let (mut lo, mut hi) = (
        (f64::INFINITY, f64::INFINITY),
        (-f64::INFINITY, -f64::INFINITY),
    );
    for p in corners {
        let (col, row) = face_coords(face, face.view(p), n);
        lo = (lo.0.min(col), lo.1.min(row));
        hi = (hi.0.max(col), hi.1.max(row));
    }
    let m = CENTRE_MARGIN;
    lo.0 - m >= 0.0
        && lo.1 - m >= 0.0
        && (!holds_centre(lo.0 - m, hi.0 + m) || !holds_centre(lo.1 - m, hi.1 + m))
}

/// The box's corners in frame coordinates.
fn box_corners(frame: &Frame, bounds: &Aabb) -> [DVec3; 8] {
    let mut corners = [DVec3::ZERO; 8];
    for (k, c) in corners.iter_mut().enumerate() {
        let p = DVec3::new(
            if k & 1 == 0 {
                bounds.min.x
            } else {
                bounds.max.x
            },
            if k & 2 == 0 {
                bounds.min.y
            } else {
                bounds.max.y
            },
            if k & 4 == 0 {
                bounds.min.z
            } else {
                bounds.max.z
            },
        );
        *c = frame.to_local(p);
    }
    corners
}

/// The footprint of a box (its corners in frame coordinates) on one face at resolution `n`:
/// `None` when it cannot reach the face (every corner outside one plane of the face's
/// frustum), `Err(())` when it cannot be bounded (a corner at or behind the face's eye plane
/// while the box may reach the face). Rectangles are widened by a pixel on each side, so the
/// rounding of any polygon's own projection stays inside.
fn face_footprint(face: Face, corners: &[DVec3; 8], n: usize) -> Result<Option<Footprint>, ()> {
    {
        let v = corners.map(|p| face.view(p));
        // The face's frustum: d ≥ 0, |a| ≤ d, and |b| ≤ d (top) or 0 ≤ b ≤ d (sides).
        // Written out, not as function pointers, so that each inlines.
        let plane = |k: usize, p: DVec3| match k {
            0 => p.z,
            1 => p.z - p.x,
            2 => p.z + p.x,
            3 => p.z - p.y,
            4 => p.z + p.y,
            _ => p.y,
        };
        let used = if face.is_top() { 5 } else { 6 };
        if (0..used).any(|k| v.iter().all(|&p| plane(k, p) < 0.0)) {
            return Ok(None);
        }
        if v.iter().any(|p| p.z <= 0.0) {
            return Err(());
        }
        let rows = face.rows(n) as f64;
        let (mut c_lo, mut c_hi, mut r_lo, mut r_hi) =
            (f64::INFINITY, -f64::INFINITY, f64::INFINITY, -f64::INFINITY);
        let mut projected = [(0.0, 0.0); 8];
        for (k, &p) in v.iter().enumerate() {
            let (col, row) = face_coords(face, p, n);
            projected[k] = (col, row);
            c_lo = c_lo.min(col);
            c_hi = c_hi.max(col);
            r_lo = r_lo.min(row);
            r_hi = r_hi.max(row);
        }
        // Pixel k's centre is at k + ½; widened by one pixel each way.
        let clamp = |x: f64, hi: f64| x.clamp(0.0, hi - 1.0) as usize;
        let (c0, c1) = (
            clamp((c_lo - 1.5).floor(), n as f64),
            clamp((c_hi + 0.5).ceil(), n as f64),
        );
        let (r0, r1) = (
            clamp((r_lo - 1.5).floor(), rows),
            clamp((r_hi + 0.5).ceil(), rows),
        );
        if c_hi < 0.0 || r_hi < 0.0 || c_lo > n as f64 || r_lo > rows {
            return Ok(None);
        }
        Ok(Some(Footprint {
            rect: Rect { c0, c1, r0, r1 },
            corners: projected,
            n,
            rows: face.rows(n),
        }))
    }
}

#[cfg(test)]
mod between_tests {
    use super::*;
    use crate::hemicube::Projector;

    /// A world point whose frame-local coordinates are `(x, y, z)`.
    fn at(frame: &Frame, x: f64, y: f64, z: f64) -> DVec3 {
        frame.apex + frame.u * x + frame.v * y + frame.n * z
    }

    #[test]
    fn a_box_between_pixel_centres_is_skipped_and_holds_nothing_that_covers_one() {
        let n = 64;
        let frame = Frame::new(DVec3::new(0.3, -0.2, 0.1), DVec3::new(0.0, 0.6, 0.8), 0.4);
        // Top face: col = (x/z + 1) · 32. At x/z = −0.6875 the column is 10.0, midway
        // between the centres 9.5 and 10.5; a box a tenth of a pixel wide around it.
        let (z, r) = (10.0, 0.1 / 32.0 * 10.0 / 2.0);
        let box_at = |col: f64| {
            let x = (col / 32.0 - 1.0) * z;
            let mut b = Aabb::EMPTY;
            for dx in [-r, r] {
                for dy in [-r, r] {
                    for dz in [-r, r] {
                        b.add(at(&frame, x + dx, x + dy, z + dz));
                    }
                }
            }
            (b, x)
        };
        let (between, x) = box_at(10.0);
        assert!(between_centres(&frame, &between, n, 4.0 / n as f64));
        // A triangle inside it covers no pixel.
        let tri = [
            at(&frame, x - r / 2.0, x - r / 2.0, z),
            at(&frame, x + r / 2.0, x - r / 2.0, z),
            at(&frame, x, x + r / 2.0, z),
        ];
        let mut p = Projector::new(n);
        let normal = (tri[1] - tri[0]).cross(tri[2] - tri[0]).normalize();
        if p.prepare(&frame, &tri, normal).is_some() {
            p.spans(|s| panic!("covers {s:?}"));
        }
        // Centred on a pixel centre, or too wide: not skipped.
        assert!(!between_centres(&frame, &box_at(10.5).0, n, 4.0 / n as f64));
        let (wide, _) = box_at(10.0);
        assert!(!between_centres(&frame, &wide, n, 1e-6));
    }
}
