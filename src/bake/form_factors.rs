//! Form-factor output: per element (the CSR rows) or per glTF node (the surface matrix), as
//! JSON or as a safetensors file.

use std::borrow::Cow;
use std::collections::HashMap;
use std::io::Write;
use std::path::Path;

use safetensors::{Dtype, View};
use serde::Serialize;
use thiserror::Error;

use super::json::{element_records, write_json, Document, Stats};
use crate::mesh::Mesh;
use crate::params::{FfFormat, Method, SolveParams};
use crate::scene::Scene;
use crate::solver::NodeGroups;
use crate::visibility::{Aggregated, FormFactorMatrix};

/// The form factors to write.
#[derive(Clone, Copy)]
pub enum FfData<'a> {
    /// Element to element.
    Elements(&'a FormFactorMatrix),
    /// glTF node to glTF node.
    Surfaces(&'a NodeGroups, &'a Aggregated),
}

#[derive(Debug, Error)]
pub enum FfWriteError {
    #[error(transparent)]
    Io(#[from] std::io::Error),
    #[error("JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("safetensors: {0}")]
    Safetensors(#[from] safetensors::SafeTensorError),
}

/// One surface of the aggregated document.
#[derive(Serialize)]
struct SurfaceRecord<'a> {
    node: &'a str,
    /// The glTF node index (an extension of API.md).
    index: usize,
    area: f64,
    elements: usize,
}

/// The `aggregate=node` document of API.md.
#[derive(Serialize)]
struct SurfaceDocument<'a> {
    method: Method,
    resolution: u32,
    aggregate: &'static str,
    surfaces: Vec<SurfaceRecord<'a>>,
    matrix: Vec<&'a [f64]>,
    stats: &'a Stats,
}

fn surface_records<'a>(nodes: &'a NodeGroups, agg: &Aggregated) -> Vec<SurfaceRecord<'a>> {
    nodes
        .nodes
        .iter()
        .enumerate()
        .map(|(g, (index, name))| SurfaceRecord {
            node: name,
            index: *index,
            area: agg.areas[g],
            elements: agg.elements[g],
        })
        .collect()
}

/// The form-factor document of API.md as JSON, written to `out`.
pub fn write_form_factor_json(
    scene: &Scene,
    params: &SolveParams,
    mesh: &Mesh,
    data: FfData<'_>,
    stats: &Stats,
    out: impl Write,
) -> serde_json::Result<()> {
    match data {
        FfData::Elements(matrix) => {
            let records = element_records(scene, mesh);
            let doc = Document {
                method: params.method,
                resolution: params.resolution,
                patches: &records,
                radiosity: None,
                irradiance: None,
                form_factors: Some(matrix),
                surfaces: None,
                plan: None,
                solve: None,
                stats,
            };
            write_json(&doc, out)
        }
        FfData::Surfaces(nodes, agg) => {
            let doc = SurfaceDocument {
                method: params.method,
                resolution: params.resolution,
                aggregate: "node",
                surfaces: surface_records(nodes, agg),
                matrix: (0..agg.groups).map(|a| agg.row(a)).collect(),
                stats,
            };
            serde_json::to_writer(out, &doc)
        }
    }
}

/// A tensor whose little-endian bytes are made only when the writer asks for them, so that
/// at most one tensor's bytes exist at a time beside the matrix.
struct Lazy<'a> {
    dtype: Dtype,
    shape: Vec<usize>,
    len: usize,
    bytes: Box<dyn Fn() -> Vec<u8> + 'a>,
}

impl View for &Lazy<'_> {
    fn dtype(&self) -> Dtype {
        self.dtype
    }
    fn shape(&self) -> &[usize] {
        &self.shape
    }
    fn data(&self) -> Cow<'_, [u8]> {
        Cow::Owned((self.bytes)())
    }
    fn data_len(&self) -> usize {
        self.len
    }
}

fn lazy<'a, T: Copy, const B: usize>(
    dtype: Dtype,
    items: &'a [T],
    le: fn(T) -> [u8; B],
) -> Lazy<'a> {
    Lazy {
        dtype,
        shape: vec![items.len()],
        len: items.len() * B,
        bytes: Box::new(move || items.iter().flat_map(|&x| le(x)).collect()),
    }
}

type Tensors<'a> = (Vec<(String, Lazy<'a>)>, HashMap<String, String>);

