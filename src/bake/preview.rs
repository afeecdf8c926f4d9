//! A preview of a bake: the baked `.glb` (its `COLOR_0`, already exposed as the download is)
//! drawn by a small software rasterizer to a PNG, so a bake can be looked at without a
//! viewer. From a glTF camera of the scene, or from a view that frames the scene.
//!
//! Back faces of single-sided materials are not drawn (as a glTF viewer draws them), so a
//! room framed from outside is seen through its near walls. Colours are interpolated
//! perspective-correct; triangles are clipped at a near plane 1e-4 of the scene's radius in
//! front of the eye (relative, so the unit does not matter).

use glam::{DMat4, DVec3};

use crate::scene::Camera;

/// The largest preview side, and the most pixels (16 bytes each while drawing: 64 MiB).
pub const MAX_SIDE: u32 = 4096;
/// What a side may be, as an error says it.
pub const SIDE_RANGE: &str = "an integer in 1..=4096";
pub const MAX_PIXELS: u64 = 2048 * 2048;
/// The field of view of a framed preview.
const FRAMED_YFOV: f64 = 0.7;
/// What is drawn where nothing is (linear; sRGB 0.08): darker than any lit surface's usual
/// exposure, not black, so an unlit surface stands out from the background.
const BACKGROUND: f32 = 0.007;

/// Where a preview looks from.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum View {
    /// The scene's first glTF camera, else a framed view.
    Auto,
    /// The scene's `n`th camera.
    Camera(usize),
    /// A view that frames the scene (see [`framed`]).
    Framed,
}

#[derive(Debug, thiserror::Error)]
pub enum PreviewError {
    #[error("{0}")]
    Size(String),
    #[error("camera = {asked} is out of range: the scene has {count} perspective cameras")]
    NoCamera { asked: usize, count: usize },
    #[error("the baked file cannot be read: {0}")]
    Baked(String),
}

/// A bound on what drawing a `width × height` preview of a baked file of `glb_bytes` holds:
/// 16 bytes a pixel (colour and depth), 3 more for the PNG's rows, and the triangles read
/// back (at most one of 80 bytes per 12 bytes of the file's indices, so ~7× the file).
pub fn estimate_bytes(width: u32, height: u32, glb_bytes: usize) -> u64 {
    width as u64 * height as u64 * 19 + 7 * glb_bytes as u64
}

/// Checks a preview's size.
pub fn check_size(width: u32, height: u32) -> Result<(), PreviewError> {
    if width == 0 || height == 0 || width > MAX_SIDE || height > MAX_SIDE {
        return Err(PreviewError::Size(format!(
            "width × height = {width} × {height} is out of range: each in 1..={MAX_SIDE}"
        )));
    }
    if width as u64 * height as u64 > MAX_PIXELS {
        return Err(PreviewError::Size(format!(
            "width × height = {width} × {height} is more than {MAX_PIXELS} pixels"
        )));
    }
    Ok(())
}

/// One triangle to draw: corners, their linear colours, and whether its back is drawn.
struct Tri {
    p: [DVec3; 3],
    c: [[f32; 3]; 3],
    double_sided: bool,
}

/// Renders the baked `glb` as a `width × height` PNG, from `view` (`cameras`: the scene's).
pub fn render_png(
    glb: &[u8],
    cameras: &[Camera],
    view: View,
    width: u32,
    height: u32,
) -> Result<Vec<u8>, PreviewError> {
    check_size(width, height)?;
    let tris = triangles(glb)?;
    let framing = choose(&tris, cameras, view, width as f64 / height as f64)?;
    let image = draw(&tris, &framing.camera, width as usize, height as usize);
    encode(&image, width, height)
}

/// Where a preview looks from, and what it looks at.
#[derive(Clone, Copy, Debug, PartialEq, serde::Serialize)]
pub struct Framing {
    pub camera: Camera,
    /// The glTF camera it is (its number among the scene's perspective cameras), or `None`
    /// for a framed view.
    pub gltf_camera: Option<usize>,
    /// The centre and radius of a sphere around the baked scene (its bounding box's).
    pub centre: DVec3,
    pub radius: f64,
}

/// The view a `width × height` preview of the baked `glb` would be drawn from, without
/// drawing it: what a client's own 3-D view starts from so that it matches the preview.
pub fn framing(
    glb: &[u8],
    cameras: &[Camera],
    view: View,
    width: u32,
    height: u32,
) -> Result<Framing, PreviewError> {
    check_size(width, height)?;
    choose(
        &triangles(glb)?,
        cameras,
        view,
        width as f64 / height as f64,
    )
}

