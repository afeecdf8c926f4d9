//! `EXT_meshopt_compression` (what gltfpack and glTF-Transform write for the web): buffer views
//! stored compressed, decoded into the uncompressed layout their own `bufferView` describes
//! before any accessor is read, so that the rest of the importer reads plain glTF.
//!
//! The three bitstreams (attributes, triangles, indices) are decoded by meshoptimizer itself
//! (the `meshopt` crate's copy of its C++ decoder), every precondition its C code asserts
//! checked here first; the filters (octahedral, quaternion, exponential: Appendix B of the
//! extension's specification) are applied here, since that copy of the library leaves them
//! out. Decoded data lands in the view's own buffer, which for a file that requires the
//! extension is a placeholder (`fallback`, no data): it is allocated at its `byteLength`
//! within the upload's memory bound, before anything is decoded.

use super::ImportError;

/// The extension's name.
pub const EXT: &str = "EXT_meshopt_compression";

/// How a view's bytes are compressed.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Mode {
    Attributes,
    Triangles,
    Indices,
}

/// What is applied to decoded attributes.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
enum Filter {
    None,
    Octahedral,
    Quaternion,
    Exponential,
}

/// One compressed buffer view: where its compressed bytes are and what they decode to.
#[derive(Clone, Debug, PartialEq)]
pub struct Compressed {
    /// The `bufferView` index.
    view: usize,
    /// Its target: the view's own buffer, offset and length.
    target: (usize, usize, usize),
    /// The compressed bytes: buffer, offset, length.
    source: (usize, usize, usize),
    stride: usize,
    count: usize,
    mode: Mode,
    filter: Filter,
}

/// The file's compressed views and its fallback buffers (placeholders without data), read
/// from its JSON (the `gltf` crate does not keep this extension's objects).
#[derive(Debug, Default)]
pub struct Layout {
    pub views: Vec<Compressed>,
    pub fallback: Vec<usize>,
}

impl Layout {
    /// Reads the extension's objects from `json`, checking each against the rules of its
    /// specification, and naming the first that breaks one.
    pub fn read(json: &[u8]) -> Result<Layout, ImportError> {
        let doc: serde_json::Value =
            serde_json::from_slice(json).map_err(|e| ImportError::Json(e.to_string()))?;
        let mut layout = Layout::default();
        let empty = Vec::new();
        let array = |name: &str| doc.get(name).and_then(|v| v.as_array()).unwrap_or(&empty);
        for (i, b) in array("buffers").iter().enumerate() {
            let fallback = b
                .pointer(&format!("/extensions/{EXT}/fallback"))
                .and_then(|f| f.as_bool())
                .unwrap_or(false);
            if fallback && b.get("uri").is_none() {
                layout.fallback.push(i);
            }
        }
        for (v, view) in array("bufferViews").iter().enumerate() {
            let Some(ext) = view.pointer(&format!("/extensions/{EXT}")) else {
                continue;
            };
            let at = format!("bufferViews[{v}].extensions.{EXT}");
            layout.views.push(compressed(v, view, ext, &at)?);
        }
        Ok(layout)
    }
}

