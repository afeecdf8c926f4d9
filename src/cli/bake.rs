//! `hemibake bake IN -o OUT.glb [--json OUT.json] [solve parameters]`.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::Args;
use hemibake::bake::{bake_glb, write_solution_json};
use hemibake::solver::{solve, Control};

use super::{load_scene, print_warnings, CliError, SolveArgs};

#[derive(Args, Debug)]
pub struct BakeArgs {
    /// The scene: .glb, or .gltf with data: URIs only
    pub input: PathBuf,
    /// Where to write the baked .glb
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the solution JSON (radiosity and irradiance per element, surface means)
    #[arg(long)]
    pub json: Option<PathBuf>,
    #[command(flatten)]
    pub solve: SolveArgs,
}

fn write_file(
    path: &Path,
    f: impl FnOnce(&mut BufWriter<std::fs::File>) -> std::io::Result<()>,
) -> Result<(), CliError> {
    let run = || -> std::io::Result<()> {
        let mut out = BufWriter::new(std::fs::File::create(path)?);
        f(&mut out)?;
        out.flush()
    };
    run().map_err(|e| CliError::Other(format!("cannot write {}: {e}", path.display())))
}

pub fn run(args: &BakeArgs) -> Result<(), CliError> {
    let scene = load_scene(&args.input)?;
    print_warnings(&scene);
    let params = args.solve.validate(scene.bounds().diagonal())?;
    let control = Control::default();
    let bar =
        indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} [{elapsed}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let interval = hemibake::meter::Interval::begin();
    let solved = std::thread::scope(|s| {
        let job = s.spawn(|| solve(&scene, &params, &control));
        while !job.is_finished() {
            let p = control.progress.snapshot();
            bar.set_message(format!(
                "solving: {} shots, unshot {:.2e}",
                p.shots, p.unshot_fraction
            ));
            bar.tick();
            std::thread::sleep(Duration::from_millis(100));
        }
        job.join()
    });
    bar.finish_and_clear();
    let solved = solved
        .map_err(|_| CliError::Other("the solver panicked".into()))?
        .map_err(|e| CliError::BadArguments(e.to_string()))?;
    if let Some(why) = solved.solution.shortfall(params.tolerance) {
        eprintln!("hemibake: warning: {why}");
    }
    let glb = bake_glb(&scene, &params, &solved);
    write_file(&args.output, |out| out.write_all(&glb))?;
    if let Some(path) = &args.json {
        write_file(path, |out| {
            write_solution_json(&scene, &params, &solved, out).map_err(std::io::Error::other)
        })?;
    }
    let s = &solved.solution;
    let peak = interval.map_or(String::new(), |i| {
        format!(", peak heap {:.1} MiB", i.end() as f64 / (1 << 20) as f64)
    });
    eprintln!(
        "{} elements in {} patches: {} shots{}, unshot {:.1e} ({:?}), {:.0} ms{peak} → {}",
        solved.stats.elements,
        solved.stats.patches,
        s.shots,
        if s.sweeps > 0 {
            format!(", {} sweeps", s.sweeps)
        } else {
            String::new()
        },
        s.unshot_fraction,
        s.stop.unwrap_or(hemibake::solver::StopReason::Converged),
        solved.stats.form_factor_ms + solved.stats.solve_ms,
        args.output.display()
    );
    Ok(())
}
