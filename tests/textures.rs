//! Textured reflectance and emission: a floor with a checker texture against the same floor
//! cut into the checker's squares by geometry, element reflectances against the exact area
//! fractions of the texels under them, and the rules of `scene::texture` (sRGB, sampler wrap,
//! texCoord sets, `KHR_texture_transform`, `COLOR_0`, metallic-roughness, emissive maps).

mod common;

use common::{node_mean, solve_glb};
use hemibake::gltf_writer::{add_material, GltfBuilder};
use hemibake::scene::texture::srgb_to_linear;
use serde_json::{json, Value};

/// The checker's two sRGB-encoded values, and its squares per side (5: their edges do not
/// fall on the elements' 1/32 grid, so textured elements straddle them).
const DARK: u8 = 90;
const LIGHT: u8 = 220;
const SQUARES: usize = 5;
/// Texels per side of the checker image.
const TEXELS: usize = 60;

fn linear(v: u8) -> f64 {
    srgb_to_linear(v as f64 / 255.0)
}

/// The checker as an RGB PNG: square (i, j) (i along u, j along v, v down the image) is
/// light when i + j is even.
fn checker_png() -> Vec<u8> {
    let mut img = image::RgbImage::new(TEXELS as u32, TEXELS as u32);
    for (x, y, p) in img.enumerate_pixels_mut() {
        let (i, j) = (x as usize * SQUARES / TEXELS, y as usize * SQUARES / TEXELS);
        let v = if (i + j) % 2 == 0 { LIGHT } else { DARK };
        *p = image::Rgb([v, v, v]);
    }
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .unwrap();
    out
}

/// An accessor of VEC2 floats.
fn add_vec2(b: &mut GltfBuilder, data: &[[f32; 2]]) -> usize {
    add_floats(b, data, "VEC2")
}

/// An accessor of `N`-component floats of glTF type `kind`.
fn add_floats<const N: usize>(b: &mut GltfBuilder, data: &[[f32; N]], kind: &str) -> usize {
    let bytes: Vec<u8> = data
        .iter()
        .flat_map(|p| p.iter().flat_map(|c| c.to_le_bytes()))
        .collect();
    let view = b.add_view(&bytes, Some(34962));
    b.push(
        "accessors",
        json!({"bufferView": view, "componentType": 5126, "count": data.len(), "type": kind}),
    )
}

/// A quad primitive: corners `c` (clockwise seen from its front), with `uv` at them.
fn quad(
    b: &mut GltfBuilder,
    c: [[f32; 3]; 4],
    uv: Option<[[f32; 2]; 4]>,
    material: usize,
) -> Value {
    let pos = b.add_vec3(&c);
    let idx = b.add_indices(&[0, 2, 1, 0, 3, 2]);
    let mut attributes = json!({"POSITION": pos});
    if let Some(uv) = uv {
        attributes["TEXCOORD_0"] = json!(add_vec2(b, &uv));
    }
    json!({"attributes": attributes, "indices": idx, "material": material})
}

/// A closed 1 m box (walls, ceiling, a light panel under the ceiling) around the floor that
/// `floor` adds (its primitives, in node "floor").
fn room(floor: impl FnOnce(&mut GltfBuilder) -> Vec<Value>) -> Vec<u8> {
    let mut b = GltfBuilder::new("hemibake tests");
    let white = add_material(&mut b, "white", [0.7; 3], [0.0; 3], false);
    let red = add_material(&mut b, "red", [0.6, 0.1, 0.1], [0.0; 3], false);
    let light = add_material(&mut b, "light", [0.0; 3], [12.0; 3], false);
    let floor_prims = floor(&mut b);
    let mut nodes = Vec::new();
    let mut node = |b: &mut GltfBuilder, name: &str, prims: Vec<Value>| {
        let mesh = b.push("meshes", json!({"primitives": prims}));
        nodes.push(b.push("nodes", json!({"name": name, "mesh": mesh})));
    };
    node(&mut b, "floor", floor_prims);
    let walls: [(&str, [[f32; 3]; 4], usize); 5] = [
        (
            "ceiling",
            [[0., 1., 0.], [0., 1., 1.], [1., 1., 1.], [1., 1., 0.]],
            white,
        ),
        (
            "back",
            [[0., 0., 0.], [0., 1., 0.], [1., 1., 0.], [1., 0., 0.]],
            white,
        ),
        (
            "front",
            [[0., 0., 1.], [1., 0., 1.], [1., 1., 1.], [0., 1., 1.]],
            white,
        ),
        (
            "left",
            [[0., 0., 0.], [0., 0., 1.], [0., 1., 1.], [0., 1., 0.]],
            red,
        ),
        (
            "right",
            [[1., 0., 0.], [1., 1., 0.], [1., 1., 1.], [1., 0., 1.]],
            white,
        ),
    ];
    for (name, c, m) in walls {
        let p = quad(&mut b, c, None, m);
        node(&mut b, name, vec![p]);
    }
    let y = 0.99;
    let p = quad(
        &mut b,
        [
            [0.35, y, 0.35],
            [0.35, y, 0.65],
            [0.65, y, 0.65],
            [0.65, y, 0.35],
        ],
        None,
        light,
    );
    node(&mut b, "light", vec![p]);
    b.set_scene(&nodes);
    b.to_glb()
}

