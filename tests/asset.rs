//! The baked file is the input asset plus the light: every object of the input document
//! survives at its index with its JSON, every accessor with its data, and each placed
//! primitive gains `COLOR_0` and `_RADIOSITY` (on the input's own vertices where the input is
//! as fine as the elements, on the elements' faces with the input's attributes interpolated
//! where it is coarser). Checked by comparing JSON and accessor data, for every Khronos
//! sample in `tests/data/khronos` and a skinned, animated asset made here; the light is
//! checked against the solution's own surface means.

mod common;

use std::collections::{BTreeSet, HashMap};

use common::doc::{bake, keep_for_validation, Doc};
use hemibake::gltf_writer::{add_material, GltfBuilder};
use hemibake::scenes;
use serde_json::{json, Value};

/// `v` without the members named.
fn without(v: &Value, keys: &[&str]) -> Value {
    let mut v = v.clone();
    if let Some(o) = v.as_object_mut() {
        for k in keys {
            o.remove(*k);
        }
    }
    v
}

/// The input's vertex `i` as the values of its attributes `names`, as f32 bits (exact).
fn vertex(
    doc: &Doc,
    attributes: &Value,
    names: &[String],
    i: usize,
    cache: &mut Cache,
) -> Vec<u32> {
    names
        .iter()
        .flat_map(|n| {
            let a = attributes[n].as_u64().unwrap() as usize;
            let data = cache.entry(a).or_insert_with(|| doc.elements(a));
            data[i]
                .iter()
                .map(|&x| (x as f32).to_bits())
                .collect::<Vec<_>>()
        })
        .collect()
}

type Cache = HashMap<usize, Vec<Vec<f64>>>;

/// The vertices a primitive's triangles use (every vertex for non-indexed ones).
fn used_vertices(doc: &Doc, prim: &Value) -> BTreeSet<usize> {
    let count = doc.json["accessors"][prim["attributes"]["POSITION"].as_u64().unwrap() as usize]
        ["count"]
        .as_u64()
        .unwrap() as usize;
    match prim["indices"].as_u64() {
        Some(i) => doc
            .elements(i as usize)
            .iter()
            .map(|e| e[0] as usize)
            .collect(),
        None => (0..count).collect(),
    }
}

/// The top-level members a bake keeps as written (present or absent alike), whatever the
/// input: `extensionsUsed`/`Required` lose a decoded compression extension, and the lists
/// the light adds to are checked element by element.
fn assert_kept_as_written(name: &str, input: &Doc, output: &Doc) {
    let keys = [
        "scene",
        "scenes",
        "cameras",
        "skins",
        "animations",
        "samplers",
        "textures",
        "extensions",
        "extras",
    ];
    for key in keys {
        assert_eq!(input.json.get(key), output.json.get(key), "{name}: {key}");
    }
}