fn choose(
    tris: &[Tri],
    cameras: &[Camera],
    view: View,
    aspect: f64,
) -> Result<Framing, PreviewError> {
    let corners = corners(tris);
    let (centre, radius) = sphere(&corners);
    let (camera, gltf_camera) = match view {
        View::Camera(n) => (
            *cameras.get(n).ok_or(PreviewError::NoCamera {
                asked: n,
                count: cameras.len(),
            })?,
            Some(n),
        ),
        View::Auto if !cameras.is_empty() => (cameras[0], Some(0)),
        View::Auto | View::Framed => (framed_camera(&corners, aspect), None),
    };
    Ok(Framing {
        camera,
        gltf_camera,
        centre,
        radius,
    })
}

/// The baked file's triangles in world space, with their colours.
fn triangles(glb: &[u8]) -> Result<Vec<Tri>, PreviewError> {
    let bad = |e: &dyn std::fmt::Display| PreviewError::Baked(e.to_string());
    let g = gltf::Gltf::from_slice(glb).map_err(|e| bad(&e))?;
    let blob = g.blob.clone().unwrap_or_default();
    let mut out = Vec::new();
    let Some(scene) = g.default_scene().or_else(|| g.scenes().next()) else {
        return Ok(out);
    };
    let mut stack: Vec<(gltf::Node, DMat4)> = scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
    while let Some((node, parent)) = stack.pop() {
        let local = node.transform().matrix().map(|c| c.map(f64::from));
        let world = parent * DMat4::from_cols_array_2d(&local);
        for prim in node.mesh().iter().flat_map(|m| m.primitives()) {
            let r = prim.reader(|_| Some(&blob));
            let Some(positions) = r.read_positions() else {
                continue;
            };
            let pos: Vec<DVec3> = positions
                .map(|p| world.transform_point3(DVec3::from(p.map(f64::from))))
                .collect();
            let mut col: Vec<[f32; 3]> = match r.read_colors(0) {
                Some(c) => c.into_rgb_f32().collect(),
                None => vec![[1.0; 3]; pos.len()],
            };
            // What an unlit material shows: base colour factor × texture × COLOR_0 (the
            // texture read at the vertices: a preview's resolution).
            let pbr = prim.material().pbr_metallic_roughness();
            let factor = pbr.base_color_factor();
            let texture = pbr.base_color_texture().and_then(|info| {
                let uv: Vec<[f32; 2]> = r.read_tex_coords(info.tex_coord())?.into_f32().collect();
                let image = match info.texture().source()?.source() {
                    gltf::image::Source::View { view, .. } => {
                        let at = view.offset();
                        blob.get(at..at + view.length())?
                    }
                    gltf::image::Source::Uri { .. } => return None,
                };
                Some((uv, image::load_from_memory(image).ok()?.to_rgb8()))
            });
            for (k, c) in col.iter_mut().enumerate() {
                let t =
                    texture.as_ref().and_then(|(uv, img)| {
                        let [u, v] = *uv.get(k)?;
                        let (w, h) = img.dimensions();
                        let x = ((u as f64 * w as f64).floor() as i64).rem_euclid(w as i64) as u32;
                        let y = ((v as f64 * h as f64).floor() as i64).rem_euclid(h as i64) as u32;
                        Some(img.get_pixel(x, y).0.map(|b| {
                            crate::scene::texture::srgb_to_linear(b as f64 / 255.0) as f32
                        }))
                    });
                for ch in 0..3 {
                    c[ch] *= factor[ch] * t.map_or(1.0, |t| t[ch]);
                }
            }
            let idx: Vec<u32> = match r.read_indices() {
                Some(i) => i.into_u32().collect(),
                None => (0..pos.len() as u32).collect(),
            };
            // Strips and fans as glTF assembles them; points and lines are not drawn.
            let tris = crate::scene::assemble(
                prim.mode(),
                Some(idx),
                pos.len().min(col.len()),
                "a baked primitive",
                &mut Vec::new(),
            )
            .map_err(|e| bad(&e))?;
            let double_sided = prim.material().double_sided();
            for t in tris {
                let v = t.map(|k| k as usize);
                out.push(Tri {
                    p: v.map(|i| pos[i]),
                    c: v.map(|i| col[i]),
                    double_sided,
                });
            }
        }
        stack.extend(node.children().map(|c| (c, world)));
    }
    Ok(out)
}

