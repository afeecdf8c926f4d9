//! An independent reference for radiosity: Monte Carlo path tracing of the mean exitant
//! radiance of every surface of a glTF scene.
//!
//! It shares no code with hemibake's solver or importer: the document is read with the `gltf`
//! crate's own accessors, rays are traced with the `obvhs` BVH (f32), and the sampling is its
//! own. What it assumes is what API.md states: Lambertian surfaces with reflectance
//! `baseColorFactor × (1 − metallicFactor)`, exitant radiance `emissiveFactor ×
//! emissiveStrength` on the front of an emitter (both sides when double-sided), single-sided
//! surfaces opaque and black from behind, directional lights in lux and point lights in candela
//! (`KHR_lights_punctual`).
//!
//! The estimator, per sample point x on a surface with normal n: `L(x) = Le + ρ · R(x)`, where
//! `R = E / π` is estimated by next-event estimation on the emitters (area sampling, shadow
//! ray), the punctual lights (shadow ray), and one cosine-distributed bounce, whose hit point
//! contributes its emission weighted against the emitter sample by the balance heuristic
//! (multiple importance sampling) and then its own reflected radiance; Russian roulette after
//! the second bounce. The per-surface mean and its standard error come from independent
//! paths over points spread uniformly by area.
#![allow(dead_code)]

use std::f64::consts::PI;

use glam::{DMat4, DVec3};
use obvhs::cwbvh::{builder::build_cwbvh_from_tris, CwBvh};
use obvhs::ray::{Ray, RayHit};
use obvhs::triangle::Triangle as BvhTriangle;
use obvhs::BvhBuildParams;
use rayon::prelude::*;

/// One mean: a flat part of a node (all its triangles in one plane), or a whole node where it
/// has more planes than [`CURVED_PLANES`].
#[derive(Clone, Debug)]
pub struct SurfaceMean {
    /// glTF node index and name.
    pub node: usize,
    pub node_name: String,
    /// A point of the plane and its unit normal (front side); `None` for a curved node.
    pub plane: Option<(DVec3, DVec3)>,
    /// Whether this is the back side of a double-sided surface.
    pub back: bool,
    pub area: f64,
    /// Mean exitant radiance per channel, and its standard error.
    pub mean: [f64; 3],
    pub stderr: [f64; 3],
}

/// Paths per unit of parallel work.
const CHUNK: usize = 1024;

/// A node with more distinct planes than this is treated as one curved surface.
pub const CURVED_PLANES: usize = 32;

#[derive(Clone, Debug)]
pub struct Reference {
    pub surfaces: Vec<SurfaceMean>,
    /// The scene's bounding-box diagonal.
    pub diagonal: f64,
}

impl Reference {
    /// The surface of node `node` that holds an element with centroid `p` and normal `n`: the
    /// flat surface whose plane contains `p` (within 1e-6 of the diagonal: the planes of a
    /// node are distinct by more than that) facing the same way, else the node's curved one.
    pub fn locate(&self, node: usize, p: DVec3, n: DVec3) -> Option<usize> {
        let tol = 1e-6 * self.diagonal;
        self.surfaces.iter().position(|s| {
            s.node == node
                && match s.plane {
                    Some((q, m)) => {
                        let m = if s.back { -m } else { m };
                        m.dot(n) > 0.999 && (p - q).dot(m).abs() <= tol
                    }
                    None => true,
                }
        })
    }

    /// Area-weighted mean per node (both sides of a double-sided node together), with its
    /// standard error, as surfaces without a plane.
    pub fn node_means(&self) -> Vec<SurfaceMean> {
        let mut out: Vec<SurfaceMean> = Vec::new();
        for s in &self.surfaces {
            let k = match out.iter().position(|o| o.node == s.node) {
                Some(k) => k,
                None => {
                    out.push(SurfaceMean {
                        plane: None,
                        back: false,
                        area: 0.0,
                        mean: [0.0; 3],
                        stderr: [0.0; 3],
                        ..s.clone()
                    });
                    out.len() - 1
                }
            };
            let o = &mut out[k];
            o.area += s.area;
            for c in 0..3 {
                o.mean[c] += s.area * s.mean[c];
                o.stderr[c] += (s.area * s.stderr[c]).powi(2);
            }
        }
        for o in &mut out {
            for c in 0..3 {
                o.mean[c] /= o.area;
                o.stderr[c] = o.stderr[c].sqrt() / o.area;
            }
        }
        out
    }
}

