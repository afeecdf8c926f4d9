//! The input document as it was given, kept beside the scene so that a baked file can be the
//! asset itself plus the light: its JSON (every field, unknown ones and extras included), its
//! buffers' bytes and the bytes of images it named by a file URI.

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