/// The floor corners (y = 0, facing up) and the UVs that put the image on it: u along x, v
/// along z.
const FLOOR: [[f32; 3]; 4] = [[0., 0., 0.], [1., 0., 0.], [1., 0., 1.], [0., 0., 1.]];
const FLOOR_UV: [[f32; 2]; 4] = [[0., 0.], [1., 0.], [1., 1.], [0., 1.]];

fn add_checker_texture(b: &mut GltfBuilder, sampler: Value) -> usize {
    let png = checker_png();
    let view = b.add_view(&png, None);
    let image = b.push(
        "images",
        json!({"bufferView": view, "mimeType": "image/png"}),
    );
    let sampler = b.push("samplers", sampler);
    b.push("textures", json!({"source": image, "sampler": sampler}))
}

/// The textured floor: one quad, one material whose base colour is the checker.
fn textured_room(sampler: Value) -> Vec<u8> {
    room(|b| {
        let tex = add_checker_texture(b, sampler);
        let m = b.push(
            "materials",
            json!({"name": "checker", "pbrMetallicRoughness": {
                "baseColorTexture": {"index": tex}, "metallicFactor": 0.0}}),
        );
        vec![quad(b, FLOOR, Some(FLOOR_UV), m)]
    })
}

/// The same floor cut by geometry: one quad per checker square, in two materials of the
/// squares' linear reflectances.
fn split_room() -> Vec<u8> {
    room(|b| {
        let light = add_material(b, "light-square", [linear(LIGHT); 3], [0.0; 3], false);
        let dark = add_material(b, "dark-square", [linear(DARK); 3], [0.0; 3], false);
        let s = 1.0 / SQUARES as f32;
        let mut prims = Vec::new();
        for i in 0..SQUARES {
            for j in 0..SQUARES {
                let (x, z) = (i as f32 * s, j as f32 * s);
                let c = [
                    [x, 0., z],
                    [x + s, 0., z],
                    [x + s, 0., z + s],
                    [x, 0., z + s],
                ];
                let m = if (i + j) % 2 == 0 { light } else { dark };
                prims.push(quad(b, c, None, m));
            }
        }
        prims
    })
}

const NODES: [&str; 6] = ["floor", "ceiling", "back", "front", "left", "right"];

#[test]
fn a_checker_textured_floor_lights_the_room_as_the_same_floor_cut_by_geometry() {
    let params = [("quality", "medium")];
    let (ts, tsolved) = solve_glb(&textured_room(json!({})), &params);
    let (gs, gsolved) = solve_glb(&split_room(), &params);
    assert!(
        !ts.warnings.iter().any(|w| w.contains("texture")),
        "{:?}",
        ts.warnings
    );
    let mut worst = 0.0f64;
    for name in NODES {
        let t = node_mean(&ts, &tsolved, name);
        let g = node_mean(&gs, &gsolved, name);
        for c in 0..3 {
            let rel = (t[c] - g[c]).abs() / g[c];
            worst = worst.max(rel);
            assert!(
                rel < 0.01,
                "{name}[{c}]: textured {} vs split {} ({rel:.4})",
                t[c],
                g[c]
            );
        }
    }
    eprintln!(
        "textured vs split floor: worst node-mean difference {:.4}%",
        100.0 * worst
    );
}

/// Area of the part of triangle `t` (UV) inside the square `[x0, x1] × [y0, y1]`, by
/// Sutherland–Hodgman clipping.
fn clipped_area(t: &[[f64; 2]; 3], x0: f64, x1: f64, y0: f64, y1: f64) -> f64 {
    let mut poly: Vec<[f64; 2]> = t.to_vec();
    let planes: [(usize, f64, bool); 4] =
        [(0, x0, true), (0, x1, false), (1, y0, true), (1, y1, false)];
    for (axis, at, keep_above) in planes {
        let inside = |p: &[f64; 2]| {
            if keep_above {
                p[axis] >= at
            } else {
                p[axis] <= at
            }
        };
        let mut out = Vec::new();
        for k in 0..poly.len() {
            let (a, b) = (poly[k], poly[(k + 1) % poly.len()]);
            if inside(&a) {
                out.push(a);
            }
            if inside(&a) != inside(&b) {
                let s = (at - a[axis]) / (b[axis] - a[axis]);
                out.push([a[0] + s * (b[0] - a[0]), a[1] + s * (b[1] - a[1])]);
            }
        }
        poly = out;
        if poly.is_empty() {
            return 0.0;
        }
    }
    let n = poly.len();
    0.5 * (0..n)
        .map(|k| {
            let (a, b) = (poly[k], poly[(k + 1) % n]);
            a[0] * b[1] - b[0] * a[1]
        })
        .sum::<f64>()
        .abs()
}

