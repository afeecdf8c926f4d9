//! Command-line arguments and the subcommands.

mod bake;
mod form_factors;
mod inspect;
mod relight;
#[cfg(feature = "server")]
mod serve;

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};
use hemibake::params::{RawParams, SolveParams};
use hemibake::scene::{import_with, ImportLimits, Scene};

#[derive(Parser, Debug)]
#[command(
    name = "hemibake",
    version,
    about = "Bakes diffuse global illumination (hemicube radiosity) into glTF scenes"
)]
pub struct Cli {
    #[command(subcommand)]
    pub command: Command,
}

#[derive(Subcommand, Debug)]
pub enum Command {
    /// Print scene statistics: triangles, surfaces, materials, emitters, bounds, the mesh.
    Inspect(inspect::InspectArgs),
    /// Compute the element form-factor matrix and write it as JSON (API.md).
    FormFactors(Box<form_factors::FormFactorArgs>),
    /// Solve for radiosity and write the baked .glb (vertex colours) and optionally JSON.
    Bake(Box<bake::BakeArgs>),
    /// Solve a bake kept with `bake --keep-transport` again with new emission and lights.
    Relight(Box<relight::RelightArgs>),
    /// Run the HTTP solving service (API.md): POST a scene, poll the job, download the bake.
    #[cfg(feature = "server")]
    Serve(serve::ServeArgs),
    /// Solve a bake farm's jobs (queued by any `serve --store postgres://…`), without HTTP.
    #[cfg(feature = "server")]
    Worker(serve::WorkerArgs),
}

/// Meshing parameters, named as in API.md (kebab-cased).
#[derive(Args, Debug, Clone, Default)]
pub struct MeshArgs {
    /// Longest edge of a receiver element, in scene units; 0 = no subdivision
    /// [default: bounding-box diagonal / 40]
    #[arg(long, allow_hyphen_values = true)]
    pub element_size: Option<String>,
    /// Longest edge of a shooting patch; 0 = patches are the elements [default: 4 × element size]
    #[arg(long, allow_hyphen_values = true)]
    pub patch_size: Option<String>,
    /// Elements at least per glTF node's bounding-box diagonal: a small node is meshed at its
    /// own diagonal / this (never finer than the scene's sizes / 8); 0 = off
    /// [default: the preset's, else 0]
    #[arg(long, allow_hyphen_values = true)]
    pub object_elements: Option<String>,
}

