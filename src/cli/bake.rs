//! `hemibake bake IN -o OUT.glb [--json OUT.json] [solve parameters]`.

use std::io::{BufWriter, Write};
use std::path::{Path, PathBuf};
use std::time::Duration;

use clap::Args;
use hemibake::bake::{bake_glb, write_solution_json};
use hemibake::solver::{solve, Control};

use super::{print_warnings, CliError, SceneFile, SolveArgs};

#[derive(Args, Debug)]
pub struct BakeArgs {
    /// The scene: .glb, or .gltf with data: URIs only
    pub input: PathBuf,
    #[command(flatten)]
    pub outputs: Outputs,
    /// Keep the transport for `hemibake relight`: write it, with the scene and the
    /// parameters, to this file
    #[arg(long)]
    pub keep_transport: Option<PathBuf>,
    #[command(flatten)]
    pub solve: SolveArgs,
}

/// What a bake (or a relight) writes.
#[derive(Args, Debug, Clone)]
pub struct Outputs {
    /// Where to write the baked .glb
    #[arg(short, long)]
    pub output: PathBuf,
    /// Also write the solution JSON (radiosity and irradiance per element, surface means)
    #[arg(long)]
    pub json: Option<PathBuf>,
    /// Also render the baked result to this PNG (from the scene's first glTF camera, else a
    /// view that frames the scene)
    #[arg(long)]
    pub preview: Option<PathBuf>,
    /// The preview's size, WIDTHxHEIGHT
    #[arg(long, default_value = "512x512", value_parser = parse_size)]
    pub preview_size: (u32, u32),
}

fn parse_size(s: &str) -> Result<(u32, u32), String> {
    let want = || format!("{s:?} is not WIDTHxHEIGHT (e.g. 640x480)");
    let (w, h) = s.split_once(['x', 'X']).ok_or_else(want)?;
    let size = (
        w.trim().parse().map_err(|_| want())?,
        h.trim().parse().map_err(|_| want())?,
    );
    hemibake::bake::preview::check_size(size.0, size.1).map_err(|e| e.to_string())?;
    Ok(size)
}

pub(super) fn write_file(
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
    let file = SceneFile::read(&args.input)?;
    let scene = file.import()?;
    print_warnings(&scene);
    let mut raw = args.solve.raw();
    if args.keep_transport.is_some() {
        raw.keep_transport = Some("true".into());
    }
    let params = raw
        .validate(scene.bounds().diagonal())
        .map_err(|e| CliError::BadArguments(e.to_string()))?;
    if args.solve.lightmap && args.outputs.preview.is_some() {
        return Err(CliError::BadArguments(
            "--preview draws the baked file's vertex colours, and a --lightmap bake has none: \
             bake without --lightmap for a preview"
                .into(),
        ));
    }
    let (solved, peak) = solve_with_progress(|control| solve(&scene, &params, control))?;
    if let (Some(path), Some(transport)) = (&args.keep_transport, &solved.transport) {
        let kept = super::relight::Kept::file(&file, &raw, transport);
        write_file(path, |out| out.write_all(&kept))?;
    }
    finish(&scene, &params, &solved, &args.outputs, peak)
}

/// Runs `solve` on a thread with a spinner on stderr showing its progress.
pub(super) fn solve_with_progress(
    solve: impl FnOnce(&Control) -> Result<hemibake::solver::Solved, hemibake::Error> + Send,
) -> Result<(hemibake::solver::Solved, Option<f64>), CliError> {
    let control = Control::default();
    let bar =
        indicatif::ProgressBar::with_draw_target(None, indicatif::ProgressDrawTarget::stderr());
    bar.set_style(
        indicatif::ProgressStyle::with_template("{spinner} {msg} [{elapsed}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_spinner()),
    );
    let interval = hemibake::meter::Interval::begin();
    let solved = std::thread::scope(|s| {
        let job = s.spawn(|| solve(&control));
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
    // Peak heap of the solve, in MiB.
    let peak = interval.map(|i| i.end() as f64 / (1 << 20) as f64);
    Ok((solved, peak))
}

/// Writes the baked .glb (and the solution JSON, the preview) of `solved` and says what was
/// done.
pub(super) fn finish(
    scene: &hemibake::scene::Scene,
    params: &hemibake::params::SolveParams,
    solved: &hemibake::solver::Solved,
    outputs: &Outputs,
    peak: Option<f64>,
) -> Result<(), CliError> {
    let Outputs {
        output,
        json,
        preview,
        preview_size: (w, h),
    } = outputs;
    if let Some(why) = solved.solution.shortfall(params.tolerance) {
        eprintln!("hemibake: warning: {why}");
    }
    let glb = bake_glb(scene, params, solved);
    write_file(output, |out| out.write_all(&glb))?;
    if let Some(path) = preview {
        use hemibake::bake::preview::{render_png, View};
        let png = render_png(&glb, &scene.cameras, View::Auto, *w, *h)
            .map_err(|e| CliError::Other(format!("the preview: {e}")))?;
        write_file(path, |out| out.write_all(&png))?;
    }
    if let Some(path) = json {
        write_file(path, |out| {
            write_solution_json(scene, params, solved, out).map_err(std::io::Error::other)
        })?;
    }
    let s = &solved.solution;
    let peak = peak.map_or(String::new(), |mib| format!(", peak heap {mib:.1} MiB"));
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
        output.display()
    );
    Ok(())
}
