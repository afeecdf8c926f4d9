//! `hemibake inspect IN [--json]`.

use std::path::PathBuf;

use clap::Args;
use hemibake::mesh::subdivide;
use hemibake::params::RawParams;

use super::{load_scene, CliError, MeshArgs};

#[derive(Args, Debug)]
pub struct InspectArgs {
    /// The scene: .glb, or .gltf with data: URIs only
    pub input: PathBuf,
    /// Print one JSON object instead of text
    #[arg(long)]
    pub json: bool,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Plan as if every effect were simulated (the solve's --force-full)
    #[arg(long)]
    pub force_full: bool,
}

pub fn run(args: &InspectArgs) -> Result<(), CliError> {
    let scene = load_scene(&args.input)?;
    let raw = RawParams {
        element_size: args.mesh.element_size.clone(),
        patch_size: args.mesh.patch_size.clone(),
        ..Default::default()
    };
    let params = raw
        .validate(scene.bounds().diagonal())
        .map_err(|e| CliError::BadArguments(e.to_string()))?;
    let mesh =
        subdivide(&scene, &params.mesh).map_err(|e| CliError::BadArguments(e.to_string()))?;
    let report = hemibake::inspect::report(&scene, &mesh, args.force_full);
    if args.json {
        let text =
            serde_json::to_string_pretty(&report).map_err(|e| CliError::Other(e.to_string()))?;
        println!("{text}");
    } else {
        print!("{report}");
    }
    Ok(())
}