#[derive(Clone, Copy, Debug)]
struct Material {
    reflectance: DVec3,
    emission: DVec3,
    double_sided: bool,
}

#[derive(Clone, Copy, Debug)]
struct Tri {
    v: [DVec3; 3],
    normal: DVec3,
    area: f64,
    material: usize,
}

enum Punctual {
    /// Travel direction (unit) and illuminance at normal incidence per channel.
    Directional(DVec3, DVec3),
    /// Position and intensity per channel (candela).
    Point(DVec3, DVec3),
}

struct World {
    tris: Vec<Tri>,
    materials: Vec<Material>,
    lights: Vec<Punctual>,
    bvh: CwBvh,
    bvh_tris: Vec<BvhTriangle>,
    /// Emitting sides: (triangle, back side?) with the cumulative weight for sampling.
    emitters: Vec<(usize, bool)>,
    emitter_cdf: Vec<f64>,
    /// Each triangle's glTF node index and name.
    owner: Vec<(usize, String)>,
    diagonal: f64,
    /// How far a ray's origin is lifted off its surface: 1e-6 of the diagonal, far above the
    /// f32 BVH's rounding (6e-8 relative) and far below any feature of a real scene.
    lift: f64,
}

/// PCG64 (O'Neill 2014: a 128-bit LCG with the XSL-RR output): each path its own stream
/// (the seed picks the increment), so the result does not depend on the thread count.
struct Rng {
    state: u128,
    inc: u128,
}

impl Rng {
    const MUL: u128 = 0x2360_ED05_1FC6_5DA4_4385_DF64_9FCC_F645;

    fn new(seed: u64) -> Self {
        let mut r = Rng {
            state: 0,
            inc: ((seed as u128) << 1) | 1,
        };
        r.step();
        r.state = r
            .state
            .wrapping_add(0x4D59_5DF4_D0F3_3173 ^ ((seed as u128) << 64));
        r.step();
        r
    }
    fn step(&mut self) {
        self.state = self.state.wrapping_mul(Self::MUL).wrapping_add(self.inc);
    }
    fn next(&mut self) -> f64 {
        self.step();
        let x = ((self.state >> 64) as u64) ^ (self.state as u64);
        let bits = x.rotate_right((self.state >> 122) as u32);
        (bits >> 11) as f64 / (1u64 << 53) as f64
    }
}

fn uniform_in(t: &Tri, rng: &mut Rng) -> DVec3 {
    let (a, b) = (rng.next(), rng.next());
    let s = a.sqrt();
    t.v[0] * (1.0 - s) + t.v[1] * (s * (1.0 - b)) + t.v[2] * (s * b)
}

fn pick(cdf: &[f64], u: f64) -> usize {
    let x = u * cdf.last().copied().unwrap_or(0.0);
    cdf.partition_point(|&c| c <= x).min(cdf.len() - 1)
}

fn v3(p: DVec3) -> glam34::Vec3A {
    glam34::Vec3A::new(p.x as f32, p.y as f32, p.z as f32)
}