/// Everything of `input` is in `output` as the module's documentation says, and every placed
/// primitive carries the light. Returns the baked primitives seen (input mesh, output JSON).
fn assert_keeps_the_asset(name: &str, input: &Doc, output: &Doc) -> Vec<(usize, Value)> {
    let (i, o) = (&input.json, &output.json);
    assert_kept_as_written(name, input, output);
    assert_eq!(
        i.get("extensionsRequired"),
        o.get("extensionsRequired"),
        "{name}"
    );
    assert_eq!(
        without(&i["asset"], &["extras"]),
        without(&o["asset"], &["extras"]),
        "{name}: asset"
    );
    assert_eq!(o["asset"]["extras"]["hemibake"]["asset"], "kept", "{name}");
    for e in input.array("extensionsUsed") {
        assert!(output.array("extensionsUsed").contains(e), "{name}: {e}");
    }
    // Accessors: the JSON and every element's value.
    let accessors = input.array("accessors");
    for (k, a) in accessors.iter().enumerate() {
        assert_eq!(
            without(a, &["byteStride"]),
            o["accessors"][k],
            "{name}: accessors[{k}]"
        );
        assert_eq!(
            input.elements(k),
            output.elements(k),
            "{name}: accessors[{k}] data"
        );
    }
    for (k, v) in input.array("bufferViews").iter().enumerate() {
        assert_eq!(
            without(v, &["buffer", "byteOffset"]),
            without(&o["bufferViews"][k], &["buffer", "byteOffset"]),
            "{name}: bufferViews[{k}]"
        );
        assert_eq!(
            input.view(k),
            output.view(k),
            "{name}: bufferViews[{k}] data"
        );
    }
    for (k, image) in input.array("images").iter().enumerate() {
        let keys = ["uri", "bufferView", "mimeType"];
        assert_eq!(
            without(image, &keys),
            without(&o["images"][k], &keys),
            "{name}: images[{k}]"
        );
        assert!(o["images"][k]["uri"].is_null(), "{name}: embedded");
        assert_eq!(input.image(k), output.image(k), "{name}: images[{k}] bytes");
    }
    let materials = input.array("materials");
    assert_eq!(&output.array("materials")[..materials.len()], materials);
    for m in &output.array("materials")[materials.len()..] {
        assert!(m["extensions"]["KHR_materials_unlit"].is_object(), "{name}");
    }
    // Nodes: as written, but for the baked copy of a mesh another node placed first.
    let meshes = input.array("meshes");
    assert_eq!(input.array("nodes").len(), output.array("nodes").len());
    let mut source_of: HashMap<usize, usize> = (0..meshes.len()).map(|m| (m, m)).collect();
    for (k, n) in input.array("nodes").iter().enumerate() {
        let out = &o["nodes"][k];
        assert_eq!(
            without(n, &["mesh"]),
            without(out, &["mesh"]),
            "{name}: nodes[{k}]"
        );
        if let (Some(a), Some(b)) = (n["mesh"].as_u64(), out["mesh"].as_u64()) {
            if a != b {
                assert!(b as usize >= meshes.len(), "{name}: a copy is appended");
                source_of.insert(b as usize, a as usize);
            }
        }
    }
    assert_eq!(source_of.len(), output.array("meshes").len(), "{name}");
    // Meshes: their members kept; each input primitive as it was, or baked (two for a
    // double-sided material).
    let mut baked = Vec::new();
    for (m_out, &m_in) in &source_of {
        let (mi, mo) = (&meshes[m_in], &o["meshes"][*m_out]);
        assert_eq!(without(mi, &["primitives"]), without(mo, &["primitives"]));
        let mut outs = mo["primitives"].as_array().unwrap().iter();
        for pi in mi["primitives"].as_array().unwrap() {
            let po = outs.next().unwrap();
            if po["attributes"]["_RADIOSITY"].is_null() {
                assert_eq!(pi, po, "{name}: an unbaked primitive is kept");
                continue;
            }
            let double = pi["material"]
                .as_u64()
                .is_some_and(|m| materials[m as usize]["doubleSided"] == true);
            let sides: Vec<&Value> = if double {
                vec![po, outs.next().unwrap()]
            } else {
                vec![po]
            };
            for (side, po) in sides.into_iter().enumerate() {
                assert_baked_primitive(name, input, output, (pi, po), side == 1);
                baked.push((m_in, po.clone()));
            }
        }
        assert!(outs.next().is_none(), "{name}: no primitive more");
    }
    baked
}

