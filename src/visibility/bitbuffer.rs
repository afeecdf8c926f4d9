//! `bitbuffer`: the paper's bit-buffered front-to-back hemicube. One FREE/OCCUPIED bit per
//! pixel, 64 to a word; polygons come nearest first from the BSP tree, and a polygon's form
//! factor is the sum of the delta form factors of the free pixels it covers, taken while it is
//! projected. Per span: build the word masks, `free = mask & !occupied`, add each run of free
//! bits with one subtraction of the row's prefix sums, `occupied |= mask`. Traversal stops as
//! soon as every pixel is occupied, and it skips every subtree and every group of a node's
//! fragments (holding whole polygons) whose projected bounds fall on occupied pixels only
//! (`coverage.rs`): hidden geometry costs a box test, not its polygons. The skip is exact (the
//! same form factors, bit for bit, as [`BitBuffer::without_culling`], the paper's method).

use std::ops::ControlFlow;
use std::sync::Arc;

use super::closed::ShellSides;
use super::coverage::{between_centres, box_hidden, centre_pixel, row_full, Coarse, Rect};
use super::scene::below;
use super::{Accum, VisScene, Visibility, ABSORBED};
use crate::bsp::{Group, Node, Order};
use crate::geometry::Aabb;
use crate::hemicube::{DeltaTable, Frame, PixelRect, Projector, RowFit, Span, FACES};

/// Words per row at resolution `n`.
fn words_per_row(n: usize) -> usize {
    n.div_ceil(64)
}

/// Words of one hemicube at resolution `n`: the top face's `n` rows and four sides of `n/2`.
pub fn words(n: usize) -> usize {
    3 * n * words_per_row(n)
}

pub struct BitBuffer {
    table: Arc<DeltaTable>,
    projector: Projector,
    /// Per face, `rows × words_per_row` words; a set bit is an occupied pixel.
    faces: [Vec<u64>; 5],
    /// The coarse level of `faces`, for the subtree test.
    coarse: Coarse,
    stack: Vec<(u32, bool)>,
    /// The polygon being drawn: its spans, each with the row's prefix sums at its two ends.
    spans: Vec<(Span, f64, f64)>,
    /// Skip hidden subtrees and groups (on unless [`BitBuffer::without_culling`]).
    culling: bool,
    /// Which closed shells the hemicube's eye is outside of.
    sides: ShellSides,
    /// Fragments projected over all its hemicubes (what culling saves, against
    /// [`BitBuffer::without_culling`]).
    pub projected: u64,
}

impl BitBuffer {
    pub fn new(table: Arc<DeltaTable>) -> Self {
        let n = table.resolution();
        let faces = FACES.map(|f| vec![0u64; f.rows(n) * words_per_row(n)]);
        BitBuffer {
            projector: Projector::new(n),
            faces,
            coarse: Coarse::new(n),
            table,
            stack: Vec::new(),
            spans: Vec::new(),
            culling: true,
            sides: ShellSides::default(),
            projected: 0,
        }
    }

    /// The same without the hierarchical subtree test: every fragment in front of the base
    /// plane is projected, as the paper's method does (to measure what culling saves).
    pub fn without_culling(table: Arc<DeltaTable>) -> Self {
        BitBuffer {
            culling: false,
            ..BitBuffer::new(table)
        }
    }
}

/// Nodes with fewer fragments below them are not worth a box test: projecting them costs
/// about as much.
const MIN_FRAGMENTS_TO_TEST: u32 = 4;

/// `len` ones from bit `start` (`start + len ≤ 64`, `len ≥ 1`).
#[inline]
pub(super) fn ones(start: u32, len: u32) -> u64 {
    // Shifts of 0..=63 only, without a branch for the whole word.
    (!0u64 >> (64 - len)) << start
}

/// A row's prefix sums while one span of it is marked: known at the span's two ends, from
/// the row's table or polynomial pieces elsewhere (a run inside the span). At high
/// resolutions the pieces stay in cache where a table of every column would not.
struct Prefix<'a> {
    fit: RowFit<'a>,
    ends: [(usize, f64); 2],
}

impl Prefix<'_> {
    #[cfg(test)]
    fn new(fit: RowFit<'_>, c0: usize, c1: usize) -> Prefix<'_> {
        Prefix {
            fit,
            ends: [(c0, fit.at(c0)), (c1, fit.at(c1))],
        }
    }

    #[inline(always)]
    fn at(&self, c: usize) -> f64 {
        match self.ends {
            [(c0, p0), _] if c == c0 => p0,
            [_, (c1, p1)] if c == c1 => p1,
            _ => self.fit.at(c),
        }
    }

    /// The form factor of the whole span.
    fn span(&self) -> f64 {
        self.ends[1].1 - self.ends[0].1
    }
}