impl World {
    fn load(glb: &[u8]) -> World {
        let gltf = gltf::Gltf::from_slice(glb).expect("the reference reads the glTF");
        let blob = gltf.blob.clone().unwrap_or_default();
        let doc = gltf.document;
        let buffers: Vec<&[u8]> = doc
            .buffers()
            .map(|b| match b.source() {
                gltf::buffer::Source::Bin => blob.as_slice(),
                gltf::buffer::Source::Uri(_) => panic!("the reference reads GLB buffers only"),
            })
            .collect();
        let materials: Vec<Material> = doc
            .materials()
            .map(|m| {
                let pbr = m.pbr_metallic_roughness();
                let c = pbr.base_color_factor();
                let k = 1.0 - pbr.metallic_factor() as f64;
                let e = m.emissive_factor();
                let s = m.emissive_strength().unwrap_or(1.0) as f64;
                Material {
                    reflectance: DVec3::new(c[0] as f64, c[1] as f64, c[2] as f64) * k,
                    emission: DVec3::new(e[0] as f64, e[1] as f64, e[2] as f64) * s,
                    double_sided: m.double_sided(),
                }
            })
            .chain(std::iter::once(Material {
                // The glTF default material: white, metallic 1 → black for diffuse light.
                reflectance: DVec3::ZERO,
                emission: DVec3::ZERO,
                double_sided: false,
            }))
            .collect();
        let default_material = materials.len() - 1;
        let mut tris = Vec::new();
        let mut lights = Vec::new();
        let scene = doc
            .default_scene()
            .or_else(|| doc.scenes().next())
            .expect("a scene");
        let mut stack: Vec<(gltf::Node, DMat4)> =
            scene.nodes().map(|n| (n, DMat4::IDENTITY)).collect();
        let mut owner = Vec::new();
        while let Some((node, parent)) = stack.pop() {
            let local =
                DMat4::from_cols_array_2d(&node.transform().matrix().map(|c| c.map(f64::from)));
            let world = parent * local;
            if let Some(mesh) = node.mesh() {
                for prim in mesh.primitives() {
                    assert_eq!(
                        prim.mode(),
                        gltf::mesh::Mode::Triangles,
                        "the reference reads triangle lists"
                    );
                    let r = prim.reader(|b| Some(buffers[b.index()]));
                    let pos: Vec<DVec3> = r
                        .read_positions()
                        .expect("POSITION")
                        .map(|p| {
                            world.transform_point3(DVec3::new(
                                p[0] as f64,
                                p[1] as f64,
                                p[2] as f64,
                            ))
                        })
                        .collect();
                    let idx: Vec<u32> = match r.read_indices() {
                        Some(i) => i.into_u32().collect(),
                        None => (0..pos.len() as u32).collect(),
                    };
                    let flip = world.determinant() < 0.0;
                    let material = prim.material().index().unwrap_or(default_material);
                    for t in idx.chunks_exact(3) {
                        let mut v = [pos[t[0] as usize], pos[t[1] as usize], pos[t[2] as usize]];
                        if flip {
                            v.swap(1, 2);
                        }
                        let c = (v[1] - v[0]).cross(v[2] - v[0]);
                        let area = c.length() / 2.0;
                        if area > 0.0 {
                            tris.push(Tri {
                                v,
                                normal: c / (2.0 * area),
                                area,
                                material,
                            });
                            owner.push((node.index(), node.name().unwrap_or("").to_string()));
                        }
                    }
                }
            }
            if let Some(light) = node.light() {
                let color = DVec3::from(light.color().map(f64::from)) * light.intensity() as f64;
                match light.kind() {
                    gltf::khr_lights_punctual::Kind::Directional => {
                        lights.push(Punctual::Directional(
                            world.transform_vector3(DVec3::NEG_Z).normalize(),
                            color,
                        ))
                    }
                    gltf::khr_lights_punctual::Kind::Point => {
                        lights.push(Punctual::Point(world.transform_point3(DVec3::ZERO), color))
                    }
                    gltf::khr_lights_punctual::Kind::Spot { .. } => {
                        panic!("the reference traces no spot lights")
                    }
                }
            }
            stack.extend(node.children().map(|c| (c, world)));
        }
        let (lo, hi) = tris.iter().flat_map(|t| t.v).fold(
            (DVec3::splat(f64::INFINITY), DVec3::splat(f64::NEG_INFINITY)),
            |(a, b), p| (a.min(p), b.max(p)),
        );
        let diagonal = (hi - lo).length();
        let bvh_tris: Vec<BvhTriangle> = tris
            .iter()
            .map(|t| BvhTriangle {
                v0: v3(t.v[0]),
                v1: v3(t.v[1]),
                v2: v3(t.v[2]),
            })
            .collect();
        let bvh = build_cwbvh_from_tris(
            &bvh_tris,
            BvhBuildParams::medium_build(),
            &mut Default::default(),
        );
        let mut emitters = Vec::new();
        let mut emitter_cdf = Vec::new();
        let mut total = 0.0;
        for (i, t) in tris.iter().enumerate() {
            let m = &materials[t.material];
            let w = t.area * m.emission.element_sum();
            if w > 0.0 {
                for back in [false, true] {
                    if !back || m.double_sided {
                        total += w;
                        emitters.push((i, back));
                        emitter_cdf.push(total);
                    }
                }
            }
        }
        World {
            tris,
            owner,
            diagonal,
            materials,
            lights,
            bvh,
            bvh_tris,
            emitters,
            emitter_cdf,
            lift: 1e-6 * diagonal,
        }
    }

