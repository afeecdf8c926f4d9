//! Outputs of a solve: the baked glTF (vertex radiosity) and the JSON documents of API.md.

mod asset;
mod form_factors;
mod gltf;
mod json;
pub mod lightmap;
pub mod preview;
mod vertex;

pub use asset::{element_light, write_asset, Carrier, Light};
pub use form_factors::{
    form_factor_bytes, form_factor_media_type, write_form_factor_file, write_form_factor_json,
    FfData, FfWriteError,
};
pub use gltf::write_glb;
pub use json::{
    element_records, surface_means, write_json, Document, ElementRecord, Stats, SurfaceMean,
};
pub use vertex::{bake_vertices, corner_values, BakedPrimitive, CornerValues, ElementValues};

use crate::mesh::Mesh;
use crate::params::{Exposure, Output};
use crate::scene::Scene;

/// The scale that maps radiosity to `COLOR_0`: fixed, or (auto) the one that maps the
/// brightest channel of the brightest non-emitting element to 1 (1 when nothing is lit); where
/// a surface keeps its texture, the brightest of its elements' `COLOR_0` values (the light
/// alone, which exceeds the radiosity where the texture is dark) counts too, so that nothing
/// a viewer shows is clipped.
pub fn exposure_scale(
    exposure: Exposure,
    scene: &Scene,
    mesh: &Mesh,
    radiosity: &[[f64; 3]],
    irradiance: &[[f64; 3]],
) -> f64 {
    match exposure {
        Exposure::Fixed(k) => k,
        Exposure::Auto => {
            if let Some(source) = &scene.source {
                let light = element_light(scene, source, mesh, radiosity, irradiance);
                return auto_exposure(scene, mesh, radiosity, &light);
            }
            let textured = (0..scene.surfaces.len()).any(|s| scene.kept_map(s).is_some());
            let colours = if textured {
                element_colours(scene, mesh, &element_surfaces(scene, mesh), radiosity)
            } else {
                Vec::new()
            };
            auto_exposure(scene, mesh, radiosity, &colours)
        }
    }
}

/// The automatic exposure of [`exposure_scale`], given each element's `COLOR_0` value
/// (`colours`; empty where they are the radiosities).
fn auto_exposure(scene: &Scene, mesh: &Mesh, radiosity: &[[f64; 3]], colours: &[[f64; 3]]) -> f64 {
    let brightest = mesh
        .elements
        .iter()
        .enumerate()
        .filter(|(_, e)| {
            !scene
                .material_of(&scene.triangles[e.triangle as usize])
                .is_emitter()
        })
        .map(|(i, _)| {
            let l = colours.get(i).unwrap_or(&radiosity[i]);
            let r = &radiosity[i];
            l[0].max(l[1]).max(l[2]).max(r[0]).max(r[1]).max(r[2])
        })
        .fold(0.0, f64::max);
    if brightest > 0.0 {
        1.0 / brightest
    } else {
        1.0
    }
}

/// The automatic exposure of a lightmap: the one that maps the brightest channel of the
/// brightest non-emitting element's `E / π` (what its texels hold) to 1, so that a viewer's
/// diffuse colour × texel (the radiosity × exposure) is never clipped; 1 when nothing is lit.
fn lightmap_exposure(scene: &Scene, mesh: &Mesh, irradiance: &[[f64; 3]]) -> f64 {
    let brightest = mesh
        .elements
        .iter()
        .zip(irradiance)
        .filter(|(e, _)| {
            !scene
                .material_of(&scene.triangles[e.triangle as usize])
                .is_emitter()
        })
        .map(|(_, e)| e[0].max(e[1]).max(e[2]) / std::f64::consts::PI)
        .fold(0.0, f64::max);
    if brightest > 0.0 {
        1.0 / brightest
    } else {
        1.0
    }
}

/// What each element's `COLOR_0` carries: its radiosity; on a surface that keeps its base
/// colour texture, its radiosity over the mean of `baseColorFactor × baseColorTexture` under
/// it, so that the unlit material's base colour times `COLOR_0` gives the radiosity back
/// (0 where that mean is 0: nothing shows there).
pub fn element_colours(
    scene: &Scene,
    mesh: &Mesh,
    surfaces: &[usize],
    radiosity: &[[f64; 3]],
) -> Vec<[f64; 3]> {
    use rayon::prelude::*;
    (0..mesh.elements.len())
        .into_par_iter()
        .map(|i| {
            if scene.kept_map(surfaces[i]).is_none() {
                return radiosity[i];
            }
            let albedo = mesh.element_mean(i, |t, piece| scene.base_albedo(t, piece));
            light_over(radiosity[i], albedo)
        })
        .collect()
}

