//! The JSON documents of API.md: receiver elements in world space with their glTF source,
//! and, as the run provides them, the CSR rows `F(i → j)`, radiosity and irradiance.

use std::io::Write;

use serde::Serialize;

use crate::mesh::Mesh;
use crate::params::Method;
use crate::scene::Scene;
use crate::visibility::FormFactorMatrix;

/// One receiver element, as API.md's `patches[]` entries.
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct ElementRecord {
    /// Row (and column) index in `form_factors`.
    pub id: usize,
    /// glTF node name, or `node<index>`.
    pub node: String,
    pub mesh: usize,
    pub primitive: usize,
    /// Source triangle's index in its primitive.
    pub triangle: u32,
    pub area: f64,
    pub centroid: [f64; 3],
    pub normal: [f64; 3],
    /// The element's corners; for a cluster of faces, its outline (the first boundary
    /// loop, which is the whole outline where the cluster has no hole).
    pub vertices: Vec<[f64; 3]>,
    /// Faces of a cluster (an extension of API.md; absent for a single triangle).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub faces: Option<u32>,
    pub reflectance: [f64; 3],
    pub emission: [f64; 3],
    /// The other face of a double-sided surface (an extension of API.md's fields).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub twin: Option<u32>,
}

/// Every element of `mesh` as a record.
pub fn element_records(scene: &Scene, mesh: &Mesh) -> Vec<ElementRecord> {
    mesh.elements
        .iter()
        .enumerate()
        .map(|(i, e)| {
            let t = &scene.triangles[e.triangle as usize];
            let s = &scene.surfaces[t.surface as usize];
            let (reflectance, emission) = mesh.element_look(scene, i);
            ElementRecord {
                id: i,
                node: s.node_name.clone(),
                mesh: s.mesh,
                primitive: s.primitive,
                triangle: t.index,
                area: e.area,
                centroid: e.centroid.to_array(),
                normal: e.normal.to_array(),
                vertices: mesh
                    .outline(e.outline)
                    .next()
                    .unwrap_or_default()
                    .iter()
                    .map(|p| p.to_array())
                    .collect(),
                faces: (e.face_count > 1).then_some(e.face_count),
                reflectance,
                emission,
                twin: e.twin,
            }
        })
        .collect()
}

/// Statistics of a form-factor computation or solve (the `stats` object of API.md).
#[derive(Clone, Debug, Default, PartialEq, Serialize, serde::Deserialize)]
pub struct Stats {
    pub patches: usize,
    pub elements: usize,
    pub bsp_fragments: usize,
    pub bsp_depth: usize,
    /// Bytes of one hemicube's per-pixel buffers for the method and resolution.
    pub hemicube_bytes: usize,
    /// Hemicube workspaces made (at most one per worker thread).
    pub workspaces: usize,
    pub form_factor_ms: f64,
    /// Hemicubes shot (progressive refinement).
    pub shots: u64,
    pub solve_ms: f64,
}

/// The area-weighted mean radiosity of one surface (an extension of API.md).
#[derive(Clone, Debug, PartialEq, Serialize)]
pub struct SurfaceMean {
    pub node: String,
    pub mesh: usize,
    pub primitive: usize,
    /// Receiving area (both faces of a double-sided surface).
    pub area: f64,
    pub radiosity: [f64; 3],
    pub irradiance: [f64; 3],
}

/// The mean radiosity and irradiance of every surface.
pub fn surface_means(
    scene: &Scene,
    mesh: &Mesh,
    radiosity: &[[f64; 3]],
    irradiance: &[[f64; 3]],
) -> Vec<SurfaceMean> {
    let mut sums = vec![([0.0; 3], [0.0; 3], 0.0); scene.surfaces.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        let s = scene.triangles[e.triangle as usize].surface as usize;
        let (l, ir, a) = &mut sums[s];
        for c in 0..3 {
            l[c] += e.area * radiosity[i][c];
            ir[c] += e.area * irradiance[i][c];
        }
        *a += e.area;
    }
    scene
        .surfaces
        .iter()
        .zip(sums)
        .map(|(s, (l, ir, a))| SurfaceMean {
            node: s.node_name.clone(),
            mesh: s.mesh,
            primitive: s.primitive,
            area: a,
            radiosity: l.map(|x| if a > 0.0 { x / a } else { 0.0 }),
            irradiance: ir.map(|x| if a > 0.0 { x / a } else { 0.0 }),
        })
        .collect()
}

#[derive(Serialize)]
struct Csr<'a> {
    format: &'static str,
    rows: usize,
    row_offsets: &'a [u64],
    columns: &'a [u32],
    values: &'a [f64],
}

fn csr<S: serde::Serializer>(m: &Option<&FormFactorMatrix>, s: S) -> Result<S::Ok, S::Error> {
    match m {
        Some(m) => Csr {
            format: "csr",
            rows: m.rows,
            row_offsets: &m.row_offsets,
            columns: &m.columns,
            values: &m.values,
        }
        .serialize(s),
        None => s.serialize_none(),
    }
}

/// The whole document; absent parts are left out.
#[derive(Serialize)]
pub struct Document<'a> {
    pub method: Method,
    pub resolution: u32,
    pub patches: &'a [ElementRecord],
    #[serde(skip_serializing_if = "Option::is_none")]
    pub radiosity: Option<&'a [[f64; 3]]>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub irradiance: Option<&'a [[f64; 3]]>,
    #[serde(skip_serializing_if = "Option::is_none", serialize_with = "csr")]
    pub form_factors: Option<&'a FormFactorMatrix>,
    #[serde(skip_serializing_if = "Option::is_none")]
    pub surfaces: Option<&'a [SurfaceMean]>,
    /// The solve plan (solve results only).
    #[serde(skip_serializing_if = "Option::is_none")]
    pub plan: Option<&'a crate::plan::Plan>,
    /// How the solve ended (an extension of API.md): params, stop reason, energy.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub solve: Option<serde_json::Value>,
    pub stats: &'a Stats,
}

/// Writes the document as JSON, streaming (nothing is built in memory first).
pub fn write_json(doc: &Document<'_>, out: impl Write) -> serde_json::Result<()> {
    serde_json::to_writer(out, doc)
}