/// A view of the whole scene: from outside its bounding sphere, along the axis direction
/// whose view shows the most front-facing area less the back-facing area it looks through
/// (so a room open on one side is seen through its opening), views from above or below
/// counting half; up +Y. Where every direction scores alike (a closed object seen from
/// outside), the first wins: from +Z looking along −Z, glTF's front.
pub fn framed_camera(triangles: &[[DVec3; 3]], aspect: f64) -> Camera {
    let (centre, radius) = sphere(triangles);
    let directions = [
        DVec3::NEG_Z,
        DVec3::Z,
        DVec3::NEG_X,
        DVec3::X,
        DVec3::NEG_Y,
        DVec3::Y,
    ];
    let score = |v: DVec3| -> f64 {
        let weight = if v.y != 0.0 { 0.5 } else { 1.0 };
        // Twice the projected area, facing the eye where the normal opposes v.
        let facing: f64 = triangles
            .iter()
            .map(|t| -(t[1] - t[0]).cross(t[2] - t[0]).dot(v))
            .sum();
        weight * facing
    };
    // Ties go to the first (a strict comparison, with a margin relative to the scene's
    // area, so that rounding does not pick), so the choice is stable.
    let total: f64 = triangles
        .iter()
        .map(|t| (t[1] - t[0]).cross(t[2] - t[0]).length())
        .sum();
    let mut forward = directions[0];
    let mut best = score(forward);
    for &v in &directions[1..] {
        let s = score(v);
        if s > best + 1e-9 * total {
            (forward, best) = (v, s);
        }
    }
    let up = if forward.y != 0.0 {
        DVec3::NEG_Z
    } else {
        DVec3::Y
    };
    let half = (FRAMED_YFOV / 2.0).min((aspect * (FRAMED_YFOV / 2.0).tan()).atan());
    Camera {
        eye: centre - forward * (radius / half.sin()),
        forward,
        up,
        yfov: FRAMED_YFOV,
    }
}

fn corners(tris: &[Tri]) -> Vec<[DVec3; 3]> {
    tris.iter().map(|t| t.p).collect()
}

/// The centre and radius of the triangles' bounding box's sphere (the unit sphere when
/// there is nothing, or nothing finite).
fn sphere(triangles: &[[DVec3; 3]]) -> (DVec3, f64) {
    let (mut lo, mut hi) = (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY));
    for t in triangles {
        for &p in t {
            lo = lo.min(p);
            hi = hi.max(p);
        }
    }
    let r = (hi - lo).length() / 2.0;
    if lo.is_finite() && hi.is_finite() && r > 0.0 {
        ((lo + hi) / 2.0, r)
    } else {
        (DVec3::ZERO, 1.0)
    }
}

/// Draws the triangles seen from `camera`: linear colours, row 0 at the top.
fn draw(tris: &[Tri], camera: &Camera, w: usize, h: usize) -> Vec<[f32; 3]> {
    let mut image = vec![[BACKGROUND; 3]; w * h];
    // 1 / depth, larger nearer; 0 is infinitely far.
    let mut nearness = vec![0.0f32; w * h];
    let forward = camera.forward.normalize();
    let right = forward.cross(camera.up).normalize();
    let up = right.cross(forward);
    let focal = 1.0 / (camera.yfov / 2.0).tan();
    let near = 1e-4 * sphere(&corners(tris)).1;
    let (hw, hh) = (w as f64 / 2.0, h as f64 / 2.0);
    let mut poly: Vec<(DVec3, [f32; 3])> = Vec::with_capacity(4);
    for t in tris {
        let n = (t.p[1] - t.p[0]).cross(t.p[2] - t.p[0]);
        if !t.double_sided && (t.p[0] - camera.eye).dot(n) >= 0.0 {
            continue;
        }
        // Camera space: x right, y up, z along the view.
        let q = t.p.map(|p| {
            let d = p - camera.eye;
            DVec3::new(d.dot(right), d.dot(up), d.dot(forward))
        });
        clip_near(&q, &t.c, near, &mut poly);
        if poly.len() < 3 {
            continue;
        }
        let screen: Vec<(f64, f64, f64, [f32; 3])> = poly
            .iter()
            .map(|&(p, c)| {
                let x = hw + focal * p.x / p.z * hh;
                let y = hh - focal * p.y / p.z * hh;
                (x, y, 1.0 / p.z, c)
            })
            .collect();
        for k in 1..screen.len() - 1 {
            fill(
                [screen[0], screen[k], screen[k + 1]],
                w,
                h,
                &mut image,
                &mut nearness,
            );
        }
    }
    image
}

/// The part of camera-space triangle `q` at z ≥ `near`, as a polygon (0, 3 or 4 corners).
fn clip_near(q: &[DVec3; 3], c: &[[f32; 3]; 3], near: f64, out: &mut Vec<(DVec3, [f32; 3])>) {
    out.clear();
    for i in 0..3 {
        let (a, b) = (i, (i + 1) % 3);
        let (za, zb) = (q[a].z - near, q[b].z - near);
        if za >= 0.0 {
            out.push((q[a], c[a]));
        }
        if (za >= 0.0) != (zb >= 0.0) {
            let s = za / (za - zb);
            let p = q[a] + (q[b] - q[a]) * s;
            let col = std::array::from_fn(|ch| c[a][ch] + (c[b][ch] - c[a][ch]) * s as f32);
            out.push((p, col));
        }
    }
}