/// The light that `base` (what a material shows before `COLOR_0`) turns into `radiosity`,
/// per channel; 0 where the base is 0 (nothing shows there whatever the light).
fn light_over(radiosity: [f64; 3], base: [f64; 3]) -> [f64; 3] {
    std::array::from_fn(|c| {
        if base[c] > 0.0 {
            radiosity[c] / base[c]
        } else {
            0.0
        }
    })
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

/// The baked `.glb` of a solve: the input asset plus the light ([`write_asset`]) where the
/// scene keeps its source, else a file of the scene's surfaces alone ([`write_glb`]).
pub fn bake_glb(scene: &Scene, params: &SolveParams, solved: &Solved) -> Vec<u8> {
    let radiosity = &solved.solution.radiosity;
    if let Some(source) = &scene.source {
        let irradiance = &solved.solution.irradiance;
        let light = element_light(scene, source, &solved.mesh, radiosity, irradiance);
        let carrier = match params.output {
            Output::Lightmap => Carrier::Lightmap {
                texels: params.lightmap_texels,
            },
            _ => Carrier::VertexColours,
        };
        let exposure = match (params.exposure, carrier) {
            (Exposure::Fixed(k), _) => k,
            (Exposure::Auto, Carrier::VertexColours) => {
                auto_exposure(scene, &solved.mesh, radiosity, &light)
            }
            (Exposure::Auto, Carrier::Lightmap { .. }) => {
                lightmap_exposure(scene, &solved.mesh, irradiance)
            }
        };
        let values = Light {
            radiosity,
            light: &light,
            irradiance,
        };
        let mut extras = run_summary(params, solved, exposure);
        extras["asset"] = serde_json::json!("kept");
        match write_asset(
            scene,
            source,
            &solved.mesh,
            &values,
            exposure,
            extras,
            carrier,
        ) {
            Ok(glb) => return glb,
            Err(e) => {
                // The importer reads only what the light needs; an attribute it never read can
                // still be unreadable (a NORMAL of another count than POSITION): then the file
                // is the scene's surfaces alone, and says why.
                tracing::warn!(error = %e, "the asset could not be kept: baking the scene alone");
                return write_scene_glb(scene, params, solved, Some(e.to_string()));
            }
        }
    }
    write_scene_glb(scene, params, solved, None)
}

/// The baked file of the scene's surfaces alone ([`write_glb`]); `why` says why the asset was
/// not kept (`asset.extras.hemibake.asset` is `"rebuilt"` and `asset_not_kept` the reason).
fn write_scene_glb(
    scene: &Scene,
    params: &SolveParams,
    solved: &Solved,
    why: Option<String>,
) -> Vec<u8> {
    let radiosity = &solved.solution.radiosity;
    let surfaces = element_surfaces(scene, &solved.mesh);
    let colour = element_colours(scene, &solved.mesh, &surfaces, radiosity);
    let exposure = match params.exposure {
        Exposure::Fixed(k) => k,
        Exposure::Auto => auto_exposure(scene, &solved.mesh, radiosity, &colour),
    };
    let texcoord = |t: u32, p: glam::DVec3| {
        let t = t as usize;
        let r = scene.kept_map(scene.triangles[t].surface as usize)?;
        Some(scene.texcoord_at(t, r, p).to_array())
    };
    let prims = bake_vertices(
        scene.surfaces.len(),
        &surfaces,
        &solved.mesh,
        &ElementValues {
            radiosity,
            colour: &colour,
        },
        &texcoord,
    );
    let mut extras = run_summary(params, solved, exposure);
    extras["asset"] = serde_json::json!("rebuilt");
    if let Some(why) = why {
        extras["asset_not_kept"] = serde_json::json!(why);
    }
    write_glb(scene, &prims, exposure, extras)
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
    let exposure = exposure_scale(
        params.exposure,
        scene,
        &solved.mesh,
        &s.radiosity,
        &s.irradiance,
    );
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
