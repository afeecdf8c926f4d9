//! The baked file as the input asset itself plus the light.
//!
//! Every object of the input document is kept at its index with its JSON as written (nodes,
//! meshes, materials, textures, samplers, images, cameras, skins, animations, scenes,
//! extensions, extras), and every accessor with its bytes; the buffers become the one GLB
//! buffer (each buffer view moved with its buffer) and an image read from a file is
//! embedded. The light is added:
//!
//! - Each placed mesh primitive gets `COLOR_0` (the light × exposure, clamped to [0, 1], times
//!   the input's own `COLOR_0` where it had one, which moves to `_INPUT_COLOR_0`) and
//!   `_RADIOSITY` (the unclamped linear exitant radiance), and a baked copy of its material
//!   with `KHR_materials_unlit` (appended; the input material stays), so that base colour
//!   factor × texture × `COLOR_0` shows the radiosity × exposure. An emitter's copy has a
//!   white base colour and no base colour texture (its light is in `COLOR_0` whole).
//! - Where the input is as fine as the elements (each of its triangles one element, or
//!   clustered into one), the primitive keeps its own vertices and indices and the light is
//!   what the bake fits at each vertex (`bake::vertex`: a quadratic through the elements
//!   around it; where the input shares a vertex across a crease the fitted sides'
//!   area-weighted mean). Where it is coarser, the
//!   primitive is the elements' faces: new vertices with every attribute interpolated from
//!   the input triangle they lie in (`NORMAL` renormalised; `JOINTS_n`/`WEIGHTS_n` blended
//!   per joint; morph targets likewise), the input's own vertex values exactly at its corners.
//! - A double-sided material's surfaces get a second primitive for the back (reversed
//!   triangles, negated normals) and their baked material is single-sided: each side shows
//!   its own light.
//! - A mesh placed by several nodes is baked per node: the first keeps the mesh's index, the
//!   others get baked copies (their light differs).

use std::collections::HashMap;

use glam::{DVec2, DVec3};
use serde_json::{json, Value};

use super::lightmap::{self, Chart, Page, Rect, Tile};
use super::vertex::Carried;
use super::CornerValues;
use crate::geometry::triangle_area;
use crate::gltf_writer::GltfBuilder;
use crate::mesh::Mesh;
use crate::scene::texture::barycentric;
use crate::scene::{ImportError, Material, Scene, Source};

/// Barycentric weights below this are a point on the opposite edge or corner: they are
/// ratios of areas, so the tolerance is scale-free, and 1e-9 is far above the ~1e-15
/// rounding of a point computed on that edge and far below any real interior offset.
const ON_EDGE: f64 = 1e-9;

/// What `COLOR_0` multiplies in a viewer, per element: the light, such that the baked
/// material's base (base colour factor × base colour texture × the input's `COLOR_0`; white ×
/// `COLOR_0` for an emitter) times it is the radiosity.
///
/// Where a non-emitter's metallic factor is constant over it (no metallic-roughness texture),
/// radiosity is `base × (1 − metallic) × E / π`, so the light is `(1 − metallic) E / π` exactly,
/// from the element's irradiance `E`, point by point and without sampling its textures again.
/// Otherwise it is the element's radiosity over the mean of the base under it (0 where that
/// is 0).
pub fn element_light(
    scene: &Scene,
    source: &Source,
    mesh: &Mesh,
    radiosity: &[[f64; 3]],
    irradiance: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    use rayon::prelude::*;
    (0..mesh.elements.len())
        .into_par_iter()
        .map(|i| {
            let tri = &scene.triangles[mesh.elements[i].triangle as usize];
            let surface = tri.surface as usize;
            let material = scene.material_of(tri);
            let metal_map = material
                .maps
                .as_deref()
                .is_some_and(|m| m.metallic_roughness.is_some())
                && scene.shading.mapped.get(surface).copied().unwrap_or(false);
            if !material.is_emitter() && !metal_map {
                let diffuse = 1.0 - metallic(source, material);
                return irradiance[i].map(|e| diffuse * e / std::f64::consts::PI);
            }
            let base = mesh.element_mean(i, |t, piece| shown_base(scene, source, t, piece));
            super::light_over(radiosity[i], base)
        })
        .collect()
}

/// `metallicFactor` as the importer read it (1 by default, and for the default material).
fn metallic(source: &Source, material: &Material) -> f64 {
    if let Some(maps) = material.maps.as_deref() {
        return maps.metallic;
    }
    material
        .gltf_index
        .and_then(|m| {
            source.json["materials"][m]["pbrMetallicRoughness"]["metallicFactor"].as_f64()
        })
        .unwrap_or(1.0)
        .clamp(0.0, 1.0)
}

/// The mean over a piece of triangle `t` of what its baked material shows before `COLOR_0`.
fn shown_base(scene: &Scene, source: &Source, t: usize, piece: &[DVec3; 3]) -> [f64; 3] {
    let tri = &scene.triangles[t];
    let surface = tri.surface as usize;
    let material = scene.material_of(tri);
    let factor = if material.is_emitter() {
        [1.0; 3]
    } else if scene.kept_map(surface).is_some() {
        scene.base_albedo(t, piece)
    } else {
        base_factor(source, material)
    };
    let colors = &scene.shading.colors;
    if colors.is_empty() {
        return factor;
    }
    // Vertex colours are linear over the triangle: their mean over the piece is their value at
    // its centroid.
    let centroid = (piece[0] + piece[1] + piece[2]) / 3.0;
    let w = barycentric(&tri.vertices, centroid);
    std::array::from_fn(|k| {
        let c: f64 = (0..3).map(|j| w[j] * colors[3 * t + j][k] as f64).sum();
        factor[k] * c
    })
}

/// `baseColorFactor`'s RGB as the input wrote it (white by default).
fn base_factor(source: &Source, material: &Material) -> [f64; 3] {
    let factor = material.gltf_index.and_then(|m| {
        source.json["materials"][m]["pbrMetallicRoughness"]["baseColorFactor"].as_array()
    });
    match factor {
        Some(f) => std::array::from_fn(|k| f.get(k).and_then(Value::as_f64).unwrap_or(1.0)),
        None => [1.0; 3],
    }
}

/// Per element: radiosity, the light [`element_light`] gives, and irradiance.
pub struct Light<'a> {
    pub radiosity: &'a [[f64; 3]],
    pub light: &'a [[f64; 3]],
    pub irradiance: &'a [[f64; 3]],
}

/// How the light goes into the asset.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Carrier {
    /// `COLOR_0` and `_RADIOSITY` per vertex, under unlit copies of the materials.
    VertexColours,
    /// Lightmaps at `texels` per scene unit (`None`: [`lightmap::density`]'s default),
    /// through `MOZ_lightmap` on lit copies of the materials; the input's triangles kept.
    Lightmap { texels: Option<f64> },
}