fn compressed(
    v: usize,
    view: &serde_json::Value,
    ext: &serde_json::Value,
    at: &str,
) -> Result<Compressed, ImportError> {
    let bad = |why: String| ImportError::invalid(at, why);
    let int =
        |obj: &serde_json::Value, key: &str, default: Option<u64>| -> Result<usize, ImportError> {
            match obj.get(key) {
                None => default
                    .map(|d| d as usize)
                    .ok_or_else(|| bad(format!("has no {key}"))),
                Some(x) => x
                    .as_u64()
                    .and_then(|n| usize::try_from(n).ok())
                    .ok_or_else(|| bad(format!("{key} is not a non-negative integer: {x}"))),
            }
        };
    let mode = match ext.get("mode").and_then(|m| m.as_str()) {
        Some("ATTRIBUTES") => Mode::Attributes,
        Some("TRIANGLES") => Mode::Triangles,
        Some("INDICES") => Mode::Indices,
        other => {
            return Err(bad(format!(
                "mode is {other:?}: ATTRIBUTES, TRIANGLES or INDICES"
            )))
        }
    };
    let filter = match ext.get("filter").and_then(|m| m.as_str()) {
        None | Some("NONE") => Filter::None,
        Some("OCTAHEDRAL") => Filter::Octahedral,
        Some("QUATERNION") => Filter::Quaternion,
        Some("EXPONENTIAL") => Filter::Exponential,
        Some(other) => {
            return Err(bad(format!(
                "filter is {other:?}: NONE, OCTAHEDRAL, QUATERNION or EXPONENTIAL"
            )))
        }
    };
    let stride = int(ext, "byteStride", None)?;
    let count = int(ext, "count", None)?;
    let source = (
        int(ext, "buffer", None)?,
        int(ext, "byteOffset", Some(0))?,
        int(ext, "byteLength", None)?,
    );
    let target = (
        int(view, "buffer", None)?,
        int(view, "byteOffset", Some(0))?,
        int(view, "byteLength", None)?,
    );
    // The rules of the specification, which are also what meshoptimizer's decoder asserts.
    if let Some(s) = view.get("byteStride") {
        if s.as_u64() != Some(stride as u64) {
            return Err(bad(format!(
                "byteStride {stride} differs from the bufferView's {s}"
            )));
        }
    }
    if stride.checked_mul(count) != Some(target.2) {
        return Err(bad(format!(
            "byteStride × count is {stride} × {count}, but the bufferView's byteLength is {}",
            target.2
        )));
    }
    let ok = match mode {
        Mode::Attributes => stride % 4 == 0 && (4..=256).contains(&stride),
        Mode::Triangles => matches!(stride, 2 | 4) && count % 3 == 0 && filter == Filter::None,
        Mode::Indices => matches!(stride, 2 | 4) && filter == Filter::None,
    } && match filter {
        Filter::None => true,
        Filter::Octahedral => matches!(stride, 4 | 8),
        Filter::Quaternion => stride == 8,
        Filter::Exponential => stride % 4 == 0,
    };
    if !ok {
        return Err(bad(format!(
            "byteStride {stride}, count {count}, mode {mode:?} and filter {filter:?} do not \
             go together (attributes: a multiple of 4 up to 256; triangles: 2 or 4 bytes, a \
             multiple of 3 indices; indices: 2 or 4 bytes; filters on attributes only, \
             octahedral 4 or 8 bytes, quaternion 8, exponential a multiple of 4)"
        )));
    }
    Ok(Compressed {
        view: v,
        target,
        source,
        stride,
        count,
        mode,
        filter,
    })
}

/// Decodes every compressed view of `layout` into `buffers` (the fallback buffers already
/// allocated at their `byteLength`).
pub fn decode(layout: &Layout, buffers: &mut [Vec<u8>]) -> Result<(), ImportError> {
    for c in &layout.views {
        let at = format!("bufferViews[{}].extensions.{EXT}", c.view);
        let bad = |why: String| ImportError::invalid(&at, why);
        let (sb, so, sl) = c.source;
        let source = buffers
            .get(sb)
            .and_then(|b| b.get(so..so.checked_add(sl)?))
            .ok_or_else(|| {
                bad(format!(
                    "its compressed bytes ({sl} at {so} of buffers[{sb}]) lie outside the buffer"
                ))
            })?
            .to_vec();
        let (tb, to, tl) = c.target;
        let buffer_len = buffers.get(tb).map_or(0, Vec::len);
        let target = buffers
            .get_mut(tb)
            .and_then(|b| b.get_mut(to..to.checked_add(tl)?))
            .ok_or_else(|| {
                bad(format!(
                    "its bufferView ({tl} bytes at {to} of buffers[{tb}], which has \
                     {buffer_len}) lies outside its buffer"
                ))
            })?;
        let code = decode_stream(c, &source, target);
        if code != 0 {
            return Err(bad(format!(
                "the compressed {:?} data does not decode (meshoptimizer error {code})",
                c.mode
            )));
        }
        match c.filter {
            Filter::None => {}
            Filter::Octahedral => octahedral(target, c.stride),
            Filter::Quaternion => quaternion(target),
            Filter::Exponential => exponential(target),
        }
    }
    Ok(())
}

/// meshoptimizer's decoder for `c.mode`, writing `target` (exactly `c.count × c.stride`
/// bytes, checked by [`Layout::read`] and [`decode`]); 0 on success.
fn decode_stream(c: &Compressed, source: &[u8], target: &mut [u8]) -> i32 {
    debug_assert_eq!(target.len(), c.count * c.stride);
    let (dst, src) = (target.as_mut_ptr().cast(), source.as_ptr());
    // SAFETY: `target` holds `count × stride` writable bytes, which is all the decoders
    // write; `source` is read within its length (the decoders check the stream's bounds
    // against it, as their documentation says, also for untrusted input); and the sizes
    // meet the decoders' asserted preconditions (stride and count checked in `compressed`).
    unsafe {
        match c.mode {
            Mode::Attributes => {
                meshopt::ffi::meshopt_decodeVertexBuffer(dst, c.count, c.stride, src, source.len())
            }
            Mode::Triangles => {
                meshopt::ffi::meshopt_decodeIndexBuffer(dst, c.count, c.stride, src, source.len())
            }
            Mode::Indices => {
                meshopt::ffi::meshopt_decodeIndexSequence(dst, c.count, c.stride, src, source.len())
            }
        }
    }
}