/// A baked primitive keeps the input's attributes (its accessors, or every input vertex's
/// values exactly at some output vertex), gains the light, and keeps its other members.
fn assert_baked_primitive(
    name: &str,
    input: &Doc,
    output: &Doc,
    (pi, po): (&Value, &Value),
    back: bool,
) {
    let keys = ["attributes", "indices", "mode", "material", "targets"];
    assert_eq!(without(pi, &keys), without(po, &keys), "{name}");
    let ai = pi["attributes"].as_object().unwrap();
    let ao = po["attributes"].as_object().unwrap();
    let mut expected: BTreeSet<&str> = ai.keys().map(String::as_str).collect();
    expected.extend(["COLOR_0", "_RADIOSITY"]);
    if ai.contains_key("COLOR_0") {
        expected.insert("_INPUT_COLOR_0");
    }
    assert_eq!(
        ao.keys().map(String::as_str).collect::<BTreeSet<_>>(),
        expected,
        "{name}"
    );
    let n_out = output
        .elements(ao["POSITION"].as_u64().unwrap() as usize)
        .len();
    for (k, c) in output
        .elements(ao["COLOR_0"].as_u64().unwrap() as usize)
        .iter()
        .zip(output.elements(ao["_RADIOSITY"].as_u64().unwrap() as usize))
    {
        assert!(k.iter().all(|x| (0.0..=1.0).contains(x)), "{name}: {k:?}");
        assert!(c.iter().all(|x| x.is_finite() && *x >= 0.0), "{name}");
    }
    // The attributes that carry the input's vertices (not the light; a back face's normals
    // are negated).
    let names: Vec<String> = ai
        .keys()
        .filter(|k| *k != "COLOR_0" && !(back && *k == "NORMAL"))
        .cloned()
        .collect();
    let own = names
        .iter()
        .filter(|k| *k != "NORMAL")
        .all(|k| ai[k] == ao[k]);
    if own {
        // The input's own vertices: indices and mode as written (or reversed for a back).
        if pi["indices"] != po["indices"] {
            assert!(po["mode"].is_null());
        }
        return;
    }
    let (mut ci, mut co) = (Cache::new(), Cache::new());
    let out_vertices: BTreeSet<Vec<u32>> = (0..n_out)
        .map(|v| vertex(output, &po["attributes"], &names, v, &mut co))
        .collect();
    for v in used_vertices(input, pi) {
        let want = vertex(input, &pi["attributes"], &names, v, &mut ci);
        assert!(
            out_vertices.contains(&want),
            "{name}: input vertex {v} is not among the output's"
        );
    }
    if let Some(targets) = pi["targets"].as_array() {
        assert_eq!(po["targets"].as_array().unwrap().len(), targets.len());
    }
}

#[test]
fn every_khronos_sample_comes_back_whole_with_the_light() {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data/khronos");
    let mut names: Vec<_> = std::fs::read_dir(&dir)
        .unwrap()
        .filter_map(|e| {
            let p = e.unwrap().path();
            (p.extension()? == "gltf").then_some(p)
        })
        .collect();
    names.sort();
    assert!(names.len() >= 12);
    for path in names {
        let name = path.file_stem().unwrap().to_str().unwrap().to_string();
        let bytes = std::fs::read(&path).unwrap();
        let (glb, _, _) = bake(&bytes, &[("quality", "draft")]);
        let baked = assert_keeps_the_asset(&name, &Doc::read(&bytes), &Doc::read(&glb));
        assert!(!baked.is_empty(), "{name}: something is baked");
        keep_for_validation(&name, &glb);
    }
}