/// Writes the baked asset. `extras` becomes `asset.extras.hemibake`.
pub fn write_asset(
    scene: &Scene,
    source: &Source,
    mesh: &Mesh,
    values: &Light<'_>,
    exposure: f64,
    extras: Value,
    carrier: Carrier,
) -> Result<Vec<u8>, ImportError> {
    let mut doc = source.json.clone();
    let bin = merged_buffers(source, &mut doc);
    if let Some(o) = doc.as_object_mut() {
        o.remove("buffers");
    }
    // `byteStride` on an accessor is a glTF 1.0 leftover that 2.0 does not define (the
    // validator warns of it): dropped.
    if let Some(accessors) = doc.get_mut("accessors").and_then(Value::as_array_mut) {
        for a in accessors.iter_mut().filter_map(Value::as_object_mut) {
            a.remove("byteStride");
        }
    }
    let mut b = GltfBuilder::from_parts(doc, bin);
    embed_images(source, &mut b);
    let asset = &mut b.json_mut()["asset"];
    if asset["extras"].is_null() {
        asset["extras"] = json!({});
    }
    if let Some(e) = asset["extras"].as_object_mut() {
        e.insert("hemibake".into(), extras);
    }

    // The faces of each surface, by side.
    let mut faces: Vec<[Vec<(usize, usize)>; 2]> = vec![Default::default(); scene.surfaces.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        let back = e.twin.is_some_and(|t| (t as usize) < i);
        let s = scene.triangles[e.triangle as usize].surface as usize;
        for f in e.faces() {
            faces[s][back as usize].push((f, i));
        }
    }
    // Front faces per scene triangle: 1 where the input triangle is one element's face.
    let mut per_triangle = vec![0u32; scene.triangles.len()];
    for side in &faces {
        for &(f, _) in &side[0] {
            per_triangle[mesh.faces[f].triangle as usize] += 1;
        }
    }
    let mut triangles_of: Vec<Vec<usize>> = vec![Vec::new(); scene.surfaces.len()];
    for (t, tri) in scene.triangles.iter().enumerate() {
        triangles_of[tri.surface as usize].push(t);
    }
    let by_instance: HashMap<(usize, usize), usize> = scene
        .surfaces
        .iter()
        .enumerate()
        .map(|(k, s)| ((s.node, s.primitive), k))
        .collect();

    let mut layout = match carrier {
        Carrier::VertexColours => None,
        Carrier::Lightmap { texels } => {
            match Layout::new(scene, source, &faces, &triangles_of, texels) {
                Ok(l) => Some(l),
                Err(why) => {
                    // The vertex colours still carry the light; the file says why.
                    tracing::warn!(%why, "no lightmap: baking vertex colours");
                    let note = &mut b.json_mut()["asset"]["extras"]["hemibake"];
                    note["lightmap_not_made"] = json!(why);
                    None
                }
            }
        }
    };
    let textures = layout.as_mut().map(|l| l.textures(&mut b));
    // The vertex colours: the light the bake fits at each face's corners.
    let corners = layout.is_none().then(|| {
        let element_values = super::ElementValues {
            radiosity: values.radiosity,
            colour: values.light,
        };
        let surfaces = super::element_surfaces(scene, mesh);
        super::corner_values(scene.surfaces.len(), &surfaces, mesh, &element_values)
    });

    let mut materials = HashMap::new();
    let mut claimed = std::collections::HashSet::new();
    for node in &scene.nodes {
        let Some(m) = source.json["nodes"][node.index]["mesh"].as_u64() else {
            continue;
        };
        let m = m as usize;
        let input = &source.json["meshes"][m];
        let mut baked = input.clone();
        let Some(prims) = input["primitives"].as_array() else {
            continue;
        };
        let mut out = Vec::new();
        for (p, prim) in prims.iter().enumerate() {
            let Some(&s) = by_instance.get(&(node.index, p)) else {
                out.push(prim.clone());
                continue;
            };
            let surface = &scene.surfaces[s];
            let material = &scene.materials[surface.material];
            let double = !faces[s][1].is_empty();
            let (vertices, tris) = source.triangles(surface.mesh, surface.primitive)?;
            let job = Primitive {
                scene,
                source,
                mesh,
                values,
                fitted: corners.as_ref(),
                exposure,
                surface: s,
                json: prim,
                vertices,
                tris,
            };
            if let (Some(layout), Some(textures)) = (layout.as_mut(), textures.as_ref()) {
                for side in 0..if double { 2 } else { 1 } {
                    layout.fill(&job, &faces[s][side], side);
                    for (page, set, mut baked) in layout.primitives(&job, &mut b, side)? {
                        let m = *materials
                            .entry((surface.material, page, set))
                            .or_insert_with(|| {
                                let texture = textures[page];
                                lightmap_material(&mut b, source, material, double, texture, set)
                            });
                        baked["material"] = json!(m);
                        out.push(baked);
                    }
                }
                continue;
            }
            let baked_material = *materials
                .entry((surface.material, usize::MAX, 0))
                .or_insert_with(|| baked_material(&mut b, source, material, double));
            let sides = if double { 2 } else { 1 };
            let fine = triangles_of[s].iter().all(|&t| per_triangle[t] == 1);
            for side in 0..sides {
                let mut baked = if fine {
                    job.own_vertices(&mut b, &faces[s][side], side == 1)?
                } else {
                    job.faces(&mut b, &faces[s][side], side == 1)?
                };
                baked["material"] = json!(baked_material);
                out.push(baked);
            }
        }
        baked["primitives"] = Value::Array(out);
        if claimed.insert(m) {
            b.json_mut()["meshes"][m] = baked;
        } else {
            let copy = b.push("meshes", baked);
            b.json_mut()["nodes"][node.index]["mesh"] = json!(copy);
        }
    }
    if let Some(layout) = layout {
        layout.write(&mut b, exposure);
    }
    Ok(b.to_glb())
}

/// Every buffer's bytes in one, each at an offset aligned to 16 bytes (so every accessor
/// keeps its alignment); the buffer views are pointed at their data there. A buffer no view
/// uses (a compressed payload, once decoded) is left out.
fn merged_buffers(source: &Source, doc: &mut Value) -> Vec<u8> {
    let used: std::collections::HashSet<u64> = doc["bufferViews"]
        .as_array()
        .into_iter()
        .flatten()
        .map(|v| v["buffer"].as_u64().unwrap_or(0))
        .collect();
    let mut bin = Vec::new();
    let mut offsets = Vec::new();
    for (i, data) in source.buffers.0.iter().enumerate() {
        if !used.contains(&(i as u64)) {
            offsets.push(0);
            continue;
        }
        while !bin.len().is_multiple_of(16) {
            bin.push(0);
        }
        offsets.push(bin.len());
        let declared = source.json["buffers"][i]["byteLength"]
            .as_u64()
            .map_or(data.len(), |n| (n as usize).min(data.len()));
        bin.extend_from_slice(&data[..declared]);
    }
    if let Some(views) = doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for view in views {
            let buffer = view["buffer"].as_u64().unwrap_or(0) as usize;
            let offset = view["byteOffset"].as_u64().unwrap_or(0) as usize;
            view["buffer"] = json!(0);
            view["byteOffset"] = json!(offsets.get(buffer).copied().unwrap_or(0) + offset);
        }
    }
    bin
}

/// Images the input named by a URI (a file or `data:`) go into the buffer as views of their
/// own (a GLB should not carry data URIs); images in buffer views stay as they are, and so
/// does a URI whose bytes are no image format this knows (PNG, JPEG, KTX2, WebP).
fn embed_images(source: &Source, b: &mut GltfBuilder) {
    for (i, bytes) in source.images.iter().enumerate() {
        let Some(bytes) = bytes.as_deref() else {
            continue;
        };
        let Some(mime) = sniff(bytes) else {
            continue;
        };
        let view = b.add_view(bytes, None);
        let image = &mut b.json_mut()["images"][i];
        if let Some(o) = image.as_object_mut() {
            o.remove("uri");
        }
        image["bufferView"] = json!(view);
        image["mimeType"] = json!(mime);
    }
}

/// The media type of image bytes, from their signature.
fn sniff(bytes: &[u8]) -> Option<&'static str> {
    if bytes.starts_with(b"\x89PNG\r\n\x1a\n") {
        Some("image/png")
    } else if bytes.starts_with(&[0xFF, 0xD8, 0xFF]) {
        Some("image/jpeg")
    } else if bytes.starts_with(b"\xABKTX 20\xBB") {
        Some("image/ktx2")
    } else if bytes.len() >= 12 && &bytes[..4] == b"RIFF" && &bytes[8..12] == b"WEBP" {
        Some("image/webp")
    } else {
        None
    }
}

