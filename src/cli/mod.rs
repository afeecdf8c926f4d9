//! Command-line arguments and the subcommands.

mod inspect;

use std::path::{Path, PathBuf};

use clap::{Args, Parser, Subcommand};
use hemibake::scene::{import, ImportLimits, Scene};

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
}

/// Meshing parameters, named as in API.md (kebab-cased).
#[derive(Args, Debug, Clone, Default)]
pub struct MeshArgs {
    /// Longest edge of a receiver element, in scene units; 0 = no subdivision
    /// [default: bounding-box diagonal / 40]
    #[arg(long, allow_negative_numbers = true)]
    pub element_size: Option<f64>,
    /// Longest edge of a shooting patch; 0 = patches are the elements [default: 4 × element size]
    #[arg(long, allow_negative_numbers = true)]
    pub patch_size: Option<f64>,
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
    }
}

/// Reads and imports a scene file.
pub fn load_scene(path: &Path) -> Result<Scene, CliError> {
    let bytes = std::fs::read(path)
        .map_err(|e| CliError::Other(format!("cannot read {}: {e}", path.display())))?;
    import(&bytes, &ImportLimits::default()).map_err(|source| CliError::InvalidScene {
        path: path.to_owned(),
        source,
    })
}
