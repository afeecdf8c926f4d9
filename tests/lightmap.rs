//! `output = lightmap`: the baked asset keeps the input's triangles and carries the light in
//! lightmaps (`MOZ_lightmap` on `TEXCOORD_1`). Checked from the output file alone, as a viewer
//! reads it: each node's lightmap, sampled bilinearly over its triangles, has the node's mean
//! `E / π` of the solve; no bilinear sample of one chart reads a texel another chart reads; an
//! input with its own `TEXCOORD_1` keeps its vertices and gets the same light.

mod common;

use std::collections::HashMap;

use common::doc::{bake, keep_for_validation, Doc};
use glam::{DMat4, DQuat, DVec2, DVec3};
use hemibake::scenes;
use serde_json::Value;

/// One lightmap page: its side and linear values (`E / π`).
struct Map {
    side: usize,
    values: Vec<[f64; 3]>,
}

impl Map {
    /// What a bilinear, clamped sampler reads at `uv`.
    fn sample(&self, uv: DVec2) -> [f64; 3] {
        let q = uv * self.side as f64 - DVec2::splat(0.5);
        let (x0, y0) = (q.x.floor(), q.y.floor());
        let (fx, fy) = (q.x - x0, q.y - y0);
        let at = |x: f64, y: f64| {
            let x = (x as i64).clamp(0, self.side as i64 - 1) as usize;
            let y = (y as i64).clamp(0, self.side as i64 - 1) as usize;
            self.values[y * self.side + x]
        };
        let (a, b, c, d) = (
            at(x0, y0),
            at(x0 + 1.0, y0),
            at(x0, y0 + 1.0),
            at(x0 + 1.0, y0 + 1.0),
        );
        std::array::from_fn(|k| {
            (a[k] * (1.0 - fx) + b[k] * fx) * (1.0 - fy) + (c[k] * (1.0 - fx) + d[k] * fx) * fy
        })
    }
}

/// The lightmaps of a baked file, by texture index, decoded from their linear images.
fn lightmaps(doc: &Doc) -> HashMap<usize, Map> {
    let pages = doc.json["asset"]["extras"]["hemibake"]["lightmap"]["pages"]
        .as_array()
        .expect("a lightmap bake lists its pages");
    let mut out = HashMap::new();
    for page in pages {
        let image = page["image"].as_u64().unwrap();
        let linear = page["linear_image"].as_u64().unwrap() as usize;
        let scale = page["scale"].as_f64().unwrap();
        let texture = doc
            .array("textures")
            .iter()
            .position(|t| t["source"].as_u64() == Some(image))
            .unwrap();
        let img = image::load_from_memory(&doc.image(linear))
            .unwrap()
            .to_rgb16();
        assert_eq!(img.width(), img.height());
        let side = img.width() as usize;
        assert_eq!(page["size"].as_u64(), Some(side as u64));
        let values = img
            .pixels()
            .map(|p| p.0.map(|v| v as f64 / 65535.0 * scale))
            .collect();
        out.insert(texture, Map { side, values });
    }
    out
}

/// Each node's world matrix.
fn world_matrices(doc: &Doc) -> Vec<DMat4> {
    let nodes = doc.array("nodes");
    let local = |n: &Value| -> DMat4 {
        if let Some(m) = n["matrix"].as_array() {
            let m: Vec<f64> = m.iter().map(|x| x.as_f64().unwrap()).collect();
            return DMat4::from_cols_slice(&m);
        }
        let v = |key: &str, default: &[f64]| -> Vec<f64> {
            n[key].as_array().map_or(default.to_vec(), |a| {
                a.iter().map(|x| x.as_f64().unwrap()).collect()
            })
        };
        let t = v("translation", &[0.0; 3]);
        let r = v("rotation", &[0.0, 0.0, 0.0, 1.0]);
        let s = v("scale", &[1.0; 3]);
        DMat4::from_scale_rotation_translation(
            DVec3::new(s[0], s[1], s[2]),
            DQuat::from_xyzw(r[0], r[1], r[2], r[3]),
            DVec3::new(t[0], t[1], t[2]),
        )
    };
    let mut parent = vec![None; nodes.len()];
    for (i, n) in nodes.iter().enumerate() {
        for c in n["children"].as_array().into_iter().flatten() {
            parent[c.as_u64().unwrap() as usize] = Some(i);
        }
    }
    (0..nodes.len())
        .map(|mut i| {
            let mut m = local(&nodes[i]);
            while let Some(p) = parent[i] {
                m = local(&nodes[p]) * m;
                i = p;
            }
            m
        })
        .collect()
}