    /// The nearest triangle hit along `dir` from `origin` within `tmax`.
    fn hit(&self, origin: DVec3, dir: DVec3, tmax: f64) -> Option<(usize, f64)> {
        let ray = Ray::new(v3(origin), v3(dir), 0.0, tmax as f32);
        let mut h = RayHit::none();
        self.bvh
            .ray_traverse(ray, &mut h, |r, id| {
                self.bvh_tris[self.bvh.primitive_indices[id] as usize].intersect(r)
            })
            .then(|| {
                (
                    self.bvh.primitive_indices[h.primitive_id as usize] as usize,
                    h.t as f64,
                )
            })
    }

    fn blocked(&self, origin: DVec3, dir: DVec3, tmax: f64) -> bool {
        let ray = Ray::new(v3(origin), v3(dir), 0.0, tmax as f32);
        !self.bvh.ray_traverse_miss(ray, |r, id| {
            self.bvh_tris[self.bvh.primitive_indices[id] as usize].intersect(r)
        })
    }

    /// The area density with which [`direct`](Self::direct) picks a point on an emitting side
    /// of triangle `t`: its emission's share of the total, per area.
    fn light_pdf(&self, t: &Tri) -> f64 {
        let total = self.emitter_cdf.last().copied().unwrap_or(0.0);
        self.materials[t.material].emission.element_sum() / total
    }

    /// The cumulative areas of `tris`, to pick one of them by area.
    fn area_cdf(&self, tris: &[usize]) -> Vec<f64> {
        tris.iter()
            .scan(0.0, |a, &t| {
                *a += self.tris[t].area;
                Some(*a)
            })
            .collect()
    }

    /// `E / π` at `x` (normal `n`) from the emitters and the punctual lights, one sample each.
    fn direct(&self, x: DVec3, n: DVec3, rng: &mut Rng) -> DVec3 {
        let origin = x + n * self.lift;
        let mut sum = DVec3::ZERO;
        if !self.emitters.is_empty() {
            let k = pick(&self.emitter_cdf, rng.next());
            let (i, back) = self.emitters[k];
            let t = &self.tris[i];
            let y = uniform_in(t, rng);
            let d = y - origin;
            let dist = d.length();
            let w = d / dist;
            let cos_x = n.dot(w);
            let ny = if back { -t.normal } else { t.normal };
            let cos_y = -ny.dot(w);
            if cos_x > 0.0 && cos_y > 0.0 && !self.blocked(origin, w, dist * (1.0 - 1e-5)) {
                // 1e-5: stop short of the emitter itself (f32 distance rounding is ~1e-7).
                // Balance heuristic against the cosine bounce, which finds the same light
                // with the solid-angle density cos_x / π: the emitter sample alone has
                // unbounded variance where an emitter meets the receiver (a corner).
                let light = self.light_pdf(t) * dist * dist / cos_y;
                let bounce = cos_x / PI;
                sum += self.materials[t.material].emission
                    * (cos_x / (PI * light))
                    * (light / (light + bounce));
            }
        }
        for l in &self.lights {
            let (w, e, dist) = match *l {
                Punctual::Directional(dir, e) => (-dir, e, f64::INFINITY),
                Punctual::Point(p, i) => {
                    let d = p - origin;
                    let r = d.length();
                    (d / r, i / (r * r), r)
                }
            };
            let cos = n.dot(w);
            if cos > 0.0 && !self.blocked(origin, w, if dist.is_finite() { dist } else { f64::MAX })
            {
                sum += e * (cos / PI);
            }
        }
        sum
    }

    /// One path's estimate of the exitant radiance at `x` on triangle `tri` (side by `n`).
    fn radiance(&self, tri: usize, x: DVec3, n: DVec3, rng: &mut Rng) -> DVec3 {
        let m = &self.materials[self.tris[tri].material];
        let mut total = m.emission;
        let mut throughput = m.reflectance;
        let (mut x, mut n) = (x, n);
        for depth in 0.. {
            if throughput.max_element() <= 0.0 {
                break;
            }
            total += throughput * self.direct(x, n, rng);
            // Cosine-distributed bounce.
            let (u1, u2) = (rng.next(), rng.next());
            let r = u1.sqrt();
            let phi = 2.0 * PI * u2;
            let (b1, b2) = n.any_orthonormal_pair();
            let w = (b1 * (r * phi.cos()) + b2 * (r * phi.sin()) + n * (1.0 - u1).max(0.0).sqrt())
                .normalize();
            let Some((h, dist)) = self.hit(x + n * self.lift, w, f64::MAX) else {
                break;
            };
            let t = &self.tris[h];
            let hm = &self.materials[t.material];
            let facing = t.normal.dot(w) < 0.0;
            if !facing && !hm.double_sided {
                break;
            }
            // The bounce found an emitter: its share of the balance heuristic (see `direct`).
            if hm.emission.max_element() > 0.0 && (facing || hm.double_sided) {
                let cos_x = n.dot(w);
                let cos_y = if facing {
                    -t.normal.dot(w)
                } else {
                    t.normal.dot(w)
                };
                let light = self.light_pdf(t) * dist * dist / cos_y.max(f64::MIN_POSITIVE);
                let bounce = cos_x / PI;
                total += throughput * hm.emission * (bounce / (light + bounce));
            }
            x = x + n * self.lift + w * dist;
            n = if facing { t.normal } else { -t.normal };
            throughput *= hm.reflectance;
            if depth >= 2 {
                let q = throughput.max_element().clamp(0.05, 1.0);
                if rng.next() >= q {
                    break;
                }
                throughput /= q;
            }
        }
        total
    }
}

