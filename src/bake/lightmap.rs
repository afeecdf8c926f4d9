//! Lightmaps: charts of a surface's triangles, packed into square pages, whose texels hold the
//! light sampled from the elements.
//!
//! A chart is a connected set of triangles (edges shared by welded positions) whose normals lie
//! within [`CHART_CONE_DEG`] of its first triangle's, projected onto that triangle's plane at
//! `texels` per scene unit. Each chart gets a rectangle of its own with [`BORDER`] texels around
//! its triangles; rectangles never overlap. A texel whose square touches a triangle of the chart
//! is *covered*; covered texels are then grown by [`DILATE`] rings inside the chart's rectangle,
//! so that bilinear filtering anywhere on a triangle reads only its chart's texels (a sample
//! reads the texels within one of it on each axis: the covered texel it lies in and its
//! neighbours, all within the first ring).

use std::collections::HashMap;

use glam::{DVec2, DVec3};

/// Texels between a chart's triangles and the edge of its rectangle: [`DILATE`] rings of
/// padding, and one texel more that neither of two neighbouring charts writes.
pub const BORDER: u32 = 3;
/// Rings of padding grown around a chart's covered texels (1 is what bilinear filtering reads;
/// the second keeps a texture's rounding of UVs on the safe side).
pub const DILATE: u32 = 2;
/// The largest page, texels on a side (what every WebGL implementation takes; a multiple of
/// 16, as every packed page's side is).
pub const MAX_PAGE: u32 = 4096;
/// The texels a scene's lightmaps aim at when `lightmap_texels` is not given: a 1024² page's
/// worth, shared out by area.
pub const DEFAULT_TEXELS: f64 = (1u64 << 20) as f64;
/// At most this many texels in all of a scene's pages (16 Mi: four 2048² pages, about 400 MiB
/// while they are filled and encoded).
pub const MAX_TEXELS: u64 = 1 << 24;
/// Bytes held per texel while pages are filled and encoded, for memory estimates: the page's
/// values (12) and, while it is drawn, its tiles (17: a chart's each per worker, an own-UV
/// page's whole); then, the tiles gone, its 8- and 16-bit copies (9) and the PNGs. The faces
/// waiting to be drawn (140 bytes each, one or two per element) fit in the room
/// `solver::memory` leaves per element.
pub const BYTES_PER_TEXEL: u64 = 32;
/// Triangles whose normals are within this angle of a chart's first triangle's join it: the
/// planar projection then shrinks no triangle by more than cos 30° ≈ 0.87, and turns none over.
pub const CHART_CONE_DEG: f64 = 30.0;

/// Texels per scene unit for `texels` total over `area` (both sides counted), given, or from
/// [`DEFAULT_TEXELS`] when `None`.
pub fn density(given: Option<f64>, area: f64) -> f64 {
    match given {
        Some(t) => t,
        // 60% of the texels on the triangles: the rest is borders and packing.
        None if area > 0.0 => (0.6 * DEFAULT_TEXELS / area).sqrt(),
        None => 1.0,
    }
}

/// An estimate of the texels of a scene of `area` (both sides counted) at `texels` per unit
/// with `charts` charts (their borders; admission passes 0, as the charts are not known before
/// the bake): for admission, before anything is allocated.
pub fn estimate_texels(area: f64, texels: f64, charts: u64) -> u64 {
    let body = area * texels * texels / 0.8;
    let borders = (charts as f64) * ((2 * BORDER + 1) as f64).powi(2);
    (body + borders).min(u64::MAX as f64 / 2.0) as u64
}

/// Whether a baked `.glb` carries its light in lightmaps (`asset.extras.hemibake.lightmap`,
/// which [`super::bake_glb`] writes for `output = lightmap`): such a file has no vertex
/// colours for a preview to draw.
pub fn is_lightmapped(glb: &[u8]) -> bool {
    let Some(len) = glb.get(12..16) else {
        return false;
    };
    let len = u32::from_le_bytes([len[0], len[1], len[2], len[3]]) as usize;
    glb.get(20..20usize.saturating_add(len))
        .and_then(|json| serde_json::from_slice::<serde_json::Value>(json).ok())
        .is_some_and(|doc| doc["asset"]["extras"]["hemibake"]["lightmap"].is_object())
}