/// Rounds a normalized component back to a signed integer of `max`'s width.
fn snorm(x: f32, max: f32) -> i32 {
    (x * max).round() as i32
}

/// The octahedral filter: four 8-bit (stride 4) or 16-bit (stride 8) components in place.
fn octahedral(data: &mut [u8], stride: usize) {
    let wide = stride == 8;
    let max = if wide { 32767.0 } else { 127.0 };
    for e in data.chunks_exact_mut(stride) {
        let get = |k: usize| -> f32 {
            if wide {
                i16::from_le_bytes([e[2 * k], e[2 * k + 1]]) as f32
            } else {
                e[k] as i8 as f32
            }
        };
        let one = get(2);
        // A zero "1.0" is invalid input (the result is unspecified): leave the element.
        if one == 0.0 {
            continue;
        }
        let (mut x, mut y) = (get(0) / one, get(1) / one);
        let z = 1.0 - x.abs() - y.abs();
        let t = z.min(0.0);
        x -= t.copysign(x);
        y -= t.copysign(y);
        let len = (x * x + y * y + z * z).sqrt();
        let out = [x / len, y / len, z / len];
        for (k, v) in out.iter().enumerate() {
            let n = snorm(*v, max);
            if wide {
                e[2 * k..2 * k + 2].copy_from_slice(&(n as i16).to_le_bytes());
            } else {
                e[k] = n as i8 as u8;
            }
        }
    }
}

/// The quaternion filter: four 16-bit components in place.
fn quaternion(data: &mut [u8]) {
    let range = 1.0 / 2f32.sqrt();
    for e in data.chunks_exact_mut(8) {
        let q: [i16; 4] = std::array::from_fn(|k| i16::from_le_bytes([e[2 * k], e[2 * k + 1]]));
        let one = (q[3] | 3) as f32;
        let [x, y, z] = [q[0], q[1], q[2]].map(|c| c as f32 / one * range);
        let w = (1.0 - x * x - y * y - z * z).max(0.0).sqrt();
        let max = (q[3] & 3) as usize;
        let mut out = [0i16; 4];
        for (k, v) in [(1, x), (2, y), (3, z), (0, w)] {
            out[(max + k) % 4] = snorm(v, 32767.0) as i16;
        }
        for (k, v) in out.iter().enumerate() {
            e[2 * k..2 * k + 2].copy_from_slice(&v.to_le_bytes());
        }
    }
}