/// Solve parameters, named as in API.md (kebab-cased). Values are checked by the library,
/// so the CLI and the HTTP service refuse the same values with the same words.
#[derive(Args, Debug, Clone, Default)]
pub struct SolveArgs {
    /// Visibility method: bitbuffer, bsp-front-to-back, bsp-back-to-front or zbuffer
    /// [default: bitbuffer]
    #[arg(long)]
    pub method: Option<String>,
    /// Hemicube resolution N (even, 8..=4096): top face N × N, sides N × N/2 [default: the
    /// preset's, 256 without one; doubled for each halving of an explicit --element-size
    /// below the preset's, up to 1024]
    #[arg(long, allow_hyphen_values = true)]
    pub resolution: Option<String>,
    #[command(flatten)]
    pub mesh: MeshArgs,
    /// Stop when unshot power < tolerance × emitted power, in (0, 1) [default: 0.001]
    #[arg(long, allow_hyphen_values = true)]
    pub tolerance: Option<String>,
    /// At most this many shots
    #[arg(long, allow_hyphen_values = true)]
    pub max_shots: Option<String>,
    /// Stop solving after this many seconds
    #[arg(long, allow_hyphen_values = true)]
    pub time_limit: Option<String>,
    /// Hemicube sample points per shooting patch: 1, 4, 9, …, 64 [default: 1]
    #[arg(long, allow_hyphen_values = true)]
    pub samples: Option<String>,
    /// Turn each shot's hemicube by a pseudo-random angle about its normal
    #[arg(long)]
    pub rotate: bool,
    /// Seed of the rotations [default: 0]
    #[arg(long, allow_hyphen_values = true)]
    pub seed: Option<String>,
    /// Patches shot together, their hemicubes in parallel, 1..=256 [default: 8]
    #[arg(long, allow_hyphen_values = true)]
    pub batch: Option<String>,
    /// How shots reach receivers: analytic (closed form × hemicube visibility) or hemicube
    /// [default: analytic]
    #[arg(long)]
    pub transfer: Option<String>,
    /// Compute the full element form-factor matrix and solve by Gauss–Seidel
    #[arg(long)]
    pub form_factors: bool,
    /// Scale before COLOR_0 is clamped to [0, 1]: a number > 0, or auto [default: auto]
    #[arg(long, allow_hyphen_values = true)]
    pub exposure: Option<String>,
    /// Form factors per element (none) or per glTF node (node: the area-weighted
    /// surface-to-surface matrix, computed without holding the element matrix) [default: none]
    #[arg(long)]
    pub aggregate: Option<String>,
    /// Encoding of form-factor output: json or safetensors (CSR arrays) [default: json]
    #[arg(long)]
    pub ff_format: Option<String>,
    /// Simulate every effect even where the solve plan would skip it (for checking)
    #[arg(long)]
    pub force_full: bool,
    /// A preset for resolution, element size, samples and tolerance: draft, medium, high or
    /// reference; explicit parameters override it
    #[arg(long)]
    pub quality: Option<String>,
    /// Bake the light into lightmaps (MOZ_lightmap on TEXCOORD_1) instead of vertex colours
    #[arg(long)]
    pub lightmap: bool,
    /// Lightmap texels per scene unit [default: about 2^20 texels over the scene]
    #[arg(long, allow_hyphen_values = true)]
    pub lightmap_texels: Option<String>,
    /// Adaptive elements: refinement passes (0..=4), each halving the elements whose
    /// irradiance differs from a neighbour's by more than --refine-contrast, then solving
    /// again [default: 0; 1 at --quality medium]
    #[arg(long, allow_hyphen_values = true)]
    pub refine: Option<String>,
    /// The relative difference between neighbouring elements above which both are refined,
    /// in (0, 1) [default: 0.2; 0.35 at --quality medium]
    #[arg(long, allow_hyphen_values = true)]
    pub refine_contrast: Option<String>,
    /// Contact meshing: cut surfaces along the lines where others touch or pass through them,
    /// so no patch or element straddles one (true or false) [default: true]
    #[arg(long, allow_hyphen_values = true)]
    pub contacts: Option<String>,
    /// Where one sample point's row disagrees with its near receivers' element transfers by
    /// more than 2%, draw it again from 2 × 2 points (true or false) [default: true from
    /// quality high, else false]
    #[arg(long, allow_hyphen_values = true)]
    pub resample: Option<String>,
}

impl SolveArgs {
    pub fn raw(&self) -> RawParams {
        let flag = |b: bool| b.then(|| "true".to_string());
        RawParams {
            method: self.method.clone(),
            resolution: self.resolution.clone(),
            element_size: self.mesh.element_size.clone(),
            patch_size: self.mesh.patch_size.clone(),
            object_elements: self.mesh.object_elements.clone(),
            tolerance: self.tolerance.clone(),
            max_shots: self.max_shots.clone(),
            time_limit: self.time_limit.clone(),
            samples: self.samples.clone(),
            rotate: flag(self.rotate),
            seed: self.seed.clone(),
            batch: self.batch.clone(),
            transfer: self.transfer.clone(),
            form_factors: flag(self.form_factors),
            exposure: self.exposure.clone(),
            output: self.lightmap.then(|| "lightmap".to_string()),
            aggregate: self.aggregate.clone(),
            ff_format: self.ff_format.clone(),
            force_full: flag(self.force_full),
            quality: self.quality.clone(),
            keep_transport: None,
            lightmap_texels: self.lightmap_texels.clone(),
            refine: self.refine.clone(),
            refine_contrast: self.refine_contrast.clone(),
            contacts: self.contacts.clone(),
            resample: self.resample.clone(),
        }
    }

    /// Validated parameters for a scene whose bounding box has `diagonal`.
    pub fn validate(&self, diagonal: f64) -> Result<SolveParams, CliError> {
        self.raw()
            .validate(diagonal)
            .map_err(|e| CliError::BadArguments(e.to_string()))
    }
}

