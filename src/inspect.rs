//! What `hemibake inspect` reports: scene statistics and the mesh at the chosen sizes.

use std::fmt;

use serde::Serialize;

use crate::geometry::{triangle_area, Aabb};
use crate::mesh::{Mesh, MeshParams};
use crate::scene::{Dropped, Scene};

/// The report, printed as text or (with `--json`) as one JSON object.
#[derive(Clone, Debug, Serialize)]
pub struct Report {
    pub scene: SceneReport,
    pub elements: usize,
    pub patches: usize,
    pub mesh: MeshParams,
    /// The solve plan (API.md's `plan`).
    pub plan: crate::plan::Plan,
}

#[derive(Clone, Debug, Serialize)]
pub struct SceneReport {
    pub triangles: usize,
    pub surfaces: usize,
    pub nodes: usize,
    /// Surfaces whose material emits.
    pub emitters: usize,
    pub emitter_area: f64,
    /// Flux leaving the emitters, π·L·A per channel (both faces of double-sided ones).
    pub emitted_power: [f64; 3],
    pub area: f64,
    pub bounds: Bounds,
    pub dropped: DroppedReport,
    pub materials: Vec<MaterialReport>,
    /// `KHR_lights_punctual` lights placed in the scene.
    pub lights: Vec<crate::scene::Light>,
    pub warnings: Vec<String>,
}

#[derive(Clone, Debug, Serialize)]
pub struct Bounds {
    pub min: [f64; 3],
    pub max: [f64; 3],
    pub diagonal: f64,
}

#[derive(Clone, Debug, Serialize)]
pub struct DroppedReport {
    #[serde(flatten)]
    pub by_reason: Dropped,
    pub total: usize,
}

#[derive(Clone, Debug, Serialize)]
pub struct MaterialReport {
    /// glTF material index; `null` for the glTF default material.
    pub index: Option<usize>,
    pub name: Option<String>,
    pub reflectance: [f64; 3],
    pub emission: [f64; 3],
    pub double_sided: bool,
    pub triangles: usize,
    /// The textures that multiply its factors, as decoded (absent when it has none).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub maps: Vec<MapReport>,
}

/// One texture a material reads.
#[derive(Clone, Debug, Serialize)]
pub struct MapReport {
    /// `baseColorTexture`, `metallicRoughnessTexture` or `emissiveTexture`.
    pub map: &'static str,
    /// Width and height held (after any reduction to the import's texture budget).
    pub texels: [usize; 2],
    /// The `TEXCOORD_n` set it reads.
    pub tex_coord: usize,
}

fn map_reports(scene: &Scene, m: &crate::scene::Material) -> Vec<MapReport> {
    let Some(maps) = m.maps.as_deref() else {
        return Vec::new();
    };
    [
        ("baseColorTexture", &maps.base_color),
        ("metallicRoughnessTexture", &maps.metallic_roughness),
        ("emissiveTexture", &maps.emissive),
    ]
    .into_iter()
    .filter_map(|(map, r)| {
        let r = r.as_ref()?;
        let top = &scene.textures[r.texture].levels[0];
        Some(MapReport {
            map,
            texels: [top.width, top.height],
            tex_coord: r.set,
        })
    })
    .collect()
}