/// Sum of the delta form factors of the set bits of `free`, a word whose bit 0 is column
/// `base`, and their count: one prefix-sum subtraction per run of set bits. The count is
/// the runs' lengths, not a population count, which x86-64's baseline lacks (a dozen
/// instructions in its place: 3.13 against 2.93 ms a hemicube at N = 1024, alternated).
#[inline]
fn runs(mut free: u64, base: usize, prefix: &Prefix<'_>) -> (f64, u32) {
    let (mut sum, mut count) = (0.0, 0);
    while free != 0 {
        let start = free.trailing_zeros();
        let len = (!(free >> start)).trailing_zeros();
        let at = base + start as usize;
        sum += prefix.at(at + len as usize) - prefix.at(at);
        count += len;
        free &= !ones(start, len);
    }
    (sum, count)
}

/// Marks columns `c0..c1` of one row occupied; returns the form factor of the pixels that were
/// free, how many they were, and which words became full (bit `k`: word `c0 / 64 + k`), for
/// the coarse level ([`Coarse::filled`]).
#[inline]
fn mark(row: &mut [u64], prefix: &Prefix<'_>, c0: usize, c1: usize) -> (f64, u32, u64) {
    let (w0, w1) = (c0 / 64, (c1 - 1) / 64);
    let (b0, b1) = ((c0 % 64) as u32, ((c1 - 1) % 64) as u32);
    if w0 == w1 {
        // The span lies in one word: one mask, one test, and the word's runs walked alone
        // ([`runs`]). The walk below does the same for one word, slower: without this path
        // 2.95 against 2.67 ms a hemicube at N = 1024, 1.71 against 1.56 at 512.
        let mask = ones(b0, b1 - b0 + 1);
        let free = mask & !row[w0];
        row[w0] |= mask;
        return if free == 0 {
            (0.0, 0, 0)
        } else {
            let (sum, count) = runs(free, w0 * 64, prefix);
            (sum, count, u64::from(row[w0] == !0))
        };
    }
    // Runs of free pixels are followed across word boundaries, so that a run's form factor
    // is one subtraction at its two ends however many words it crosses: the prefix sums at
    // the span's ends are known, those inside it are evaluated (a polynomial at high N).
    // Cut at every word, a free span of k words cost k − 1 evaluations more: 19.0 against
    // 15.9 ms a hemicube at N = 4096 (`bench_methods`' scene, alternated).
    let (mut sum, mut count, mut filled) = (0.0, 0, 0);
    // The first column of the run of free pixels still open, if one is.
    let mut open: Option<usize> = None;
    for (w, word) in row.iter_mut().enumerate().take(w1 + 1).skip(w0) {
        let lo = if w == w0 { b0 } else { 0 };
        let hi = if w == w1 { b1 } else { 63 };
        let mask = ones(lo, hi - lo + 1);
        let free = mask & !*word;
        *word |= mask;
        filled |= u64::from(free != 0 && *word == !0) << (w - w0);
        let base = w * 64;
        // Bits of `free` from `bit` on are still to be read.
        let mut bit = 0;
        loop {
            if let Some(start) = open {
                // The open run ends at the first occupied (or unmasked) bit from `bit` on.
                let end = bit + (!free >> bit).trailing_zeros();
                if end >= 64 {
                    break;
                }
                sum += prefix.at(base + end as usize) - prefix.at(start);
                count += (base + end as usize - start) as u32;
                open = None;
                bit = end;
            }
            let rest = free >> bit;
            if rest == 0 {
                break;
            }
            bit += rest.trailing_zeros();
            open = Some(base + bit as usize);
        }
    }
    if let Some(start) = open {
        // Open to the span's last column: bit `b1` of `w1` is free.
        let end = w1 * 64 + b1 as usize + 1;
        sum += prefix.at(end) - prefix.at(start);
        count += (end - start) as u32;
    }
    (sum, count, filled)
}

/// Whether pixel (`col`, `row`) of a face's mask is occupied.
#[inline]
fn occupied(words: &[u64], wpr: usize, col: usize, row: usize) -> bool {
    words[row * wpr + col / 64] & (1 << (col % 64)) != 0
}

