//! What textures cost a bake: the same scene baked with plain materials and with every
//! material's base colour textured, side by side.
//!
//! `cargo run --release --example texture_cost -- [cornell|hall[:D]] [texels] [k=v ...]`
//! rebuilds the scene as one triangle soup per surface, gives every triangle texture
//! coordinates by planar projection (one tile per 0.5 m along the two axes its normal is
//! furthest from) and, in the textured copy, a `texels × texels` checker (512 by default,
//! REPEAT) as every material's `baseColorTexture`, then imports and bakes both with the given
//! parameters (`quality=medium` by default) and prints the times (import, bake, and of the
//! bake what the elements' textured means took), the shots, and the overhead, each the best of
//! three runs. The textured
//! copy reflects less (the checker's mean is below 1), so its shot count may differ: the
//! element-look column is the cost of the texture averaging itself. Each is also written as
//! a lightmapped file (`output = lightmap`, from the same solve): the lightmap column is what
//! that file takes instead of the vertex-coloured one.

use std::time::Instant;

use hemibake::gltf_writer::{add_material, GltfBuilder};
use hemibake::params::RawParams;
use hemibake::scene::{import, ImportLimits, Scene};
use hemibake::solver::solve;
use serde_json::json;

fn checker_png(texels: u32) -> Vec<u8> {
    let img = image::RgbImage::from_fn(texels, texels, |x, y| {
        let v = if (x * 8 / texels + y * 8 / texels).is_multiple_of(2) {
            255
        } else {
            200
        };
        image::Rgb([v, v, v])
    });
    let mut out = Vec::new();
    img.write_to(&mut std::io::Cursor::new(&mut out), image::ImageFormat::Png)
        .expect("PNG encodes");
    out
}

/// `scene` as a GLB: one node and mesh per surface, its triangles with planar UVs, each
/// material plain or with `texture` (PNG bytes) as its base colour.
fn rebuild(scene: &Scene, texture: Option<&[u8]>) -> Vec<u8> {
    let mut b = GltfBuilder::new("hemibake texture_cost");
    let tex = texture.map(|png| {
        let view = b.add_view(png, None);
        let image = b.push(
            "images",
            json!({"bufferView": view, "mimeType": "image/png"}),
        );
        b.push("textures", json!({"source": image}))
    });
    for m in &scene.materials {
        let i = add_material(&mut b, "m", m.reflectance, m.emission, m.double_sided);
        if let Some(t) = tex {
            b.json_mut()["materials"][i]["pbrMetallicRoughness"]["baseColorTexture"] =
                json!({"index": t});
        }
    }
    let mut nodes = Vec::new();
    for (s, surface) in scene.surfaces.iter().enumerate() {
        let tris: Vec<_> = scene
            .triangles
            .iter()
            .filter(|t| t.surface as usize == s)
            .collect();
        let mut pos = Vec::new();
        let mut uv: Vec<u8> = Vec::new();
        for t in &tris {
            let n = (t.vertices[1] - t.vertices[0])
                .cross(t.vertices[2] - t.vertices[0])
                .abs();
            let (a, c) = if n.x >= n.y && n.x >= n.z {
                (1, 2)
            } else if n.y >= n.z {
                (0, 2)
            } else {
                (0, 1)
            };
            for v in t.vertices {
                pos.push([v.x as f32, v.y as f32, v.z as f32]);
                for k in [a, c] {
                    uv.extend_from_slice(&((v[k] / 0.5) as f32).to_le_bytes());
                }
            }
        }
        let p = b.add_vec3(&pos);
        let view = b.add_view(&uv, Some(34962));
        let u = b.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5126, "count": pos.len(), "type": "VEC2"}),
        );
        let mesh = b.push(
            "meshes",
            json!({"primitives": [{"attributes": {"POSITION": p, "TEXCOORD_0": u},
                "material": surface.material}]}),
        );
        nodes.push(b.push("nodes", json!({"mesh": mesh})));
    }
    b.set_scene(&nodes);
    b.to_glb()
}

