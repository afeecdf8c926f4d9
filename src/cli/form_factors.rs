//! `hemibake form-factors IN -o FF.json [solve parameters]`.

use std::io::{BufWriter, Write};
use std::path::PathBuf;

use clap::Args;
use hemibake::bake::write_form_factor_json;
use hemibake::solver::form_factors;

use super::{load_scene, print_warnings, progress_bar, CliError, SolveArgs};

#[derive(Args, Debug)]
pub struct FormFactorArgs {
    /// The scene: .glb, or .gltf with data: URIs only
    pub input: PathBuf,
    /// Where to write the form-factor JSON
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
    let ff = form_factors(&scene, &params, &progress)
        .map_err(|e| CliError::BadArguments(e.to_string()))?;
    bar.finish_and_clear();
    let write = || -> std::io::Result<()> {
        let mut out = BufWriter::new(std::fs::File::create(&args.output)?);
        write_form_factor_json(&scene, &params, &ff.mesh, &ff.matrix, &ff.stats, &mut out)?;
        out.flush()
    };
    write().map_err(|e| CliError::Other(format!("cannot write {}: {e}", args.output.display())))?;
    eprintln!(
        "{} elements, {} non-zero form factors, {:.0} ms ({}, N = {}) → {}",
        ff.stats.elements,
        ff.matrix.values.len(),
        ff.stats.form_factor_ms,
        params.method,
        params.resolution,
        args.output.display()
    );
    Ok(())
}