/// The baked copy of `material`, appended: its JSON with `KHR_materials_unlit` as its only
/// extension (an emitter's
/// with a white base colour and no base colour texture; single-sided where its sides are
/// baked as two primitives).
fn baked_material(
    b: &mut GltfBuilder,
    source: &Source,
    material: &Material,
    sides_apart: bool,
) -> usize {
    let mut m = material
        .gltf_index
        .map(|i| source.json["materials"][i].clone())
        .filter(Value::is_object)
        .unwrap_or_else(|| json!({}));
    if material.is_emitter() {
        if !m["pbrMetallicRoughness"].is_object() {
            m["pbrMetallicRoughness"] = json!({});
        }
        let pbr = &mut m["pbrMetallicRoughness"];
        let alpha = pbr["baseColorFactor"][3].as_f64().unwrap_or(1.0);
        pbr["baseColorFactor"] = json!([1.0, 1.0, 1.0, alpha]);
        if let Some(o) = pbr.as_object_mut() {
            o.remove("baseColorTexture");
        }
    }
    if sides_apart {
        if let Some(o) = m.as_object_mut() {
            o.remove("doubleSided");
        }
    }
    // Unlit alone: the light already holds what other material extensions would add
    // (emission strength, sheen, …), and the validator warns of any beside it.
    m["extensions"] = json!({"KHR_materials_unlit": {}});
    b.use_extension("KHR_materials_unlit");
    b.push("materials", m)
}

/// The lightmapped copy of `material`, appended: its JSON as written (lit, its extensions
/// kept) with `MOZ_lightmap` naming `texture` on `TEXCOORD_<set>` at intensity π (the texels are
/// `E / π` × exposure: three.js adds texel × intensity to the irradiance, and shows it times
/// the diffuse colour over π); single-sided where its sides are baked as two primitives.
fn lightmap_material(
    b: &mut GltfBuilder,
    source: &Source,
    material: &Material,
    sides_apart: bool,
    texture: usize,
    set: usize,
) -> usize {
    let mut m = material
        .gltf_index
        .map(|i| source.json["materials"][i].clone())
        .filter(Value::is_object)
        .unwrap_or_else(|| json!({}));
    if sides_apart {
        if let Some(o) = m.as_object_mut() {
            o.remove("doubleSided");
        }
    }
    if !m["extensions"].is_object() {
        m["extensions"] = json!({});
    }
    m["extensions"]["MOZ_lightmap"] = json!({
        "index": texture,
        "texCoord": set,
        "intensity": std::f64::consts::PI,
    });
    b.use_extension("MOZ_lightmap");
    b.push("materials", m)
}

/// A face to draw into a page: its rectangle, corners (texel units) and corner values.
type Stroke = (Rect, [DVec2; 3], [[f64; 3]; 3]);

/// Where each surface's sides lie in the lightmap pages, and the pages being filled.
struct Layout {
    /// Texels per scene unit.
    density: f64,
    pages: Vec<Page>,
    /// Per page: its sRGB image's index.
    images: Vec<usize>,
    /// Per page: the rectangles written into (each chart's; an own page's whole).
    rects: Vec<Vec<Rect>>,
    /// Per page: the faces to draw into it, each with its rectangle, corners (texel units)
    /// and corner values; drawn by [`write`](Self::write), a tile per rectangle in parallel.
    strokes: Vec<Vec<Stroke>>,
    /// Per surface and side.
    maps: Vec<[SideMap; 2]>,
    /// Per surface: its charts (none where it has its own `TEXCOORD_1`).
    charts: Vec<Vec<Chart>>,
    /// Per scene triangle: its chart among its surface's.
    chart_of: Vec<u32>,
}

enum SideMap {
    Unused,
    /// The input's own `TEXCOORD_1` (2 values per input vertex), on a page of its own.
    Own {
        page: usize,
        uv: Vec<f64>,
    },
    /// Per chart of the surface: its rectangle and density.
    Charts(Vec<(Rect, f64)>),
}

impl Layout {
    /// Charts every surface side (or takes its own `TEXCOORD_1`) and packs the pages; an
    /// error says why no lightmap is made (too many texels).
    fn new(
        scene: &Scene,
        source: &Source,
        faces: &[[Vec<(usize, usize)>; 2]],
        triangles_of: &[Vec<usize>],
        texels: Option<f64>,
    ) -> Result<Layout, String> {
        let sides = |s: usize| {
            (0..2)
                .filter(|&side| !faces[s][side].is_empty())
                .collect::<Vec<_>>()
        };
        let area: f64 = (0..scene.surfaces.len())
            .map(|s| {
                let a: f64 = triangles_of[s]
                    .iter()
                    .map(|&t| triangle_area(&scene.triangles[t].vertices))
                    .sum();
                a * sides(s).len() as f64
            })
            .sum();
        let mut charts = vec![Vec::new(); scene.surfaces.len()];
        let mut chart_of = vec![u32::MAX; scene.triangles.len()];
        // Surfaces with their own TEXCOORD_1: (surface, its UVs, world area over UV area).
        let mut own = Vec::new();
        for s in 0..scene.surfaces.len() {
            let surface = &scene.surfaces[s];
            let prim = &source.json["meshes"][surface.mesh]["primitives"][surface.primitive];
            if let Some(a) = prim["attributes"]["TEXCOORD_1"].as_u64() {
                let at = format!(
                    "meshes[{}].primitives[{}].attributes.TEXCOORD_1",
                    surface.mesh, surface.primitive
                );
                let (n, tris) = source
                    .triangles(surface.mesh, surface.primitive)
                    .map_err(|e| e.to_string())?;
                let (uv, dims) = source
                    .read(a as usize, n as u64, &at)
                    .map_err(|e| e.to_string())?;
                if dims != 2 || uv.len() != 2 * n {
                    return Err(format!("{at} is not one VEC2 per vertex"));
                }
                let (mut world, mut mapped) = (0.0, 0.0);
                for &t in &triangles_of[s] {
                    let tri = &scene.triangles[t];
                    let k = tris[tri.index as usize];
                    let q = k.map(|v| DVec2::new(uv[2 * v as usize], uv[2 * v as usize + 1]));
                    mapped += 0.5 * (q[1] - q[0]).perp_dot(q[2] - q[0]).abs();
                    world += triangle_area(&tri.vertices);
                }
                let stretch = if mapped > 0.0 { world / mapped } else { 0.0 };
                own.push((s, uv, stretch));
                continue;
            }
            let list: Vec<(usize, [DVec3; 3])> = triangles_of[s]
                .iter()
                .map(|&t| (t, scene.triangles[t].vertices))
                .collect();
            let c = lightmap::charts(&list);
            for (k, chart) in c.iter().enumerate() {
                for &t in &chart.triangles {
                    chart_of[t] = k as u32;
                }
            }
            charts[s] = c;
        }

        // At a density: each chart's rectangle per side, packed; an own page per side.
        let arrange = |density: f64| {
            let mut requests = Vec::new();
            let mut who = Vec::new();
            for (s, list) in charts.iter().enumerate() {
                for side in sides(s) {
                    for (k, chart) in list.iter().enumerate() {
                        let (size, d) = lightmap::chart_rect(chart.size, density);
                        requests.push(size);
                        who.push((s, side, k, d));
                    }
                }
            }
            let own_sides: Vec<u32> = own
                .iter()
                .map(|(_, _, stretch)| {
                    // The page that gives the surface `density` texels per unit on average.
                    let side = (density * stretch.sqrt()).ceil();
                    (side.min(lightmap::MAX_PAGE as f64) as u32)
                        .next_power_of_two()
                        .clamp(16, lightmap::MAX_PAGE)
                })
                .collect();
            let wanted: u64 = requests.iter().map(|&(w, h)| w as u64 * h as u64).sum();
            let (pages, placed) = if requests.is_empty() || wanted > lightmap::MAX_TEXELS {
                (Vec::new(), Vec::new())
            } else {
                lightmap::pack(&requests)
            };
            let total: u64 = pages
                .iter()
                .map(|&p| p as u64 * p as u64)
                .sum::<u64>()
                .max(wanted)
                + own
                    .iter()
                    .zip(&own_sides)
                    .map(|((s, ..), &p)| sides(*s).len() as u64 * p as u64 * p as u64)
                    .sum::<u64>();
            (total, pages, placed, who, own_sides)
        };
        let mut density = lightmap::density(texels, area);
        let mut plan = arrange(density);
        if texels.is_none() {
            // The default aims at DEFAULT_TEXELS; where borders, packing or an input's own
            // TEXCOORD_1 (a small part of its square) take more than 4× that, it goes lower.
            for _ in 0..8 {
                let budget = 4.0 * lightmap::DEFAULT_TEXELS;
                if (plan.0 as f64) <= budget {
                    break;
                }
                density *= 0.9 * (budget / plan.0 as f64).sqrt();
                plan = arrange(density);
            }
        }
        let (total, page_sides, placed, who, own_sides) = plan;
        if total > lightmap::MAX_TEXELS {
            return Err(format!(
                "the lightmaps would take {total} texels at {density:.4} texels per unit, more \
                 than {} (set lightmap_texels lower)",
                lightmap::MAX_TEXELS
            ));
        }
        let mut sides_all = page_sides.clone();
        let mut own_pages = Vec::new();
        for ((s, _, _), &side_len) in own.iter().zip(&own_sides) {
            for side in sides(*s) {
                own_pages.push((*s, side, sides_all.len()));
                sides_all.push(side_len);
            }
        }
        let mut rects = vec![Vec::new(); sides_all.len()];
        let mut maps: Vec<[SideMap; 2]> = (0..scene.surfaces.len())
            .map(|_| [SideMap::Unused, SideMap::Unused])
            .collect();
        for (&(s, side, k, d), &rect) in who.iter().zip(&placed) {
            if let SideMap::Unused = maps[s][side] {
                maps[s][side] = SideMap::Charts(vec![(Rect::default(), 0.0); charts[s].len()]);
            }
            if let SideMap::Charts(list) = &mut maps[s][side] {
                list[k] = (rect, d);
            }
            rects[rect.page as usize].push(rect);
        }
        let mut uvs: HashMap<usize, Vec<f64>> = own.into_iter().map(|(s, uv, _)| (s, uv)).collect();
        for (s, side, page) in own_pages {
            let size = sides_all[page];
            rects[page].push(Rect {
                page: page as u32,
                x: 0,
                y: 0,
                w: size,
                h: size,
            });
            let uv = if sides(s).last() == Some(&side) {
                uvs.remove(&s).unwrap_or_default()
            } else {
                uvs[&s].clone()
            };
            maps[s][side] = SideMap::Own { page, uv };
        }
        Ok(Layout {
            density,
            strokes: vec![Vec::new(); sides_all.len()],
            pages: sides_all.into_iter().map(Page::new).collect(),
            images: Vec::new(),
            rects,
            maps,
            charts,
            chart_of,
        })
    }