/// The floor's material's mean over each element against the exact area fractions of light
/// and dark squares under the element's UV footprint, through `transform` (offset,
/// rotation, scale of `KHR_texture_transform`; v = z, u = x on this floor). Returns the
/// elements checked and how many straddle a square edge.
fn elements_reflect_the_texels_under_them(
    transform: Option<([f64; 2], f64, [f64; 2])>,
) -> (usize, usize) {
    // NEAREST: the texture is its squares exactly, so the exact mean over an element is the
    // area fractions of light and dark squares under it. REPEAT wraps a transformed UV.
    let glb = room(|b| {
        let tex = add_checker_texture(b, json!({"magFilter": 9728}));
        let mut info = json!({"index": tex});
        if let Some((offset, rotation, scale)) = transform {
            info["extensions"] = json!({"KHR_texture_transform": {
                "offset": offset, "rotation": rotation, "scale": scale}});
            b.use_extension("KHR_texture_transform");
        }
        let m = b.push(
            "materials",
            json!({"name": "checker", "pbrMetallicRoughness": {
                "baseColorTexture": info, "metallicFactor": 0.0}}),
        );
        vec![quad(b, FLOOR, Some(FLOOR_UV), m)]
    });
    let (offset, rotation, scale) = transform.unwrap_or(([0.0; 2], 0.0, [1.0; 2]));
    // The extension's T · R · S, with R = [[cos, sin], [−sin, cos]] (its example's sense).
    let (sn, cs) = rotation.sin_cos();
    let map = |u: f64, v: f64| {
        let (u, v) = (u * scale[0], v * scale[1]);
        [cs * u + sn * v + offset[0], -sn * u + cs * v + offset[1]]
    };
    let (scene, solved) = solve_glb(&glb, &[("quality", "medium")]);
    let mesh = &solved.mesh;
    let mut checked = 0;
    let mut mixed = 0;
    for (i, e) in mesh.elements.iter().enumerate() {
        let t = &scene.triangles[e.triangle as usize];
        if scene.surfaces[t.surface as usize].node_name != "floor" {
            continue;
        }
        let (mut light, mut area) = (0.0, 0.0);
        for f in e.faces() {
            let uv = mesh.face_corners(f).map(|p| map(p.x, p.z));
            let s = 1.0 / SQUARES as f64;
            let lo =
                |k: usize| (uv.iter().map(|p| p[k]).fold(f64::MAX, f64::min) / s).floor() as i64;
            let hi =
                |k: usize| (uv.iter().map(|p| p[k]).fold(f64::MIN, f64::max) / s).ceil() as i64;
            for a in lo(0)..hi(0) {
                for b in lo(1)..hi(1) {
                    let (x, y) = (a as f64 * s, b as f64 * s);
                    let part = clipped_area(&uv, x, x + s, y, y + s);
                    let n = SQUARES as i64;
                    if (a.rem_euclid(n) + b.rem_euclid(n)) % 2 == 0 {
                        light += part;
                    }
                    area += part;
                }
            }
        }
        let fraction = light / area;
        let want = fraction * linear(LIGHT) + (1.0 - fraction) * linear(DARK);
        let got = mesh.element_look(&scene, i).0;
        assert!(
            (got[0] - want).abs() < 0.01 * want,
            "element {i}: {got:?} vs the texels' {want} (light fraction {fraction})"
        );
        checked += 1;
        mixed += usize::from(fraction > 0.01 && fraction < 0.99);
    }
    (checked, mixed)
}

#[test]
fn each_floor_element_reflects_the_texels_under_it() {
    let (checked, _) = elements_reflect_the_texels_under_them(None);
    assert!(checked > 50, "{checked} floor elements");
    // Shifted, turned and scaled, the squares' edges cross elements: the mean is tested on
    // mixed elements, not only on pure ones.
    let (checked, mixed) =
        elements_reflect_the_texels_under_them(Some(([0.1, 0.37], 0.4, [1.3, 0.8])));
    eprintln!("{checked} floor elements, {mixed} across square edges");
    assert!(
        mixed > checked / 10,
        "{mixed} of {checked} straddle an edge"
    );
}