/// A baked primitive's triangles: world corners and `TEXCOORD_1` per corner, the lightmap's
/// texture index, and each triangle's chart (its connected component over shared vertices).
struct Triangles {
    texture: usize,
    corners: Vec<([DVec3; 3], [DVec2; 3])>,
    chart: Vec<usize>,
}

/// The lightmapped triangles of every node, by node name (`node<index>` where it has none).
fn node_triangles(doc: &Doc) -> HashMap<String, Vec<Triangles>> {
    let world = world_matrices(doc);
    let mut out: HashMap<String, Vec<Triangles>> = HashMap::new();
    for (i, node) in doc.array("nodes").iter().enumerate() {
        let Some(m) = node["mesh"].as_u64() else {
            continue;
        };
        let name = node["name"]
            .as_str()
            .map_or(format!("node{i}"), str::to_string);
        for prim in doc.json["meshes"][m as usize]["primitives"]
            .as_array()
            .unwrap()
        {
            let material = &doc.json["materials"][prim["material"].as_u64().unwrap() as usize];
            let lightmap = &material["extensions"]["MOZ_lightmap"];
            let texture = lightmap["index"].as_u64().unwrap() as usize;
            let set = lightmap["texCoord"].as_u64().unwrap();
            let attr = |k: &str| prim["attributes"][k].as_u64().unwrap() as usize;
            let positions = doc.elements(attr("POSITION"));
            let uvs = doc.elements(attr(&format!("TEXCOORD_{set}")));
            let indices: Vec<usize> = match prim["indices"].as_u64() {
                Some(a) => doc
                    .elements(a as usize)
                    .iter()
                    .map(|e| e[0] as usize)
                    .collect(),
                None => (0..positions.len()).collect(),
            };
            // Charts: union-find over the vertices the triangles share, a vertex being the
            // same as another at the same position and UV (a chart across split vertices).
            let mut root: Vec<usize> = (0..positions.len()).collect();
            let mut same: HashMap<Vec<u64>, usize> = HashMap::new();
            fn find(root: &mut [usize], mut v: usize) -> usize {
                while root[v] != v {
                    root[v] = root[root[v]];
                    v = root[v];
                }
                v
            }
            for v in 0..positions.len() {
                let key: Vec<u64> = positions[v]
                    .iter()
                    .chain(&uvs[v])
                    .map(|x| x.to_bits())
                    .collect();
                let first = *same.entry(key).or_insert(v);
                let (a, b) = (find(&mut root, v), find(&mut root, first));
                root[a] = b;
            }
            for t in indices.chunks_exact(3) {
                for k in 1..3 {
                    let (a, b) = (find(&mut root, t[0]), find(&mut root, t[k]));
                    root[a] = b;
                }
            }
            let mut corners = Vec::new();
            let mut chart = Vec::new();
            for t in indices.chunks_exact(3) {
                let p = [0, 1, 2].map(|k| {
                    let e = &positions[t[k]];
                    world[i].transform_point3(DVec3::new(e[0], e[1], e[2]))
                });
                let q = [0, 1, 2].map(|k| DVec2::new(uvs[t[k]][0], uvs[t[k]][1]));
                corners.push((p, q));
                chart.push(find(&mut root, t[0]));
            }
            out.entry(name.clone()).or_default().push(Triangles {
                texture,
                corners,
                chart,
            });
        }
    }
    out
}