/// The triangles of one surface: a node's side, one plane (or the whole node where curved).
struct Group {
    node: usize,
    name: String,
    plane: Option<(DVec3, DVec3)>,
    back: bool,
    tris: Vec<usize>,
}

/// Groups the triangles into surfaces: per node and side, by plane; nodes with more than
/// [`CURVED_PLANES`] planes are one curved surface each.
fn surfaces(world: &World) -> Vec<Group> {
    let (owner, diagonal) = (&world.owner, world.diagonal);
    let tol = 1e-6 * diagonal;
    let mut groups: Vec<Group> = Vec::new();
    let mut node_groups: std::collections::BTreeMap<(usize, bool), Vec<usize>> = Default::default();
    for (i, t) in world.tris.iter().enumerate() {
        for back in [false, true] {
            if back && !world.materials[t.material].double_sided {
                continue;
            }
            let n = if back { -t.normal } else { t.normal };
            let list = node_groups.entry((owner[i].0, back)).or_default();
            let found = list.iter().copied().find(|&g| {
                let (q, m) = groups[g].plane.unwrap();
                let m = if back { -m } else { m };
                m.dot(n) > 1.0 - 1e-9 && t.v.iter().all(|v| (*v - q).dot(m).abs() <= tol)
            });
            match found {
                Some(g) => groups[g].tris.push(i),
                None => {
                    list.push(groups.len());
                    groups.push(Group {
                        node: owner[i].0,
                        name: owner[i].1.clone(),
                        plane: Some((t.v[0], t.normal)),
                        back,
                        tris: vec![i],
                    });
                }
            }
        }
    }
    // Nodes with many planes become one curved surface each.
    let mut merged: Vec<Group> = Vec::new();
    for list in node_groups.values() {
        if list.len() > CURVED_PLANES {
            let first = &groups[list[0]];
            merged.push(Group {
                node: first.node,
                name: first.name.clone(),
                plane: None,
                back: first.back,
                tris: list.iter().flat_map(|&g| groups[g].tris.clone()).collect(),
            });
        } else {
            for &g in list {
                let gr = &groups[g];
                merged.push(Group {
                    node: gr.node,
                    name: gr.name.clone(),
                    plane: gr.plane,
                    back: gr.back,
                    tris: gr.tris.clone(),
                });
            }
        }
    }
    merged
}

/// Traces `glb`: about `samples` paths per surface (at least 64), seeded by `seed`.
pub fn trace(glb: &[u8], samples: usize, seed: u64) -> Reference {
    let world = World::load(glb);
    let diagonal = world.diagonal;
    let merged = surfaces(&world);
    let samples = samples.max(64);
    let surfaces = merged
        .par_iter()
        .enumerate()
        .map(|(g, group)| {
            let cdf = world.area_cdf(&group.tris);
            // Fixed chunks summed in order: the same sums at any thread count.
            let chunks: Vec<(DVec3, DVec3)> = (0..samples.div_ceil(CHUNK))
                .into_par_iter()
                .map(|c| {
                    let mut sums = (DVec3::ZERO, DVec3::ZERO);
                    for k in c * CHUNK..((c + 1) * CHUNK).min(samples) {
                        let mut rng = Rng::new(seed ^ ((g as u64) << 32) ^ k as u64);
                        let t = group.tris[pick(&cdf, rng.next())];
                        let tri = &world.tris[t];
                        let x = uniform_in(tri, &mut rng);
                        let n = if group.back { -tri.normal } else { tri.normal };
                        let l = world.radiance(t, x, n, &mut rng);
                        sums.0 += l;
                        sums.1 += l * l;
                    }
                    sums
                })
                .collect();
            let (sum, sq) = chunks
                .iter()
                .fold((DVec3::ZERO, DVec3::ZERO), |a, b| (a.0 + b.0, a.1 + b.1));
            let m = samples as f64;
            let mean = sum / m;
            let var = (sq / m - mean * mean).max(DVec3::ZERO) / (m - 1.0);
            SurfaceMean {
                node: group.node,
                node_name: group.name.clone(),
                plane: group.plane,
                back: group.back,
                area: cdf.last().copied().unwrap_or(0.0),
                mean: mean.to_array(),
                stderr: var.to_array().map(f64::sqrt),
            }
        })
        .collect();
    Reference { surfaces, diagonal }
}

