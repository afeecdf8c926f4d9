//! A plain description of a scene (named surfaces with materials) and its glTF output.

use glam::DVec3;
use serde_json::json;

use crate::gltf_writer::{add_material, GltfBuilder};

#[derive(Clone, Debug, PartialEq)]
pub struct MaterialSpec {
    pub name: String,
    pub reflectance: [f64; 3],
    pub emission: [f64; 3],
    pub double_sided: bool,
}

/// One node with one mesh of triangles, in world coordinates.
#[derive(Clone, Debug, PartialEq)]
pub struct SurfaceSpec {
    pub name: String,
    pub positions: Vec<[f64; 3]>,
    pub indices: Vec<u32>,
    /// Index into [`SceneSpec::materials`].
    pub material: usize,
}

/// A `KHR_lights_punctual` directional light on a node of its own.
#[derive(Clone, Debug, PartialEq)]
pub struct LightSpec {
    pub name: String,
    /// The direction the light travels (need not be unit length).
    pub direction: [f64; 3],
    pub color: [f64; 3],
    /// Lux at normal incidence.
    pub intensity: f64,
}

impl LightSpec {
    pub fn directional(name: &str, direction: [f64; 3], color: [f64; 3], intensity: f64) -> Self {
        LightSpec {
            name: name.into(),
            direction,
            color,
            intensity,
        }
    }
}

#[derive(Clone, Debug, Default, PartialEq)]
pub struct SceneSpec {
    pub materials: Vec<MaterialSpec>,
    pub surfaces: Vec<SurfaceSpec>,
    pub lights: Vec<LightSpec>,
}

impl SceneSpec {
    pub fn material(&mut self, name: &str, reflectance: [f64; 3], emission: [f64; 3]) -> usize {
        self.materials.push(MaterialSpec {
            name: name.into(),
            reflectance,
            emission,
            double_sided: false,
        });
        self.materials.len() - 1
    }

    /// Adds planar quads (corners in order around the quad) as one surface, each wound so
    /// that its front faces `toward` (or away from it when `toward` is behind the front).
    pub fn quads(&mut self, name: &str, quads: &[[[f64; 3]; 4]], material: usize, facing: Facing) {
        let mut s = SurfaceSpec {
            name: name.into(),
            positions: Vec::new(),
            indices: Vec::new(),
            material,
        };
        for q in quads {
            let mut q = *q;
            let [a, b, c, d] = q.map(DVec3::from);
            let n = (b - a).cross(c - a) + (c - a).cross(d - a);
            let centre = (a + b + c + d) / 4.0;
            let wants = match facing {
                Facing::Toward(p) => DVec3::from(p) - centre,
                Facing::AwayFrom(p) => centre - DVec3::from(p),
            };
            if n.dot(wants) < 0.0 {
                q.reverse();
            }
            let base = s.positions.len() as u32;
            s.positions.extend_from_slice(&q);
            s.indices.extend([0, 1, 2, 0, 2, 3].map(|i| base + i));
        }
        self.surfaces.push(s);
    }

    /// Adds a surface of raw triangles (`indices` into `positions`, wound as given).
    pub fn triangles(
        &mut self,
        name: &str,
        positions: Vec<[f64; 3]>,
        indices: Vec<u32>,
        material: usize,
    ) {
        self.surfaces.push(SurfaceSpec {
            name: name.into(),
            positions,
            indices,
            material,
        });
    }