/// Each node's area-weighted mean of its lightmap, sampled bilinearly at the centroids of
/// sub-triangles half a texel across.
fn lightmap_means(doc: &Doc) -> HashMap<String, [f64; 3]> {
    let maps = lightmaps(doc);
    node_triangles(doc)
        .into_iter()
        .map(|(name, prims)| {
            let (mut sum, mut area) = ([0.0; 3], 0.0);
            for prim in &prims {
                let map = &maps[&prim.texture];
                for (p, q) in &prim.corners {
                    let a = 0.5 * (p[1] - p[0]).cross(p[2] - p[0]).length();
                    let longest = (0..3)
                        .map(|k| (q[(k + 1) % 3] - q[k]).length())
                        .fold(0.0, f64::max);
                    let n = ((longest * map.side as f64 * 2.0).ceil() as usize).clamp(1, 1024);
                    let mut s = [0.0; 3];
                    let mut count = 0.0;
                    for i in 0..n {
                        for j in 0..n - i {
                            let mut points = vec![(i as f64 + 1.0 / 3.0, j as f64 + 1.0 / 3.0)];
                            if i + j + 1 < n {
                                points.push((i as f64 + 2.0 / 3.0, j as f64 + 2.0 / 3.0));
                            }
                            for (u, v) in points {
                                let (u, v) = (u / n as f64, v / n as f64);
                                let uv = q[0] * (1.0 - u - v) + q[1] * u + q[2] * v;
                                let x = map.sample(uv);
                                for k in 0..3 {
                                    s[k] += x[k];
                                }
                                count += 1.0;
                            }
                        }
                    }
                    for k in 0..3 {
                        sum[k] += a * s[k] / count;
                    }
                    area += a;
                }
            }
            (name, sum.map(|s| s / area))
        })
        .collect()
}

/// Each node's area-weighted mean `E / π` over its elements, from the solve.
fn solved_means(
    scene: &hemibake::scene::Scene,
    solved: &hemibake::solver::Solved,
) -> HashMap<String, [f64; 3]> {
    let mut sums: HashMap<String, ([f64; 3], f64)> = HashMap::new();
    for (e, irr) in solved.mesh.elements.iter().zip(&solved.solution.irradiance) {
        let t = &scene.triangles[e.triangle as usize];
        let s = sums
            .entry(scene.surfaces[t.surface as usize].node_name.clone())
            .or_default();
        for (sum, x) in s.0.iter_mut().zip(irr) {
            *sum += e.area * x / std::f64::consts::PI;
        }
        s.1 += e.area;
    }
    sums.into_iter()
        .map(|(n, (s, a))| (n, s.map(|x| x / a)))
        .collect()
}

/// Every node's lightmap mean within `tol` (relative) of its solved mean, for channels above
/// 1e-3 of the brightest; returns the worst difference.
fn assert_means_agree(label: &str, doc: &Doc, want: &HashMap<String, [f64; 3]>, tol: f64) -> f64 {
    let got = lightmap_means(doc);
    let brightest = want.values().flatten().fold(0.0f64, |m, &x| m.max(x));
    let mut worst = 0.0f64;
    for (name, w) in want {
        let g = got
            .get(name)
            .unwrap_or_else(|| panic!("{label}: node {name} has no lightmap"));
        for k in 0..3 {
            if w[k] > 1e-3 * brightest {
                let d = (g[k] - w[k]).abs() / w[k];
                worst = worst.max(d);
                assert!(
                    d <= tol,
                    "{label}: node {name} channel {k}: lightmap {} against solved {} ({:.2}%)",
                    g[k],
                    w[k],
                    100.0 * d
                );
            }
        }
    }
    eprintln!(
        "{label}: {} nodes, worst lightmap mean off by {:.3}%",
        want.len(),
        100.0 * worst
    );
    worst
}

/// Whether the closed triangle `q` meets the axis-aligned box `[lo, hi]` (separating axes: the
/// box's two and the triangle's three edge normals).
fn meets(q: &[DVec2; 3], lo: DVec2, hi: DVec2) -> bool {
    let box_corners = [lo, DVec2::new(hi.x, lo.y), hi, DVec2::new(lo.x, hi.y)];
    let mut axes = vec![DVec2::X, DVec2::Y];
    for k in 0..3 {
        axes.push((q[(k + 1) % 3] - q[k]).perp());
    }
    axes.iter().all(|&a| {
        let span = |pts: &[DVec2]| {
            pts.iter()
                .map(|p| p.dot(a))
                .fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), x| {
                    (l.min(x), h.max(x))
                })
        };
        let (t0, t1) = span(q);
        let (b0, b1) = span(&box_corners);
        t0 <= b1 && b0 <= t1
    })
}