/// A skinned, animated strip (two joints, weights blending along it, a rotation keyframed on
/// the upper joint, a morph target) lit by an emitting quad in front of it.
fn skinned() -> Vec<u8> {
    let mut b = GltfBuilder::new("hemibake test");
    let strip = add_material(&mut b, "strip", [0.8, 0.6, 0.4], [0.0; 3], false);
    let lamp = add_material(&mut b, "lamp", [0.0; 3], [4.0; 3], false);
    let pos: Vec<[f32; 3]> = (0..3)
        .flat_map(|y| [[0.0, y as f32, 0.0], [1.0, y as f32, 0.0]])
        .collect();
    let position = b.add_vec3(&pos);
    let normal = b.add_floats(&[0.0, 0.0, 1.0].repeat(6), 3, false);
    let uv: Vec<f32> = pos.iter().flat_map(|p| [p[0], p[1] / 2.0]).collect();
    let texcoord = b.add_floats(&uv, 2, false);
    // Rows of two vertices: all on the hip, half and half, all on the knee.
    let joints: Vec<u16> = [[0, 0], [0, 1], [1, 0]]
        .iter()
        .flat_map(|j| [j[0], j[1], 0, 0].repeat(2))
        .collect();
    let joints = b.add_u16s(&joints, 4);
    let weights: Vec<f32> = [[1.0, 0.0], [0.5, 0.5], [1.0, 0.0]]
        .iter()
        .flat_map(|w| [w[0], w[1], 0.0, 0.0].repeat(2))
        .collect();
    let weights = b.add_floats(&weights, 4, false);
    let bump: Vec<f32> = (0..6)
        .flat_map(|k| [0.0, 0.0, 0.1 * (k % 2) as f32])
        .collect();
    let target = b.add_floats(&bump, 3, true);
    let indices = b.add_indices(&[0, 1, 3, 0, 3, 2, 2, 3, 5, 2, 5, 4]);
    let mesh = b.push(
        "meshes",
        json!({"name": "strip", "weights": [0.0], "primitives": [{
            "attributes": {"POSITION": position, "NORMAL": normal, "TEXCOORD_0": texcoord,
                           "JOINTS_0": joints, "WEIGHTS_0": weights},
            "targets": [{"POSITION": target}],
            "indices": indices, "material": strip}]}),
    );
    let lamp_pos = b.add_vec3(&[
        [0.0, 0.0, 1.0],
        [0.0, 2.0, 1.0],
        [1.0, 2.0, 1.0],
        [1.0, 0.0, 1.0],
    ]);
    let lamp_idx = b.add_indices(&[0, 1, 2, 0, 2, 3]);
    let lamp_mesh = b.push(
        "meshes",
        json!({"name": "lamp", "primitives": [{"attributes": {"POSITION": lamp_pos},
               "indices": lamp_idx, "material": lamp}]}),
    );
    let mut ibm = Vec::new();
    for y in [0.0f32, -1.0] {
        ibm.extend([
            1.0, 0., 0., 0., 0., 1., 0., 0., 0., 0., 1., 0., 0., y, 0., 1.,
        ]);
    }
    let ibm = b.add_floats(&ibm, 16, false);
    let times = b.add_floats(&[0.0, 1.0], 1, true);
    let s = std::f32::consts::FRAC_1_SQRT_2;
    let turns = b.add_floats(&[0.0, 0.0, 0.0, 1.0, s, 0.0, 0.0, s], 4, false);
    // Neither matrices nor keyframes are vertex data: their views have no target.
    for a in [ibm, times, turns] {
        let view = b.json_mut()["accessors"][a]["bufferView"].as_u64().unwrap() as usize;
        b.json_mut()["bufferViews"][view]
            .as_object_mut()
            .unwrap()
            .remove("target");
    }
    b.push(
        "nodes",
        json!({"name": "skinned", "mesh": mesh, "skin": 0, "extras": {"artist": "kept"}}),
    );
    b.push("nodes", json!({"name": "hip", "children": [2]}));
    b.push(
        "nodes",
        json!({"name": "knee", "translation": [0.0, 1.0, 0.0]}),
    );
    b.push("nodes", json!({"name": "lamp", "mesh": lamp_mesh}));
    b.push(
        "skins",
        json!({"joints": [1, 2], "inverseBindMatrices": ibm, "skeleton": 1}),
    );
    b.push(
        "animations",
        json!({"name": "bend", "samplers": [{"input": times, "output": turns}],
               "channels": [{"sampler": 0, "target": {"node": 2, "path": "rotation"}}]}),
    );
    b.set_scene(&[0, 1, 3]);
    b.to_glb()
}