    /// One texture per page (its image written by [`write`](Self::write)), sampled linearly
    /// without mipmaps (a mip level would mix charts) and clamped at the edges.
    fn textures(&mut self, b: &mut GltfBuilder) -> Vec<usize> {
        const LINEAR: u32 = 9729;
        const CLAMP_TO_EDGE: u32 = 33071;
        if self.pages.is_empty() {
            return Vec::new();
        }
        let sampler = b.push(
            "samplers",
            json!({"magFilter": LINEAR, "minFilter": LINEAR,
                   "wrapS": CLAMP_TO_EDGE, "wrapT": CLAMP_TO_EDGE}),
        );
        let mut textures = Vec::new();
        for i in 0..self.pages.len() {
            let image = b.push(
                "images",
                json!({"name": format!("hemibake lightmap {i}"), "mimeType": "image/png"}),
            );
            self.images.push(image);
            textures.push(b.push("textures", json!({"sampler": sampler, "source": image})));
        }
        textures
    }

    /// The page, texel position (texel units) and rectangle of point `p` of scene triangle
    /// `t` on side `side` of `job`'s surface.
    fn texel(&self, job: &Primitive<'_>, t: usize, side: usize, p: DVec3) -> (usize, DVec2, Rect) {
        match &self.maps[job.surface][side] {
            SideMap::Own { page, uv } => {
                let w = barycentric(&job.scene.triangles[t].vertices, p);
                let k = job.corners(t);
                let at = |c: usize| DVec2::new(uv[2 * k[c] as usize], uv[2 * k[c] as usize + 1]);
                let q = at(0) * w[0] + at(1) * w[1] + at(2) * w[2];
                let side = self.pages[*page].side as f64;
                (*page, q * side, self.rects[*page][0])
            }
            SideMap::Charts(list) => {
                let k = self.chart_of[t] as usize;
                let (rect, d) = list[k];
                let corner = DVec2::new(
                    (rect.x + lightmap::BORDER) as f64,
                    (rect.y + lightmap::BORDER) as f64,
                );
                let q = corner + self.charts[job.surface][k].project(p) * d;
                (rect.page as usize, q, rect)
            }
            SideMap::Unused => unreachable!("a side without faces is never filled"),
        }
    }

    /// Records the light of `faces` (one side of `job`'s surface) for the pages: `E / π` per
    /// element, welded to vertices as the vertex bake welds them, linear over each face.
    fn fill(&mut self, job: &Primitive<'_>, faces: &[(usize, usize)], side: usize) {
        let (verts, ids) = job.weld(faces);
        let mut sums = vec![([0.0f64; 3], 0.0f64); verts.len()];
        let irradiance = job.values.irradiance;
        for (&(f, e), id) in faces.iter().zip(&ids) {
            let area = job.mesh.faces[f].area;
            for &i in id {
                let s = &mut sums[i as usize];
                for k in 0..3 {
                    s.0[k] += area * irradiance[e][k];
                }
                s.1 += area;
            }
        }
        let value = |i: u32| {
            let (v, a) = sums[i as usize];
            v.map(|x| {
                if a > 0.0 {
                    x / a / std::f64::consts::PI
                } else {
                    0.0
                }
            })
        };
        for (&(f, _), id) in faces.iter().zip(&ids) {
            let face = &job.mesh.faces[f];
            let t = face.triangle as usize;
            let mut page = 0;
            let mut rect = Rect::default();
            let q = std::array::from_fn(|c| {
                let p = job.mesh.positions[face.vertices[c] as usize];
                let (pg, q, r) = self.texel(job, t, side, p);
                (page, rect) = (pg, r);
                q
            });
            self.strokes[page].push((rect, q, id.map(value)));
        }
    }