/// No texel that a bilinear sample anywhere on one chart reads is read by another chart: a
/// sample at `q` reads the texels whose centres lie within one texel of it on each axis, so
/// texel `(i, j)` serves the triangles that meet `[i − 0.5, i + 1.5] × [j − 0.5, j + 1.5]`.
/// Returns the number of charts.
fn assert_charts_apart(doc: &Doc) -> usize {
    let maps = lightmaps(doc);
    let mut owner: HashMap<(usize, usize, usize), (usize, usize)> = HashMap::new();
    let mut charts = std::collections::HashSet::new();
    for (p, prim) in node_triangles(doc).values().flatten().enumerate() {
        let side = maps[&prim.texture].side as f64;
        for ((_, q), &chart) in prim.corners.iter().zip(&prim.chart) {
            let id = (p, chart);
            charts.insert(id);
            let q = q.map(|x| x * side);
            let lo = q[0].min(q[1]).min(q[2]);
            let hi = q[0].max(q[1]).max(q[2]);
            let (x0, y0) = ((lo.x - 1.5).floor().max(0.0), (lo.y - 1.5).floor().max(0.0));
            let (x1, y1) = ((hi.x + 1.5).ceil().min(side), (hi.y + 1.5).ceil().min(side));
            for y in y0 as usize..y1 as usize {
                for x in x0 as usize..x1 as usize {
                    let c = DVec2::new(x as f64, y as f64);
                    if !meets(&q, c - DVec2::splat(0.5), c + DVec2::splat(1.5)) {
                        continue;
                    }
                    let was = *owner.entry((prim.texture, x, y)).or_insert(id);
                    assert_eq!(
                        was, id,
                        "texel ({x}, {y}) of texture {} is read by two charts",
                        prim.texture
                    );
                }
            }
        }
    }
    charts.len()
}

const PAIRS: &[(&str, &str)] = &[("quality", "draft"), ("output", "lightmap")];

#[test]
fn the_cornell_box_lightmap_holds_the_solved_light_and_its_charts_stay_apart() {
    let input = scenes::cornell_box().to_glb();
    let (glb, scene, solved) = bake(&input, PAIRS);
    keep_for_validation("lightmap-cornell", &glb);
    let doc = Doc::read(&glb);
    assert!(doc
        .array("extensionsUsed")
        .iter()
        .any(|e| e == "MOZ_lightmap"));
    let charts = assert_charts_apart(&doc);
    // Each wall, the floor and ceiling, every block face: one chart (the floor a single one).
    assert!(charts >= 16, "{charts} charts");
    let want = solved_means(&scene, &solved);
    assert_means_agree("cornell", &doc, &want, 0.01);

    // The input's triangles are kept: as many per node as it had.
    let input_doc = Doc::read(&input);
    let count = |d: &Doc| -> usize {
        node_triangles(d)
            .values()
            .flatten()
            .map(|p| p.corners.len())
            .sum()
    };
    let input_triangles: usize = input_doc
        .array("meshes")
        .iter()
        .flat_map(|m| m["primitives"].as_array().unwrap())
        .map(|p| {
            input_doc.json["accessors"][p["indices"].as_u64().unwrap() as usize]["count"]
                .as_u64()
                .unwrap() as usize
                / 3
        })
        .sum();
    assert_eq!(count(&doc), input_triangles);

    // The charts' UVs are the first set where the input has none.
    for mesh in doc.array("meshes") {
        let prim = &mesh["primitives"][0];
        assert!(prim["attributes"]["TEXCOORD_0"].is_u64(), "{prim}");
        assert!(prim["attributes"]["TEXCOORD_1"].is_null(), "{prim}");
    }

    // An input with a TEXCOORD_1 keeps its own vertices and UVs and gets the same light on
    // pages of its own: the lightmapped file with its UVs as TEXCOORD_1 too, baked again.
    let mut with_uv1 = doc.json.clone();
    for mesh in with_uv1["meshes"].as_array_mut().unwrap() {
        for prim in mesh["primitives"].as_array_mut().unwrap() {
            prim["attributes"]["TEXCOORD_1"] = prim["attributes"]["TEXCOORD_0"].clone();
        }
    }
    let glb = hemibake::gltf_writer::glb(&with_uv1, &doc.buffers[0]);
    let doc = Doc::read(&glb);
    let (again, scene2, solved2) = bake(&glb, PAIRS);
    keep_for_validation("lightmap-cornell-own-uv", &again);
    let doc2 = Doc::read(&again);
    for (m, mesh) in doc.array("meshes").iter().enumerate() {
        for (p, prim) in mesh["primitives"].as_array().unwrap().iter().enumerate() {
            let other = &doc2.json["meshes"][m]["primitives"][p];
            assert_eq!(prim["attributes"], other["attributes"], "mesh {m}");
            assert_eq!(prim["indices"], other["indices"], "mesh {m}");
        }
    }
    assert_means_agree(
        "cornell, own TEXCOORD_1",
        &doc2,
        &solved_means(&scene2, &solved2),
        0.01,
    );
}

