//! Textured reflectance and emission: images decoded into linear light with a box-filtered
//! pyramid, and the mean of a material over a piece of a triangle.
//!
//! What an element reflects is the mean, over its UV footprint, of
//! `baseColorFactor × baseColorTexture × COLOR_0 × (1 − metallicFactor × B(metallicRoughnessTexture))`,
//! and what it emits the mean of `emissiveFactor × strength × emissiveTexture`: the product is
//! taken at each sample point, then averaged, so textures that vary together are not averaged
//! apart. Base colour and emissive textures are sRGB-encoded and decoded to linear light; the
//! metallic-roughness texture is linear (glTF 2.0 §3.9). Samplers' wrap modes, `texCoord` and
//! `KHR_texture_transform` are honoured. A texel counts as a square of its value (box
//! reconstruction, whatever the sampler's filters): the mean over a footprint is the exact
//! area-weighted mean of the texels it covers, read on the pyramid level that keeps a
//! footprint within [`MAX_FOOTPRINT`] texels.

use glam::{DAffine2, DMat2, DVec2, DVec3};

use super::ImportError;

/// A glTF sampler's wrap mode on one axis.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Wrap {
    Repeat,
    Clamp,
    Mirror,
}

impl Wrap {
    fn from_gltf(w: gltf::texture::WrappingMode) -> Wrap {
        match w {
            gltf::texture::WrappingMode::ClampToEdge => Wrap::Clamp,
            gltf::texture::WrappingMode::MirroredRepeat => Wrap::Mirror,
            gltf::texture::WrappingMode::Repeat => Wrap::Repeat,
        }
    }

    /// Texel index `i` of a row of `n` texels, wrapped.
    fn index(self, i: i64, n: usize) -> usize {
        let n = n as i64;
        let k = match self {
            Wrap::Repeat => i.rem_euclid(n),
            Wrap::Clamp => i.clamp(0, n - 1),
            Wrap::Mirror => {
                let m = i.rem_euclid(2 * n);
                if m >= n {
                    2 * n - 1 - m
                } else {
                    m
                }
            }
        };
        k as usize
    }
}

/// One level of a texture's pyramid: linear RGB, row-major, row 0 at `v = 0` (glTF's UV
/// origin is the image's top-left corner).
#[derive(Clone, Debug, PartialEq)]
pub struct Level {
    pub width: usize,
    pub height: usize,
    pub texels: Vec<[f32; 3]>,
}

/// A decoded image in linear light, with its box-filtered pyramid (level 0 full size).
#[derive(Clone, Debug, PartialEq)]
pub struct Texture {
    pub levels: Vec<Level>,
    /// Every texel has equal channels.
    pub grey: bool,
}

/// A material's use of a texture.
#[derive(Clone, Debug, PartialEq)]
pub struct TextureRef {
    /// Index into [`super::Scene::textures`].
    pub texture: usize,
    /// The `TEXCOORD_n` set read (after `KHR_texture_transform`'s `texCoord`).
    pub set: usize,
    /// `KHR_texture_transform` (identity without it).
    pub transform: DAffine2,
    pub wrap: [Wrap; 2],
}

impl TextureRef {
    /// The texture coordinates `uv` of this set as the texture reads them.
    pub fn at(&self, uv: DVec2) -> DVec2 {
        self.transform.transform_point2(uv)
    }
}

/// The maps of a textured material, and the factors they multiply.
#[derive(Clone, Debug, PartialEq)]
pub struct Maps {
    pub base_color: Option<TextureRef>,
    /// `metallicRoughnessTexture`: its blue channel scales `metallic`.
    pub metallic_roughness: Option<TextureRef>,
    pub emissive: Option<TextureRef>,
    /// `baseColorFactor.rgb`.
    pub base_factor: [f64; 3],
    /// `metallicFactor`.
    pub metallic: f64,
}

impl Maps {
    pub fn refs(&self) -> impl Iterator<Item = &TextureRef> {
        [&self.base_color, &self.metallic_roughness, &self.emissive]
            .into_iter()
            .flatten()
    }
}

/// Linear light to the sRGB transfer function (IEC 61966-2-1), for values in [0, 1].
pub fn linear_to_srgb(c: f64) -> f64 {
    let c = c.clamp(0.0, 1.0);
    if c <= 0.003_130_8 {
        c * 12.92
    } else {
        1.055 * c.powf(1.0 / 2.4) - 0.055
    }
}

/// sRGB transfer function to linear light (IEC 61966-2-1).
pub fn srgb_to_linear(c: f64) -> f64 {
    if c <= 0.04045 {
        c / 12.92
    } else {
        ((c + 0.055) / 1.055).powf(2.4)
    }
}

