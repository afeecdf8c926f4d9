//! Reading a glTF document back in tests: JSON, buffer views, images and accessors decoded
//! exactly.

use serde_json::Value;

/// A document and its buffers' bytes.
pub struct Doc {
    pub json: Value,
    pub buffers: Vec<Vec<u8>>,
}

fn data_uri(uri: &str) -> Vec<u8> {
    use base64::Engine;
    base64::engine::general_purpose::STANDARD
        .decode(uri.split_once(',').unwrap().1)
        .unwrap()
}

impl Doc {
    /// A `.gltf` with `data:` URIs, or a `.glb`.
    pub fn read(bytes: &[u8]) -> Doc {
        if bytes.starts_with(b"glTF") {
            let (json, bin) = super::glb_chunks(bytes);
            return Doc {
                json: serde_json::from_slice(json).unwrap(),
                buffers: vec![bin.to_vec()],
            };
        }
        let json: Value = serde_json::from_slice(bytes).unwrap();
        let buffers = json["buffers"]
            .as_array()
            .into_iter()
            .flatten()
            .map(|b| data_uri(b["uri"].as_str().unwrap()))
            .collect();
        Doc { json, buffers }
    }

    pub fn array(&self, key: &str) -> &[Value] {
        self.json[key].as_array().map_or(&[], Vec::as_slice)
    }

    /// Buffer view `v`'s bytes.
    pub fn view(&self, v: usize) -> &[u8] {
        let view = &self.json["bufferViews"][v];
        let b = &self.buffers[view["buffer"].as_u64().unwrap() as usize];
        let at = view["byteOffset"].as_u64().unwrap_or(0) as usize;
        &b[at..at + view["byteLength"].as_u64().unwrap() as usize]
    }

    /// Image `i`'s bytes.
    pub fn image(&self, i: usize) -> Vec<u8> {
        let image = &self.json["images"][i];
        match image["uri"].as_str() {
            Some(uri) => data_uri(uri),
            None => self
                .view(image["bufferView"].as_u64().unwrap() as usize)
                .to_vec(),
        }
    }

    /// Accessor `a`'s elements, each component decoded exactly (sparse values substituted).
    pub fn elements(&self, a: usize) -> Vec<Vec<f64>> {
        let acc = &self.json["accessors"][a];
        let dims = match acc["type"].as_str().unwrap() {
            "SCALAR" => 1,
            "VEC2" => 2,
            "VEC3" => 3,
            "VEC4" | "MAT2" => 4,
            "MAT3" => 9,
            _ => 16,
        };
        let component = acc["componentType"].as_u64().unwrap();
        let normalized = acc["normalized"].as_bool().unwrap_or(false);
        let size = match component {
            5120 | 5121 => 1,
            5122 | 5123 => 2,
            _ => 4,
        };
        let count = acc["count"].as_u64().unwrap() as usize;
        let decode = |b: &[u8], c: u64| -> f64 {
            let raw = match c {
                5120 => b[0] as i8 as f64,
                5121 => b[0] as f64,
                5122 => i16::from_le_bytes([b[0], b[1]]) as f64,
                5123 => u16::from_le_bytes([b[0], b[1]]) as f64,
                5125 => u32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
                _ => f32::from_le_bytes(b[..4].try_into().unwrap()) as f64,
            };
            let max = match c {
                5120 => 127.0,
                5121 => 255.0,
                5122 => 32767.0,
                5123 => 65535.0,
                _ => 1.0,
            };
            if normalized {
                (raw / max).max(-1.0)
            } else {
                raw
            }
        };
        let mut out = vec![vec![0.0; dims]; count];
        if let Some(v) = acc["bufferView"].as_u64() {
            let bytes = self.view(v as usize);
            let stride = self.json["bufferViews"][v as usize]["byteStride"]
                .as_u64()
                .map_or(size * dims, |s| s as usize);
            let offset = acc["byteOffset"].as_u64().unwrap_or(0) as usize;
            for (i, e) in out.iter_mut().enumerate() {
                for (k, x) in e.iter_mut().enumerate() {
                    let at = offset + i * stride + k * size;
                    *x = decode(&bytes[at..at + size], component);
                }
            }
        }
        if let Some(sparse) = acc["sparse"].as_object() {
            let n = sparse["count"].as_u64().unwrap() as usize;
            let idx = &sparse["indices"];
            let ibytes = self.view(idx["bufferView"].as_u64().unwrap() as usize);
            let ioff = idx["byteOffset"].as_u64().unwrap_or(0) as usize;
            let ic = idx["componentType"].as_u64().unwrap();
            let isize = match ic {
                5121 => 1,
                5123 => 2,
                _ => 4,
            };
            let vals = &sparse["values"];
            let vbytes = self.view(vals["bufferView"].as_u64().unwrap() as usize);
            let voff = vals["byteOffset"].as_u64().unwrap_or(0) as usize;
            for s in 0..n {
                let at = ioff + s * isize;
                let target = decode(&ibytes[at..at + isize], ic) as usize;
                for (k, x) in out[target].iter_mut().enumerate() {
                    let at = voff + (s * dims + k) * size;
                    *x = decode(&vbytes[at..at + size], component);
                }
            }
        }
        out
    }
}

/// Bakes `input` with the CLI's defaults (quality `draft` keeps it quick).
pub fn bake(
    input: &[u8],
    pairs: &[(&str, &str)],
) -> (Vec<u8>, hemibake::scene::Scene, hemibake::solver::Solved) {
    let (scene, solved) = super::solve_glb(input, pairs);
    assert!(scene.source.is_some(), "the scene keeps its source");
    let params = hemibake::params::RawParams::from_pairs(pairs.iter().copied())
        .unwrap()
        .validate(scene.bounds().diagonal())
        .unwrap();
    let glb = hemibake::bake::bake_glb(&scene, &params, &solved);
    (glb, scene, solved)
}

/// Writes a baked file where `.ci/run` validates it with the Khronos glTF-Validator.
pub fn keep_for_validation(name: &str, glb: &[u8]) {
    let dir = std::path::Path::new(env!("CARGO_TARGET_TMPDIR")).join("baked-assets");
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join(format!("{name}.glb")), glb).unwrap();
}