    /// The baked primitives of one side of `job`'s surface with the page each shows and the
    /// UV set it reads: the input's own (reversed for the back) where it has `TEXCOORD_1`;
    /// else one per page its charts lie on, the input's triangles with a vertex per (chart,
    /// input vertex) and the charts' UVs as its next UV set (`TEXCOORD_1` after a
    /// `TEXCOORD_0`; `TEXCOORD_0` where it has none, as sets must be numbered from 0).
    fn primitives(
        &self,
        job: &Primitive<'_>,
        b: &mut GltfBuilder,
        side: usize,
    ) -> Result<Vec<(usize, usize, Value)>, ImportError> {
        let back = side == 1;
        let list = match &self.maps[job.surface][side] {
            SideMap::Own { page, .. } => {
                let mut prim = job.json.clone();
                if back {
                    job.turn(b, &mut prim)?;
                }
                return Ok(vec![(*page, 1, prim)]);
            }
            SideMap::Charts(list) => list,
            SideMap::Unused => return Ok(Vec::new()),
        };
        let mut scene_tri = vec![usize::MAX; job.tris.len()];
        for chart in &self.charts[job.surface] {
            for &t in &chart.triangles {
                scene_tri[job.scene.triangles[t].index as usize] = t;
            }
        }
        // Per page: vertices, their UVs, the vertex of each (chart, input vertex), indices.
        type Group = (Vec<Corners>, Vec<f32>, HashMap<(u32, u32), u32>, Vec<u32>);
        let mut groups: Vec<(usize, Group)> = Vec::new();
        for (i, corners) in job.tris.iter().enumerate() {
            let t = scene_tri[i];
            // A triangle the importer dropped (degenerate) goes with the first chart, at the
            // first texel of its rectangle.
            let chart = if t == usize::MAX { 0 } else { self.chart_of[t] };
            let Some(&(rect, _)) = list.get(chart as usize) else {
                continue;
            };
            let page = rect.page as usize;
            let g = match groups.iter().position(|(p, _)| *p == page) {
                Some(g) => g,
                None => {
                    groups.push((page, Default::default()));
                    groups.len() - 1
                }
            };
            let side_len = self.pages[page].side as f64;
            let (verts, uvs, keys, indices) = &mut groups[g].1;
            let order = if back {
                [corners[0], corners[2], corners[1]]
            } else {
                *corners
            };
            for v in order {
                let next = verts.len() as u32;
                let id = *keys.entry((chart, v)).or_insert_with(|| {
                    verts.push(([v; 3], [1.0, 0.0, 0.0]));
                    let q = if t == usize::MAX {
                        DVec2::new(rect.x as f64 + 0.5, rect.y as f64 + 0.5)
                    } else {
                        let j = job.corners(t).iter().position(|&c| c == v).unwrap_or(0);
                        self.texel(job, t, side, job.scene.triangles[t].vertices[j])
                            .1
                    };
                    uvs.extend([(q.x / side_len) as f32, (q.y / side_len) as f32]);
                    next
                });
                indices.push(id);
            }
        }
        let set = (0..)
            .find(|k| job.json["attributes"][format!("TEXCOORD_{k}")].is_null())
            .unwrap_or(0);
        let mut out = Vec::new();
        for (page, (verts, uvs, _, indices)) in groups {
            let (mut prim, _) = job.gathered(b, &verts, &indices, back, false)?;
            prim["attributes"][format!("TEXCOORD_{set}")] = json!(b.add_floats(&uvs, 2, false));
            out.push((page, set, prim));
        }
        Ok(out)
    }

    /// Finishes the pages (means, padding), writes each as an sRGB PNG (× `exposure`) and a
    /// linear 16-bit PNG, and says what was made in `asset.extras.hemibake.lightmap`.
    fn write(mut self, b: &mut GltfBuilder, exposure: f64) {
        let mut pages = Vec::new();
        for (i, page) in self.pages.iter_mut().enumerate() {
            draw(page, std::mem::take(&mut self.strokes[i]));
            let scale = page.peak();
            let (srgb, linear) = rayon::join(|| page.png_srgb(exposure), || page.png_linear(scale));
            let view = b.add_view(&srgb, None);
            let image = self.images[i];
            b.json_mut()["images"][image]["bufferView"] = json!(view);
            let view = b.add_view(&linear, None);
            let linear = b.push(
                "images",
                json!({"name": format!("hemibake lightmap {i}, linear"), "bufferView": view,
                       "mimeType": "image/png",
                       "extras": {"hemibake": {"linear_lightmap_of": image, "scale": scale}}}),
            );
            pages.push(json!({
                "size": page.side,
                "image": image,
                "linear_image": linear,
                "scale": scale,
                "rectangles": self.rects[i].len(),
            }));
        }
        b.json_mut()["asset"]["extras"]["hemibake"]["lightmap"] = json!({
            "texels_per_unit": self.density,
            "texel_value": "E / pi x exposure (sRGB); linear image: E / pi = value / 65535 x scale",
            "intensity": std::f64::consts::PI,
            "pages": pages,
        });
    }
}

/// Draws `strokes` into `page`: a tile per rectangle (rectangles never overlap), each drawn
/// and finished (means, padding) on its own, in parallel, then copied in.
fn draw(page: &mut Page, mut strokes: Vec<Stroke>) {
    use rayon::prelude::*;
    strokes.sort_by_key(|(r, ..)| (r.y, r.x));
    let tiles: Vec<&[Stroke]> = strokes
        .chunk_by(|a, b| (a.0.x, a.0.y) == (b.0.x, b.0.y))
        .collect();
    let page = std::sync::Mutex::new(page);
    let blank = Rect::default();
    tiles.into_par_iter().for_each_init(
        || Tile::new(blank),
        |tile, list| {
            tile.reset(list[0].0);
            for &(_, q, c) in list {
                tile.triangle(q, c);
            }
            tile.finish();
            // A poisoned lock means another tile's copy panicked: that panic is the one reported.
            if let Ok(mut page) = page.lock() {
                page.blit(tile);
            }
        },
    );
}

/// One placed primitive being baked.
struct Primitive<'a> {
    scene: &'a Scene,
    source: &'a Source,
    mesh: &'a Mesh,
    values: &'a Light<'a>,
    /// The light at the faces' corners (for vertex colours; `None` for lightmaps).
    fitted: Option<&'a CornerValues>,
    exposure: f64,
    surface: usize,
    /// The input primitive's JSON.
    json: &'a Value,
    /// The input's vertex count and its triangles' vertex indices (glTF's order).
    vertices: usize,
    tris: Vec<[u32; 3]>,
}

/// Per output vertex: area-weighted sums of radiosity and light, and the area.
type Sums = ([f64; 3], [f64; 3], f64);

/// Per output triangle: its area, the element it lies on and its output vertices.
type Carrying = (f64, usize, [u32; 3]);

