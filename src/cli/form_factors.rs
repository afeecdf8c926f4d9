//! `hemibake form-factors IN -o FF.(json|safetensors) [--aggregate node] [--ff-format F]
//! [solve parameters]`.

use std::path::PathBuf;

use clap::Args;
use hemibake::bake::{write_form_factor_file, FfData};
use hemibake::params::Aggregate;
use hemibake::solver::{form_factors, surface_form_factors};

use super::{load_scene, print_warnings, progress_bar, CliError, SolveArgs};

#[derive(Args, Debug)]
pub struct FormFactorArgs {
    /// The scene: .glb, or .gltf with data: URIs only
    pub input: PathBuf,
    /// Where to write the form factors (JSON, or safetensors with --ff-format safetensors)
    #[arg(short, long)]
    pub output: PathBuf,
    #[command(flatten)]
    pub solve: SolveArgs,
}

pub fn run(args: &FormFactorArgs) -> Result<(), CliError> {
    let scene = load_scene(&args.input)?;
    print_warnings(&scene);
    let params = args.solve.validate(scene.bounds().diagonal())?;
    let bar = progress_bar(0, "form factors");
    let progress = |done: usize, total: usize| {
        bar.set_length(total as u64);
        bar.set_position(done as u64);
    };
    let bad = |e: hemibake::Error| CliError::BadArguments(e.to_string());
    let cannot_write = |e: hemibake::bake::FfWriteError| {
        CliError::Other(format!("cannot write {}: {e}", args.output.display()))
    };
    let summary = match params.aggregate {
        Aggregate::None => {
            let ff = form_factors(&scene, &params, &progress).map_err(bad)?;
            bar.finish_and_clear();
            let data = FfData::Elements(&ff.matrix);
            write_form_factor_file(&scene, &params, &ff.mesh, data, &ff.stats, &args.output)
                .map_err(cannot_write)?;
            format!(
                "{} elements, {} non-zero form factors, {:.0} ms",
                ff.stats.elements,
                ff.matrix.values.len(),
                ff.stats.form_factor_ms
            )
        }
        Aggregate::Node => {
            let ff = surface_form_factors(&scene, &params, &progress).map_err(bad)?;
            bar.finish_and_clear();
            let data = FfData::Surfaces(&ff.nodes, &ff.aggregated);
            write_form_factor_file(&scene, &params, &ff.mesh, data, &ff.stats, &args.output)
                .map_err(cannot_write)?;
            format!(
                "{} elements in {} nodes, {:.0} ms",
                ff.stats.elements, ff.aggregated.groups, ff.stats.form_factor_ms
            )
        }
    };
    eprintln!(
        "{summary} ({}, N = {}) → {}",
        params.method,
        params.resolution,
        args.output.display()
    );
    Ok(())
}