impl Texture {
    /// Builds the pyramid over `base` (linear RGB), keeping at most `max_texels` texels in
    /// all: levels too large for that are dropped from the top (each level holds the means of
    /// 2 × 2 texels of the one above, so means over footprints larger than its texels keep).
    /// Returns the texture and how many levels were dropped.
    pub fn new(mut base: Level, max_texels: usize) -> (Texture, usize) {
        let grey = base.texels.iter().all(|t| t[0] == t[1] && t[1] == t[2]);
        let mut dropped = 0;
        // A pyramid holds 4/3 of its top level: halve the top until the whole fits.
        while (base.width > 1 || base.height > 1) && base.texels.len() / 3 * 4 > max_texels {
            base = halve(&base);
            dropped += 1;
        }
        let mut levels = vec![base];
        while let Some(last) = levels.last().filter(|l| l.width > 1 || l.height > 1) {
            let next = halve(last);
            levels.push(next);
        }
        (Texture { levels, grey }, dropped)
    }

    /// Texels held, over every level.
    pub fn texel_count(&self) -> usize {
        self.levels.iter().map(|l| l.texels.len()).sum()
    }

    /// The exact mean of `level`'s texels (each a square of its value, wrapped as `r` says)
    /// over the triangle `uv`; the texel under its centroid where it has no area.
    fn box_mean(&self, r: &TextureRef, level: usize, uv: &[DVec2; 3]) -> [f64; 3] {
        let l = &self.levels[level.min(self.levels.len() - 1)];
        let size = DVec2::new(l.width as f64, l.height as f64);
        let p = uv.map(|q| q * size);
        let texel = |i: i64, j: i64| {
            let t = l.texels[r.wrap[1].index(j, l.height) * l.width + r.wrap[0].index(i, l.width)];
            [t[0] as f64, t[1] as f64, t[2] as f64]
        };
        let area = 0.5 * (p[1] - p[0]).perp_dot(p[2] - p[0]).abs();
        let lo = p[0].min(p[1]).min(p[2]);
        let hi = p[0].max(p[1]).max(p[2]);
        // A sliver whose width is under 1e-9 of its length (or no triangle at all) would
        // divide clipping's rounding by rounding (f64 keeps ~1e-16 of the texel coordinates):
        // it reads the texel under its centroid. The test is scale-free.
        let extent = (hi - lo).max_element();
        if area <= 1e-9 * extent * extent {
            let c = (p[0] + p[1] + p[2]) / 3.0;
            return texel(c.x.floor() as i64, c.y.floor() as i64);
        }
        // Only on the pyramid's last level (whose 1 × 1 texel is the image's mean) can a
        // footprint still span this many texels: it reads that level whole.
        if (hi - lo).element_sum() > 4.0 * MAX_FOOTPRINT {
            let n = l.texels.len() as f64;
            return std::array::from_fn(|k| l.texels.iter().map(|t| t[k] as f64).sum::<f64>() / n);
        }
        let mut sum = [0.0; 3];
        let whole = Poly::triangle(p);
        for j in (lo.y.floor() as i64)..(hi.y.ceil() as i64) {
            let row = whole.clip(1, j as f64, true).clip(1, j as f64 + 1.0, false);
            if row.n == 0 {
                continue;
            }
            let (x0, x1) = row.x_range();
            let (first, end) = (x0.floor() as i64, x1.ceil() as i64);
            // Texels whose four corners lie in the (convex) triangle are wholly inside it:
            // they weigh 1 without clipping, and only the row's ends are clipped.
            let (inner_first, inner_end) =
                match (span_at(&p, j as f64), span_at(&p, j as f64 + 1.0)) {
                    (Some((a0, b0)), Some((a1, b1))) => {
                        let a = (a0.max(a1).ceil() as i64).clamp(first, end);
                        (a, (b0.min(b1).floor() as i64).clamp(a, end))
                    }
                    _ => (end, end),
                };
            let clipped = |i: i64| {
                row.clip(0, i as f64, true)
                    .clip(0, i as f64 + 1.0, false)
                    .area()
            };
            for i in (first..inner_first).chain(inner_end..end) {
                let a = clipped(i);
                if a > 0.0 {
                    let t = texel(i, j);
                    for k in 0..3 {
                        sum[k] += a * t[k];
                    }
                }
            }
            if inner_first < inner_end {
                // The row's interior read in order (a wrapped index per texel would cost an
                // integer division each).
                let base = r.wrap[1].index(j, l.height) * l.width;
                let mut run = [0.0; 3];
                let mut k = r.wrap[0].index(inner_first, l.width);
                for i in inner_first..inner_end {
                    let t = l.texels[base + k];
                    for c in 0..3 {
                        run[c] += t[c] as f64;
                    }
                    k = if r.wrap[0] == Wrap::Repeat && k + 1 < l.width {
                        k + 1
                    } else {
                        r.wrap[0].index(i + 1, l.width)
                    };
                }
                for c in 0..3 {
                    sum[c] += run[c];
                }
            }
        }
        sum.map(|s| s / area)
    }

