//! The builder itself.

use base64::Engine;
use serde_json::{json, Value};

const ARRAY_BUFFER: u32 = 34962;
const ELEMENT_ARRAY_BUFFER: u32 = 34963;
const FLOAT: u32 = 5126;
const UNSIGNED_INT: u32 = 5125;

/// A glTF document under construction, with one binary buffer.
#[derive(Clone, Debug)]
pub struct GltfBuilder {
    root: Value,
    bin: Vec<u8>,
}

impl GltfBuilder {
    pub fn new(generator: &str) -> Self {
        GltfBuilder {
            root: json!({"asset": {"version": "2.0", "generator": generator}}),
            bin: Vec::new(),
        }
    }

    /// A builder that goes on from a document and the bytes of its one buffer (the document's
    /// `buffers` are replaced by that one when it is written).
    pub fn from_parts(root: Value, bin: Vec<u8>) -> Self {
        GltfBuilder { root, bin }
    }

    /// The bytes of the buffer so far.
    pub fn bin_len(&self) -> usize {
        self.bin.len()
    }

    /// A float accessor of `dims` components per element (`type` SCALAR, VEC2, VEC3, VEC4,
    /// MAT3 for 9 or MAT4 for 16), with `min`/`max` where `bounds` asks for them (POSITION requires them).
    pub fn add_floats(&mut self, data: &[f32], dims: usize, bounds: bool) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.add_view(&bytes, Some(ARRAY_BUFFER));
        let count = data.len() / dims;
        let mut a = json!({"bufferView": view, "componentType": FLOAT, "count": count,
                           "type": vector_type(dims)});
        if bounds {
            let mut min = vec![f32::INFINITY; dims];
            let mut max = vec![f32::NEG_INFINITY; dims];
            for e in data.chunks_exact(dims) {
                for k in 0..dims {
                    min[k] = min[k].min(e[k]);
                    max[k] = max[k].max(e[k]);
                }
            }
            a["min"] = json!(min);
            a["max"] = json!(max);
        }
        self.push("accessors", a)
    }

    /// An unsigned-short accessor of `dims` components per element (as `JOINTS_n` needs).
    pub fn add_u16s(&mut self, data: &[u16], dims: usize) -> usize {
        let bytes: Vec<u8> = data.iter().flat_map(|f| f.to_le_bytes()).collect();
        let view = self.add_view(&bytes, Some(ARRAY_BUFFER));
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": 5123, "count": data.len() / dims,
                   "type": vector_type(dims)}),
        )
    }

    /// The JSON document, for additions the builder has no method for (or, in tests, damage).
    pub fn json_mut(&mut self) -> &mut Value {
        &mut self.root
    }

    /// Appends `v` to the top-level array `key` and returns its index.
    pub fn push(&mut self, key: &str, v: Value) -> usize {
        let arr = self.root[key].as_array_mut();
        match arr {
            Some(a) => {
                a.push(v);
                a.len() - 1
            }
            None => {
                self.root[key] = json!([v]);
                0
            }
        }
    }

    /// Lists `name` in `extensionsUsed` (once).
    pub fn use_extension(&mut self, name: &str) {
        let used = &mut self.root["extensionsUsed"];
        if !used.is_array() {
            *used = json!([]);
        }
        let list = used.as_array_mut().expect("just made an array");
        if !list.iter().any(|e| e == name) {
            list.push(json!(name));
        }
    }

    /// Appends `bytes` to the buffer (4-byte aligned) as a new buffer view.
    pub fn add_view(&mut self, bytes: &[u8], target: Option<u32>) -> usize {
        while !self.bin.len().is_multiple_of(4) {
            self.bin.push(0);
        }
        let offset = self.bin.len();
        self.bin.extend_from_slice(bytes);
        let mut view = json!({"buffer": 0, "byteOffset": offset, "byteLength": bytes.len()});
        if let Some(t) = target {
            view["target"] = json!(t);
        }
        self.push("bufferViews", view)
    }

    /// A VEC3 float accessor with the `min`/`max` that POSITION requires.
    pub fn add_vec3(&mut self, data: &[[f32; 3]]) -> usize {
        let bytes: Vec<u8> = data
            .iter()
            .flatten()
            .flat_map(|f| f.to_le_bytes())
            .collect();
        let view = self.add_view(&bytes, Some(ARRAY_BUFFER));
        let mut min = [f32::INFINITY; 3];
        let mut max = [f32::NEG_INFINITY; 3];
        for p in data {
            for k in 0..3 {
                min[k] = min[k].min(p[k]);
                max[k] = max[k].max(p[k]);
            }
        }
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": FLOAT, "count": data.len(),
                   "type": "VEC3", "min": min, "max": max}),
        )
    }

    /// A SCALAR unsigned-int index accessor.
    pub fn add_indices(&mut self, idx: &[u32]) -> usize {
        let bytes: Vec<u8> = idx.iter().flat_map(|i| i.to_le_bytes()).collect();
        let view = self.add_view(&bytes, Some(ELEMENT_ARRAY_BUFFER));
        self.push(
            "accessors",
            json!({"bufferView": view, "componentType": UNSIGNED_INT, "count": idx.len(),
                   "type": "SCALAR"}),
        )
    }

    /// Makes `nodes` the roots of the default scene.
    pub fn set_scene(&mut self, nodes: &[usize]) {
        self.root["scenes"] = json!([{"nodes": nodes}]);
        self.root["scene"] = json!(0);
    }

    fn finished(&self, uri: Option<String>) -> Value {
        let mut root = self.root.clone();
        if !self.bin.is_empty() {
            let mut buffer = json!({"byteLength": self.bin.len()});
            if let Some(uri) = uri {
                buffer["uri"] = json!(uri);
            }
            root["buffers"] = json!([buffer]);
        }
        root
    }

    /// A binary glTF (`.glb`).
    pub fn to_glb(&self) -> Vec<u8> {
        glb(&self.finished(None), &self.bin)
    }

    /// A JSON glTF (`.gltf`) with its buffer embedded as a base64 `data:` URI.
    pub fn to_gltf(&self) -> Vec<u8> {
        let b64 = base64::engine::general_purpose::STANDARD.encode(&self.bin);
        let uri = format!("data:application/octet-stream;base64,{b64}");
        serde_json::to_vec_pretty(&self.finished(Some(uri))).expect("JSON values serialize")
    }
}