#[test]
fn the_level_lightmap_holds_the_solved_light() {
    let input = scenes::hall(1).to_glb();
    let (glb, scene, solved) = bake(&input, PAIRS);
    keep_for_validation("lightmap-hall", &glb);
    let doc = Doc::read(&glb);
    let charts = assert_charts_apart(&doc);
    assert!(charts > 50, "{charts} charts");
    assert_means_agree("hall", &doc, &solved_means(&scene, &solved), 0.01);
}

#[test]
fn lightmap_texels_set_the_density_and_are_refused_without_a_lightmap() {
    let input = scenes::cornell_box().to_glb();
    let (glb, ..) = bake(
        &input,
        &[
            ("quality", "draft"),
            ("output", "lightmap"),
            ("lightmap_texels", "50"),
        ],
    );
    let doc = Doc::read(&glb);
    let lm = &doc.json["asset"]["extras"]["hemibake"]["lightmap"];
    assert_eq!(lm["texels_per_unit"], 50.0);
    // 50 texels per unit on a box about 0.55 units a side: pages far smaller than the default.
    assert!(lm["pages"][0]["size"].as_u64().unwrap() <= 256, "{lm}");
    let refused = hemibake::params::RawParams::from_pairs([("lightmap_texels", "50")])
        .unwrap()
        .validate(1.0)
        .unwrap_err()
        .to_string();
    assert!(refused.contains("lightmap_texels"), "{refused}");
    for bad in ["0", "-3", "NaN", "many"] {
        let e = hemibake::params::RawParams::from_pairs([
            ("output", "lightmap"),
            ("lightmap_texels", bad),
        ])
        .unwrap()
        .validate(1.0)
        .unwrap_err()
        .to_string();
        assert!(e.contains("lightmap_texels"), "{bad}: {e}");
    }
}

#[cfg(feature = "server")]
#[test]
fn the_service_bakes_lightmaps_and_refuses_what_it_cannot_hold() {
    use common::server::{problem, Server};
    use std::time::Duration;
    let server = Server::start(hemibake::service::Config::default());
    let input = scenes::cornell_box().to_glb();
    let id = server.submit(input.clone(), "quality=draft&output=lightmap");
    server.wait_for(&id, "succeeded", Duration::from_secs(120));
    let r = server.get(&format!("/v1/jobs/{id}/result"));
    assert_eq!(r.status(), 200);
    assert_eq!(r.headers()["content-type"], "model/gltf-binary");
    let glb = r.bytes().unwrap().to_vec();
    assert!(hemibake::bake::lightmap::is_lightmapped(&glb));
    assert!(lightmap_means(&Doc::read(&glb)).len() == 8);
    // A preview draws vertex colours, which a lightmapped file does not have.
    let p = problem(server.get(&format!("/v1/jobs/{id}/preview.png")), 409);
    assert!(
        p["detail"].as_str().unwrap().contains("output=lightmap"),
        "{p}"
    );

    // lightmap_texels without a lightmap, and more texels than a bake may hold: 400s naming it.
    let r = server.post(input.clone(), "model/gltf-binary", "lightmap_texels=10");
    let p = problem(r, 400);
    assert!(
        p["detail"].as_str().unwrap().contains("lightmap_texels"),
        "{p}"
    );
    let r = server.post(
        input,
        "model/gltf-binary",
        "output=lightmap&lightmap_texels=100000",
    );
    let p = problem(r, 400);
    let detail = p["detail"].as_str().unwrap();
    assert!(
        detail.contains("lightmap_texels") && detail.contains("texels"),
        "{p}"
    );
    server.stop().unwrap();
}