/// The tensors and header metadata of API.md's safetensors layout.
fn tensors<'a>(
    scene: &Scene,
    params: &SolveParams,
    mesh: &'a Mesh,
    data: FfData<'a>,
    areas: &'a [f64],
    stats: &Stats,
) -> Result<Tensors<'a>, FfWriteError> {
    let mut meta = HashMap::from([
        ("method".to_string(), params.method.to_string()),
        ("resolution".to_string(), params.resolution.to_string()),
        ("stats".to_string(), serde_json::to_string(stats)?),
    ]);
    let tensors = match data {
        FfData::Elements(m) => {
            meta.insert("format".into(), "csr".into());
            meta.insert("rows".into(), m.rows.to_string());
            meta.insert(
                "patches".into(),
                serde_json::to_string(&element_records(scene, mesh))?,
            );
            vec![
                (
                    "row_offsets".into(),
                    lazy(Dtype::U64, &m.row_offsets, u64::to_le_bytes),
                ),
                (
                    "columns".into(),
                    lazy(Dtype::U32, &m.columns, u32::to_le_bytes),
                ),
                (
                    "values".into(),
                    lazy(Dtype::F32, &m.values, |v: f64| (v as f32).to_le_bytes()),
                ),
                ("areas".into(), lazy(Dtype::F64, areas, f64::to_le_bytes)),
            ]
        }
        FfData::Surfaces(nodes, agg) => {
            meta.insert("aggregate".into(), "node".into());
            meta.insert("format".into(), "dense".into());
            meta.insert(
                "surfaces".into(),
                serde_json::to_string(&surface_records(nodes, agg))?,
            );
            let mut matrix = lazy(Dtype::F64, &agg.matrix, f64::to_le_bytes);
            matrix.shape = vec![agg.groups, agg.groups];
            vec![
                ("matrix".into(), matrix),
                (
                    "areas".into(),
                    lazy(Dtype::F64, &agg.areas, f64::to_le_bytes),
                ),
            ]
        }
    };
    Ok((tensors, meta))
}

fn element_areas(mesh: &Mesh, data: FfData<'_>) -> Vec<f64> {
    match data {
        FfData::Elements(_) => mesh.elements.iter().map(|e| e.area).collect(),
        FfData::Surfaces(..) => Vec::new(),
    }
}

/// The media type of form-factor output in `format`.
pub fn form_factor_media_type(format: FfFormat) -> &'static str {
    match format {
        FfFormat::Json => "application/json",
        FfFormat::Safetensors => "application/octet-stream",
    }
}

/// The form factors in `params.ff_format`, in memory (the service's download).
pub fn form_factor_bytes(
    scene: &Scene,
    params: &SolveParams,
    mesh: &Mesh,
    data: FfData<'_>,
    stats: &Stats,
) -> Result<Vec<u8>, FfWriteError> {
    match params.ff_format {
        FfFormat::Json => {
            let mut out = Vec::new();
            write_form_factor_json(scene, params, mesh, data, stats, &mut out)?;
            Ok(out)
        }
        FfFormat::Safetensors => {
            let areas = element_areas(mesh, data);
            let (t, meta) = tensors(scene, params, mesh, data, &areas, stats)?;
            let views = t.iter().map(|(n, l)| (n.clone(), l));
            Ok(safetensors::serialize(views, Some(meta))?)
        }
    }
}

/// The form factors in `params.ff_format`, written to the file `path`, tensor by tensor.
pub fn write_form_factor_file(
    scene: &Scene,
    params: &SolveParams,
    mesh: &Mesh,
    data: FfData<'_>,
    stats: &Stats,
    path: &Path,
) -> Result<(), FfWriteError> {
    match params.ff_format {
        FfFormat::Json => {
            let mut out = std::io::BufWriter::new(std::fs::File::create(path)?);
            write_form_factor_json(scene, params, mesh, data, stats, &mut out)?;
            Ok(out.flush()?)
        }
        FfFormat::Safetensors => {
            let areas = element_areas(mesh, data);
            let (t, meta) = tensors(scene, params, mesh, data, &areas, stats)?;
            let views = t.iter().map(|(n, l)| (n.clone(), l));
            safetensors::serialize_to_file(views, Some(meta), path)?;
            // The crate writes through a private temporary file (mode 0600); make it as
            // readable as any other output file.
            #[cfg(unix)]
            {
                use std::os::unix::fs::PermissionsExt;
                std::fs::set_permissions(path, std::fs::Permissions::from_mode(0o644))?;
            }
            Ok(())
        }
    }
}