/// The exponential filter: each 32-bit word, 8 bits of signed exponent over 24 of signed
/// mantissa, becomes the float 2^e × m.
fn exponential(data: &mut [u8]) {
    for w in data.chunks_exact_mut(4) {
        let v = i32::from_le_bytes([w[0], w[1], w[2], w[3]]);
        let (e, m) = (v >> 24, (v << 8) >> 8);
        // Exponents beyond ±100 are out of the specified range; powi saturates them to 0 or
        // infinity, which the importer then refuses as non-finite positions.
        let f = (m as f32) * 2f32.powi(e);
        w.copy_from_slice(&f.to_le_bytes());
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_exponential_filter_is_two_to_the_e_times_m() {
        let word = |e: i32, m: i32| ((e << 24) | (m & 0xff_ffff)).to_le_bytes();
        let mut data: Vec<u8> = [word(-3, 12), word(0, -5), word(4, 3)].concat();
        exponential(&mut data);
        let out: Vec<f32> = data
            .chunks_exact(4)
            .map(|w| f32::from_le_bytes([w[0], w[1], w[2], w[3]]))
            .collect();
        assert_eq!(out, [1.5, -5.0, 48.0]);
    }

    #[test]
    fn the_octahedral_filter_gives_unit_vectors() {
        // (0.5, 0.25) in 8-bit octahedral form is the upper-hemisphere vector
        // (0.5, 0.25, 0.25) normalized; (0.75, -0.75) folds into the lower one.
        let max = 127i8;
        let mut data = vec![
            (max / 2) as u8,
            (max / 4) as u8,
            max as u8,
            7,
            96u8,
            (-96i8) as u8,
            max as u8,
            0,
        ];
        octahedral(&mut data, 4);
        let v: Vec<[f32; 3]> = data
            .chunks_exact(4)
            .map(|e| std::array::from_fn(|k| e[k] as i8 as f32 / 127.0))
            .collect();
        for n in &v {
            let len = (n[0] * n[0] + n[1] * n[1] + n[2] * n[2]).sqrt();
            assert!((len - 1.0).abs() < 0.02, "{n:?}");
        }
        assert!(v[0][2] > 0.0 && v[0][0] > v[0][1]);
        assert!(v[1][2] < 0.0, "{:?}", v[1]);
        assert_eq!(data[3], 7, "the fourth component passes through");
    }

    #[test]
    fn the_quaternion_filter_restores_the_largest_component() {
        // The identity rotation: w (index 3) is the largest, x, y, z are zero; K = 12.
        let one: i16 = (1 << 11) - 1;
        let q = [0i16, 0, 0, (one & !3) | 3];
        let mut data: Vec<u8> = q.iter().flat_map(|c| c.to_le_bytes()).collect();
        quaternion(&mut data);
        let out: Vec<i16> = data
            .chunks_exact(2)
            .map(|c| i16::from_le_bytes([c[0], c[1]]))
            .collect();
        assert_eq!(out, [0, 0, 0, 32767]);
    }

    #[test]
    fn rules_of_the_specification_are_checked_before_decoding() {
        let json = |ext: &str| {
            format!(
                r#"{{"buffers":[{{"byteLength":64}},{{"byteLength":12,"extensions":{{"EXT_meshopt_compression":{{"fallback":true}}}}}}],
                "bufferViews":[{{"buffer":1,"byteLength":12,"extensions":{{"EXT_meshopt_compression":{ext}}}}}]}}"#
            )
        };
        let ok = Layout::read(
            json(r#"{"buffer":0,"byteLength":10,"byteStride":4,"count":3,"mode":"ATTRIBUTES"}"#)
                .as_bytes(),
        )
        .unwrap();
        assert_eq!(ok.fallback, [1]);
        assert_eq!(ok.views.len(), 1);
        for (ext, says) in [
            (
                r#"{"buffer":0,"byteLength":10,"byteStride":6,"count":2,"mode":"ATTRIBUTES"}"#,
                "do not go together",
            ),
            (
                r#"{"buffer":0,"byteLength":10,"byteStride":4,"count":4,"mode":"ATTRIBUTES"}"#,
                "byteLength is 12",
            ),
            (
                r#"{"buffer":0,"byteLength":10,"byteStride":2,"count":6,"mode":"TRIANGLES","filter":"OCTAHEDRAL"}"#,
                "do not go together",
            ),
            (
                r#"{"buffer":0,"byteLength":10,"byteStride":4,"count":3,"mode":"ZIP"}"#,
                "mode is",
            ),
            (
                r#"{"buffer":0,"byteLength":10,"byteStride":4,"count":3,"mode":"ATTRIBUTES","filter":"LZ"}"#,
                "filter is",
            ),
            (
                r#"{"buffer":0,"byteStride":4,"count":3,"mode":"ATTRIBUTES"}"#,
                "no byteLength",
            ),
        ] {
            let e = Layout::read(json(ext).as_bytes()).unwrap_err().to_string();
            assert!(
                e.contains("bufferViews[0].extensions.EXT_meshopt_compression"),
                "{e}"
            );
            assert!(e.contains(says), "{ext}: {e}");
        }
    }

    #[test]
    fn garbage_is_an_error_not_a_crash() {
        let json = br#"{"buffers":[{"byteLength":64},{"byteLength":48}],
            "bufferViews":[
              {"buffer":1,"byteLength":48,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteLength":64,"byteStride":16,"count":3,"mode":"ATTRIBUTES"}}},
              {"buffer":1,"byteLength":12,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteLength":64,"byteStride":4,"count":3,"mode":"TRIANGLES"}}},
              {"buffer":1,"byteLength":12,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteLength":64,"byteStride":4,"count":3,"mode":"INDICES"}}},
              {"buffer":1,"byteOffset":40,"byteLength":12,"extensions":{"EXT_meshopt_compression":{"buffer":0,"byteLength":64,"byteStride":4,"count":3,"mode":"INDICES"}}}
            ]}"#;
        let layout = Layout::read(json).unwrap();
        for (k, view) in layout.views.iter().enumerate() {
            let one = Layout {
                views: vec![view.clone()],
                fallback: vec![],
            };
            let mut buffers = vec![vec![0x5au8; 64], vec![0u8; 48]];
            let e = decode(&one, &mut buffers).unwrap_err().to_string();
            assert!(e.contains(&format!("bufferViews[{k}]")), "{e}");
        }
    }
}