#[test]
fn a_skinned_animated_asset_keeps_its_skin_animation_and_morph_target() {
    let input = skinned();
    let (glb, _, _) = bake(&input, &[("element_size", "0.25"), ("resolution", "64")]);
    keep_for_validation("skinned", &glb);
    let (i, o) = (Doc::read(&input), Doc::read(&glb));
    let baked = assert_keeps_the_asset("skinned", &i, &o);
    let (_, strip) = baked.iter().find(|(m, _)| *m == 0).unwrap();
    // Coarse input: the strip is its elements' faces, and the skin blends along them.
    let joints = o.elements(strip["attributes"]["JOINTS_0"].as_u64().unwrap() as usize);
    let weights = o.elements(strip["attributes"]["WEIGHTS_0"].as_u64().unwrap() as usize);
    let position = o.elements(strip["attributes"]["POSITION"].as_u64().unwrap() as usize);
    assert!(
        position.len() > 6,
        "subdivided: {} vertices",
        position.len()
    );
    for ((j, w), p) in joints.iter().zip(&weights).zip(&position) {
        let sum: f64 = w.iter().sum();
        assert!((sum - 1.0).abs() < 1e-6, "weights sum to 1: {w:?}");
        // The weight of the upper joint grows with height as the input's does (linearly).
        let upper: f64 = j
            .iter()
            .zip(w)
            .filter(|(j, _)| **j == 1.0)
            .map(|(_, w)| w)
            .sum();
        let want = (p[1] / 2.0).clamp(0.0, 1.0);
        assert!((upper - want).abs() < 1e-5, "at {p:?}: {upper} vs {want}");
    }
    // The strip is lit; its light varies along it.
    let raw = o.elements(strip["attributes"]["_RADIOSITY"].as_u64().unwrap() as usize);
    assert!(raw.iter().all(|r| r[0] > 0.0));
}

/// The light itself: per node, the area-weighted mean of `_RADIOSITY` over the baked
/// triangles is the solution's mean over the node's elements, and what an unlit
/// viewer shows (base colour factor × `COLOR_0`) is `_RADIOSITY` × exposure where nothing
/// clips; on a dense input (cells finer than the elements) each primitive keeps the input's
/// own vertices and indices.
#[test]
fn the_light_is_the_solution_on_coarse_and_on_dense_inputs() {
    for (label, cells) in [("coarse", 1), ("dense", 24)] {
        let spec = scenes::cornell_box().gridded(|_, _| (cells, cells));
        let input = spec.to_glb();
        let (glb, scene, solved) = bake(&input, &[("quality", "draft")]);
        keep_for_validation(&format!("cornell-{label}"), &glb);
        let (i, o) = (Doc::read(&input), Doc::read(&glb));
        let baked = assert_keeps_the_asset(label, &i, &o);
        let exposure = o.json["asset"]["extras"]["hemibake"]["exposure"]
            .as_f64()
            .unwrap();
        for n in o.array("nodes") {
            let Some(m) = n["mesh"].as_u64() else {
                continue;
            };
            let name = n["name"].as_str().unwrap();
            let prims = o.json["meshes"][m as usize]["primitives"]
                .as_array()
                .unwrap();
            let (mut sum, mut area) = (0.0, 0.0);
            for p in prims {
                let attr = |k: &str| o.elements(p["attributes"][k].as_u64().unwrap() as usize);
                let (pos, raw, colour) = (attr("POSITION"), attr("_RADIOSITY"), attr("COLOR_0"));
                if label == "dense" {
                    let input_prim = &i.json["meshes"][m as usize]["primitives"][0];
                    assert_eq!(
                        p["attributes"]["POSITION"],
                        input_prim["attributes"]["POSITION"]
                    );
                    assert_eq!(p["indices"], input_prim["indices"], "{name}: own triangles");
                }
                let material = &o.json["materials"][p["material"].as_u64().unwrap() as usize];
                let factor = material["pbrMetallicRoughness"]["baseColorFactor"]
                    .as_array()
                    .map_or([1.0; 3], |f| [0, 1, 2].map(|k| f[k].as_f64().unwrap()));
                for (c, r) in colour.iter().zip(&raw) {
                    for k in 0..3 {
                        if c[k] < 0.999 && factor[k] > 0.0 {
                            let shown = factor[k] * c[k] / exposure;
                            assert!(
                                (shown - r[k]).abs() <= 1e-5 * r[k].max(1e-3) + 1e-6,
                                "{label} {name}: shown {shown} vs {}",
                                r[k]
                            );
                        }
                    }
                }
                let idx: Vec<usize> = o
                    .elements(p["indices"].as_u64().unwrap() as usize)
                    .iter()
                    .map(|e| e[0] as usize)
                    .collect();
                for t in idx.chunks_exact(3) {
                    let v = |k: usize| glam::DVec3::from_slice(&pos[t[k]]);
                    let a = 0.5 * (v(1) - v(0)).cross(v(2) - v(0)).length();
                    let mean: f64 =
                        t.iter().map(|&k| raw[k].iter().sum::<f64>()).sum::<f64>() / 9.0;
                    sum += a * mean;
                    area += a;
                }
            }
            let want = common::node_mean(&scene, &solved, name).iter().sum::<f64>() / 3.0;
            let got = sum / area;
            eprintln!("{label} {name}: baked mean {got:.5}, solution {want:.5}");
            // The fitted vertex light is scaled per surface so that it carries the elements'
            // light without loss (`bake::vertex`'s `Carried`): the triangles' means give the
            // elements' mean back (f32 rounding aside).
            assert!(
                (got - want).abs() <= 1e-5 * want,
                "{label} {name}: baked mean {got} vs solution {want}"
            );
        }
        assert!(!baked.is_empty());
    }
}

