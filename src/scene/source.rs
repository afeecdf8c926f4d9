//! The input document as it was given, kept beside the scene so that a baked file can be the
//! asset itself plus the light: its JSON (every field, unknown ones and extras included), its
//! buffers' bytes (compressed geometry decoded into them) and the bytes of images it named by
//! a URI.

use gltf::json::Root;

use super::accessor::{self, Allowed};
use super::buffers::Buffers;
use super::ImportError;

/// The input glTF, for writing it back.
pub struct Source {
    /// The document's JSON, exactly as parsed (numbers and unknown members kept).
    pub json: serde_json::Value,
    /// The same, typed, for reading accessors.
    pub root: Root,
    /// Every buffer's bytes, by buffer index (the GLB binary chunk, `data:` URIs and files).
    pub buffers: Buffers,
    /// By image index: the bytes of an image its `uri` names (a file beside the `.gltf`, an
    /// upload part, or a `data:` URI), to be embedded in the baked file's buffer; `None` for
    /// images in buffer views and files that could not be read.
    pub images: Vec<Option<Vec<u8>>>,
}

impl std::fmt::Debug for Source {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("Source")
            .field("buffers", &self.buffers.0.len())
            .field("bytes", &self.bytes())
            .finish()
    }
}

impl Source {
    /// Heap held (buffers and images; the JSON is small beside them and not counted).
    pub fn bytes(&self) -> u64 {
        let b: usize = self.buffers.0.iter().map(Vec::len).sum();
        let i: usize = self.images.iter().flatten().map(Vec::len).sum();
        (b + i) as u64
    }

    /// Accessor `index`, every component as f64 (normalized integers mapped as the
    /// specification says), with its component count per element; at most `max_count`
    /// elements (an accessor without a buffer view allocates what it declares).
    pub fn read(
        &self,
        index: usize,
        max_count: u64,
        user: &str,
    ) -> Result<(Vec<f64>, usize), ImportError> {
        let dims = self
            .root
            .accessors
            .get(index)
            .and_then(|a| match a.type_ {
                gltf::json::validation::Checked::Valid(t) => Some(t.multiplicity()),
                _ => None,
            })
            .ok_or_else(|| ImportError::invalid(user, format!("accessors[{index}] is invalid")))?;
        let data = accessor::read(
            &self.root,
            &self.buffers,
            index,
            Allowed::Any,
            max_count,
            user,
        )?;
        Ok((data, dims))
    }
}

impl Source {
    /// The vertex count and the vertex-index triples (in glTF's order, before any is dropped:
    /// a scene triangle's `index` indexes them) of `meshes[mesh].primitives[primitive]`.
    pub fn triangles(
        &self,
        mesh: usize,
        primitive: usize,
    ) -> Result<(usize, Vec<[u32; 3]>), ImportError> {
        use gltf::json::validation::Checked;
        let at = format!("meshes[{mesh}].primitives[{primitive}]");
        let prim = self
            .root
            .meshes
            .get(mesh)
            .and_then(|m| m.primitives.get(primitive))
            .ok_or_else(|| ImportError::invalid(&at, "does not exist"))?;
        let position = prim
            .attributes
            .get(&Checked::Valid(gltf::Semantic::Positions))
            .ok_or_else(|| ImportError::invalid(&at, "has no POSITION"))?
            .value();
        let vertices = self
            .root
            .accessors
            .get(position)
            .map(|a| a.count.0 as usize)
            .ok_or_else(|| ImportError::invalid(&at, "its POSITION accessor does not exist"))?;
        let mode = match prim.mode {
            Checked::Valid(m) => m,
            Checked::Invalid => return Err(ImportError::invalid(&at, "invalid mode")),
        };
        let indices = match prim.indices {
            Some(a) => {
                let idx = accessor::read(
                    &self.root,
                    &self.buffers,
                    a.value(),
                    Allowed::Indices,
                    u32::MAX as u64,
                    &at,
                )?;
                Some(idx.into_iter().map(|i| i as u32).collect())
            }
            None => None,
        };
        let tris = super::primitive::assemble(mode, indices, vertices, &at, &mut Vec::new())?;
        Ok((vertices, tris))
    }
}