fn vector_type(dims: usize) -> &'static str {
    match dims {
        1 => "SCALAR",
        2 => "VEC2",
        3 => "VEC3",
        4 => "VEC4",
        9 => "MAT3",
        _ => "MAT4",
    }
}

/// A binary glTF (`.glb`) of a document and its binary chunk (none when `bin` is empty),
/// each padded to 4 bytes.
pub fn glb(doc: &Value, bin: &[u8]) -> Vec<u8> {
    let mut json = serde_json::to_vec(doc).expect("JSON values serialize");
    while !json.len().is_multiple_of(4) {
        json.push(b' ');
    }
    let mut bin = bin.to_vec();
    while !bin.len().is_multiple_of(4) {
        bin.push(0);
    }
    let bin_chunk = if bin.is_empty() { 0 } else { 8 + bin.len() };
    let total = 12 + 8 + json.len() + bin_chunk;
    let mut out = Vec::with_capacity(total);
    out.extend_from_slice(b"glTF");
    out.extend_from_slice(&2u32.to_le_bytes());
    out.extend_from_slice(&(total as u32).to_le_bytes());
    out.extend_from_slice(&(json.len() as u32).to_le_bytes());
    out.extend_from_slice(b"JSON");
    out.extend_from_slice(&json);
    if !bin.is_empty() {
        out.extend_from_slice(&(bin.len() as u32).to_le_bytes());
        out.extend_from_slice(b"BIN\0");
        out.extend_from_slice(&bin);
    }
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn glb_is_framed_and_aligned() {
        let mut b = GltfBuilder::new("test");
        b.add_vec3(&[[0.0, 1.0, 2.0]]);
        let glb = b.to_glb();
        assert_eq!(&glb[0..4], b"glTF");
        assert_eq!(
            u32::from_le_bytes(glb[8..12].try_into().unwrap()) as usize,
            glb.len()
        );
        assert_eq!(glb.len() % 4, 0);
    }
}