/// Fills one screen triangle `(x, y, 1/z, colour)`, perspective-correct, at pixel centres.
fn fill(
    v: [(f64, f64, f64, [f32; 3]); 3],
    w: usize,
    h: usize,
    image: &mut [[f32; 3]],
    nearness: &mut [f32],
) {
    let area = (v[1].0 - v[0].0) * (v[2].1 - v[0].1) - (v[2].0 - v[0].0) * (v[1].1 - v[0].1);
    if area == 0.0 || !area.is_finite() {
        return;
    }
    let (x0, x1) = (
        v.iter().map(|p| p.0).fold(f64::INFINITY, f64::min),
        v.iter().map(|p| p.0).fold(f64::NEG_INFINITY, f64::max),
    );
    let (y0, y1) = (
        v.iter().map(|p| p.1).fold(f64::INFINITY, f64::min),
        v.iter().map(|p| p.1).fold(f64::NEG_INFINITY, f64::max),
    );
    let span = |lo: f64, hi: f64, n: usize| {
        let a = (lo - 0.5).ceil().max(0.0) as usize;
        let b = ((hi - 0.5).floor() + 1.0).clamp(0.0, n as f64) as usize;
        a..b.max(a)
    };
    for y in span(y0, y1, h) {
        for x in span(x0, x1, w) {
            let (px, py) = (x as f64 + 0.5, y as f64 + 0.5);
            let b = [(1, 2), (2, 0), (0, 1)].map(|(i, j)| {
                ((v[j].0 - v[i].0) * (py - v[i].1) - (px - v[i].0) * (v[j].1 - v[i].1)) / area
            });
            if b.iter().any(|&k| k < 0.0) {
                continue;
            }
            let zinv = b[0] * v[0].2 + b[1] * v[1].2 + b[2] * v[2].2;
            let at = y * w + x;
            if zinv as f32 <= nearness[at] {
                continue;
            }
            nearness[at] = zinv as f32;
            image[at] = std::array::from_fn(|ch| {
                let sum: f64 = (0..3).map(|k| b[k] * v[k].2 * v[k].3[ch] as f64).sum();
                (sum / zinv) as f32
            });
        }
    }
}

/// Linear to sRGB, 8 bits.
fn srgb8(x: f32) -> u8 {
    let x = x.clamp(0.0, 1.0);
    let s = if x <= 0.003_130_8 {
        12.92 * x
    } else {
        1.055 * x.powf(1.0 / 2.4) - 0.055
    };
    (s * 255.0).round() as u8
}

fn encode(image: &[[f32; 3]], width: u32, height: u32) -> Result<Vec<u8>, PreviewError> {
    let mut out = Vec::new();
    let mut enc = png::Encoder::new(&mut out, width, height);
    enc.set_color(png::ColorType::Rgb);
    enc.set_depth(png::BitDepth::Eight);
    let bytes: Vec<u8> = image.iter().flat_map(|c| c.map(srgb8)).collect();
    let fail = |e: png::EncodingError| PreviewError::Baked(e.to_string());
    let mut writer = enc.write_header().map_err(fail)?;
    writer.write_image_data(&bytes).map_err(fail)?;
    writer.finish().map_err(fail)?;
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn sizes_beyond_the_limits_are_refused() {
        assert_eq!(SIDE_RANGE, format!("an integer in 1..={MAX_SIDE}"));
        assert!(check_size(512, 512).is_ok());
        for (w, h) in [(0, 10), (10, 0), (MAX_SIDE + 1, 1), (4096, 4096)] {
            assert!(check_size(w, h).is_err(), "{w} × {h}");
        }
    }

    #[test]
    fn a_triangle_across_the_near_plane_is_clipped_to_its_front() {
        let q = [
            DVec3::new(0.0, 0.0, -1.0),
            DVec3::new(1.0, 0.0, 1.0),
            DVec3::new(-1.0, 0.0, 1.0),
        ];
        let c = [[1.0; 3], [0.0; 3], [0.0; 3]];
        let mut out = Vec::new();
        clip_near(&q, &c, 0.0, &mut out);
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|(p, _)| p.z >= 0.0));
        // Halfway along the edges from the clipped corner: half its colour.
        assert_eq!(out[0].1, [0.5; 3]);
        clip_near(&q.map(|p| p - DVec3::Z * 5.0), &c, 0.0, &mut out);
        assert!(out.is_empty());
    }
}