/// One chart: its scene triangles and its projection.
#[derive(Clone, Debug)]
pub struct Chart {
    pub triangles: Vec<usize>,
    origin: DVec3,
    u: DVec3,
    v: DVec3,
    /// Extent of the projected triangles, in scene units.
    pub size: DVec2,
}

impl Chart {
    /// Position `p` in the chart's plane, in scene units from its lower corner.
    pub fn project(&self, p: DVec3) -> DVec2 {
        let d = p - self.origin;
        DVec2::new(d.dot(self.u), d.dot(self.v))
    }
}

/// The charts of triangles `tris` (each with its three world-space corners).
pub fn charts(tris: &[(usize, [DVec3; 3])]) -> Vec<Chart> {
    let key = |p: DVec3| [p.x.to_bits(), p.y.to_bits(), p.z.to_bits()];
    let mut edges: HashMap<([u64; 3], [u64; 3]), Vec<u32>> = HashMap::new();
    let normals: Vec<DVec3> = tris
        .iter()
        .map(|(_, v)| (v[1] - v[0]).cross(v[2] - v[0]).normalize_or_zero())
        .collect();
    for (i, (_, v)) in tris.iter().enumerate() {
        for j in 0..3 {
            let (a, b) = (key(v[j]), key(v[(j + 1) % 3]));
            edges
                .entry(if a < b { (a, b) } else { (b, a) })
                .or_default()
                .push(i as u32);
        }
    }
    let cone = CHART_CONE_DEG.to_radians().cos();
    let mut chart_of = vec![u32::MAX; tris.len()];
    let mut out = Vec::new();
    for seed in 0..tris.len() {
        if chart_of[seed] != u32::MAX {
            continue;
        }
        let c = out.len() as u32;
        let n = normals[seed];
        let mut members = vec![seed];
        chart_of[seed] = c;
        let mut next = 0;
        while next < members.len() {
            let i = members[next];
            next += 1;
            let v = &tris[i].1;
            for j in 0..3 {
                let (a, b) = (key(v[j]), key(v[(j + 1) % 3]));
                let e = if a < b { (a, b) } else { (b, a) };
                for &k in &edges[&e] {
                    let k = k as usize;
                    if chart_of[k] == u32::MAX && normals[k].dot(n) >= cone {
                        chart_of[k] = c;
                        members.push(k);
                    }
                }
            }
        }
        // A degenerate first triangle has no normal: its chart is itself, in any plane.
        let n = if n == DVec3::ZERO { DVec3::Z } else { n };
        let u = n.any_orthonormal_vector();
        let v = n.cross(u);
        let mut lo = DVec2::splat(f64::INFINITY);
        let mut hi = DVec2::splat(f64::NEG_INFINITY);
        for &i in &members {
            for p in tris[i].1 {
                let q = DVec2::new(p.dot(u), p.dot(v));
                lo = lo.min(q);
                hi = hi.max(q);
            }
        }
        out.push(Chart {
            triangles: members.iter().map(|&i| tris[i].0).collect(),
            origin: u * lo.x + v * lo.y,
            u,
            v,
            size: hi - lo,
        });
    }
    out
}

/// A rectangle of a page.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq)]
pub struct Rect {
    pub page: u32,
    pub x: u32,
    pub y: u32,
    pub w: u32,
    pub h: u32,
}

/// The rectangle a chart of `size` scene units needs at `texels` per unit, borders included,
/// and the density it gets (lower than `texels` where the chart would not fit a page).
pub fn chart_rect(size: DVec2, texels: f64) -> ((u32, u32), f64) {
    let room = (MAX_PAGE - 2 * BORDER - 1) as f64;
    let longest = size.x.max(size.y) * texels;
    let texels = if longest > room {
        texels * room / longest
    } else {
        texels
    };
    let side = |s: f64| ((s * texels).ceil() as u32).max(1) + 2 * BORDER;
    ((side(size.x), side(size.y)), texels)
}