/// One surface of a comparison: the reference and hemibake's relative difference (%).
pub struct Row {
    pub name: String,
    pub label: String,
    pub reference: [f64; 3],
    pub stderr_pct: [f64; 3],
    pub error_pct: [f64; 3],
}

pub struct Report {
    pub rows: Vec<Row>,
    /// Per node: its name and hemibake's relative difference per channel (%).
    pub nodes: Vec<(String, [f64; 3])>,
    pub surface_rms: f64,
    pub surface_max: f64,
    pub node_rms: f64,
    pub node_max: f64,
}

impl Reference {
    /// hemibake's area-weighted mean radiosity over the elements on each surface against the
    /// reference; RMS and max of the relative differences over surfaces × channels whose
    /// reference value exceeds 1e-4 of the brightest, per surface and per node.
    pub fn compare(
        &self,
        scene: &hemibake::scene::Scene,
        solved: &hemibake::solver::Solved,
    ) -> Report {
        let reference = self;
        let groups = hemibake::solver::NodeGroups::new(scene, &solved.mesh);
        let mut sums = vec![(DVec3::ZERO, 0.0); reference.surfaces.len()];
        for (i, e) in solved.mesh.elements.iter().enumerate() {
            let node = groups.nodes[groups.group[i]].0;
            if let Some(s) = reference.locate(node, e.centroid, e.normal) {
                sums[s].0 += DVec3::from(solved.solution.radiosity[i]) * e.area;
                sums[s].1 += e.area;
            }
        }
        let brightest = reference
            .surfaces
            .iter()
            .flat_map(|s| s.mean)
            .fold(0.0, f64::max);
        let mut rows = Vec::new();
        let (mut sq, mut count, mut max) = (0.0, 0, 0.0f64);
        let mut per_node: Vec<(usize, DVec3, f64)> = Vec::new();
        for (s, (sum, area)) in reference.surfaces.iter().zip(&sums) {
            let ours = if *area > 0.0 {
                *sum / *area
            } else {
                DVec3::ZERO
            };
            match per_node.iter_mut().find(|n| n.0 == s.node) {
                Some(n) => {
                    n.1 += ours * s.area;
                    n.2 += s.area;
                }
                None => per_node.push((s.node, ours * s.area, s.area)),
            }
            let mut error_pct = [0.0; 3];
            for c in 0..3 {
                if s.mean[c] > 1e-4 * brightest {
                    let e = ours[c] / s.mean[c] - 1.0;
                    error_pct[c] = e * 100.0;
                    sq += e * e;
                    count += 1;
                    max = max.max(e.abs());
                }
            }
            rows.push(Row {
                name: s.node_name.clone(),
                label: match s.plane {
                    None => "all".into(),
                    Some((_, n)) => axis(n),
                },
                reference: s.mean,
                stderr_pct: std::array::from_fn(|c| 100.0 * s.stderr[c] / s.mean[c].max(1e-300)),
                error_pct,
            });
        }
        let (mut nsq, mut ncount, mut nmax) = (0.0, 0, 0.0f64);
        let mut nodes = Vec::new();
        for n in reference.node_means() {
            let (node, mean) = (n.node, n.mean);
            let (_, sum, area) = per_node.iter().find(|n| n.0 == node).unwrap();
            let ours = *sum / *area;
            let mut error_pct = [0.0; 3];
            for c in 0..3 {
                if mean[c] > 1e-4 * brightest {
                    let e = ours[c] / mean[c] - 1.0;
                    error_pct[c] = 100.0 * e;
                    nsq += e * e;
                    ncount += 1;
                    nmax = nmax.max(e.abs());
                }
            }
            nodes.push((n.node_name, error_pct));
        }
        Report {
            rows,
            nodes,
            surface_rms: (sq / count.max(1) as f64).sqrt(),
            surface_max: max,
            node_rms: (nsq / ncount.max(1) as f64).sqrt(),
            node_max: nmax,
        }
    }
}