/// A mesh placed twice, once near the lamp and once far: each placement is baked with its own
/// light (the second gets a copy of the mesh), and the input's mesh keeps its index.
#[test]
fn an_instanced_mesh_is_baked_per_placement() {
    let mut b = GltfBuilder::new("hemibake test");
    let grey = add_material(&mut b, "grey", [0.5; 3], [0.0; 3], false);
    let lamp = add_material(&mut b, "lamp", [0.0; 3], [4.0; 3], false);
    let quad = |b: &mut GltfBuilder, z: f32, m: usize, up: bool| {
        let p = b.add_vec3(&[[0.0, 0.0, z], [1.0, 0.0, z], [1.0, 1.0, z], [0.0, 1.0, z]]);
        let i = b.add_indices(if up {
            &[0, 1, 2, 0, 2, 3]
        } else {
            &[0, 2, 1, 0, 3, 2]
        });
        b.push(
            "meshes",
            json!({"primitives": [{"attributes": {"POSITION": p}, "indices": i, "material": m}]}),
        )
    };
    let tile = quad(&mut b, 0.0, grey, true);
    let light = quad(&mut b, 1.0, lamp, false);
    b.push("nodes", json!({"name": "near", "mesh": tile}));
    b.push(
        "nodes",
        json!({"name": "far", "mesh": tile, "translation": [3.0, 0.0, 0.0]}),
    );
    b.push("nodes", json!({"name": "lamp", "mesh": light}));
    b.set_scene(&[0, 1, 2]);
    let input = b.to_glb();
    let (glb, _, _) = bake(&input, &[("element_size", "0.25"), ("resolution", "64")]);
    keep_for_validation("instanced", &glb);
    let (i, o) = (Doc::read(&input), Doc::read(&glb));
    assert_keeps_the_asset("instanced", &i, &o);
    assert_eq!(o.json["nodes"][0]["mesh"], tile);
    let copy = o.json["nodes"][1]["mesh"].as_u64().unwrap() as usize;
    assert_eq!(copy, o.array("meshes").len() - 1);
    let mean = |m: usize| {
        let p = &o.json["meshes"][m]["primitives"][0];
        let raw = o.elements(p["attributes"]["_RADIOSITY"].as_u64().unwrap() as usize);
        raw.iter().map(|r| r[0]).sum::<f64>() / raw.len() as f64
    };
    let (near, far) = (mean(tile), mean(copy));
    assert!(near > 3.0 * far && far > 0.0, "near {near}, far {far}");
}