/// Packs rectangles of `sizes` into square pages: returns the side of each page and each
/// rectangle's place. Shelves, tallest first; a page's side is a multiple of 16 texels, the
/// smallest (in steps of about 6%) that takes everything up to [`MAX_PAGE`], then more pages of
/// that side. Not a power of two: the sampler clamps and has no mipmaps, which is what WebGL 1
/// asks of such textures, and a power of two would leave up to three quarters of a page empty.
pub fn pack(sizes: &[(u32, u32)]) -> (Vec<u32>, Vec<Rect>) {
    let total: u64 = sizes.iter().map(|&(w, h)| w as u64 * h as u64).sum();
    let widest = sizes.iter().map(|&(w, h)| w.max(h)).max().unwrap_or(1);
    let round = |s: u32| s.div_ceil(16) * 16;
    let mut side = round((total as f64).sqrt().ceil() as u32)
        .max(round(widest))
        .clamp(16, MAX_PAGE);
    let mut order: Vec<usize> = (0..sizes.len()).collect();
    order.sort_by_key(|&i| (std::cmp::Reverse(sizes[i].1), std::cmp::Reverse(sizes[i].0)));
    loop {
        let mut rects = vec![Rect::default(); sizes.len()];
        let (mut page, mut x, mut y, mut shelf) = (0u32, 0u32, 0u32, 0u32);
        for &i in &order {
            let (w, h) = sizes[i];
            if x + w > side {
                x = 0;
                y += shelf;
                shelf = 0;
            }
            if y + h > side {
                page += 1;
                x = 0;
                y = 0;
                shelf = 0;
            }
            rects[i] = Rect { page, x, y, w, h };
            x += w;
            shelf = shelf.max(h);
        }
        if page == 0 || side >= MAX_PAGE {
            return (vec![side; page as usize + 1], rects);
        }
        side = round(side + side / 16).min(MAX_PAGE);
    }
}

/// Texel state: nothing written, covered by a triangle's edge only, centre inside a triangle.
const EMPTY: u8 = 0;
const EDGE: u8 = 1;
const INSIDE: u8 = 2;

/// One rectangle of a page being filled (a chart's, or an own page's whole): texels in rows
/// of `rect.w`, with their sums, weights and states. Rectangles never overlap, so tiles are
/// filled in parallel and copied into their page ([`Page::blit`]).
pub struct Tile {
    pub rect: Rect,
    value: Vec<[f32; 3]>,
    weight: Vec<f32>,
    state: Vec<u8>,
}

impl Tile {
    pub fn new(rect: Rect) -> Self {
        let mut tile = Tile {
            rect,
            value: Vec::new(),
            weight: Vec::new(),
            state: Vec::new(),
        };
        tile.reset(rect);
        tile
    }

    /// Empties the tile for `rect`, keeping its buffers (a page's tiles drawn one after
    /// another reuse one allocation instead of faulting in fresh memory for each).
    pub fn reset(&mut self, rect: Rect) {
        let n = rect.w as usize * rect.h as usize;
        self.rect = rect;
        self.weight.clear();
        self.weight.resize(n, 0.0);
        self.value.clear();
        self.value.resize(n, [0.0; 3]);
        self.state.clear();
        self.state.resize(n, EMPTY);
    }

    /// Writes a triangle with corners `q` (texel units of the page) and corner values `c`,
    /// linear between them, into the texels of the tile it covers. A texel whose centre is
    /// inside takes the value there; one the triangle only touches (its centre within half a
    /// texel's diagonal of it) takes the value at the nearest point, unless a triangle covers
    /// its centre.
    pub fn triangle(&mut self, q: [DVec2; 3], c: [[f64; 3]; 3]) {
        let clip = self.rect;
        let area = (q[1] - q[0]).perp_dot(q[2] - q[0]);
        if area.abs() <= f64::EPSILON * q[0].abs().max_element().max(1.0) {
            return;
        }
        // Half a texel's diagonal: a texel's square touches the triangle only if its centre is
        // that close to it.
        const REACH: f64 = std::f64::consts::FRAC_1_SQRT_2;
        let lo = q[0].min(q[1]).min(q[2]) - REACH;
        let hi = q[0].max(q[1]).max(q[2]) + REACH;
        let x0 = (lo.x.floor().max(clip.x as f64)) as u32;
        let y0 = (lo.y.floor().max(clip.y as f64)) as u32;
        let x1 = (hi.x.ceil().min((clip.x + clip.w) as f64)) as u32;
        let y1 = (hi.y.ceil().min((clip.y + clip.h) as f64)) as u32;
        // Per edge k (opposite corner k): λ_k = a·x + b·y + c0, the signed area opposite
        // corner k over the whole, a linear form evaluated at each texel centre; the fourth
        // value is how far outside the edge, in λ, half a texel's diagonal reaches.
        let edge = [0, 1, 2].map(|k| {
            let (u, v) = (q[(k + 1) % 3], q[(k + 2) % 3]);
            let d = v - u;
            // λ(p) = d.perp_dot(p − u) / area = (d.x (p.y − u.y) − d.y (p.x − u.x)) / area.
            let (a, b) = (-d.y / area, d.x / area);
            (a, b, -(a * u.x + b * u.y), REACH * d.length() / area.abs())
        });
        for y in y0..y1 {
            let py = y as f64 + 0.5;
            let row = (y - clip.y) as usize * clip.w as usize;
            for x in x0..x1 {
                let px = x as f64 + 0.5;
                let l = edge.map(|(a, b, c0, _)| a * px + b * py + c0);
                let at = row + (x - clip.x) as usize;
                if l.iter().all(|&w| w >= 0.0) {
                    if self.state[at] != INSIDE {
                        self.state[at] = INSIDE;
                        self.weight[at] = 0.0;
                        self.value[at] = [0.0; 3];
                    }
                    let v = blend(&c, l);
                    add(&mut self.value[at], v, &mut self.weight[at]);
                    continue;
                }
                if self.state[at] == INSIDE {
                    continue;
                }
                let near = (0..3).all(|k| l[k] >= -edge[k].3);
                if !near {
                    continue;
                }
                let clamped = l.map(|w| w.max(0.0));
                let sum: f64 = clamped.iter().sum();
                let v = blend(&c, clamped.map(|w| w / sum));
                self.state[at] = EDGE;
                add(&mut self.value[at], v, &mut self.weight[at]);
            }
        }
    }

