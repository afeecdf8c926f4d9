//! `hemibake relight KEPT -o OUT.glb [--set section.name.field=value …] [--changes F.json]`:
//! a bake kept with `hemibake bake … --keep-transport KEPT`, solved again with new emission
//! and light intensities, without a hemicube or a BSP tree.
//!
//! The kept file: `HBKEEP1\n`, the length (u64, little-endian) of a JSON header (`input`:
//! the scene's folder, for a `.gltf`'s own files; `input_bytes`; `params`: the bake's
//! parameters as given), the scene file's bytes, then the transport (`solver::Transport`).

use std::path::{Path, PathBuf};

use clap::Args;
use hemibake::params::RawParams;
use hemibake::scene::apply_changes;
use hemibake::solver::{relight, Transport};
use serde_json::{json, Map, Value};

use super::bake::{finish, solve_with_progress};
use super::{CliError, SceneFile};

#[derive(Args, Debug)]
pub struct RelightArgs {
    /// A file written by `hemibake bake … --keep-transport`
    pub kept: PathBuf,
    #[command(flatten)]
    pub outputs: super::bake::Outputs,
    /// A change, `materials.NAME.emission=R,G,B`, `lights.NAME.intensity=I` or
    /// `lights.NAME.color=R,G,B` (NAME a glTF name or index); repeatable
    #[arg(long = "set")]
    pub set: Vec<String>,
    /// The changes as the JSON body of `POST /v1/jobs/{id}/relight`
    #[arg(long)]
    pub changes: Option<PathBuf>,
}

/// What a kept file holds.
pub struct Kept {
    /// The scene file as it was baked (`path` is the kept file's, for errors).
    scene: SceneFile,
    params: Vec<(String, String)>,
    transport: Vec<u8>,
}

const MAGIC: &[u8; 8] = b"HBKEEP1\n";

impl Kept {
    /// The kept file of a bake of `scene` with `raw` that kept `transport`.
    pub fn file(scene: &SceneFile, raw: &RawParams, transport: &Transport) -> Vec<u8> {
        let params: Map<String, Value> = raw
            .pairs()
            .into_iter()
            .map(|(k, v)| (k.to_string(), Value::String(v)))
            .collect();
        let header = json!({
            "input": scene.folder.to_string_lossy(),
            "input_bytes": scene.bytes.len(),
            "params": params,
        })
        .to_string();
        let transport = transport.to_bytes();
        let mut out = Vec::with_capacity(16 + header.len() + scene.bytes.len() + transport.len());
        out.extend_from_slice(MAGIC);
        out.extend_from_slice(&(header.len() as u64).to_le_bytes());
        out.extend_from_slice(header.as_bytes());
        out.extend_from_slice(&scene.bytes);
        out.extend_from_slice(&transport);
        out
    }

    fn from_bytes(path: &Path, bytes: &[u8]) -> Result<Kept, String> {
        let bad = || "not a file written by `hemibake bake --keep-transport`".to_string();
        let rest = bytes.strip_prefix(MAGIC).ok_or_else(bad)?;
        let (len, rest) = rest.split_first_chunk::<8>().ok_or_else(bad)?;
        let len = usize::try_from(u64::from_le_bytes(*len)).map_err(|_| bad())?;
        if len > rest.len() {
            return Err(bad());
        }
        let header: Value = serde_json::from_slice(&rest[..len]).map_err(|_| bad())?;
        let rest = &rest[len..];
        let scene_len = header["input_bytes"].as_u64().ok_or_else(bad)? as usize;
        if scene_len > rest.len() {
            return Err(bad());
        }
        let params = header["params"]
            .as_object()
            .ok_or_else(bad)?
            .iter()
            .map(|(k, v)| Ok((k.clone(), v.as_str().ok_or_else(bad)?.to_string())))
            .collect::<Result<_, String>>()?;
        Ok(Kept {
            scene: SceneFile {
                path: path.to_owned(),
                bytes: rest[..scene_len].to_vec(),
                folder: PathBuf::from(header["input"].as_str().ok_or_else(bad)?),
            },
            params,
            transport: rest[scene_len..].to_vec(),
        })
    }
}

/// `section.name.field=value` as the JSON body's `{section: {name: {field: value}}}`: the
/// name is what lies between the first dot and the last; the value is one number, or three
/// separated by commas.
fn set_change(body: &mut Value, set: &str) -> Result<(), CliError> {
    let bad = |why: &str| CliError::BadArguments(format!("--set {set}: {why}"));
    let (path, value) = set
        .split_once('=')
        .ok_or_else(|| bad("expected section.name.field=value"))?;
    let (section, rest) = path
        .split_once('.')
        .ok_or_else(|| bad("expected section.name.field=value"))?;
    let (name, field) = rest
        .rsplit_once('.')
        .ok_or_else(|| bad("expected section.name.field=value"))?;
    let numbers: Vec<f64> = value
        .split(',')
        .map(|v| v.trim().parse::<f64>())
        .collect::<Result<_, _>>()
        .map_err(|_| bad("the value is not a number or a list of numbers"))?;
    let value = match numbers.as_slice() {
        [x] => json!(x),
        list => json!(list),
    };
    body[section][name][field] = value;
    Ok(())
}

pub fn run(args: &RelightArgs) -> Result<(), CliError> {
    let read = |path: &Path| {
        std::fs::read(path)
            .map_err(|e| CliError::Other(format!("cannot read {}: {e}", path.display())))
    };
    let kept = Kept::from_bytes(&args.kept, &read(&args.kept)?)
        .map_err(|e| CliError::BadArguments(format!("{}: {e}", args.kept.display())))?;
    let mut body = match &args.changes {
        Some(path) => serde_json::from_slice(&read(path)?)
            .map_err(|e| CliError::BadArguments(format!("{}: not JSON: {e}", path.display())))?,
        None => json!({}),
    };
    for set in &args.set {
        set_change(&mut body, set)?;
    }
    let mut scene = kept.scene.import()?;
    apply_changes(&mut scene, &body).map_err(|e| CliError::BadArguments(e.to_string()))?;
    let params = RawParams::from_pairs(kept.params.iter().map(|(k, v)| (k.as_str(), v.as_str())))
        .and_then(|r| r.validate(scene.bounds().diagonal()))
        .map_err(|e| CliError::BadArguments(format!("{}: {e}", args.kept.display())))?;
    let transport = Transport::from_bytes(&kept.transport)
        .map_err(|e| CliError::BadArguments(format!("{}: {e}", args.kept.display())))?;
    let (solved, peak) =
        solve_with_progress(|control| relight(&scene, &params, &transport, control))?;
    finish(&scene, &params, &solved, &args.outputs, peak)
}