impl Primitive<'_> {
    fn at(&self) -> String {
        let s = &self.scene.surfaces[self.surface];
        format!("meshes[{}].primitives[{}]", s.mesh, s.primitive)
    }

    /// The input's attributes, by name.
    fn attributes(&self) -> Vec<(String, usize)> {
        self.json["attributes"]
            .as_object()
            .map(|o| {
                o.iter()
                    .filter_map(|(k, v)| Some((k.clone(), v.as_u64()? as usize)))
                    .collect()
            })
            .unwrap_or_default()
    }

    /// Accessor `index` as `vertices` elements; an accessor of another count is an error
    /// naming it.
    fn read(
        &self,
        index: usize,
        vertices: usize,
        what: &str,
    ) -> Result<(Vec<f64>, usize), ImportError> {
        let at = format!("{}.{what}", self.at());
        let (data, dims) = self.source.read(index, vertices as u64, &at)?;
        if data.len() != vertices * dims {
            return Err(ImportError::invalid(
                at,
                format!(
                    "accessors[{index}] has {} elements for {vertices} vertices",
                    data.len() / dims.max(1)
                ),
            ));
        }
        Ok((data, dims))
    }

    /// The input vertices at scene triangle `t`'s corners, in its corner order.
    fn corners(&self, t: usize) -> [u32; 3] {
        let [a, b, c] = self.tris[self.scene.triangles[t].index as usize];
        if self.scene.surfaces[self.surface].mirrored {
            [a, c, b]
        } else {
            [a, b, c]
        }
    }

    /// Adds corner `corner` of face `face` (of element `e`), weighted by `area`: the light
    /// fitted there, or without [`Primitive::fitted`] the element's.
    fn add(&self, sums: &mut Sums, area: f64, (face, corner, e): (usize, usize, usize)) {
        let (radiosity, light) = match self.fitted {
            Some(c) => {
                let id = c.corners[face][corner] as usize;
                (c.radiosity[id], c.colour[id])
            }
            None => (self.values.radiosity[e], self.values.light[e]),
        };
        for k in 0..3 {
            sums.0[k] += area * radiosity[k];
            sums.1[k] += area * light[k];
        }
        sums.2 += area;
    }

    /// `COLOR_0` (light × exposure × the input's colour, clamped) and `_RADIOSITY`, added to
    /// `prim`'s attributes; the input's `COLOR_0` (as `colour`: its values per output vertex
    /// and their component count) moves to `_INPUT_COLOR_0` when `input` names its accessor.
    fn add_light(
        &self,
        b: &mut GltfBuilder,
        prim: &mut Value,
        (sums, triangles): (&[Sums], &[Carrying]),
        colour: Option<(&[f64], usize)>,
        input: Option<Value>,
    ) {
        let of = |(_, _, w): &Sums, x: f64| if *w > 0.0 { x / w } else { 0.0 };
        let mut radiosity: Vec<[f64; 3]> = sums.iter().map(|s| s.0.map(|x| of(s, x))).collect();
        let mut light: Vec<[f64; 3]> = sums.iter().map(|s| s.1.map(|x| of(s, x))).collect();
        // Where the vertices carry the fitted light, the surface keeps its total.
        if self.fitted.is_some() {
            let mut carried = Carried::default();
            for &(area, e, t) in triangles {
                let element = [self.values.radiosity[e], self.values.light[e]];
                let corner = |v: u32| [radiosity[v as usize], light[v as usize]];
                carried.add(area, element, t.map(corner));
            }
            carried.conserve(&mut radiosity, &mut light);
        }
        let dims = colour.map_or(3, |(_, d)| d);
        let mut out = Vec::with_capacity(sums.len() * dims);
        let mut raw = Vec::with_capacity(sums.len() * 3);
        for (v, (r, l)) in radiosity.iter().zip(&light).enumerate() {
            for k in 0..dims {
                let c = colour.map_or(1.0, |(c, d)| c[v * d + k]);
                out.push(if k < 3 {
                    (l[k] * self.exposure * c).clamp(0.0, 1.0) as f32
                } else {
                    c as f32
                });
            }
            raw.extend(r.iter().map(|&x| x as f32));
        }
        let colour = b.add_floats(&out, dims, false);
        let raw = b.add_floats(&raw, 3, false);
        let attributes = &mut prim["attributes"];
        if let Some(old) = input {
            attributes["_INPUT_COLOR_0"] = old;
        }
        attributes["COLOR_0"] = json!(colour);
        attributes["_RADIOSITY"] = json!(raw);
    }

    /// The input's own vertices and triangles, with the light of the faces around each
    /// vertex; for the back (`back`), the triangles reversed and the normals negated.
    fn own_vertices(
        &self,
        b: &mut GltfBuilder,
        faces: &[(usize, usize)],
        back: bool,
    ) -> Result<Value, ImportError> {
        let n = self.vertices;
        let mut sums: Vec<Sums> = vec![([0.0; 3], [0.0; 3], 0.0); n];
        let mut triangles: Vec<Carrying> = Vec::with_capacity(faces.len());
        for &(f, e) in faces {
            let face = &self.mesh.faces[f];
            let t = face.triangle as usize;
            let k = self.corners(t);
            let mut at = [0u32; 3];
            for (c, &v) in face.vertices.iter().enumerate() {
                let w = barycentric(
                    &self.scene.triangles[t].vertices,
                    self.mesh.positions[v as usize],
                );
                at[c] = k[argmax(&w)];
                self.add(&mut sums[at[c] as usize], face.area, (f, c, e));
            }
            triangles.push((face.area, e, at));
        }
        let mut prim = self.json.clone();
        let attributes = self.attributes();
        let input = attributes
            .iter()
            .find(|(k, _)| k == "COLOR_0")
            .map(|&(_, a)| a);
        let colour = input
            .map(|a| self.read(a, n, "attributes.COLOR_0"))
            .transpose()?;
        self.add_light(
            b,
            &mut prim,
            (&sums, &triangles),
            colour.as_ref().map(|(c, d)| (c.as_slice(), *d)),
            input.map(|a| json!(a)),
        );
        if back {
            self.turn(b, &mut prim)?;
        }
        Ok(prim)
    }

    /// `prim` (the input's own vertices) turned into its back: the triangles reversed and the
    /// normals (also of morph targets) negated.
    fn turn(&self, b: &mut GltfBuilder, prim: &mut Value) -> Result<(), ImportError> {
        let n = self.vertices;
        {
            let reversed: Vec<u32> = self.tris.iter().flat_map(|&[a, b, c]| [a, c, b]).collect();
            prim["indices"] = json!(b.add_indices(&reversed));
            if let Some(o) = prim.as_object_mut() {
                o.remove("mode");
            }
            let mut negated = |a: &Value, what: &str| -> Result<Option<usize>, ImportError> {
                let Some(a) = a.as_u64() else {
                    return Ok(None);
                };
                let (data, _) = self.read(a as usize, n, what)?;
                let flipped: Vec<f32> = data.iter().map(|&x| -x as f32).collect();
                Ok(Some(b.add_floats(&flipped, 3, false)))
            };
            if let Some(a) = negated(&self.json["attributes"]["NORMAL"], "attributes.NORMAL")? {
                prim["attributes"]["NORMAL"] = json!(a);
            }
            let targets = self.json["targets"].as_array().into_iter().flatten();
            for (i, target) in targets.enumerate() {
                if let Some(a) = negated(&target["NORMAL"], "targets.NORMAL")? {
                    prim["targets"][i]["NORMAL"] = json!(a);
                }
            }
        }
        Ok(())
    }

    /// Welds the corners of `faces`: one output vertex per (mesh vertex, the input corners of
    /// the input triangle, edge or corner it lies on), with its input corners and weights.
    /// Returns the vertices and each face's three vertex ids.
    fn weld(&self, faces: &[(usize, usize)]) -> (Vec<Corners>, Vec<[u32; 3]>) {
        self.weld_apart(faces, None)
    }

    /// [`Primitive::weld`], with the vertices on a contact line one per side of it where
    /// `sectors` (`Mesh::contact_sectors`) are given.
    fn weld_apart(
        &self,
        faces: &[(usize, usize)],
        sectors: Option<&HashMap<(u32, u32), u32>>,
    ) -> (Vec<Corners>, Vec<[u32; 3]>) {
        let mut verts: Vec<Corners> = Vec::new();
        let mut keys: HashMap<(u32, [u32; 3], Option<u32>), u32> = HashMap::new();
        let mut ids = Vec::with_capacity(faces.len());
        for &(f, _) in faces {
            let face = &self.mesh.faces[f];
            let t = face.triangle as usize;
            let k = self.corners(t);
            let mut local = [0u32; 3];
            for (c, &v) in face.vertices.iter().enumerate() {
                let p = self.mesh.positions[v as usize];
                let w = clean(barycentric(&self.scene.triangles[t].vertices, p));
                let mut support = [u32::MAX; 3];
                for j in 0..3 {
                    if w[j] > 0.0 {
                        support[j] = k[j];
                    }
                }
                support.sort_unstable();
                let next = verts.len() as u32;
                let side = sectors.and_then(|s| s.get(&(v, f as u32)).copied());
                local[c] = *keys.entry((v, support, side)).or_insert_with(|| {
                    verts.push((k, w));
                    next
                });
            }
            ids.push(local);
        }
        (verts, ids)
    }

    /// The elements' faces as the primitive: vertices where faces meet in one input triangle,
    /// edge or corner (and, for vertex colours, on one side of a contact line), every
    /// attribute interpolated there from the input triangle.
    fn faces(
        &self,
        b: &mut GltfBuilder,
        faces: &[(usize, usize)],
        back: bool,
    ) -> Result<Value, ImportError> {
        let s = &self.scene.surfaces[self.surface];
        let (verts, ids) = self.weld_apart(faces, self.fitted.map(|c| &c.sectors));
        let mut sums: Vec<Sums> = vec![([0.0; 3], [0.0; 3], 0.0); verts.len()];
        let mut indices = Vec::with_capacity(3 * faces.len());
        let mut triangles: Vec<Carrying> = Vec::with_capacity(faces.len());
        for (&(f, e), local) in faces.iter().zip(&ids) {
            let mut local = *local;
            let area = self.mesh.faces[f].area;
            for (c, &id) in local.iter().enumerate() {
                self.add(&mut sums[id as usize], area, (f, c, e));
            }
            triangles.push((area, e, local));
            if s.mirrored {
                local.swap(1, 2);
            }
            indices.extend(local);
        }
        let (mut prim, colour) = self.gathered(b, &verts, &indices, back, true)?;
        let (colour, input) = match colour {
            Some((c, d, a)) => (Some((c, d)), Some(json!(a))),
            None => (None, None),
        };
        self.add_light(
            b,
            &mut prim,
            (&sums, &triangles),
            colour.as_ref().map(|(c, d)| (c.as_slice(), *d)),
            input,
        );
        Ok(prim)
    }

    /// The primitive with every input attribute (and morph target) gathered at `verts` and
    /// `indices` as its triangles; for the back, normals negated. Where `colour_apart`, the
    /// input's `COLOR_0` is not among the attributes but returned (values, components, the
    /// accessor written of them).
    #[allow(clippy::type_complexity)]
    fn gathered(
        &self,
        b: &mut GltfBuilder,
        verts: &[Corners],
        indices: &[u32],
        back: bool,
        colour_apart: bool,
    ) -> Result<(Value, Option<(Vec<f64>, usize, usize)>), ImportError> {
        let n = self.vertices;
        let mut prim = self.json.clone();
        let mut attributes = serde_json::Map::new();
        // The input's COLOR_0 interpolated: its values, and the accessor written of them.
        let mut colour = None;
        let mut skin: Vec<SkinSet> = Vec::new();
        for (name, a) in self.attributes() {
            let what = format!("attributes.{name}");
            if let Some(set) = name
                .strip_prefix("JOINTS_")
                .or(name.strip_prefix("WEIGHTS_"))
            {
                let Ok(set) = set.parse::<u32>() else {
                    continue;
                };
                let (data, dims) = self.read(a, n, &what)?;
                if dims != 4 {
                    return Err(ImportError::invalid(
                        format!("{}.{what}", self.at()),
                        "is not VEC4",
                    ));
                }
                let k = match skin.iter().position(|(s, _)| *s == set) {
                    Some(k) => k,
                    None => {
                        skin.push((set, Default::default()));
                        skin.len() - 1
                    }
                };
                if name.starts_with("JOINTS_") {
                    skin[k].1 .0 = data;
                } else {
                    skin[k].1 .1 = data;
                }
                continue;
            }
            let (data, dims) = self.read(a, n, &what)?;
            let smooth = name == "POSITION"
                || !name.starts_with('_')
                || self.source.root.accessors[a].normalized
                || matches!(
                    self.source.root.accessors[a].component_type,
                    gltf::json::validation::Checked::Valid(
                        gltf::json::accessor::GenericComponentType(
                            gltf::json::accessor::ComponentType::F32
                        )
                    )
                );
            let mut out = interpolate(verts, &data, dims, smooth);
            match name.as_str() {
                "NORMAL" => unit_vectors(verts, &mut out, 3, if back { -1.0 } else { 1.0 }),
                "TANGENT" => {
                    // xyz renormalised; the handedness w is the nearest corner's.
                    let nearest = interpolate(verts, &data, dims, false);
                    unit_vectors(verts, &mut out, 4, 1.0);
                    for (o, w) in out.chunks_exact_mut(4).zip(nearest.chunks_exact(4)) {
                        o[3] = w[3];
                    }
                }
                "COLOR_0" if colour_apart => {
                    let a = b.add_floats(&to_f32(&out), dims, false);
                    colour = Some((out, dims, a));
                    continue;
                }
                _ => {}
            }
            attributes.insert(
                name.clone(),
                json!(b.add_floats(&to_f32(&out), dims, name == "POSITION")),
            );
        }
        for (set, (joints, weights)) in &skin {
            if joints.len() != 4 * n || weights.len() != 4 * n {
                return Err(ImportError::invalid(
                    format!("{}.attributes.JOINTS_{set}", self.at()),
                    "has no WEIGHTS_n of the same set (or the other way round)",
                ));
            }
        }
        if !skin.is_empty() {
            let (j, w) = blend_skin(verts, &skin);
            let sets = skin.len();
            for (k, (set, _)) in skin.iter().enumerate() {
                let joints: Vec<u16> = (0..verts.len())
                    .flat_map(|v| j[(v * sets + k) * 4..(v * sets + k) * 4 + 4].to_vec())
                    .collect();
                let weights: Vec<f32> = (0..verts.len())
                    .flat_map(|v| w[(v * sets + k) * 4..(v * sets + k) * 4 + 4].to_vec())
                    .collect();
                attributes.insert(format!("JOINTS_{set}"), json!(b.add_u16s(&joints, 4)));
                attributes.insert(
                    format!("WEIGHTS_{set}"),
                    json!(b.add_floats(&weights, 4, false)),
                );
            }
        }
        prim["attributes"] = Value::Object(attributes);
        if let Some(targets) = self.json["targets"].as_array() {
            let mut out = Vec::new();
            for target in targets {
                let mut t = serde_json::Map::new();
                for (name, a) in target.as_object().into_iter().flatten() {
                    let Some(a) = a.as_u64() else { continue };
                    let (data, dims) = self.read(a as usize, n, &format!("targets.{name}"))?;
                    let mut d = interpolate(verts, &data, dims, true);
                    if name == "NORMAL" && back {
                        d.iter_mut().for_each(|x| *x = -*x);
                    }
                    t.insert(
                        name.clone(),
                        json!(b.add_floats(&to_f32(&d), dims, name == "POSITION")),
                    );
                }
                out.push(Value::Object(t));
            }
            prim["targets"] = Value::Array(out);
        }
        prim["indices"] = json!(b.add_indices(indices));
        if let Some(o) = prim.as_object_mut() {
            o.remove("mode");
        }
        Ok((prim, colour))
    }
}