    /// Turns sums into means and grows the covered texels by [`DILATE`] rings, each texel of
    /// a ring the mean of its written neighbours (8-connected) inside the tile.
    pub fn finish(&mut self) {
        let (w, h) = (self.rect.w as i64, self.rect.h as i64);
        for at in 0..self.value.len() {
            if self.weight[at] > 0.0 {
                let wt = self.weight[at];
                self.value[at] = self.value[at].map(|v| v / wt);
                self.weight[at] = 1.0;
            }
        }
        let mut grown = Vec::new();
        for _ in 0..DILATE {
            for y in 0..h {
                for x in 0..w {
                    let at = (y * w + x) as usize;
                    if self.state[at] != EMPTY {
                        continue;
                    }
                    let mut sum = [0.0f32; 3];
                    let mut n = 0.0f32;
                    for (dx, dy) in NEIGHBOURS {
                        let (nx, ny) = (x + dx, y + dy);
                        if nx < 0 || ny < 0 || nx >= w || ny >= h {
                            continue;
                        }
                        let n_at = (ny * w + nx) as usize;
                        if self.state[n_at] != EMPTY {
                            for k in 0..3 {
                                sum[k] += self.value[n_at][k];
                            }
                            n += 1.0;
                        }
                    }
                    if n > 0.0 {
                        grown.push((at, sum.map(|s| s / n)));
                    }
                }
            }
            for (at, v) in grown.drain(..) {
                self.value[at] = v;
                self.state[at] = EDGE;
            }
        }
    }
}

/// A page's linear values per texel, assembled from its tiles.
pub struct Page {
    pub side: u32,
    pub value: Vec<[f32; 3]>,
}

impl Page {
    pub fn new(side: u32) -> Self {
        let n = side as usize * side as usize;
        Page {
            side,
            value: vec![[0.0; 3]; n],
        }
    }

    /// Copies a finished tile's values into its rectangle.
    pub fn blit(&mut self, tile: &Tile) {
        let r = tile.rect;
        for (y, row) in tile.value.chunks_exact(r.w as usize).enumerate() {
            let at = (r.y as usize + y) * self.side as usize + r.x as usize;
            self.value[at..at + r.w as usize].copy_from_slice(row);
        }
    }

    /// The largest channel value of the page (at least the smallest positive normal f32).
    pub fn peak(&self) -> f32 {
        use rayon::prelude::*;
        self.value
            .par_iter()
            .map(|v| v[0].max(v[1]).max(v[2]))
            .reduce(|| f32::MIN_POSITIVE, f32::max)
    }