/// Builds the report of `scene` meshed as `mesh`, with the plan (`force_full` as given).
pub fn report(scene: &Scene, mesh: &Mesh, force_full: bool) -> Report {
    let mut triangles_per_material = vec![0usize; scene.materials.len()];
    let mut emitter_area = 0.0;
    let mut power = [0.0; 3];
    for t in &scene.triangles {
        let m = scene.surfaces[t.surface as usize].material;
        triangles_per_material[m] += 1;
        let mat = &scene.materials[m];
        if mat.is_emitter() {
            let faces = if mat.double_sided { 2.0 } else { 1.0 };
            let a = triangle_area(&t.vertices) * faces;
            emitter_area += a;
            for (p, e) in power.iter_mut().zip(mat.emission) {
                *p += std::f64::consts::PI * e * a;
            }
        }
    }
    let bounds = scene.bounds();
    let b = if bounds.is_empty() {
        Aabb {
            min: Default::default(),
            max: Default::default(),
        }
    } else {
        bounds
    };
    Report {
        scene: SceneReport {
            triangles: scene.triangles.len(),
            surfaces: scene.surfaces.len(),
            nodes: scene.nodes.len(),
            emitters: scene
                .surfaces
                .iter()
                .filter(|s| scene.materials[s.material].is_emitter())
                .count(),
            emitter_area,
            emitted_power: power,
            area: scene.area(),
            bounds: Bounds {
                min: b.min.to_array(),
                max: b.max.to_array(),
                diagonal: bounds.diagonal(),
            },
            dropped: DroppedReport {
                by_reason: scene.dropped,
                total: scene.dropped.total(),
            },
            materials: scene
                .materials
                .iter()
                .zip(triangles_per_material)
                .map(|(m, triangles)| MaterialReport {
                    index: m.gltf_index,
                    name: m.name.clone(),
                    reflectance: m.reflectance,
                    emission: m.emission,
                    double_sided: m.double_sided,
                    triangles,
                    maps: map_reports(scene, m),
                })
                .collect(),
            lights: scene.lights.clone(),
            warnings: scene.warnings.clone(),
        },
        elements: mesh.elements.len(),
        patches: mesh.patches.len(),
        mesh: mesh.params,
        plan: crate::plan::analyse(scene, force_full),
    }
}

fn rgb(c: [f64; 3]) -> String {
    format!("({:.4}, {:.4}, {:.4})", c[0], c[1], c[2])
}

fn xyz(c: [f64; 3]) -> String {
    format!("[{:.6}, {:.6}, {:.6}]", c[0], c[1], c[2])
}

impl fmt::Display for Report {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        let s = &self.scene;
        writeln!(
            f,
            "scene      {} triangles in {} surfaces, {} nodes, {} materials",
            s.triangles,
            s.surfaces,
            s.nodes,
            s.materials.len()
        )?;
        writeln!(
            f,
            "bounds     {} – {} (diagonal {:.6})",
            xyz(s.bounds.min),
            xyz(s.bounds.max),
            s.bounds.diagonal
        )?;
        writeln!(f, "area       {:.6}", s.area)?;
        writeln!(
            f,
            "emitters   {} surfaces, area {:.6}, emitted power {}",
            s.emitters,
            s.emitter_area,
            rgb(s.emitted_power)
        )?;
        let d = &s.dropped.by_reason;
        writeln!(
            f,
            "dropped    {} triangles ({} with a repeated index, {} with zero area)",
            s.dropped.total, d.repeated_index, d.zero_area
        )?;
        writeln!(
            f,
            "mesh       {} patches, {} elements (patch_size {:.6}, element_size {:.6})",
            self.patches, self.elements, self.mesh.patch_size, self.mesh.element_size
        )?;
        writeln!(f, "materials")?;
        for m in &s.materials {
            let index = m.index.map_or("default".to_string(), |i| i.to_string());
            writeln!(
                f,
                "  {index:>7} {:<16} reflectance {} emission {}{} — {} triangles",
                m.name.as_deref().unwrap_or("-"),
                rgb(m.reflectance),
                rgb(m.emission),
                if m.double_sided { " double-sided" } else { "" },
                m.triangles
            )?;
            for t in &m.maps {
                writeln!(
                    f,
                    "          × {} {}×{} on TEXCOORD_{}",
                    t.map, t.texels[0], t.texels[1], t.tex_coord
                )?;
            }
        }
        for l in &s.lights {
            writeln!(
                f,
                "light      {:?} {} at {} toward {}, intensity {}",
                l.kind,
                l.name.as_deref().unwrap_or("-"),
                xyz(l.position.to_array()),
                xyz(l.direction.to_array()),
                rgb(l.intensity)
            )?;
        }
        writeln!(f, "plan")?;
        for n in &self.plan.notes {
            writeln!(f, "  {n}")?;
        }
        for w in &s.warnings {
            writeln!(f, "warning    {w}")?;
        }
        Ok(())
    }
}