/// An output vertex: the input vertices at the corners of the input triangle it lies in, and
/// its weights there.
type Corners = ([u32; 3], [f64; 3]);

fn argmax(w: &[f64; 3]) -> usize {
    (0..3).fold(0, |best, j| if w[j] > w[best] { j } else { best })
}

/// Weights below [`ON_EDGE`] set to 0, the rest renormalised (and clamped into [0, 1]).
fn clean(w: [f64; 3]) -> [f64; 3] {
    let w = w.map(|x| if x < ON_EDGE { 0.0 } else { x.min(1.0) });
    let sum: f64 = w.iter().sum();
    if sum > 0.0 {
        w.map(|x| x / sum)
    } else {
        [1.0, 0.0, 0.0]
    }
}

/// Per output vertex, its corners' values weighted (`smooth`) or the nearest corner's.
fn interpolate(verts: &[Corners], data: &[f64], dims: usize, smooth: bool) -> Vec<f64> {
    let mut out = Vec::with_capacity(verts.len() * dims);
    for (k, w) in verts {
        let nearest = argmax(w);
        for d in 0..dims {
            let at = |j: usize| data[k[j] as usize * dims + d];
            out.push(if smooth && w[nearest] < 1.0 {
                (0..3).filter(|&j| w[j] > 0.0).map(|j| w[j] * at(j)).sum()
            } else {
                at(nearest)
            });
        }
    }
    out
}