    /// An sRGB 8-bit PNG of the values × `exposure` (clamped).
    pub fn png_srgb(&self, exposure: f64) -> Vec<u8> {
        use rayon::prelude::*;
        // The transfer function through a table of 2¹⁶ linear steps: a step is 1/65535, under
        // a tenth of an 8-bit sRGB step even at the steepest (darkest) end (12.92 / 65535 ×
        // 255 ≈ 0.05), so the bytes are those of the exact function but at ties; powf per
        // channel would take most of the encoding's time.
        static TABLE: std::sync::OnceLock<Vec<u8>> = std::sync::OnceLock::new();
        let table = TABLE.get_or_init(|| {
            (0..=u16::MAX)
                .map(|i| (srgb_encode(i as f64 / 65535.0) * 255.0).round() as u8)
                .collect()
        });
        let mut bytes = vec![0u8; 3 * self.value.len()];
        bytes
            .par_chunks_mut(3 * self.side as usize)
            .zip(self.value.par_chunks(self.side as usize))
            .for_each(|(out, row)| {
                for (o, c) in out.iter_mut().zip(row.iter().flatten()) {
                    // Non-negative after the clamp: + 0.5 and truncation round it.
                    *o = table[((*c as f64 * exposure).clamp(0.0, 1.0) * 65535.0 + 0.5) as usize];
                }
            });
        encode(
            &bytes,
            self.side,
            image::ExtendedColorType::Rgb8,
            "the lightmap",
        )
    }

    /// A linear 16-bit PNG of the values over `scale` (value = texel / 65535 × scale).
    pub fn png_linear(&self, scale: f32) -> Vec<u8> {
        use rayon::prelude::*;
        let mut bytes = vec![0u8; 6 * self.value.len()];
        bytes
            .par_chunks_mut(6 * self.side as usize)
            .zip(self.value.par_chunks(self.side as usize))
            .for_each(|(out, row)| {
                for (o, c) in out.chunks_exact_mut(2).zip(row.iter().flatten()) {
                    let v = ((c / scale).clamp(0.0, 1.0) * 65535.0 + 0.5) as u16;
                    o.copy_from_slice(&v.to_ne_bytes());
                }
            });
        encode(
            &bytes,
            self.side,
            image::ExtendedColorType::Rgb16,
            "the linear lightmap",
        )
    }
}

const NEIGHBOURS: [(i64, i64); 8] = [
    (-1, -1),
    (0, -1),
    (1, -1),
    (-1, 0),
    (1, 0),
    (-1, 1),
    (0, 1),
    (1, 1),
];

fn blend(c: &[[f64; 3]; 3], l: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|k| l[0] * c[0][k] + l[1] * c[1][k] + l[2] * c[2][k])
}

fn add(sum: &mut [f32; 3], v: [f64; 3], weight: &mut f32) {
    for k in 0..3 {
        sum[k] += v[k] as f32;
    }
    *weight += 1.0;
}