impl Visibility for BitBuffer {
    fn form_factors(&mut self, scene: &VisScene, frame: &Frame, out: &mut Accum) {
        let Self {
            table,
            projector,
            faces,
            coarse,
            stack,
            spans,
            culling,
            sides,
            projected,
        } = self;
        projector.set_noise(scene.noise);
        sides.begin(scene);
        let n = table.resolution();
        let wpr = words_per_row(n);
        faces.iter_mut().for_each(|f| f.fill(0));
        coarse.clear();
        let mut remaining = 3 * n * n;
        let faces = std::cell::RefCell::new(faces);
        let coarse = std::cell::RefCell::new(coarse);
        // Whether a subtree or group can be skipped: it holds whole polygons, enough of them
        // to be worth a test, and everything its bounds can cover is occupied already.
        let hidden = |contained: bool, fragments: u32, bounds: &Aabb| {
            if !*culling || !contained || fragments < MIN_FRAGMENTS_TO_TEST {
                return false;
            }
            let (faces, coarse) = (faces.borrow(), coarse.borrow());
            if let Some((face, col, row)) = centre_pixel(frame, bounds, n) {
                if !occupied(&faces[face.index()], wpr, col, row) {
                    return false;
                }
            }
            box_hidden(frame, bounds, n, |face, r| {
                let words = &faces[face.index()];
                r.corners_occupied(|col, row| occupied(words, wpr, col, row))
                    && (coarse.full(face, words, wpr, r.rect)
                        || r.rows(|row, c0, c1| {
                            row_full(&words[row * wpr..(row + 1) * wpr], c0, c1)
                        }))
            })
        };
        // The widest box that can fall between pixel centres: two of the largest pixels
        // (the top face's centre spans 2/N).
        let max_angle = 4.0 / n as f64;
        let tiny = |fragments: u32, bounds: &Aabb| {
            *culling
                && fragments >= MIN_FRAGMENTS_TO_TEST
                && between_centres(frame, bounds, n, max_angle)
        };
        let cull = |index: u32, node: &Node| {
            below(&node.bounds, frame.apex, frame.n)
                || (*culling && scene.subtree_faces_away(index, &node.bounds, frame.apex))
                || tiny(node.subtree_fragments, &node.bounds)
                || (node.tested && hidden(node.contained, node.subtree_fragments, &node.bounds))
        };
        let cull_group =
            |g: &Group| tiny(g.count, &g.bounds) || hidden(g.contained, g.count, &g.bounds);
        scene.bsp.traverse_groups(
            frame.apex,
            Order::FrontToBack,
            stack,
            cull,
            cull_group,
            |fi, f| {
                let poly = &scene.fragment_polygons[fi as usize];
                let points = scene.bsp.fragment_points(f);
                // A closed shell's back face, seen from outside the solid, lies behind the
                // shell's own front faces (`closed.rs`). A convex shell's faces are unordered
                // in the tree, so there its back faces must be skipped, culling or not.
                if (*culling || scene.is_convex(poly.shell))
                    && sides.hides_back(scene, poly.shell, poly.normal, points[0], frame.apex)
                {
                    return ControlFlow::Continue(());
                }
                *projected += 1;
                let mut faces = faces.borrow_mut();
                let mut coarse = coarse.borrow_mut();
                let Some(side) = projector.prepare(frame, points, poly.normal) else {
                    return ControlFlow::Continue(());
                };
                let (mut sum, mut covered) = (0.0, 0.0);
                // The prefix sums at every span's two ends are read (or evaluated) first, all
                // of the polygon's rows in one loop of independent loads, then the spans are
                // marked: the reads, cache misses at high N, overlap instead of waiting on
                // each row's marking (`bench_methods` at N = 2048, alternated: 9.5 against
                // 10.4 ms a hemicube). A loop of their own, not the scan's callback: the
                // evaluations then run back to back (N = 4096: 13.6 against 14.2 ms). They
                // are read even where a span turns out occupied and no covered sum is wanted:
                // putting them off until a free run needs them was slower (14.3 against 8.4
                // ms at N = 1024 with the tables, 19.7 against 17.7 at 2048 with the
                // polynomials). So the covered sum, one subtraction more, is always taken.
                spans.clear();
                // A polygon on one face whose pixel rectangle is occupied already is hidden
                // whole: the subtree test at the scale of one polygon, before its scan
                // conversion, and exact for the same reason (taken only where the fragment is
                // all of its polygon, whose covered sum then goes unread: it shows nothing).
                let hidden = |r: PixelRect| {
                    let rect = Rect {
                        c0: r.c0,
                        c1: r.c1 - 1,
                        r0: r.r0,
                        r1: r.r1 - 1,
                    };
                    coarse.full(r.face, &faces[r.face.index()], wpr, rect)
                };
                let push = |s: &Span| spans.push((*s, 0.0, 0.0));
                if *culling && poly.whole {
                    projector.spans_unless(hidden, push);
                } else {
                    // Without the rectangle's set-up: the paper's method as it is.
                    projector.spans(push);
                }
                for (s, p0, p1) in spans.iter_mut() {
                    let fit = table.row_fit(s.face.is_top(), s.row);
                    (*p0, *p1) = (fit.at(s.c0), fit.at(s.c1));
                }
                for &(ref s, p0, p1) in spans.iter() {
                    let words = &mut faces[s.face.index()];
                    let row = &mut words[s.row * wpr..(s.row + 1) * wpr];
                    let prefix = Prefix {
                        fit: table.row_fit(s.face.is_top(), s.row),
                        ends: [(s.c0, p0), (s.c1, p1)],
                    };
                    let (ff, newly, filled) = mark(row, &prefix, s.c0, s.c1);
                    sum += ff;
                    covered += prefix.span();
                    remaining -= newly as usize;
                    if *culling && filled != 0 {
                        coarse.filled(s.face, s.row, s.c0 / 64, filled);
                    }
                }
                let id = poly.receiver(side);
                if id == ABSORBED {
                    out.add_absorbed(sum);
                } else if covered > 0.0 {
                    out.add_unoccluded(id, covered);
                    if sum > 0.0 {
                        out.add(id, sum);
                    }
                }
                if remaining == 0 {
                    ControlFlow::Break(())
                } else {
                    ControlFlow::Continue(())
                }
            },
        );
    }