/// An 8 × 8 image whose left half is `left` and right half `right`, PNG- or JPEG-encoded.
fn halves(left: [u8; 3], right: [u8; 3], format: image::ImageFormat) -> Vec<u8> {
    let img = image::RgbImage::from_fn(8, 8, |x, _| image::Rgb(if x < 4 { left } else { right }));
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), format)
        .unwrap();
    out
}

fn uniform(rgb: [u8; 3]) -> (Vec<u8>, &'static str) {
    (halves(rgb, rgb, image::ImageFormat::Png), "image/png")
}

/// One unit quad facing +z (corners (0,0), (1,0), (1,1), (0,1)), with `images` (bytes,
/// mimeType) as textures 0, 1, … sampled by `sampler`, `material` as materials[0], and the
/// attributes `attributes` adds.
fn one_quad(
    images: &[(Vec<u8>, &str)],
    sampler: Value,
    material: Value,
    attributes: impl FnOnce(&mut GltfBuilder) -> Vec<(&'static str, usize)>,
) -> Vec<u8> {
    let mut b = GltfBuilder::new("hemibake tests");
    let sampler = b.push("samplers", sampler);
    for (bytes, mime) in images {
        let view = b.add_view(bytes, None);
        let image = b.push("images", json!({"bufferView": view, "mimeType": mime}));
        b.push("textures", json!({"source": image, "sampler": sampler}));
    }
    b.push("materials", material);
    let pos = b.add_vec3(&[[0., 0., 0.], [1., 0., 0.], [1., 1., 0.], [0., 1., 0.]]);
    let idx = b.add_indices(&[0, 1, 2, 0, 2, 3]);
    let mut attrs = json!({"POSITION": pos});
    for (name, v) in attributes(&mut b) {
        attrs[name] = json!(v);
    }
    let mesh = b.push(
        "meshes",
        json!({"primitives": [{"attributes": attrs, "indices": idx, "material": 0}]}),
    );
    let n = b.push("nodes", json!({"name": "quad", "mesh": mesh}));
    b.set_scene(&[n]);
    b.to_glb()
}

/// The mean reflectance and emission over the quad's first triangle.
fn quad_look(scene: &hemibake::scene::Scene) -> ([f64; 3], [f64; 3]) {
    scene.look(0, &scene.triangles[0].vertices)
}

fn import(glb: &[u8]) -> hemibake::scene::Scene {
    hemibake::scene::import(glb, &Default::default()).unwrap()
}

#[test]
fn base_colour_times_vertex_colour_times_one_minus_metallic_on_the_texcoord_set_named() {
    // Texture 0: base colour (sRGB), left half A, right half B; texture 1: metallic-roughness,
    // blue = metallic (linear).
    let (a, bb) = ([200u8, 100, 50], [10u8, 240, 30]);
    let images = [
        (halves(a, bb, image::ImageFormat::Png), "image/png"),
        uniform([0, 255, 102]),
    ];
    let material = json!({"pbrMetallicRoughness": {
        "baseColorFactor": [0.9, 0.8, 1.0, 1.0],
        "baseColorTexture": {"index": 0, "texCoord": 1},
        "metallicFactor": 0.5,
        "metallicRoughnessTexture": {"index": 1, "texCoord": 1}}});
    let glb = one_quad(&images, json!({}), material, |b| {
        // Set 1 puts the quad on the left half; set 0, which must not be read, on the right.
        let uv0 = add_vec2(b, &[[0.5, 0.], [1., 0.], [1., 1.], [0.5, 1.]]);
        let uv1 = add_vec2(b, &[[0., 0.], [0.5, 0.], [0.5, 1.], [0., 1.]]);
        let color = add_floats(b, &[[1.0, 0.5, 0.25, 0.3]; 4], "VEC4");
        vec![("TEXCOORD_0", uv0), ("TEXCOORD_1", uv1), ("COLOR_0", color)]
    });
    let scene = import(&glb);
    let (rho, emission) = quad_look(&scene);
    let base = a.map(linear);
    let factor = [0.9, 0.8, 1.0];
    let color = [1.0, 0.5, 0.25];
    let metal = 102.0 / 255.0; // linear: not decoded
    for c in 0..3 {
        let want = factor[c] * base[c] * color[c] * (1.0 - 0.5 * metal);
        assert!(
            (rho[c] - want).abs() < 1e-6,
            "channel {c}: {} vs {want}",
            rho[c]
        );
    }
    assert_eq!(emission, [0.0; 3]);
    assert!(scene.warnings.is_empty(), "{:?}", scene.warnings);
    // A coloured texture on grey factors is colour for the plan.
    assert!(hemibake::plan::analyse(&scene, false).effects.colour);
}

#[test]
fn emission_is_factor_times_strength_times_the_emissive_texture() {
    let material = json!({
        "emissiveFactor": [1.0, 0.5, 1.0],
        "emissiveTexture": {"index": 0},
        "extensions": {"KHR_materials_emissive_strength": {"emissiveStrength": 5.0}},
        "pbrMetallicRoughness": {"metallicFactor": 0.0}});
    let glb = one_quad(&[uniform([128, 64, 255])], json!({}), material, |b| {
        vec![(
            "TEXCOORD_0",
            add_vec2(b, &[[0., 0.], [1., 0.], [1., 1.], [0., 1.]]),
        )]
    });
    let scene = import(&glb);
    let (_, emission) = quad_look(&scene);
    let want = [5.0 * linear(128), 2.5 * linear(64), 5.0 * linear(255)];
    for c in 0..3 {
        assert!(
            (emission[c] - want[c]).abs() < 1e-6,
            "{emission:?} vs {want:?}"
        );
    }
}

#[test]
fn wrap_modes_and_the_texture_transform_choose_the_texels_read() {
    let (a, b) = ([255u8, 0, 0], [0u8, 0, 255]);
    let images = [(halves(a, b, image::ImageFormat::Png), "image/png")];
    let material = json!({"pbrMetallicRoughness": {
        "baseColorTexture": {"index": 0}, "metallicFactor": 0.0}});
    // UVs in [1.0, 1.5] × [0, 1]: REPEAT reads the left half, CLAMP_TO_EDGE the right edge
    // texels, MIRRORED_REPEAT the right half.
    let uv = [[1., 0.], [1.5, 0.], [1.5, 1.], [1., 1.]];
    for (wrap, want) in [(10497, a), (33071, b), (33648, b)] {
        let glb = one_quad(
            &images,
            json!({"wrapS": wrap, "wrapT": wrap}),
            material.clone(),
            |b| vec![("TEXCOORD_0", add_vec2(b, &uv))],
        );
        let (rho, _) = quad_look(&import(&glb));
        let want = want.map(linear);
        for c in 0..3 {
            assert!(
                (rho[c] - want[c]).abs() < 1e-6,
                "wrap {wrap}: {rho:?} vs {want:?}"
            );
        }
    }
    // KHR_texture_transform: offset −0.5 in u takes [0.5, 1] × [0, 1] to the left half.
    let glb = one_quad(
        &images,
        json!({}),
        json!({"pbrMetallicRoughness": {"metallicFactor": 0.0,
        "baseColorTexture": {"index": 0, "extensions": {"KHR_texture_transform": {
            "offset": [-0.5, 0.0]}}}}}),
        |b| {
            vec![(
                "TEXCOORD_0",
                add_vec2(b, &[[0.5, 0.], [1., 0.], [1., 1.], [0.5, 1.]]),
            )]
        },
    );
    let (rho, _) = quad_look(&import(&glb));
    assert!(
        (rho[0] - 1.0).abs() < 1e-6 && rho[2].abs() < 1e-6,
        "{rho:?}"
    );
}

#[test]
fn jpeg_textures_decode() {
    let jpeg = halves([180, 180, 180], [180, 180, 180], image::ImageFormat::Jpeg);
    let glb = one_quad(
        &[(jpeg, "image/jpeg")],
        json!({}),
        json!({"pbrMetallicRoughness": {
        "baseColorTexture": {"index": 0}, "metallicFactor": 0.0}}),
        |b| {
            vec![(
                "TEXCOORD_0",
                add_vec2(b, &[[0., 0.], [1., 0.], [1., 1.], [0., 1.]]),
            )]
        },
    );
    let (rho, _) = quad_look(&import(&glb));
    // A uniform JPEG decodes to within a code value or two.
    assert!((rho[0] - linear(180)).abs() < 0.01, "{rho:?}");
}

#[test]
fn what_cannot_be_decoded_warns_and_keeps_the_factor_but_a_broken_image_is_named() {
    let material = json!({"pbrMetallicRoughness": {"baseColorFactor": [0.5, 0.5, 0.5, 1.0],
        "baseColorTexture": {"index": 0}, "metallicFactor": 0.0}});
    let uv = |b: &mut GltfBuilder| {
        vec![(
            "TEXCOORD_0",
            add_vec2(b, &[[0., 0.], [1., 0.], [1., 1.], [0., 1.]]),
        )]
    };
    // A KTX2 container (its magic), which hemibake does not decode.
    let ktx2 = b"\xABKTX 20\xBB\r\n\x1A\n"
        .iter()
        .copied()
        .chain([0; 64])
        .collect::<Vec<u8>>();
    let scene = import(&one_quad(
        &[(ktx2, "image/ktx2")],
        json!({}),
        material.clone(),
        uv,
    ));
    assert_eq!(quad_look(&scene).0, [0.5; 3]);
    assert!(
        scene
            .warnings
            .iter()
            .any(|w| w.contains("images[0]") && w.contains("PNG and JPEG")),
        "{:?}",
        scene.warnings
    );
    // No TEXCOORD_0: the factor alone, said.
    let scene = import(&one_quad(
        &[uniform([0, 0, 0])],
        json!({}),
        material.clone(),
        |_| Vec::new(),
    ));
    assert_eq!(quad_look(&scene).0, [0.5; 3]);
    assert!(
        scene.warnings.iter().any(|w| w.contains("TEXCOORD_0")),
        "{:?}",
        scene.warnings
    );
    // A PNG whose data is broken: an error naming the image.
    let mut png = halves([1, 2, 3], [4, 5, 6], image::ImageFormat::Png);
    let n = png.len();
    png[40..n - 12].fill(0x5a);
    let e = hemibake::scene::import(
        &one_quad(&[(png, "image/png")], json!({}), material.clone(), uv),
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("images[0]: cannot"), "{e}");
    // A header that claims 100000 × 100000 texels: refused before any is decoded.
    let mut png = halves([1, 2, 3], [4, 5, 6], image::ImageFormat::Png);
    png[16..20].copy_from_slice(&100_000u32.to_be_bytes());
    png[20..24].copy_from_slice(&100_000u32.to_be_bytes());
    // IHDR's CRC covers its type and data (bytes 12..29), stored at 29..33.
    let crc = common::crc32(&png[12..29]);
    png[29..33].copy_from_slice(&crc.to_be_bytes());
    let e = hemibake::scene::import(
        &one_quad(&[(png, "image/png")], json!({}), material, uv),
        &Default::default(),
    )
    .unwrap_err()
    .to_string();
    assert!(e.starts_with("images[0]: 100000 × 100000 texels"), "{e}");
}

/// Khronos' TextureCoordinateTest (its materials made dielectric: as published they keep
/// glTF's default metallicFactor 1 and reflect nothing diffusely): every triangle's look
/// against an independent reading: UVs through the `gltf` crate's reader, the PNG through
/// `image`, sRGB decoded here, and the mean taken by point sampling 300 × 300 nearest texels
/// over the triangle, not by clipping.
#[test]
fn the_khronos_texture_coordinate_test_reads_as_an_independent_sampler_reads_it() {
    use base64::Engine;
    let bytes = std::fs::read("tests/data/khronos/TextureCoordinateTest.gltf").unwrap();
    let mut doc: Value = serde_json::from_slice(&bytes).unwrap();
    for m in doc["materials"].as_array_mut().unwrap() {
        m["pbrMetallicRoughness"]["metallicFactor"] = json!(0.0);
    }
    let bytes = serde_json::to_vec(&doc).unwrap();
    let scene = import(&bytes);
    assert!(
        scene.warnings.iter().all(|w| !w.contains("factor alone")),
        "{:?}",
        scene.warnings
    );

    let g = gltf::Gltf::from_slice(&bytes).unwrap();
    let data = |uri: &str| {
        base64::engine::general_purpose::STANDARD
            .decode(uri.split_once(',').unwrap().1)
            .unwrap()
    };
    let buffers: Vec<Vec<u8>> = g
        .buffers()
        .map(|b| match b.source() {
            gltf::buffer::Source::Uri(uri) => data(uri),
            gltf::buffer::Source::Bin => unreachable!(),
        })
        .collect();
    let png = match g.images().next().unwrap().source() {
        gltf::image::Source::Uri { uri, .. } => data(uri),
        gltf::image::Source::View { .. } => unreachable!(),
    };
    let img = image::load_from_memory(&png).unwrap().to_rgb8();
    let (w, h) = img.dimensions();
    let texel = |u: f64, v: f64| {
        // REPEAT, nearest.
        let x = ((u * w as f64).floor() as i64).rem_euclid(w as i64) as u32;
        let y = ((v * h as f64).floor() as i64).rem_euclid(h as i64) as u32;
        img.get_pixel(x, y).0.map(linear)
    };
    let mut checked = 0;
    for (t, tri) in scene.triangles.iter().enumerate() {
        let s = &scene.surfaces[tri.surface as usize];
        let prim = g
            .meshes()
            .nth(s.mesh)
            .unwrap()
            .primitives()
            .nth(s.primitive)
            .unwrap();
        let material = prim.material();
        let pbr = material.pbr_metallic_roughness();
        let factor = pbr.base_color_factor();
        let r = prim.reader(|b| Some(&buffers[b.index()]));
        let Some(uvs) = r.read_tex_coords(0) else {
            continue;
        };
        let uvs: Vec<[f32; 2]> = uvs.into_f32().collect();
        let idx: Vec<u32> = r.read_indices().unwrap().into_u32().collect();
        let corner = |k: usize| uvs[idx[3 * tri.index as usize + k] as usize].map(f64::from);
        let (a, mut b, mut c) = (corner(0), corner(1), corner(2));
        if s.mirrored {
            std::mem::swap(&mut b, &mut c);
        }
        let n = 300;
        let mut sum = [0.0; 3];
        let mut count = 0.0;
        for i in 0..n {
            for j in 0..n - i {
                let (wb, wc) = (
                    (i as f64 + 1.0 / 3.0) / n as f64,
                    (j as f64 + 1.0 / 3.0) / n as f64,
                );
                let wa = 1.0 - wb - wc;
                let t = texel(
                    wa * a[0] + wb * b[0] + wc * c[0],
                    wa * a[1] + wb * b[1] + wc * c[1],
                );
                for k in 0..3 {
                    sum[k] += t[k];
                }
                count += 1.0;
            }
        }
        let want: [f64; 3] = std::array::from_fn(|k| factor[k] as f64 * sum[k] / count);
        let got = scene.look(t, &tri.vertices).0;
        for k in 0..3 {
            assert!(
                (got[k] - want[k]).abs() <= 0.01 * want[k].max(0.02),
                "triangle {t} ({}): {got:?} vs {want:?}",
                s.node_name
            );
        }
        checked += 1;
    }
    assert!(checked >= 8, "{checked} textured triangles");
}

/// `inspect` lists the textures each material reads, as decoded.
#[test]
fn inspect_reports_the_maps_of_each_material() {
    let glb = one_quad(
        &[uniform([10, 20, 30])],
        json!({}),
        json!({"pbrMetallicRoughness": {
        "baseColorTexture": {"index": 0, "texCoord": 1}, "metallicFactor": 0.0}}),
        |b| {
            let uv = add_vec2(b, &[[0., 0.], [1., 0.], [1., 1.], [0., 1.]]);
            vec![("TEXCOORD_0", uv), ("TEXCOORD_1", uv)]
        },
    );
    let scene = import(&glb);
    let params = hemibake::params::RawParams::default()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let mesh = hemibake::mesh::subdivide(&scene, &params.mesh).unwrap();
    let report = serde_json::to_value(hemibake::inspect::report(&scene, &mesh, false)).unwrap();
    assert_eq!(
        report["scene"]["materials"][0]["maps"],
        json!([{"map": "baseColorTexture", "texels": [8, 8], "tex_coord": 1}])
    );
    let text = hemibake::inspect::report(&scene, &mesh, false).to_string();
    assert!(
        text.contains("× baseColorTexture 8×8 on TEXCOORD_1"),
        "{text}"
    );
}

/// The baked file keeps a textured surface's texture: its primitive carries `TEXCOORD_0` under
/// an unlit material with the base colour factor and texture, and `COLOR_0` the light alone,
/// so that what a viewer shows (factor × texture × `COLOR_0`) is the radiosity × exposure:
/// over the floor, its mean is the mean of `_RADIOSITY` × exposure within 1%, and it shows
/// the checker (light squares brighter than dark ones by about their reflectances' ratio).
#[test]
fn the_baked_file_keeps_the_texture_and_colour_carries_the_light() {
    let glb = textured_room(json!({"magFilter": 9728}));
    let scene = import(&glb);
    let params = hemibake::params::RawParams::from_pairs([("quality", "draft")])
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let solved = hemibake::solver::solve(&scene, &params, &Default::default()).unwrap();
    let baked = hemibake::bake::bake_glb(&scene, &params, &solved);
    let (json, bin) = common::glb_chunks(&baked);
    let doc: Value = serde_json::from_slice(json).unwrap();
    let exposure = doc["asset"]["extras"]["hemibake"]["exposure"]
        .as_f64()
        .unwrap();
    let view = |v: usize| {
        let v = &doc["bufferViews"][v];
        let at = v["byteOffset"].as_u64().unwrap_or(0) as usize;
        &bin[at..at + v["byteLength"].as_u64().unwrap() as usize]
    };
    let floats = |a: usize| -> Vec<f32> {
        let acc = &doc["accessors"][a];
        assert_eq!(acc["componentType"], 5126);
        view(acc["bufferView"].as_u64().unwrap() as usize)
            .chunks_exact(4)
            .map(|b| f32::from_le_bytes(b.try_into().unwrap()))
            .collect()
    };
    let floor = doc["nodes"]
        .as_array()
        .unwrap()
        .iter()
        .find(|n| n["name"] == "floor")
        .unwrap();
    let prim = &doc["meshes"][floor["mesh"].as_u64().unwrap() as usize]["primitives"][0];
    let attr = |name: &str| prim["attributes"][name].as_u64().unwrap() as usize;
    let (colour, uv, raw) = (
        floats(attr("COLOR_0")),
        floats(attr("TEXCOORD_0")),
        floats(attr("_RADIOSITY")),
    );
    let pos = floats(attr("POSITION"));
    let idx_acc = &doc["accessors"][prim["indices"].as_u64().unwrap() as usize];
    let idx: Vec<u32> = view(idx_acc["bufferView"].as_u64().unwrap() as usize)
        .chunks_exact(4)
        .map(|b| u32::from_le_bytes(b.try_into().unwrap()))
        .collect();
    let material = &doc["materials"][prim["material"].as_u64().unwrap() as usize];
    assert!(material["extensions"]["KHR_materials_unlit"].is_object());
    let pbr = &material["pbrMetallicRoughness"];
    // The input's own material (its factor by default white), made unlit.
    let factor = pbr["baseColorFactor"][0].as_f64().unwrap_or(1.0);
    let texture = &doc["textures"][pbr["baseColorTexture"]["index"].as_u64().unwrap() as usize];
    let image = &doc["images"][texture["source"].as_u64().unwrap() as usize];
    assert_eq!(image["mimeType"], "image/png");
    let png = image::load_from_memory(view(image["bufferView"].as_u64().unwrap() as usize))
        .unwrap()
        .to_rgb8();
    let (w, h) = png.dimensions();
    assert_eq!((w, h), (TEXELS as u32, TEXELS as u32));
    // Over each baked triangle, point by point: factor × texture × colour / exposure against
    // the interpolated radiosity, area-weighted.
    let (mut shown, mut radiance, mut area) = (0.0, 0.0, 0.0);
    let (mut light_sq, mut dark_sq) = ((0.0, 0.0), (0.0, 0.0));
    for t in idx.chunks_exact(3) {
        let v = |k: usize, data: &[f32], n: usize| -> Vec<f64> {
            (0..n).map(|c| data[t[k] as usize * n + c] as f64).collect()
        };
        let p: Vec<Vec<f64>> = (0..3).map(|k| v(k, &pos, 3)).collect();
        let e1 = [p[1][0] - p[0][0], p[1][2] - p[0][2]];
        let e2 = [p[2][0] - p[0][0], p[2][2] - p[0][2]];
        let a = 0.5 * (e1[0] * e2[1] - e1[1] * e2[0]).abs();
        let n = 6;
        for i in 0..n {
            for j in 0..n - i {
                let (wb, wc) = (
                    (i as f64 + 1.0 / 3.0) / n as f64,
                    (j as f64 + 1.0 / 3.0) / n as f64,
                );
                let wt = [1.0 - wb - wc, wb, wc];
                let lerp = |data: &[f32], n: usize, c: usize| -> f64 {
                    (0..3).map(|k| wt[k] * v(k, data, n)[c]).sum()
                };
                let (u, vv) = (lerp(&uv, 2, 0), lerp(&uv, 2, 1));
                let x = ((u * w as f64).floor() as i64).rem_euclid(w as i64) as u32;
                let y = ((vv * h as f64).floor() as i64).rem_euclid(h as i64) as u32;
                let tex = srgb_to_linear(png.get_pixel(x, y).0[0] as f64 / 255.0);
                let s = factor * tex * lerp(&colour, 3, 0) / exposure;
                let weight = a / (n * (n + 1) / 2) as f64;
                shown += weight * s;
                radiance += weight * lerp(&raw, 3, 0);
                area += weight;
                let sq = if (tex - linear(LIGHT)).abs() < 0.01 {
                    &mut light_sq
                } else {
                    &mut dark_sq
                };
                sq.0 += weight * s;
                sq.1 += weight;
            }
        }
    }
    let (shown, radiance) = (shown / area, radiance / area);
    eprintln!("floor: shown {shown:.5}, radiosity {radiance:.5}");
    assert!(
        (shown - radiance).abs() < 0.01 * radiance,
        "shown {shown} vs radiosity {radiance}"
    );
    let contrast = (light_sq.0 / light_sq.1) / (dark_sq.0 / dark_sq.1);
    let want = linear(LIGHT) / linear(DARK);
    assert!(
        (contrast / want - 1.0).abs() < 0.2,
        "contrast {contrast} vs {want}"
    );
}