/// The sRGB transfer function (IEC 61966-2-1) of a linear value in [0, 1].
pub fn srgb_encode(c: f64) -> f64 {
    if c <= 0.003_130_8 {
        12.92 * c
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// PNG bytes of a square image; 16-bit samples in native byte order (the encoder writes
/// them big-endian, as PNG stores them).
fn encode(bytes: &[u8], side: u32, color: image::ExtendedColorType, what: &str) -> Vec<u8> {
    use image::ImageEncoder;
    let mut out = Vec::new();
    // Fast deflate: a lightmap is smooth, and the default level takes several times longer
    // for a few percent less. The Paeth filter on every row: on lightmaps it compresses as
    // well as choosing per row (within 1%), which costs trying all five filters (10% of the
    // time). Encoding into memory fails only on a size mismatch, which the callers rule out.
    use image::codecs::png::{CompressionType, FilterType, PngEncoder};
    PngEncoder::new_with_quality(&mut out, CompressionType::Fast, FilterType::Paeth)
        .write_image(bytes, side, side, color)
        .unwrap_or_else(|e| panic!("{what}: {e}"));
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn quad(z: f64, x0: f64) -> [(usize, [DVec3; 3]); 2] {
        let p = |x: f64, y: f64| DVec3::new(x0 + x, y, z);
        [
            (0, [p(0.0, 0.0), p(1.0, 0.0), p(1.0, 1.0)]),
            (1, [p(0.0, 0.0), p(1.0, 1.0), p(0.0, 1.0)]),
        ]
    }

    #[test]
    fn coplanar_neighbours_share_a_chart_and_a_fold_does_not() {
        let flat = charts(&quad(0.0, 0.0));
        assert_eq!(flat.len(), 1);
        assert!((flat[0].size - DVec2::ONE).abs().max_element() < 1e-12);
        // Two squares sharing an edge at a right angle: two charts.
        let p = DVec3::new;
        let l = [
            (0, [p(0., 0., 0.), p(1., 0., 0.), p(1., 1., 0.)]),
            (1, [p(1., 0., 0.), p(1., 0., 1.), p(1., 1., 0.)]),
        ];
        assert_eq!(charts(&l).len(), 2);
        // Apart (no shared edge): two charts even when coplanar.
        let mut apart = quad(0.0, 0.0).to_vec();
        apart.extend(quad(0.0, 5.0).map(|(i, v)| (i + 2, v)));
        assert_eq!(charts(&apart).len(), 2);
    }

    #[test]
    fn packing_never_overlaps_and_fits_the_page() {
        let sizes: Vec<(u32, u32)> = (0..200).map(|i| (7 + i % 37, 7 + (i * 13) % 29)).collect();
        let (pages, rects) = pack(&sizes);
        for (i, a) in rects.iter().enumerate() {
            assert_eq!((a.w, a.h), sizes[i]);
            assert!(a.x + a.w <= pages[a.page as usize] && a.y + a.h <= pages[a.page as usize]);
            for b in &rects[i + 1..] {
                let apart = a.page != b.page
                    || a.x + a.w <= b.x
                    || b.x + b.w <= a.x
                    || a.y + a.h <= b.y
                    || b.y + b.h <= a.y;
                assert!(apart, "{a:?} overlaps {b:?}");
            }
        }
    }

    #[test]
    fn a_triangle_covers_its_texels_and_dilation_stays_in_its_rect() {
        let rect = Rect {
            page: 0,
            x: 2,
            y: 1,
            w: 10,
            h: 10,
        };
        let mut tile = Tile::new(rect);
        let q = [
            DVec2::new(5.0, 4.0),
            DVec2::new(9.0, 4.0),
            DVec2::new(5.0, 8.0),
        ];
        // A triangle reaching past the rect is cut at its edge.
        tile.triangle(q, [[1.0; 3], [3.0; 3], [1.0; 3]]);
        tile.triangle(
            [q[1], DVec2::new(15.0, 4.0), DVec2::new(15.0, 8.0)],
            [[1.0; 3]; 3],
        );
        tile.finish();
        let mut page = Page::new(16);
        page.blit(&tile);
        // Inside: linear in x (1 at x = 5, 3 at x = 9).
        let v = page.value[(5 * 16 + 6) as usize][0];
        assert!((v - 1.75).abs() < 1e-6, "{v}");
        // Nothing written outside the rect.
        for y in 0..16 {
            for x in 0..16 {
                if !(2..12).contains(&x) || !(1..11).contains(&y) {
                    assert_eq!(page.value[y * 16 + x], [0.0; 3], "{x} {y}");
                }
            }
        }
        // Every texel within two rings of the triangle is written (as the state says).
        let at = |x: usize, y: usize| (y - 1) * 10 + (x - 2);
        assert_ne!(tile.state[at(3, 2)], EMPTY);
        assert_ne!(tile.state[at(2, 1)], EMPTY);
        // Three rings and more away: left empty.
        assert_eq!(tile.state[at(11, 10)], EMPTY);
        assert!(tile.state.iter().filter(|&&s| s != EMPTY).count() > 20);
        // A texel the triangle only touches takes the value at its nearest point: (4, 6)'s
        // centre is half a texel left of the edge x = 5, where the value is 1.
        assert_eq!(tile.state[at(4, 6)], EDGE);
        assert!((page.value[6 * 16 + 4][0] - 1.0).abs() < 1e-6);
    }

    #[test]
    fn encodings_round_trip() {
        let mut page = Page::new(16);
        page.value[5] = [0.5, 0.25, 2.0];
        let png = page.png_linear(page.peak());
        let img = image::load_from_memory(&png).unwrap().to_rgb16();
        assert_eq!(img.get_pixel(5, 0).0, [16384, 8192, 65535]);
        let png = page.png_srgb(1.0);
        let img = image::load_from_memory(&png).unwrap().to_rgb8();
        assert_eq!(img.get_pixel(5, 0).0[0], 188);
        assert!((srgb_encode(0.5) - 0.7354).abs() < 1e-4);
    }
}