/// `+x`, `-y`, … for an axis-aligned normal, else the nearest axis with `~`.
fn axis(n: DVec3) -> String {
    let a = n.abs();
    let (k, v) = if a.x >= a.y && a.x >= a.z {
        ('x', n.x)
    } else if a.y >= a.z {
        ('y', n.y)
    } else {
        ('z', n.z)
    };
    let sign = if v > 0.0 { '+' } else { '-' };
    if a.max_element() > 1.0 - 1e-9 {
        format!("{sign}{k}")
    } else {
        format!("~{sign}{k}")
    }
}

/// The exitant radiance at one point, estimated from paths that all start there.
#[derive(Clone, Debug)]
pub struct Probe {
    /// glTF node index.
    pub node: usize,
    pub point: DVec3,
    /// The side's unit normal.
    pub normal: DVec3,
    pub mean: [f64; 3],
    pub stderr: [f64; 3],
}

/// `per_surface` points on every surface (uniform by area, seeded by `seed`), each with the
/// mean of `paths` paths from it: the reference for the light's detail, where the surface
/// means of [`trace`] see only its average.
pub fn probe(glb: &[u8], per_surface: usize, paths: usize, seed: u64) -> Vec<Probe> {
    let world = World::load(glb);
    let groups = surfaces(&world);
    let points: Vec<(usize, usize, DVec3, DVec3)> = groups
        .iter()
        .enumerate()
        .flat_map(|(g, group)| {
            let cdf = world.area_cdf(&group.tris);
            let world = &world;
            (0..per_surface).map(move |k| {
                let mut rng = Rng::new(seed ^ 0x5eed_0000_0000 ^ ((g as u64) << 24) ^ k as u64);
                let t = group.tris[pick(&cdf, rng.next())];
                let tri = &world.tris[t];
                let n = if group.back { -tri.normal } else { tri.normal };
                (group.node, t, uniform_in(tri, &mut rng), n)
            })
        })
        .collect();
    points
        .par_iter()
        .enumerate()
        .map(|(k, &(node, t, x, n))| {
            let (mut sum, mut sq) = (DVec3::ZERO, DVec3::ZERO);
            for j in 0..paths {
                let mut rng = Rng::new(seed ^ ((k as u64) << 32) ^ j as u64);
                let l = world.radiance(t, x, n, &mut rng);
                sum += l;
                sq += l * l;
            }
            let m = paths.max(2) as f64;
            let mean = sum / m;
            let var = (sq / m - mean * mean).max(DVec3::ZERO) / (m - 1.0);
            Probe {
                node,
                point: x,
                normal: n,
                mean: mean.to_array(),
                stderr: var.to_array().map(f64::sqrt),
            }
        })
        .collect()
}

/// hemibake against the probes: the radiosity of the element holding each probe's point.
pub struct PointReport {
    /// RMS relative difference over probes × channels brighter than 1e-3 of the brightest,
    /// with the probes' own noise taken out: `sqrt(mean e² − mean (σ / L)²)`.
    pub rms: f64,
    /// The probes' own noise: RMS of `σ / L` over the same values.
    pub noise: f64,
    /// Values compared, and probes no element was found for.
    pub count: usize,
    pub missed: usize,
}

/// The barycentric weights of `p` in triangle `a b c` when `p` lies in its plane (within
/// 1e-6 of `scale`) and inside it (a point on an edge belongs to either triangle: 1e-9 is
/// the rounding of the coordinates, far below any face).
fn inside_triangle(p: DVec3, [a, b, c]: [DVec3; 3], normal: DVec3, scale: f64) -> Option<[f64; 3]> {
    if (p - a).dot(normal).abs() > 1e-6 * scale {
        return None;
    }
    let (e0, e1, w) = (b - a, c - a, p - a);
    let (d00, d01, d11) = (e0.dot(e0), e0.dot(e1), e1.dot(e1));
    let (d20, d21) = (w.dot(e0), w.dot(e1));
    let den = d00 * d11 - d01 * d01;
    let v = (d11 * d20 - d01 * d21) / den;
    let u = (d00 * d21 - d01 * d20) / den;
    (v >= -1e-9 && u >= -1e-9 && u + v <= 1.0 + 1e-9).then_some([1.0 - u - v, v, u])
}

