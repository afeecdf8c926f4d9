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
        object_elements: args.mesh.object_elements.clone(),
        ..Default::default()
    };
    let params = raw
        .validate(scene.bounds().diagonal())
        .map_err(|e| CliError::BadArguments(e.to_string()))?;
    let mesh =
        subdivide(&scene, &params.mesh).map_err(|e| CliError::BadArguments(e.to_string()))?;
    let report = hemibake::inspect::report(&scene, &mesh, args.force_full);
    let text = if args.json {
        let json =
            serde_json::to_string_pretty(&report).map_err(|e| CliError::Other(e.to_string()))?;
        format!("{json}\n")
    } else {
        report.to_string()
    };
    // A reader that stops early (`hemibake inspect … | head`) is no error: print! would panic.
    use std::io::Write;
    match std::io::stdout().lock().write_all(text.as_bytes()) {
        Err(e) if e.kind() != std::io::ErrorKind::BrokenPipe => {
            Err(CliError::Other(format!("cannot write the report: {e}")))
        }
        _ => Ok(()),
    }
}