    /// The pyramid level a triangle of texture coordinates is read on: the finest on which
    /// clipping it costs at most about [`MAX_FOOTPRINT`] texels (its area in texels plus the
    /// rows and columns of its bounding box), and that cost there.
    fn level_for(&self, uv: &[DVec2; 3]) -> (usize, f64) {
        let l = &self.levels[0];
        let size = DVec2::new(l.width as f64, l.height as f64);
        let p = uv.map(|q| q * size);
        let area = 0.5 * (p[1] - p[0]).perp_dot(p[2] - p[0]).abs();
        let span = p[0].max(p[1]).max(p[2]) - p[0].min(p[1]).min(p[2]);
        let cost = |level: usize| {
            let k = 2f64.powi(level as i32);
            area / (k * k) + (span.x + span.y) / k
        };
        let mut level = 0;
        while level + 1 < self.levels.len() && cost(level) > MAX_FOOTPRINT {
            level += 1;
        }
        (level, cost(level))
    }
}

/// The span `[left, right]` of the line `y` inside the triangle `p`; `None` where the line
/// misses it.
fn span_at(p: &[DVec2; 3], y: f64) -> Option<(f64, f64)> {
    let (mut lo, mut hi) = (f64::INFINITY, f64::NEG_INFINITY);
    for k in 0..3 {
        let (a, b) = (p[k], p[(k + 1) % 3]);
        // A horizontal edge on the line adds nothing: its ends are the other edges' ends.
        if a.y != b.y && a.y.min(b.y) <= y && y <= a.y.max(b.y) {
            let x = a.x + (b.x - a.x) * ((y - a.y) / (b.y - a.y));
            lo = lo.min(x);
            hi = hi.max(x);
        }
    }
    (lo <= hi).then_some((lo, hi))
}

fn halve(l: &Level) -> Level {
    let w = l.width.div_ceil(2);
    let h = l.height.div_ceil(2);
    let mut texels = Vec::with_capacity(w * h);
    for j in 0..h {
        for i in 0..w {
            let mut sum = [0.0f64; 3];
            let mut n = 0.0;
            for y in (2 * j)..(2 * j + 2).min(l.height) {
                for x in (2 * i)..(2 * i + 2).min(l.width) {
                    let t = l.texels[y * l.width + x];
                    for k in 0..3 {
                        sum[k] += t[k] as f64;
                    }
                    n += 1.0;
                }
            }
            texels.push(sum.map(|s| (s / n) as f32));
        }
    }
    Level {
        width: w,
        height: h,
        texels,
    }
}

/// Most texels (area plus bounding rows and columns) a footprint may cost on the level it is
/// read from: a larger one is read on a coarser level of the pyramid (whose texels are means
/// of the finer ones), so that a face costs at most about this many clipped texels per map.
pub const MAX_FOOTPRINT: f64 = 1024.0;

/// A convex polygon of at most 8 corners: a triangle clipped by the four sides of a texel.
#[derive(Clone, Copy)]
struct Poly {
    p: [DVec2; 8],
    n: usize,
}

impl Poly {
    fn triangle(t: [DVec2; 3]) -> Poly {
        let mut p = [DVec2::ZERO; 8];
        p[..3].copy_from_slice(&t);
        Poly { p, n: 3 }
    }

    /// The part on one side of the line `coordinate[axis] = at` (`above`: ≥, else ≤), by
    /// Sutherland–Hodgman.
    fn clip(&self, axis: usize, at: f64, above: bool) -> Poly {
        let mut out = Poly {
            p: [DVec2::ZERO; 8],
            n: 0,
        };
        let inside = |q: DVec2| if above { q[axis] >= at } else { q[axis] <= at };
        for k in 0..self.n {
            let (a, b) = (self.p[k], self.p[(k + 1) % self.n]);
            if inside(a) && out.n < 8 {
                out.p[out.n] = a;
                out.n += 1;
            }
            if inside(a) != inside(b) && out.n < 8 {
                let s = (at - a[axis]) / (b[axis] - a[axis]);
                out.p[out.n] = a + (b - a) * s;
                out.n += 1;
            }
        }
        out
    }

    fn x_range(&self) -> (f64, f64) {
        self.p[..self.n]
            .iter()
            .fold((f64::MAX, f64::MIN), |(lo, hi), q| {
                (lo.min(q.x), hi.max(q.x))
            })
    }

    fn area(&self) -> f64 {
        if self.n < 3 {
            return 0.0;
        }
        let s: f64 = (0..self.n)
            .map(|k| self.p[k].perp_dot(self.p[(k + 1) % self.n]))
            .sum();
        0.5 * s.abs()
    }
}