/// The document as written once its compressed geometry is decoded into its buffers: each
/// buffer view loses `EXT_meshopt_compression` (its fallback buffer holds the decoded data,
/// at the view's own offset) and each primitive `KHR_draco_mesh_compression` (its accessors
/// already point at the decoded geometry), and neither extension is used or required any
/// more. Returns the float accessors whose values came out of a decoder (their `min`/`max`,
/// if any, describe the values before quantisation: see [`Source::refresh_bounds`]).
pub(super) fn decompressed(doc: &mut serde_json::Value) -> Vec<usize> {
    use serde_json::Value;
    // Removes `ext` from `v.extensions`, returning what it held.
    fn take_ext(v: &mut Value, ext: &str) -> Option<Value> {
        let o = v.as_object_mut()?;
        let e = o.get_mut("extensions")?.as_object_mut()?;
        let taken = e.remove(ext);
        if e.is_empty() {
            o.remove("extensions");
        }
        taken
    }
    let mut views = std::collections::HashSet::new();
    if let Some(list) = doc.get_mut("bufferViews").and_then(Value::as_array_mut) {
        for (k, v) in list.iter_mut().enumerate() {
            if take_ext(v, super::meshopt::EXT).is_some() {
                views.insert(k as u64);
            }
        }
    }
    if let Some(list) = doc.get_mut("buffers").and_then(Value::as_array_mut) {
        for b in list {
            take_ext(b, super::meshopt::EXT);
        }
    }
    let mut decoded: Vec<usize> = Vec::new();
    if let Some(meshes) = doc.get_mut("meshes").and_then(Value::as_array_mut) {
        for prim in meshes
            .iter_mut()
            .filter_map(|m| m.get_mut("primitives").and_then(Value::as_array_mut))
            .flatten()
        {
            if take_ext(prim, super::draco::EXT).is_some() {
                let attributes = prim["attributes"].as_object().into_iter().flatten();
                decoded.extend(
                    attributes
                        .filter_map(|(_, a)| a.as_u64())
                        .map(|a| a as usize),
                );
            }
        }
    }
    if let Some(accessors) = doc.get("accessors").and_then(Value::as_array) {
        for (k, a) in accessors.iter().enumerate() {
            let from_view = a["bufferView"].as_u64().is_some_and(|v| views.contains(&v));
            if from_view && a["componentType"] == 5126 {
                decoded.push(k);
            }
        }
    }
    if let Some(o) = doc.as_object_mut() {
        for key in ["extensionsUsed", "extensionsRequired"] {
            if let Some(list) = o.get_mut(key).and_then(Value::as_array_mut) {
                list.retain(|e| e != super::meshopt::EXT && e != super::draco::EXT);
                if list.is_empty() {
                    o.remove(key);
                }
            }
        }
    }
    decoded.sort_unstable();
    decoded.dedup();
    decoded
}

impl Source {
    /// Sets `min`/`max` of each of `accessors` that has them to its values' own (decoded
    /// geometry is quantised: the bounds written before encoding no longer hold exactly).
    pub(super) fn refresh_bounds(&mut self, accessors: &[usize]) {
        for &k in accessors {
            if self.json["accessors"][k].get("min").is_none() {
                continue;
            }
            let Ok((data, dims)) = self.read(k, u32::MAX as u64, "a decoded accessor") else {
                continue;
            };
            let mut min = vec![f64::INFINITY; dims];
            let mut max = vec![f64::NEG_INFINITY; dims];
            for e in data.chunks_exact(dims) {
                for c in 0..dims {
                    min[c] = min[c].min(e[c]);
                    max[c] = max[c].max(e[c]);
                }
            }
            if data.is_empty() {
                continue;
            }
            let a = &mut self.json["accessors"][k];
            a["min"] = serde_json::json!(min);
            a["max"] = serde_json::json!(max);
        }
    }
}
