//! Outputs of a solve: the baked glTF (vertex radiosity) and the JSON documents of API.md.

mod form_factors;
mod gltf;
mod json;
pub mod preview;
mod vertex;

pub use form_factors::{
    form_factor_bytes, form_factor_media_type, write_form_factor_file, write_form_factor_json,
    FfData, FfWriteError,
};
pub use gltf::write_glb;
pub use json::{
    element_records, surface_means, write_json, Document, ElementRecord, Stats, SurfaceMean,
};
pub use vertex::{bake_vertices, BakedPrimitive};

use crate::mesh::Mesh;
use crate::params::Exposure;
use crate::scene::Scene;

/// The scale that maps radiosity to `COLOR_0`: fixed, or (auto) the one that maps the
/// brightest channel of the brightest non-emitting element to 1 (1 when nothing is lit).
pub fn exposure_scale(
    exposure: Exposure,
    scene: &Scene,
    mesh: &Mesh,
    radiosity: &[[f64; 3]],
) -> f64 {
    match exposure {
        Exposure::Fixed(k) => k,
        Exposure::Auto => {
            let brightest = mesh
                .elements
                .iter()
                .zip(radiosity)
                .filter(|(e, _)| {
                    !scene
                        .material_of(&scene.triangles[e.triangle as usize])
                        .is_emitter()
                })
                .map(|(_, l)| l[0].max(l[1]).max(l[2]))
                .fold(0.0, f64::max);
            if brightest > 0.0 {
                1.0 / brightest
            } else {
                1.0
            }
        }
    }
}

/// Each element's surface index.
pub fn element_surfaces(scene: &Scene, mesh: &Mesh) -> Vec<usize> {
    mesh.elements
        .iter()
        .map(|e| scene.triangles[e.triangle as usize].surface as usize)
        .collect()
}

use crate::params::SolveParams;
use crate::solver::Solved;

/// What a baked file and a solution document say about the run, for `asset.extras` and the
/// JSON's `solve`.
pub fn run_summary(params: &SolveParams, solved: &Solved, exposure: f64) -> serde_json::Value {
    let s = &solved.solution;
    serde_json::json!({
        "params": params,
        "plan": solved.plan,
        "stats": solved.stats,
        "stop": s.stop,
        "unshot_fraction": s.unshot_fraction,
        "shots": s.shots,
        "sweeps": s.sweeps,
        "energy": s.energy,
        "exposure": exposure,
    })
}

/// The baked `.glb` of a solve.
pub fn bake_glb(scene: &Scene, params: &SolveParams, solved: &Solved) -> Vec<u8> {
    let radiosity = &solved.solution.radiosity;
    let exposure = exposure_scale(params.exposure, scene, &solved.mesh, radiosity);
    let prims = bake_vertices(
        scene.surfaces.len(),
        &element_surfaces(scene, &solved.mesh),
        &solved.mesh,
        radiosity,
    );
    write_glb(
        scene,
        &prims,
        exposure,
        run_summary(params, solved, exposure),
    )
}

/// The solution JSON of a solve (radiosity, irradiance, surface means; form factors when the
/// solve kept them), written to `out`.
pub fn write_solution_json(
    scene: &Scene,
    params: &SolveParams,
    solved: &Solved,
    out: impl std::io::Write,
) -> serde_json::Result<()> {
    let s = &solved.solution;
    let records = element_records(scene, &solved.mesh);
    let surfaces = surface_means(scene, &solved.mesh, &s.radiosity, &s.irradiance);
    let exposure = exposure_scale(params.exposure, scene, &solved.mesh, &s.radiosity);
    let doc = Document {
        method: params.method,
        resolution: params.resolution,
        patches: &records,
        radiosity: Some(&s.radiosity),
        irradiance: Some(&s.irradiance),
        form_factors: solved.matrix.as_ref(),
        surfaces: Some(&surfaces),
        plan: Some(&solved.plan),
        solve: Some(run_summary(params, solved, exposure)),
        stats: &solved.stats,
    };
    write_json(&doc, out)
}