/// The report of `values` (hemibake's radiosity at each probe, `None` where none was found)
/// against the probes.
fn point_report(probes: &[Probe], values: &[Option<[f64; 3]>]) -> PointReport {
    let brightest = probes.iter().flat_map(|p| p.mean).fold(0.0, f64::max);
    let (mut sq, mut noise, mut count, mut missed) = (0.0, 0.0, 0, 0);
    for (p, value) in probes.iter().zip(values) {
        let Some(value) = value else {
            missed += 1;
            continue;
        };
        for ((&v, &mean), &stderr) in value.iter().zip(&p.mean).zip(&p.stderr) {
            if mean > 1e-3 * brightest {
                let e = v / mean - 1.0;
                sq += e * e;
                noise += (stderr / mean).powi(2);
                count += 1;
            }
        }
    }
    let n = count.max(1) as f64;
    PointReport {
        rms: ((sq - noise) / n).max(0.0).sqrt(),
        noise: (noise / n).sqrt(),
        count,
        missed,
    }
}

/// Compares `solved` with `probes` element by element (piecewise constant, as solved): the
/// element whose face, on the probe's node and facing its way, holds the point.
pub fn compare_points(
    probes: &[Probe],
    scene: &hemibake::scene::Scene,
    solved: &hemibake::solver::Solved,
) -> PointReport {
    let mesh = &solved.mesh;
    let groups = hemibake::solver::NodeGroups::new(scene, mesh);
    let mut face_element = vec![0usize; mesh.faces.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        for f in e.faces() {
            face_element[f] = i;
        }
    }
    let diagonal = scene.bounds().diagonal();
    let values: Vec<Option<[f64; 3]>> = probes
        .par_iter()
        .map(|p| {
            (0..mesh.faces.len()).find_map(|f| {
                let face = &mesh.faces[f];
                let i = face_element[f];
                if groups.nodes[groups.group[i]].0 != p.node || face.normal.dot(p.normal) < 0.999 {
                    return None;
                }
                inside_triangle(p.point, mesh.face_corners(f), face.normal, diagonal)
                    .map(|_| solved.solution.radiosity[i])
            })
        })
        .collect();
    point_report(probes, &values)
}

/// Compares the baked vertex colours with `probes`: each probe's radiosity interpolated
/// (barycentric) from the vertices of the baked triangle that holds it, as a renderer shows
/// the baked file (`bake::bake_vertices`: each vertex the area-weighted mean of the elements
/// around it on its surface, never across a crease).
pub fn compare_points_baked(
    probes: &[Probe],
    scene: &hemibake::scene::Scene,
    solved: &hemibake::solver::Solved,
) -> PointReport {
    let mesh = &solved.mesh;
    let radiosity = &solved.solution.radiosity;
    let surfaces: Vec<usize> = mesh
        .elements
        .iter()
        .map(|e| scene.triangles[e.triangle as usize].surface as usize)
        .collect();
    let values = hemibake::bake::ElementValues {
        radiosity,
        colour: radiosity,
    };
    let prims =
        hemibake::bake::bake_vertices(scene.surfaces.len(), &surfaces, mesh, &values, &|_, _| None);
    let diagonal = scene.bounds().diagonal();
    let values: Vec<Option<[f64; 3]>> = probes
        .par_iter()
        .map(|p| {
            prims
                .iter()
                .filter(|prim| scene.surfaces[prim.surface].node == p.node)
                .find_map(|prim| {
                    prim.indices.chunks_exact(3).find_map(|t| {
                        let corners = [0, 1, 2].map(|k| prim.positions[t[k] as usize]);
                        let normal = (corners[1] - corners[0])
                            .cross(corners[2] - corners[0])
                            .normalize_or_zero();
                        if normal.dot(p.normal) < 0.999 {
                            return None;
                        }
                        let w = inside_triangle(p.point, corners, normal, diagonal)?;
                        let mut value = [0.0; 3];
                        for (k, &v) in t.iter().enumerate() {
                            for (c, x) in value.iter_mut().enumerate() {
                                *x += w[k] * prim.radiosity[v as usize][c];
                            }
                        }
                        Some(value)
                    })
                })
        })
        .collect();
    point_report(probes, &values)
}