/// Normalises the xyz of each `stride`-wide element that was interpolated (a vertex at an
/// input corner keeps that corner's value as written), then multiplies it by `sign`.
fn unit_vectors(verts: &[Corners], data: &mut [f64], stride: usize, sign: f64) {
    for (e, (_, w)) in data.chunks_exact_mut(stride).zip(verts) {
        let len = e[..3].iter().map(|x| x * x).sum::<f64>().sqrt();
        let scale = if w[argmax(w)] < 1.0 && len > 0.0 {
            1.0 / len
        } else {
            1.0
        };
        e[..3].iter_mut().for_each(|x| *x *= sign * scale);
    }
}

/// One skin set of an input primitive: `n` of `JOINTS_n`/`WEIGHTS_n`, and their values per
/// input vertex (4 each).
type SkinSet = (u32, (Vec<f64>, Vec<f64>));

/// Joints and weights per output vertex for the skin sets given (`(set, (joints, weights))`
/// per input vertex): a vertex at an input corner keeps that corner's; elsewhere each joint's
/// weight is the barycentric blend of its weights at the corners, the heaviest `4 × sets`
/// kept and renormalised. Laid out `[(vertex × sets + set) × 4 + slot]`.
fn blend_skin(verts: &[Corners], skin: &[SkinSet]) -> (Vec<u16>, Vec<f32>) {
    let sets = skin.len();
    let mut joints = Vec::with_capacity(verts.len() * sets * 4);
    let mut weights = Vec::with_capacity(verts.len() * sets * 4);
    for (k, w) in verts {
        let nearest = argmax(w);
        if w[nearest] >= 1.0 {
            let v = k[nearest] as usize;
            for (_, (j, wt)) in skin {
                joints.extend(j[4 * v..4 * v + 4].iter().map(|&x| x as u16));
                weights.extend(wt[4 * v..4 * v + 4].iter().map(|&x| x as f32));
            }
            continue;
        }
        let mut total: Vec<(u16, f64)> = Vec::new();
        for c in 0..3 {
            if w[c] <= 0.0 {
                continue;
            }
            let v = k[c] as usize;
            for (_, (j, wt)) in skin {
                for slot in 0..4 {
                    let (joint, weight) = (j[4 * v + slot] as u16, wt[4 * v + slot] * w[c]);
                    if weight <= 0.0 {
                        continue;
                    }
                    match total.iter_mut().find(|(x, _)| *x == joint) {
                        Some(t) => t.1 += weight,
                        None => total.push((joint, weight)),
                    }
                }
            }
        }
        total.sort_by(|a, b| b.1.total_cmp(&a.1));
        total.truncate(4 * sets);
        let sum: f64 = total.iter().map(|t| t.1).sum();
        for slot in 0..4 * sets {
            let (j, wt) = total.get(slot).copied().unwrap_or((0, 0.0));
            joints.push(j);
            weights.push(if sum > 0.0 { (wt / sum) as f32 } else { 0.0 });
        }
    }
    (joints, weights)
}

fn to_f32(data: &[f64]) -> Vec<f32> {
    data.iter().map(|&x| x as f32).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn weights_at_an_edge_or_corner_are_cleaned_scale_free() {
        assert_eq!(clean([1.0, 1e-12, -1e-13]), [1.0, 0.0, 0.0]);
        let w = clean([0.5, 0.5 - 1e-12, 1e-12]);
        assert_eq!(w[2], 0.0);
        assert!((w[0] + w[1] - 1.0).abs() < 1e-15);
        // A real interior point keeps all three.
        assert!(clean([0.2, 0.3, 0.5]).iter().all(|&x| x > 0.0));
    }

    /// Two input vertices (0: all on joint 3; 1: half joint 3, half joint 5) and a vertex
    /// between them, plus one at vertex 1 itself.
    #[test]
    fn skin_weights_blend_per_joint_and_are_exact_at_corners() {
        let skin = vec![(
            0,
            (
                vec![3.0, 0.0, 0.0, 0.0, 3.0, 5.0, 0.0, 0.0],
                vec![1.0, 0.0, 0.0, 0.0, 0.5, 0.5, 0.0, 0.0],
            ),
        )];
        let verts = [([0, 1, 0], [0.5, 0.5, 0.0]), ([0, 1, 0], [0.0, 1.0, 0.0])];
        let (j, w) = blend_skin(&verts, &skin);
        // Between: joint 3 weighs 0.75, joint 5 0.25, heaviest first, the rest empty.
        assert_eq!(&j[..4], &[3, 5, 0, 0]);
        assert_eq!(&w[..4], &[0.75, 0.25, 0.0, 0.0]);
        // At vertex 1: its own values as written.
        assert_eq!(&j[4..], &[3, 5, 0, 0]);
        assert_eq!(&w[4..], &[0.5, 0.5, 0.0, 0.0]);
    }

    #[test]
    fn more_joints_than_slots_keep_the_heaviest_renormalised() {
        // Three corners of four distinct joints each (twelve joints in all, one set).
        let joints: Vec<f64> = (0..12).map(f64::from).collect();
        let weights = [0.4, 0.3, 0.2, 0.1].repeat(3);
        let skin = vec![(0, (joints, weights))];
        let third = 1.0 / 3.0;
        let (j, w) = blend_skin(&[([0, 1, 2], [third; 3])], &skin);
        assert_eq!(j.len(), 4);
        let sum: f32 = w.iter().sum();
        assert!((sum - 1.0).abs() < 1e-6, "{w:?}");
        // The heaviest are each corner's 0.4 joints (0, 4, 8), then a 0.3 one.
        assert_eq!(&j[..3], &[0, 4, 8]);
        assert!((w[0] - 0.4 / 1.5).abs() < 1e-6);
    }

    #[test]
    fn images_are_known_by_their_signature() {
        assert_eq!(sniff(b"\x89PNG\r\n\x1a\n...."), Some("image/png"));
        assert_eq!(sniff(&[0xFF, 0xD8, 0xFF, 0xE0]), Some("image/jpeg"));
        assert_eq!(sniff(b"RIFF\0\0\0\0WEBPVP8 "), Some("image/webp"));
        assert_eq!(sniff(b"\xABKTX 20\xBB\r\n\x1a\n"), Some("image/ktx2"));
        assert_eq!(sniff(b"GIF89a"), None);
    }

    #[test]
    fn interpolation_is_exact_at_corners_and_linear_between() {
        let data = [0.0, 10.0, 1.0, 20.0, 2.0, 30.0];
        let verts = [([0, 1, 2], [1.0, 0.0, 0.0]), ([0, 1, 2], [0.25, 0.25, 0.5])];
        let smooth = interpolate(&verts, &data, 2, true);
        assert_eq!(&smooth[..2], &[0.0, 10.0]);
        assert!((smooth[2] - 1.25).abs() < 1e-12 && (smooth[3] - 22.5).abs() < 1e-12);
        // Not smooth: the nearest corner's values.
        assert_eq!(&interpolate(&verts, &data, 2, false)[2..], &[2.0, 30.0]);
    }
}