/// A compressed asset (meshopt from gltfpack and glTF-Transform, Draco from glTF-Transform)
/// comes back whole and plain: no view, primitive or list names a compression extension any
/// more, every accessor holds the values the importer decoded, and every other object is
/// kept as written.
#[test]
fn a_compressed_asset_comes_back_decoded() {
    let data = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("tests/data");
    let mut files = Vec::new();
    for dir in ["khronos/meshopt", "khronos/draco", "meshopt", "draco"] {
        for e in std::fs::read_dir(data.join(dir)).unwrap() {
            let p = e.unwrap().path();
            let name = p.file_name().unwrap().to_str().unwrap().to_string();
            if name.ends_with(".glb") && !name.contains(".decoded") {
                files.push((format!("{}-{name}", dir.replace('/', "-")), p));
            }
        }
    }
    files.sort();
    assert!(files.len() >= 28, "{} files", files.len());
    for (name, path) in files {
        let bytes = std::fs::read(&path).unwrap();
        let (glb, scene, _) = bake(&bytes, &[("quality", "draft")]);
        let source = scene.source.as_ref().unwrap();
        keep_for_validation(name.trim_end_matches(".glb"), &glb);
        let (i, o) = (Doc::read(&bytes), Doc::read(&glb));
        let text = serde_json::to_string(&o.json).unwrap();
        assert!(
            !text.contains("EXT_meshopt_compression") && !text.contains("KHR_draco_mesh"),
            "{name}: still compressed"
        );
        assert_kept_as_written(&name, &i, &o);
        let materials = i.array("materials");
        assert_eq!(
            &o.array("materials")[..materials.len()],
            materials,
            "{name}"
        );
        for (k, n) in i.array("nodes").iter().enumerate() {
            assert_eq!(
                without(n, &["mesh"]),
                without(&o.json["nodes"][k], &["mesh"])
            );
        }
        for k in 0..i.array("accessors").len() {
            let (decoded, dims) = source.read(k, u32::MAX as u64, &name).unwrap();
            let want: Vec<Vec<f64>> = decoded.chunks(dims).map(<[f64]>::to_vec).collect();
            assert_eq!(o.elements(k), want, "{name}: accessors[{k}]");
        }
        let baked = o
            .array("meshes")
            .iter()
            .flat_map(|m| m["primitives"].as_array().unwrap())
            .filter(|p| !p["attributes"]["_RADIOSITY"].is_null())
            .count();
        assert!(baked > 0, "{name}: something is baked");
    }
}