/// The `k × k` sub-triangles of equal area a triangle with corners of barycentric weights
/// `[1,0,0], [0,1,0], [0,0,1]` is cut into, as the weights of their corners.
fn sub_triangles(k: usize) -> impl Iterator<Item = [[f64; 3]; 3]> {
    let kf = k as f64;
    let w = move |i: usize, j: usize| {
        let (a, b) = (i as f64 / kf, j as f64 / kf);
        [1.0 - a - b, a, b]
    };
    (0..k).flat_map(move |i| {
        (0..k - i).flat_map(move |j| {
            let up = Some([w(i, j), w(i + 1, j), w(i, j + 1)]);
            let down = (i + j + 1 < k).then(|| [w(i + 1, j), w(i + 1, j + 1), w(i, j + 1)]);
            up.into_iter().chain(down)
        })
    })
}

/// What a material reads at one point: the texture coordinates of each set and `COLOR_0`.
pub struct Corner<'a> {
    pub uv: &'a [DVec2],
    pub color: [f64; 3],
}

/// The mean reflectance and emission of a textured material over the triangle whose corners
/// carry `corners`; `emission_factor` is `emissiveFactor × strength`.
///
/// One map alone is integrated exactly. Where several maps (or a map and vertex colours)
/// multiply, the triangle is cut into sub-triangles of about 4 texels each (at most 16 × 16
/// of them), each map's exact mean over a sub-triangle multiplies the others', and the
/// products are averaged: exact where at most one factor varies within a sub-triangle.
pub fn mean_over(
    maps: &Maps,
    textures: &[Texture],
    emission_factor: [f64; 3],
    corners: [Corner<'_>; 3],
) -> ([f64; 3], [f64; 3]) {
    let uv_of = |r: &TextureRef, w: &[f64; 3]| {
        r.at(corners[0].uv[r.set] * w[0]
            + corners[1].uv[r.set] * w[1]
            + corners[2].uv[r.set] * w[2])
    };
    let whole = [[1.0, 0.0, 0.0], [0.0, 1.0, 0.0], [0.0, 0.0, 1.0]];
    // Each map's level: the finest on which the whole footprint stays within MAX_FOOTPRINT.
    let level = |r: &TextureRef| textures[r.texture].level_for(&whole.map(|w| uv_of(r, &w)));
    let levels =
        [&maps.base_color, &maps.metallic_roughness, &maps.emissive].map(|r| r.as_ref().map(level));
    let reflect_factors = usize::from(maps.base_color.is_some())
        + usize::from(maps.metallic_roughness.is_some())
        + usize::from(corners.iter().any(|c| c.color != corners[0].color));
    let k = if reflect_factors <= 1 {
        1
    } else {
        let most = levels.iter().flatten().map(|l| l.1).fold(0.0, f64::max);
        ((most / 4.0).sqrt().ceil() as usize).clamp(1, 16)
    };
    let read = |r: &Option<TextureRef>, level: Option<(usize, f64)>, w: &[[f64; 3]; 3]| {
        r.as_ref().map(|r| {
            let uv = w.map(|w| uv_of(r, &w));
            textures[r.texture].box_mean(r, level.map_or(0, |l| l.0), &uv)
        })
    };
    let (mut rho, mut emit) = ([0.0; 3], [0.0; 3]);
    let pieces = (k * k) as f64;
    for w in sub_triangles(k) {
        // Colour is linear over the piece: its mean is the mean at the piece's corners.
        let color: [f64; 3] = std::array::from_fn(|c| {
            w.iter()
                .map(|w| (0..3).map(|v| corners[v].color[c] * w[v]).sum::<f64>())
                .sum::<f64>()
                / 3.0
        });
        let base = read(&maps.base_color, levels[0], &w).unwrap_or([1.0; 3]);
        let metal = read(&maps.metallic_roughness, levels[1], &w).map_or(1.0, |t| t[2]);
        let e = read(&maps.emissive, levels[2], &w).unwrap_or([1.0; 3]);
        let diffuse = 1.0 - maps.metallic * metal;
        for c in 0..3 {
            rho[c] += maps.base_factor[c] * base[c] * color[c] * diffuse;
            emit[c] += emission_factor[c] * e[c];
        }
    }
    (rho.map(|r| r / pieces), emit.map(|e| e / pieces))
}

/// Barycentric weights of `p` in the triangle `t` (projected onto its plane).
pub fn barycentric(t: &[DVec3; 3], p: DVec3) -> [f64; 3] {
    let e1 = t[1] - t[0];
    let e2 = t[2] - t[0];
    let d = p - t[0];
    let m = DMat2::from_cols_array(&[e1.dot(e1), e1.dot(e2), e1.dot(e2), e2.dot(e2)]);
    let rhs = DVec2::new(d.dot(e1), d.dot(e2));
    let det = m.determinant();
    if det.abs() <= 0.0 || !det.is_finite() {
        return [1.0 / 3.0; 3];
    }
    let s = m.inverse() * rhs;
    [1.0 - s.x - s.y, s.x, s.y]
}

/// Most texels an image may have by default (8192 × 4096, or 5792²;
/// [`super::ImportLimits::max_image_texels`]): decoding holds the decoded image (at most 4
/// bytes a texel at 8 bits, 8 at 16) and its linear level (12) at once.
pub const MAX_DECODED_TEXELS: u64 = 1 << 25;

/// Heap a textured import may hold for its textures: the pyramids within `max_texels`
/// (12 bytes a texel), and the decoding of the largest image allowed (the decoded image, its
/// linear level and that level's first halving: 8 + 12 + 3 bytes a texel).
pub fn memory_bound(max_texels: usize, max_image_texels: u64) -> u64 {
    (12 * max_texels as u64).saturating_add(max_image_texels.saturating_mul(23))
}

/// Decodes a PNG or JPEG into linear RGB (`srgb`: through the sRGB transfer function);
/// `None` for a format hemibake does not decode (the warning says which).
pub fn decode_image(
    bytes: &[u8],
    srgb: bool,
    max_texels: u64,
    at: &str,
) -> Result<Result<Level, String>, ImportError> {
    use image::ImageFormat;
    let format = match image::guess_format(bytes) {
        Ok(f @ (ImageFormat::Png | ImageFormat::Jpeg)) => f,
        Ok(other) => {
            return Ok(Err(format!(
                "{at} is {other:?}, which hemibake does not decode (PNG and JPEG only)"
            )))
        }
        Err(_) => {
            return Ok(Err(format!(
                "{at} is in no format hemibake recognises (PNG and JPEG only)"
            )))
        }
    };
    let reader = || {
        let mut r = image::ImageReader::with_format(std::io::Cursor::new(bytes), format);
        let mut limits = image::Limits::default();
        limits.max_alloc = Some(max_texels.saturating_mul(8));
        r.limits(limits);
        r
    };
    let (w, h) = reader()
        .into_dimensions()
        .map_err(|e| ImportError::invalid(at, format!("cannot read its {format:?} header: {e}")))?;
    if w == 0 || h == 0 || w as u64 * h as u64 > max_texels {
        return Err(ImportError::invalid(
            at,
            format!("{w} × {h} texels: hemibake decodes images of 1 to {max_texels} texels here"),
        ));
    }
    let img = reader()
        .decode()
        .map_err(|e| ImportError::invalid(at, format!("cannot decode its {format:?} data: {e}")))?;
    // 8-bit data goes through a table; 16-bit through the function itself.
    let table: Vec<f32> = (0..256)
        .map(|v| {
            let c = v as f64 / 255.0;
            (if srgb { srgb_to_linear(c) } else { c }) as f32
        })
        .collect();
    // Converted from the decoded bytes directly (no 8-bit RGB copy); grey images spread to
    // three channels, alpha is dropped.
    let channels = img.color().channel_count() as usize;
    let texels: Vec<[f32; 3]> = if img.color().bytes_per_pixel() as usize == channels {
        img.as_bytes()
            .chunks_exact(channels)
            .map(|p| {
                let at = |k: usize| table[p[if channels < 3 { 0 } else { k }] as usize];
                [at(0), at(1), at(2)]
            })
            .collect()
    } else {
        // 16 bits a channel (PNG only: JPEG is 8-bit).
        let wide = img.into_rgb16();
        wide.pixels()
            .map(|p| {
                p.0.map(|v| {
                    let c = v as f64 / 65535.0;
                    (if srgb { srgb_to_linear(c) } else { c }) as f32
                })
            })
            .collect()
    };
    Ok(Ok(Level {
        width: w as usize,
        height: h as usize,
        texels,
    }))
}

/// The texture transform of `KHR_texture_transform`: `T(offset) · R(rotation) · S(scale)`,
/// with the rotation sense of the extension's example (offset `[0, 1]`, rotation π/2 and
/// scale ½ read the lower-left quadrant, turned clockwise) and of three.js.
pub fn transform(offset: [f32; 2], rotation: f32, scale: [f32; 2]) -> DAffine2 {
    let (s, c) = (rotation as f64).sin_cos();
    let r = DMat2::from_cols_array(&[c, -s, s, c]);
    let m = r * DMat2::from_diagonal(DVec2::new(scale[0] as f64, scale[1] as f64));
    DAffine2::from_mat2_translation(m, DVec2::new(offset[0] as f64, offset[1] as f64))
}

/// The wrap modes of `texture`'s sampler (REPEAT without one).
pub fn wrap_of(texture: &gltf::Texture<'_>) -> [Wrap; 2] {
    let s = texture.sampler();
    [Wrap::from_gltf(s.wrap_s()), Wrap::from_gltf(s.wrap_t())]
}

impl super::Scene {
    /// Heap held by the scene's textures, the corner data its materials read, and the input
    /// document it keeps for the baked file.
    pub fn appearance_bytes(&self) -> u64 {
        let texels: usize = self.textures.iter().map(Texture::texel_count).sum();
        let sh = &self.shading;
        let source = self.source.as_ref().map_or(0, |s| s.bytes());
        (12 * texels + 8 * sh.uv.len() + 12 * sh.colors.len() + sh.mapped.len()) as u64 + source
    }

    /// The base colour map a baked file keeps on surface `s`: its material's, where the
    /// surface has its coordinates and the material does not emit (a texture cannot carry
    /// an emitter's light under an unlit material).
    pub fn kept_map(&self, s: usize) -> Option<&TextureRef> {
        let m = &self.materials[self.surfaces[s].material];
        let maps = m.maps.as_deref()?;
        let mapped = self.shading.mapped.get(s).copied().unwrap_or(false);
        (mapped && !m.is_emitter())
            .then_some(maps.base_color.as_ref())
            .flatten()
    }

    /// The coordinates `r` reads (its transform applied) at point `p` of triangle `t`.
    pub fn texcoord_at(&self, t: usize, r: &TextureRef, p: DVec3) -> DVec2 {
        let w = barycentric(&self.triangles[t].vertices, p);
        r.at(self.uv_at(t, r.set, &w))
    }

    /// Set `set`'s coordinates at barycentric weights `w` of triangle `t`.
    fn uv_at(&self, t: usize, set: usize, w: &[f64; 3]) -> DVec2 {
        let sets = self.shading.sets;
        (0..3)
            .map(|corner| {
                let [u, v] = self.shading.uv[(3 * t + corner) * sets + set];
                DVec2::new(u as f64, v as f64) * w[corner]
            })
            .sum()
    }

    /// Every set's coordinates at the corners (barycentric weights `w`) of a piece of
    /// triangle `t`.
    fn piece_uvs(&self, t: usize, w: &[[f64; 3]; 3]) -> [Vec<DVec2>; 3] {
        std::array::from_fn(|c| {
            (0..self.shading.sets)
                .map(|s| self.uv_at(t, s, &w[c]))
                .collect()
        })
    }

    /// The mean over the piece `piece` of triangle `t` of `baseColorFactor × baseColorTexture`
    /// (the factor alone where its surface keeps no map): what a baked file's unlit material
    /// shows before `COLOR_0` multiplies it.
    pub fn base_albedo(&self, t: usize, piece: &[DVec3; 3]) -> [f64; 3] {
        let surface = self.triangles[t].surface as usize;
        let m = &self.materials[self.surfaces[surface].material];
        let (Some(r), Some(maps)) = (self.kept_map(surface), m.maps.as_deref()) else {
            return m.reflectance;
        };
        let alone = Maps {
            base_color: Some(r.clone()),
            metallic_roughness: None,
            emissive: None,
            base_factor: maps.base_factor,
            metallic: 0.0,
        };
        let uvs = self.piece_uvs(
            t,
            &piece.map(|p| barycentric(&self.triangles[t].vertices, p)),
        );
        let corners = [0, 1, 2].map(|c| Corner {
            uv: &uvs[c],
            color: [1.0; 3],
        });
        mean_over(&alone, &self.textures, [0.0; 3], corners).0
    }

    /// Whether triangle `t`'s look is its material's factors everywhere: no maps are read on
    /// its surface and no primitive has vertex colours.
    pub fn is_plain(&self, t: usize) -> bool {
        self.shading.colors.is_empty() && self.maps_of(t).is_none()
    }

    fn maps_of(&self, t: usize) -> Option<&Maps> {
        let surface = self.triangles[t].surface as usize;
        let m = &self.materials[self.surfaces[surface].material];
        m.maps
            .as_deref()
            .filter(|_| self.shading.mapped.get(surface).copied().unwrap_or(false))
    }

    /// The mean reflectance and emission over the piece of triangle `t` whose corners are
    /// `piece` (points of its plane: a face of its subdivision, or the triangle itself).
    pub fn look(&self, t: usize, piece: &[DVec3; 3]) -> ([f64; 3], [f64; 3]) {
        let m = self.material_of(&self.triangles[t]);
        if self.is_plain(t) {
            return (m.reflectance, m.emission);
        }
        let vertices = &self.triangles[t].vertices;
        let w = piece.map(|p| barycentric(vertices, p));
        let blend = |w: &[f64; 3], at: &dyn Fn(usize) -> [f64; 3]| -> [f64; 3] {
            let (a, b, c) = (at(0), at(1), at(2));
            std::array::from_fn(|k| a[k] * w[0] + b[k] * w[1] + c[k] * w[2])
        };
        let colors = &self.shading.colors;
        let color = |w: &[f64; 3]| {
            if colors.is_empty() {
                [1.0; 3]
            } else {
                blend(w, &|c| colors[3 * t + c].map(f64::from))
            }
        };
        let Some(maps) = self.maps_of(t) else {
            // Colour alone varies, linearly: its mean over the piece is its corners' mean.
            let mean = blend(&[1.0 / 3.0; 3], &|c| color(&w[c]));
            return (
                std::array::from_fn(|k| m.reflectance[k] * mean[k]),
                m.emission,
            );
        };
        let uvs = self.piece_uvs(t, &w);
        let corners = [0, 1, 2].map(|c| Corner {
            uv: &uvs[c],
            color: color(&w[c]),
        });
        mean_over(maps, &self.textures, m.emission, corners)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn checker(n: usize, a: f32, b: f32) -> Level {
        let texels = (0..n * n)
            .map(|i| {
                let (x, y) = (i % n, i / n);
                [if (x + y) % 2 == 0 { a } else { b }; 3]
            })
            .collect();
        Level {
            width: n,
            height: n,
            texels,
        }
    }

    fn plain_ref() -> TextureRef {
        TextureRef {
            texture: 0,
            set: 0,
            transform: DAffine2::IDENTITY,
            wrap: [Wrap::Repeat; 2],
        }
    }

    fn mean(tex: &Texture, r: TextureRef, uv: [DVec2; 3]) -> f64 {
        let maps = Maps {
            base_color: Some(r),
            metallic_roughness: None,
            emissive: None,
            base_factor: [1.0; 3],
            metallic: 0.0,
        };
        let corners = uv.map(|u| [u]);
        let c = |i: usize| Corner {
            uv: &corners[i],
            color: [1.0; 3],
        };
        mean_over(
            &maps,
            std::slice::from_ref(tex),
            [0.0; 3],
            [c(0), c(1), c(2)],
        )
        .0[0]
    }

    #[test]
    fn sub_triangles_tile_the_triangle_in_equal_areas() {
        for k in 1..6 {
            let pieces: Vec<_> = sub_triangles(k).collect();
            assert_eq!(pieces.len(), k * k);
            for w in &pieces {
                let p = w.map(|w| DVec2::new(w[1], w[2]));
                let area = 0.5 * (p[1] - p[0]).perp_dot(p[2] - p[0]);
                assert!((area - 0.5 / (k * k) as f64).abs() < 1e-12, "{k}: {area}");
            }
        }
    }

    #[test]
    fn the_mean_over_whole_squares_is_the_checker_mean() {
        let (tex, _) = Texture::new(checker(64, 0.2, 0.8), usize::MAX);
        // Two triangles covering the square [0, s]², repeated s² times; s = 1000 is read on a
        // coarser level of the pyramid.
        for s in [1.0, 3.0, 1000.0, 1e12] {
            let a = mean(
                &tex,
                plain_ref(),
                [DVec2::ZERO, DVec2::new(s, 0.0), DVec2::new(s, s)],
            );
            let b = mean(
                &tex,
                plain_ref(),
                [DVec2::ZERO, DVec2::new(s, s), DVec2::new(0.0, s)],
            );
            assert!(((a + b) / 2.0 - 0.5).abs() < 1e-6, "{s}: {a} {b}");
        }
    }

    #[test]
    fn a_triangle_over_texel_edges_reads_their_area_fractions() {
        // Texels of 1/4: the triangle (0,0) (1/2,0) (0,1/2) covers texel (0,0) whole (area
        // 1/16), and half of (1,0) and of (0,1) (1/32 each): 4 × 0.25·(1/16) + 0.75·(2/32).
        let (tex, _) = Texture::new(checker(4, 0.25, 0.75), usize::MAX);
        let v = mean(
            &tex,
            plain_ref(),
            [DVec2::ZERO, DVec2::new(0.5, 0.0), DVec2::new(0.0, 0.5)],
        );
        let want = (0.25 / 16.0 + 0.75 / 32.0 + 0.75 / 32.0) / (1.0 / 8.0);
        assert!((v - want).abs() < 1e-12, "{v} vs {want}");
        // Inside one texel: that texel ((1, 2): odd, 0.75).
        let o = DVec2::new(1.2 / 4.0, 2.2 / 4.0);
        let d = 0.5 / 4.0;
        let v = mean(
            &tex,
            plain_ref(),
            [o, o + DVec2::new(d, 0.0), o + DVec2::new(0.0, d)],
        );
        assert!((v - 0.75).abs() < 1e-12);
        // No area at all: the texel under it.
        let v = mean(&tex, plain_ref(), [o, o, o]);
        assert_eq!(v, 0.75);
    }

    proptest::proptest! {
        /// The row-end clipping with whole interior texels gives what clipping the triangle
        /// by every texel of its bounding box gives.
        #[test]
        fn box_mean_matches_clipping_every_texel(
            c in proptest::collection::vec(-3.0f64..11.0, 6),
            wrap in proptest::collection::vec(0usize..3, 2),
        ) {
            let wrap = [0, 1].map(|k| [Wrap::Repeat, Wrap::Clamp, Wrap::Mirror][wrap[k]]);
            let n = 8;
            let texels = (0..n * n)
                .map(|i| [(i * 37 % 11) as f32 / 10.0, (i % 5) as f32, 1.0])
                .collect();
            let (tex, _) = Texture::new(Level { width: n, height: n, texels }, usize::MAX);
            let p = [0, 1, 2].map(|k| DVec2::new(c[2 * k], c[2 * k + 1]));
            let area = 0.5 * (p[1] - p[0]).perp_dot(p[2] - p[0]).abs();
            proptest::prop_assume!(area > 0.01);
            let r = TextureRef { wrap, ..plain_ref() };
            let got = tex.box_mean(&r, 0, &p.map(|q| q / n as f64));
            let whole = Poly::triangle(p);
            let mut want = [0.0; 3];
            for j in -4..12 {
                for i in -4..12 {
                    let a = whole
                        .clip(1, j as f64, true)
                        .clip(1, j as f64 + 1.0, false)
                        .clip(0, i as f64, true)
                        .clip(0, i as f64 + 1.0, false)
                        .area();
                    let t = tex.levels[0].texels[wrap[1].index(j, n) * n + wrap[0].index(i, n)];
                    for k in 0..3 {
                        want[k] += a * t[k] as f64 / area;
                    }
                }
            }
            for k in 0..3 {
                proptest::prop_assert!((got[k] - want[k]).abs() < 1e-9, "{got:?} {want:?}");
            }
        }
    }

    #[test]
    fn wrap_modes_index_as_opengl_does() {
        assert_eq!(Wrap::Repeat.index(-1, 4), 3);
        assert_eq!(Wrap::Repeat.index(9, 4), 1);
        assert_eq!(Wrap::Clamp.index(-3, 4), 0);
        assert_eq!(Wrap::Clamp.index(7, 4), 3);
        assert_eq!(
            (-5..9)
                .map(|i| Wrap::Mirror.index(i, 4))
                .collect::<Vec<_>>(),
            vec![3, 3, 2, 1, 0, 0, 1, 2, 3, 3, 2, 1, 0, 0]
        );
    }

    #[test]
    fn the_pyramid_keeps_the_mean_and_fits_the_budget() {
        let (tex, dropped) = Texture::new(checker(64, 0.0, 1.0), 2000);
        assert_eq!(dropped, 1);
        assert_eq!(tex.levels[0].width, 32);
        assert!(tex.texel_count() <= 2000);
        let top = tex.levels.last().unwrap();
        assert_eq!((top.width, top.height), (1, 1));
        assert!((top.texels[0][0] - 0.5).abs() < 1e-6);
    }

    #[test]
    fn texture_transform_follows_the_extension() {
        // The extension's example: offset [0, 1], rotation π/2, scale ½ uses "only the lower
        // left quadrant of the source image, rotated clockwise 90°" (v points down).
        let t = transform([0.0, 1.0], std::f32::consts::FRAC_PI_2, [0.5, 0.5]);
        let at = |u: f64, v: f64| t.transform_point2(DVec2::new(u, v));
        let near = |a: DVec2, b: DVec2| (a - b).length() < 1e-6;
        assert!(near(at(0.0, 0.0), DVec2::new(0.0, 1.0)), "{}", at(0.0, 0.0));
        assert!(near(at(1.0, 0.0), DVec2::new(0.0, 0.5)), "{}", at(1.0, 0.0));
        assert!(near(at(0.0, 1.0), DVec2::new(0.5, 1.0)), "{}", at(0.0, 1.0));
        assert!(near(at(1.0, 1.0), DVec2::new(0.5, 0.5)), "{}", at(1.0, 1.0));
        let t = transform([0.5, 0.25], 0.0, [2.0, 3.0]);
        assert_eq!(
            t.transform_point2(DVec2::new(1.0, 1.0)),
            DVec2::new(2.5, 3.25)
        );
    }

    #[test]
    fn barycentric_weights_rebuild_the_point() {
        let t = [
            DVec3::new(1.0, 0.0, 2.0),
            DVec3::new(4.0, 1.0, 2.0),
            DVec3::new(0.0, 5.0, 2.0),
        ];
        let w = [0.2, 0.5, 0.3];
        let p = t[0] * w[0] + t[1] * w[1] + t[2] * w[2];
        let b = barycentric(&t, p);
        for k in 0..3 {
            assert!((b[k] - w[k]).abs() < 1e-12);
        }
    }

    #[test]
    fn srgb_decodes_to_linear() {
        assert_eq!(srgb_to_linear(0.0), 0.0);
        assert!((srgb_to_linear(1.0) - 1.0).abs() < 1e-12);
        assert!((srgb_to_linear(0.5) - 0.214_041).abs() < 1e-6);
    }
}