    /// Cuts every quad added by [`quads`](Self::quads) into a `nu × nv` grid of quads (bilinear
    /// in its corners), `(nu, nv) = cells(surface name, corners)`; `nu` runs along the first
    /// edge. Triangles added otherwise are kept as they are.
    pub fn gridded(mut self, cells: impl Fn(&str, [DVec3; 4]) -> (usize, usize)) -> Self {
        for s in &mut self.surfaces {
            let quads: Option<Vec<[DVec3; 4]>> = s
                .indices
                .chunks(6)
                .map(|t| {
                    let b = t[0];
                    (t == [b, b + 1, b + 2, b, b + 2, b + 3])
                        .then(|| [0, 1, 2, 3].map(|k| DVec3::from(s.positions[(b + k) as usize])))
                })
                .collect();
            let Some(quads) = quads.filter(|_| s.indices.len() % 6 == 0) else {
                continue;
            };
            let (mut positions, mut indices) = (Vec::new(), Vec::new());
            for q in quads {
                let (nu, nv) = cells(&s.name, q);
                let (nu, nv) = (nu.max(1), nv.max(1));
                let at = |u: usize, v: usize| {
                    let (u, v) = (u as f64 / nu as f64, v as f64 / nv as f64);
                    let p = q[0] * (1.0 - u) * (1.0 - v)
                        + q[1] * u * (1.0 - v)
                        + q[2] * u * v
                        + q[3] * (1.0 - u) * v;
                    p.to_array()
                };
                for v in 0..nv {
                    for u in 0..nu {
                        let base = positions.len() as u32;
                        positions.extend([at(u, v), at(u + 1, v), at(u + 1, v + 1), at(u, v + 1)]);
                        indices.extend([0, 1, 2, 0, 2, 3].map(|i| base + i));
                    }
                }
            }
            s.positions = positions;
            s.indices = indices;
        }
        self
    }

    /// Multiplies every coordinate by `k`.
    pub fn scaled(mut self, k: f64) -> Self {
        for s in &mut self.surfaces {
            for p in &mut s.positions {
                *p = p.map(|c| c * k);
            }
        }
        self
    }

    /// The scene as a glTF document: one node and one mesh per surface.
    pub fn builder(&self) -> GltfBuilder {
        let mut b = GltfBuilder::new("hemibake scenes");
        for m in &self.materials {
            add_material(&mut b, &m.name, m.reflectance, m.emission, m.double_sided);
        }
        let mut roots = Vec::new();
        for s in &self.surfaces {
            let pos: Vec<[f32; 3]> = s.positions.iter().map(|p| p.map(|c| c as f32)).collect();
            let position = b.add_vec3(&pos);
            let indices = b.add_indices(&s.indices);
            let prim = json!({"attributes": {"POSITION": position}, "indices": indices,
                              "material": s.material});
            let mesh = b.push("meshes", json!({"name": s.name, "primitives": [prim]}));
            roots.push(b.push("nodes", json!({"name": s.name, "mesh": mesh})));
        }
        if !self.lights.is_empty() {
            b.use_extension("KHR_lights_punctual");
            let lights: Vec<_> = self
                .lights
                .iter()
                .map(|l| {
                    json!({"name": l.name, "type": "directional", "color": l.color,
                           "intensity": l.intensity})
                })
                .collect();
            b.json_mut()["extensions"] = json!({"KHR_lights_punctual": {"lights": lights}});
            for (i, l) in self.lights.iter().enumerate() {
                // A directional light shines along its node's local -Z.
                let to = DVec3::from(l.direction).normalize_or(DVec3::NEG_Z);
                let q = glam::DQuat::from_rotation_arc(DVec3::NEG_Z, to);
                let node = json!({"name": l.name, "rotation": [q.x, q.y, q.z, q.w],
                                  "extensions": {"KHR_lights_punctual": {"light": i}}});
                roots.push(b.push("nodes", node));
            }
        }
        b.set_scene(&roots);
        b
    }

    pub fn to_glb(&self) -> Vec<u8> {
        self.builder().to_glb()
    }

    pub fn to_gltf(&self) -> Vec<u8> {
        self.builder().to_gltf()
    }
}

/// Which way the quads of a surface face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Facing {
    /// Fronts face this point (the inside of a room).
    Toward([f64; 3]),
    /// Fronts face away from this point (the outside of a block).
    AwayFrom([f64; 3]),
}