    fn hemicube_bytes(&self) -> usize {
        self.faces.iter().map(|f| f.len() * 8).sum()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Row 50 of a 192² top face, read from its table and from its polynomials.
    fn rows() -> [(DeltaTable, usize); 2] {
        [false, true].map(|fitted| (DeltaTable::build(192, fitted), 50))
    }

    fn pixels(table: &[f64], cols: impl Iterator<Item = usize>) -> f64 {
        cols.map(|c| table[c + 1] - table[c]).sum()
    }

    #[test]
    fn runs_sum_free_pixels_only() {
        for (t, r) in rows() {
            let table = t.row_prefix(true, r);
            let prefix = Prefix::new(t.row_fit(true, r), 64, 128);
            // Bits 0..3 and 10..12 of word 1 (columns 64.. ).
            let free = 0b1_1100_0000_0111u64;
            let want = pixels(table, (64..67).chain(74..77));
            assert!((runs(free, 64, &prefix).0 - want).abs() < 1e-15);
            assert_eq!(runs(free, 64, &prefix).1, 6);
            let prefix = Prefix::new(t.row_fit(true, r), 0, 64);
            assert!((runs(!0, 0, &prefix).0 - pixels(table, 0..64)).abs() < 1e-15);
            assert!((prefix.span() - table[64]).abs() < 1e-15);
        }
    }

    #[test]
    fn mark_counts_each_pixel_once() {
        for (t, r) in rows() {
            let table = t.row_prefix(true, r);
            let mut bits = vec![0u64; 3];
            let mut marked = |c0: usize, c1: usize| {
                let prefix = Prefix::new(t.row_fit(true, r), c0, c1);
                mark(&mut bits, &prefix, c0, c1)
            };
            let close = |(ff, n, _): (f64, u32, u64), want: f64, count: u32| {
                assert_eq!(n, count);
                assert!((ff - want).abs() < 1e-15, "{ff} {want}");
            };
            close(marked(10, 20), pixels(table, 10..20), 10);
            close(marked(15, 150), pixels(table, 20..150), 130);
            close(marked(0, 192), pixels(table, (0..10).chain(150..192)), 52);
            close(marked(63, 65), 0.0, 0);
            assert_eq!(bits, vec![!0; 3]);
        }
    }

    /// The coarse level kept from the words each marking fills ([`Coarse::filled`]) answers
    /// every rectangle as the fine mask pixel by pixel does, as a face fills up span by span.
    #[test]
    fn the_coarse_level_follows_the_words_marking_fills() {
        use crate::hemicube::Face;
        let n = 192;
        let (t, wpr) = (DeltaTable::build(n, false), words_per_row(n));
        let mut words = vec![0u64; n * wpr];
        let mut coarse = Coarse::new(n);
        let mut seed = 0x2545_f491_4f6c_dd1du64;
        let mut next = |m: usize| {
            seed ^= seed << 13;
            seed ^= seed >> 7;
            seed ^= seed << 17;
            (seed % m as u64) as usize
        };
        let (mut checked, mut bands_full) = ([0usize; 2], 0);
        for round in 0..4000 {
            let row = next(n);
            // Long spans, so that bands fill up as the rounds go on.
            let c0 = next(n);
            let c1 = (c0 + 1 + next(n)).min(n);
            let prefix = Prefix::new(t.row_fit(true, row), c0, c1);
            let (_, _, filled) = mark(&mut words[row * wpr..(row + 1) * wpr], &prefix, c0, c1);
            coarse.filled(Face::Top, row, c0 / 64, filled);
            if round % 40 == 0 {
                for _ in 0..50 {
                    let (ca, cb, ra, rb) = (next(n), next(n), next(n), next(n));
                    let rect = Rect {
                        c0: ca.min(cb),
                        c1: ca.max(cb),
                        r0: ra.min(rb),
                        r1: ra.max(rb),
                    };
                    let want = (rect.r0..=rect.r1)
                        .all(|r| (rect.c0..=rect.c1).all(|c| occupied(&words, wpr, c, r)));
                    assert_eq!(coarse.full(Face::Top, &words, wpr, rect), want, "{rect:?}");
                    checked[usize::from(want)] += 1;
                }
                // Each band's bit of a word is set exactly when the word is full in every
                // row of the band.
                for (band, &bits) in coarse.bands(Face::Top).iter().enumerate() {
                    for w in 0..wpr {
                        let band_rows = super::super::coverage::BAND;
                        let rows = band * band_rows..((band + 1) * band_rows).min(n);
                        let full = rows.clone().all(|r| words[r * wpr + w] == !0);
                        assert_eq!(bits >> w & 1 == 1, full, "band {band} word {w}");
                        bands_full += usize::from(full);
                    }
                }
            }
        }
        assert!(checked[0] > 100 && checked[1] > 100, "{checked:?}");
        assert!(bands_full > 100, "{bands_full} full band words seen");
    }

    /// Random spans over a row of five words, marked one after another, against a pixel by
    /// pixel count: runs of free pixels that cross word boundaries, start or end on them, or
    /// are cut by occupied pixels anywhere.
    #[test]
    fn runs_across_words_sum_what_a_pixel_count_does() {
        let n = 320;
        for fitted in [false, true] {
            let t = DeltaTable::build(n, fitted);
            let table = t.row_prefix(false, 7);
            let mut seed = 0x9e37_79b9_7f4a_7c15u64;
            let mut next = |m: usize| {
                seed = seed
                    .wrapping_mul(6_364_136_223_846_793_005)
                    .wrapping_add(1_442_695_040_888_963_407);
                (seed >> 33) as usize % m
            };
            for _ in 0..200 {
                let (mut bits, mut taken) = (vec![0u64; n / 64], vec![false; n]);
                for _ in 0..12 {
                    let c0 = next(n);
                    // Half of them short, within a word or two.
                    let longest = if next(2) == 0 { 8 } else { n };
                    let c1 = c0 + 1 + next((n - c0).min(longest));
                    let prefix = Prefix::new(t.row_fit(false, 7), c0, c1);
                    let before: Vec<bool> = bits.iter().map(|&w| w == !0).collect();
                    let (ff, count, filled) = mark(&mut bits, &prefix, c0, c1);
                    for (w, &was) in before.iter().enumerate() {
                        let now = bits[w] == !0;
                        let flagged = w >= c0 / 64 && filled >> (w - c0 / 64) & 1 == 1;
                        assert_eq!(flagged, now && !was, "word {w} after {c0}..{c1}");
                    }
                    let free: Vec<usize> = (c0..c1).filter(|&c| !taken[c]).collect();
                    free.iter().for_each(|&c| taken[c] = true);
                    assert_eq!(count as usize, free.len(), "{c0}..{c1}");
                    let want = pixels(table, free.into_iter());
                    assert!((ff - want).abs() < 1e-15, "{c0}..{c1}: {ff} {want}");
                }
                for (c, &on) in taken.iter().enumerate() {
                    assert_eq!(bits[c / 64] >> (c % 64) & 1 == 1, on);
                }
            }
        }
    }
}