/// A progress bar on stderr, drawn only when stderr is a terminal.
pub fn progress_bar(total: usize, what: &str) -> indicatif::ProgressBar {
    let bar = indicatif::ProgressBar::with_draw_target(
        Some(total as u64),
        indicatif::ProgressDrawTarget::stderr(),
    );
    let style =
        indicatif::ProgressStyle::with_template("{msg} {bar:40} {pos}/{len} [{elapsed} < {eta}]")
            .unwrap_or_else(|_| indicatif::ProgressStyle::default_bar());
    bar.set_style(style);
    bar.set_message(what.to_string());
    bar
}

/// A failure, with the exit code API.md assigns to it.
#[derive(Debug, thiserror::Error)]
pub enum CliError {
    #[error("{0}")]
    BadArguments(String),
    #[error("{path}: {source}")]
    InvalidScene {
        path: PathBuf,
        source: hemibake::scene::ImportError,
    },
    #[error("{0}")]
    Other(String),
}

impl CliError {
    pub fn exit_code(&self) -> u8 {
        match self {
            CliError::BadArguments(_) => 2,
            CliError::InvalidScene { .. } => 3,
            CliError::Other(_) => 1,
        }
    }
}

pub fn run(cli: Cli) -> Result<(), CliError> {
    match cli.command {
        Command::Inspect(args) => inspect::run(&args),
        Command::FormFactors(args) => form_factors::run(&args),
        Command::Bake(args) => bake::run(&args),
        Command::Relight(args) => relight::run(&args),
        #[cfg(feature = "server")]
        Command::Serve(args) => serve::run(&args),
        #[cfg(feature = "server")]
        Command::Worker(args) => serve::run_worker(&args),
    }
}

/// Logs go to stderr, filtered by `RUST_LOG`; by default the service logs each request and
/// job (info) and the other commands only warnings.
pub fn init_tracing(cli: &Cli) {
    let (default, json) = match &cli.command {
        #[cfg(feature = "server")]
        Command::Serve(a) => ("info", a.solve.log_format == serve::LogFormat::Json),
        #[cfg(feature = "server")]
        Command::Worker(a) => ("info", a.solve.log_format == serve::LogFormat::Json),
        _ => ("warn", false),
    };
    let filter = tracing_subscriber::EnvFilter::try_from_default_env()
        .unwrap_or_else(|_| tracing_subscriber::EnvFilter::new(default));
    let builder = tracing_subscriber::fmt()
        .with_env_filter(filter)
        .with_writer(std::io::stderr)
        .with_ansi(std::io::IsTerminal::is_terminal(&std::io::stderr()));
    if json {
        builder.json().init();
    } else {
        builder.init();
    }
}

/// Prints the importer's warnings (what it skipped or could not honour) to stderr.
pub fn print_warnings(scene: &Scene) {
    for w in &scene.warnings {
        eprintln!("hemibake: warning: {w}");
    }
}

/// A scene file, read once: its bytes, and the folder its relative URIs are read from
/// (canonical: never outside it).
pub struct SceneFile {
    /// What errors name it by.
    pub path: PathBuf,
    pub bytes: Vec<u8>,
    pub folder: PathBuf,
}

impl SceneFile {
    pub fn read(path: &Path) -> Result<SceneFile, CliError> {
        let bytes = std::fs::read(path)
            .map_err(|e| CliError::Other(format!("cannot read {}: {e}", path.display())))?;
        let dir = path
            .parent()
            .filter(|d| !d.as_os_str().is_empty())
            .unwrap_or(Path::new("."));
        let folder = dir
            .canonicalize()
            .map_err(|e| CliError::Other(format!("cannot read {}: {e}", dir.display())))?;
        Ok(SceneFile {
            path: path.to_owned(),
            bytes,
            folder,
        })
    }

    pub fn import(&self) -> Result<Scene, CliError> {
        let files = hemibake::scene::Files::Folder(self.folder.clone());
        import_with(&self.bytes, &ImportLimits::default(), &files).map_err(|source| {
            CliError::InvalidScene {
                path: self.path.clone(),
                source,
            }
        })
    }
}

/// Reads a scene file; relative URIs in it are read from its own folder (never outside it).
pub fn load_scene(path: &Path) -> Result<Scene, CliError> {
    SceneFile::read(path)?.import()
}