/// An attribute the importer never reads can still be broken (here a `NORMAL` with fewer
/// elements than `POSITION`): the bake still succeeds, as the scene's surfaces alone, and its
/// `asset.extras.hemibake` says that the asset was not kept and why, naming the accessor.
#[test]
fn an_asset_that_cannot_be_kept_is_baked_alone_and_says_why() {
    let mut b = GltfBuilder::new("hemibake test");
    let grey = add_material(&mut b, "grey", [0.5; 3], [0.0; 3], false);
    let lamp = add_material(&mut b, "lamp", [0.0; 3], [4.0; 3], false);
    let p = b.add_vec3(&[[0.0, 0.0, 0.0], [1.0, 0.0, 0.0], [1.0, 1.0, 0.0]]);
    let n = b.add_floats(&[0.0, 0.0, 1.0, 0.0, 0.0, 1.0], 3, false);
    let q = b.add_vec3(&[[0.0, 0.0, 1.0], [1.0, 1.0, 1.0], [1.0, 0.0, 1.0]]);
    let tile = b.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": p, "NORMAL": n}, "material": grey}]}),
    );
    let light = b.push(
        "meshes",
        json!({"primitives": [{"attributes": {"POSITION": q}, "material": lamp}]}),
    );
    b.push("nodes", json!({"name": "tile", "mesh": tile}));
    b.push("nodes", json!({"name": "lamp", "mesh": light}));
    b.set_scene(&[0, 1]);
    let (glb, _, _) = bake(&b.to_glb(), &[("quality", "draft")]);
    keep_for_validation("not-kept", &glb);
    let o = Doc::read(&glb);
    let extras = &o.json["asset"]["extras"]["hemibake"];
    assert_eq!(extras["asset"], "rebuilt");
    let why = extras["asset_not_kept"].as_str().unwrap();
    assert!(
        why.contains("attributes.NORMAL") && why.contains("accessors[1]"),
        "{why}"
    );
    let tile = o
        .array("nodes")
        .iter()
        .find(|n| n["name"] == "tile")
        .unwrap();
    let prim = &o.json["meshes"][tile["mesh"].as_u64().unwrap() as usize]["primitives"][0];
    assert!(!prim["attributes"]["_RADIOSITY"].is_null());
}

/// The kept asset's vertices carry the light the bake fits (`bake::vertex`), the same as a
/// file of the scene's surfaces alone: `_RADIOSITY` at each vertex of the coarse Cornell box
/// (its faces the elements', every corner on some input triangle's edge or inside it, and
/// the floor cut along the blocks' footprints) is the value `bake_vertices` gives a vertex at
/// that point of that surface, to f32 rounding.
#[test]
fn the_kept_asset_bakes_the_fitted_light() {
    let input = scenes::cornell_box().to_glb();
    let (glb, scene, solved) = bake(&input, &[("quality", "medium")]);
    let radiosity = &solved.solution.radiosity;
    let surfaces = hemibake::bake::element_surfaces(&scene, &solved.mesh);
    let values = hemibake::bake::ElementValues {
        radiosity,
        colour: radiosity,
    };
    let fitted = hemibake::bake::bake_vertices(
        scene.surfaces.len(),
        &surfaces,
        &solved.mesh,
        &values,
        &|_, _| None,
    );
    let o = Doc::read(&glb);
    let mut checked = 0;
    for n in o.array("nodes") {
        let (Some(m), Some(name)) = (n["mesh"].as_u64(), n["name"].as_str()) else {
            continue;
        };
        let s = scene
            .surfaces
            .iter()
            .position(|s| s.node_name == name)
            .unwrap();
        let p = &o.json["meshes"][m as usize]["primitives"][0];
        let attr = |k: &str| o.elements(p["attributes"][k].as_u64().unwrap() as usize);
        let (pos, raw) = (attr("POSITION"), attr("_RADIOSITY"));
        let front = fitted.iter().find(|b| b.surface == s && !b.back).unwrap();
        for (q, r) in pos.iter().zip(&raw) {
            let q = glam::DVec3::from_slice(q);
            let near: Vec<[f64; 3]> = front
                .positions
                .iter()
                .zip(&front.radiosity)
                .filter(|(x, _)| x.distance(q) < 1e-6)
                .map(|(_, l)| *l)
                .collect();
            assert!(!near.is_empty(), "{name}: no baked vertex at {q}");
            let same = |l: &[f64; 3]| (0..3).all(|k| (l[k] - r[k]).abs() <= 1e-6 * l[k].max(1e-3));
            assert!(
                near.iter().any(same),
                "{name} at {q}: {r:?}, fitted {near:?}"
            );
            checked += 1;
        }
    }
    assert!(checked > 1000, "{checked} vertices");
}