/// Each figure is the best of this many runs (this shared machine's timings vary by a third).
const RUNS: usize = 3;

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let name = args.first().map(String::as_str).unwrap_or("cornell");
    let texels: u32 = args.get(1).and_then(|s| s.parse().ok()).unwrap_or(512);
    let mut pairs: Vec<(String, String)> = args
        .iter()
        .skip(2)
        .filter_map(|a| a.split_once('=').map(|(k, v)| (k.into(), v.into())))
        .collect();
    if pairs.is_empty() {
        pairs.push(("quality".into(), "medium".into()));
    }
    let spec = match name {
        "cornell" => hemibake::scenes::cornell_box(),
        hall if hall.starts_with("hall") => {
            let density = hall.split_once(':').map_or(Ok(1), |(_, d)| d.parse());
            hemibake::scenes::hall(density.expect("a density after ':'"))
        }
        other => panic!("unknown scene {other}: cornell or hall[:D]"),
    };
    let original = import(&spec.to_glb(), &ImportLimits::default()).expect("the scene imports");
    let png = checker_png(texels);
    println!(
        "{name}: {} triangles, {} materials, a {texels}² checker, {:?}",
        original.triangles.len(),
        original.materials.len(),
        pairs
    );
    println!(
        "best of {RUNS} runs each: | materials | import | solve | of which element looks | \
         vertex-coloured file | lightmapped file instead | elements | shots |"
    );
    println!("|---|---|---|---|---|---|---|---|");
    let mut rows = Vec::new();
    for (label, texture) in [("plain", None), ("textured", Some(png.as_slice()))] {
        let glb = rebuild(&original, texture);
        let best = |f: &mut dyn FnMut() -> f64| (0..RUNS).map(|_| f()).fold(f64::MAX, f64::min);
        let mut scene = None;
        let imported = best(&mut || {
            let t = Instant::now();
            scene = Some(import(&glb, &ImportLimits::default()).expect("the scene imports"));
            t.elapsed().as_secs_f64()
        });
        let scene = scene.expect("imported");
        let params = RawParams::from_pairs(pairs.iter().map(|(k, v)| (k.as_str(), v.as_str())))
            .and_then(|r| r.validate(scene.bounds().diagonal()))
            .expect("valid parameters");
        let mut solved = None;
        let solved_in = best(&mut || {
            let t = Instant::now();
            solved = Some(solve(&scene, &params, &Default::default()).expect("the bake"));
            t.elapsed().as_secs_f64()
        });
        let solved = solved.expect("solved");
        // The baked file (with a textured surface's light values and texture).
        let written = best(&mut || {
            let t = Instant::now();
            let out = hemibake::bake::bake_glb(&scene, &params, &solved);
            assert!(!out.is_empty());
            t.elapsed().as_secs_f64()
        });
        let mut lightmapped = params;
        lightmapped.output = hemibake::params::Output::Lightmap;
        let lightmap_written = best(&mut || {
            let t = Instant::now();
            let out = hemibake::bake::bake_glb(&scene, &lightmapped, &solved);
            assert!(hemibake::bake::lightmap::is_lightmapped(&out));
            t.elapsed().as_secs_f64()
        });
        // What the solve spent on the elements' means (as Problem takes them, in parallel).
        let looked = best(&mut || {
            use rayon::prelude::*;
            let t = Instant::now();
            let looks: Vec<_> = (0..solved.mesh.elements.len())
                .into_par_iter()
                .map(|i| solved.mesh.element_look(&scene, i))
                .collect();
            assert_eq!(looks.len(), solved.mesh.elements.len());
            t.elapsed().as_secs_f64()
        });
        println!(
            "| {label} | {:.1} ms | {solved_in:.2} s | {:.1} ms | {:.1} ms | {:.1} ms | {} | {} |",
            1e3 * imported,
            1e3 * looked,
            1e3 * written,
            1e3 * lightmap_written,
            solved.mesh.elements.len(),
            solved.solution.shots
        );
        rows.push((imported, solved_in, looked, written, lightmap_written));
    }
    // The textured bake without what the issue measures (its element looks), written as
    // vertex colours; and what texture averaging and a lightmap add to it.
    let (imported, solved_in, looked, written, lightmap_written) = rows[1];
    let base = imported + solved_in - looked + written;
    let added = looked + lightmap_written - written;
    println!(
        "texture averaging ({:.1} ms) and a lightmap instead of vertex colours ({:+.1} ms) add \
         {:.1}% to the textured bake's {:.2} s",
        1e3 * looked,
        1e3 * (lightmap_written - written),
        100.0 * added / base,
        base
    );
    let plain = rows[0];
    println!(
        "end to end: textured and lightmapped {:.2} s against plain and vertex-coloured {:.2} s \
         ({:+.1}%; the textured scene reflects less, so it shoots less)",
        imported + solved_in + lightmap_written,
        plain.0 + plain.1 + plain.3,
        100.0 * ((imported + solved_in + lightmap_written) / (plain.0 + plain.1 + plain.3) - 1.0)
    );
}
