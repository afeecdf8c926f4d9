//! `KHR_draco_mesh_compression`: a primitive's geometry stored as one Draco bitstream. Each
//! such primitive is decoded (by `draco-core`, a Rust port of Google's decoder, which decodes
//! the files glTF-Transform writes to the same positions and indices as Google's own: README)
//! and its accessors are pointed at the decoded data (positions and indices as they are,
//! every other attribute as 32-bit floats, normalized values divided out), appended as a
//! buffer of its own, so that the rest of the importer reads plain glTF. The decoded size is
//! bounded by the accessors' declared counts, checked against the upload's memory bound
//! before decoding, and the decoded counts must equal them.

use draco_core::decoder_buffer::DecoderBuffer;
use draco_core::geometry_indices::{FaceIndex, PointIndex};
use draco_core::mesh::Mesh;
use draco_core::mesh_decoder::MeshDecoder;
use serde_json::{json, Value};

use super::ImportError;

/// The extension's name.
pub const EXT: &str = "KHR_draco_mesh_compression";

/// One Draco-compressed primitive, as its JSON names it.
struct Primitive {
    at: String,
    /// The bufferView holding its bitstream.
    view: usize,
    /// The Draco attribute id of its positions.
    position_id: u32,
    /// Its POSITION and indices accessors.
    position: usize,
    indices: usize,
    /// Its other attributes that the bitstream holds (`NORMAL`, `TEXCOORD_n`, `COLOR_0`, …):
    /// name, Draco id and accessor.
    others: Vec<(String, u32, usize)>,
}

fn primitives(doc: &Value) -> Result<Vec<Primitive>, ImportError> {
    let mut out = Vec::new();
    let meshes = doc.get("meshes").and_then(Value::as_array);
    for (m, mesh) in meshes.into_iter().flatten().enumerate() {
        let prims = mesh.get("primitives").and_then(Value::as_array);
        for (p, prim) in prims.into_iter().flatten().enumerate() {
            let Some(ext) = prim.pointer(&format!("/extensions/{EXT}")) else {
                continue;
            };
            let at = format!("meshes[{m}].primitives[{p}].extensions.{EXT}");
            let index = |v: Option<&Value>, what: &str| -> Result<u64, ImportError> {
                v.and_then(Value::as_u64).ok_or_else(|| {
                    ImportError::invalid(&at, format!("{what} is missing or not an index"))
                })
            };
            let mode = prim.get("mode").and_then(Value::as_u64).unwrap_or(4);
            if mode != 4 {
                return Err(ImportError::invalid(
                    &at,
                    format!("a Draco primitive of mode {mode}: only triangle lists (4) are read"),
                ));
            }
            out.push(Primitive {
                view: index(ext.get("bufferView"), "bufferView")? as usize,
                position_id: u32::try_from(index(
                    ext.pointer("/attributes/POSITION"),
                    "attributes.POSITION",
                )?)
                .map_err(|_| ImportError::invalid(&at, "attributes.POSITION is out of range"))?,
                position: index(
                    prim.pointer("/attributes/POSITION"),
                    "the primitive's POSITION",
                )? as usize,
                indices: index(prim.get("indices"), "the primitive's indices")? as usize,
                others: other_attributes(ext, prim),
                at,
            });
        }
    }
    Ok(out)
}

/// The attributes other than `POSITION` that both the primitive and its bitstream name.
fn other_attributes(ext: &Value, prim: &Value) -> Vec<(String, u32, usize)> {
    let Some(ids) = ext.get("attributes").and_then(Value::as_object) else {
        return Vec::new();
    };
    ids.iter()
        .filter(|(name, _)| name.as_str() != "POSITION")
        .filter_map(|(name, id)| {
            let id = u32::try_from(id.as_u64()?).ok()?;
            let accessor = prim.pointer(&format!("/attributes/{name}"))?.as_u64()? as usize;
            Some((name.clone(), id, accessor))
        })
        .collect()
}

/// Decodes the Draco primitives that the file's JSON (`json`: the `gltf` crate does not keep
/// this extension's objects) names, from `buffers`, appending their decoded data to `buffers`
/// and the views and buffers that hold it to `root` (the parsed document, as JSON), within
/// `room` bytes.
pub fn decode(
    json: &[u8],
    root: &mut Value,
    buffers: &mut Vec<Vec<u8>>,
    mut room: usize,
) -> Result<(), ImportError> {
    let file: Value = serde_json::from_slice(json).map_err(|e| ImportError::Json(e.to_string()))?;
    let prims = primitives(&file)?;
    let mut rewritten = std::collections::HashSet::new();
    for prim in prims {
        let at = prim.at.as_str();
        let bad = |why: String| ImportError::invalid(at, why);
        for a in [prim.position, prim.indices] {
            if !rewritten.insert(a) {
                return Err(bad(format!(
                    "accessors[{a}] is shared with another Draco primitive, each of which \
                     decodes its own"
                )));
            }
        }
        let count = |a: usize| -> Result<usize, ImportError> {
            root.pointer(&format!("/accessors/{a}/count"))
                .and_then(Value::as_u64)
                .and_then(|c| usize::try_from(c).ok())
                .ok_or_else(|| bad(format!("accessors[{a}] has no count")))
        };
        let (points, corners) = (count(prim.position)?, count(prim.indices)?);
        let need = points
            .checked_mul(12)
            .and_then(|p| corners.checked_mul(4).and_then(|c| p.checked_add(c)))
            .filter(|&n| n <= room)
            .ok_or_else(|| {
                bad(format!(
                    "its decoded geometry ({points} points, {corners} indices) is more than the \
                     upload may hold ({room} bytes left of the upload limit)"
                ))
            })?;
        room -= need;
        let view = root
            .pointer(&format!("/bufferViews/{}", prim.view))
            .ok_or_else(|| bad(format!("bufferViews[{}] does not exist", prim.view)))?;
        let (b, off, len) = (
            view.get("buffer")
                .and_then(Value::as_u64)
                .unwrap_or(u64::MAX) as usize,
            view.get("byteOffset").and_then(Value::as_u64).unwrap_or(0) as usize,
            view.get("byteLength").and_then(Value::as_u64).unwrap_or(0) as usize,
        );
        let stream = buffers
            .get(b)
            .and_then(|data| data.get(off..off.checked_add(len)?))
            .ok_or_else(|| {
                bad(format!(
                    "bufferViews[{}] lies outside its buffer",
                    prim.view
                ))
            })?;
        let mut mesh = Mesh::new();
        MeshDecoder::new()
            .decode(&mut DecoderBuffer::new(stream), &mut mesh)
            .map_err(|e| bad(format!("the Draco bitstream does not decode: {e:?}")))?;
        if mesh.num_points() != points || mesh.num_faces() * 3 != corners {
            return Err(bad(format!(
                "it decodes to {} points and {} indices, but its accessors say {points} and \
                 {corners}",
                mesh.num_points(),
                mesh.num_faces() * 3
            )));
        }
        let att = mesh
            .attribute_by_unique_id(prim.position_id)
            .ok_or_else(|| {
                bad(format!(
                    "the bitstream has no attribute {}",
                    prim.position_id
                ))
            })?;
        let (stride, data) = (att.byte_stride() as usize, att.buffer().data());
        let float = att.data_type() == draco_core::draco_types::DataType::Float32;
        if !float || att.num_components() != 3 || stride < 12 {
            return Err(bad(format!(
                "its positions decode to {} components of {:?}, not three 32-bit floats",
                att.num_components(),
                att.data_type()
            )));
        }
        let mut out = Vec::with_capacity(need);
        for i in 0..points {
            let v = att.mapped_index(PointIndex(i as u32)).0 as usize;
            let value = v
                .checked_mul(stride)
                .and_then(|s| data.get(s..s + 12))
                .ok_or_else(|| {
                    bad(format!(
                        "point {i}'s position lies outside the decoded data"
                    ))
                })?;
            out.extend_from_slice(value);
        }
        for f in 0..mesh.num_faces() {
            for corner in mesh.face(FaceIndex(f as u32)) {
                out.extend_from_slice(&corner.0.to_le_bytes());
            }
        }
        // The other attributes follow, each as floats (the importer reads only texture
        // coordinates and colours among them, but every accessor must have data).
        let mut others = Vec::new();
        for (name, id, accessor) in &prim.others {
            if !rewritten.insert(*accessor) {
                return Err(bad(format!(
                    "accessors[{accessor}] ({name}) is shared with another Draco primitive"
                )));
            }
            let normalized = root
                .pointer(&format!("/accessors/{accessor}/normalized"))
                .and_then(Value::as_bool)
                .unwrap_or(false);
            let (components, bytes) = mesh
                .attribute_by_unique_id(*id)
                .ok_or_else(|| format!("the bitstream has no attribute {id}"))
                .and_then(|att| floats(att, points, normalized))
                .map_err(|why| bad(format!("its {name} does not decode: {why}")))?;
            if bytes.len() > room {
                return Err(bad(format!(
                    "its decoded {name} is more than the upload may hold ({room} bytes left of \
                     the upload limit)"
                )));
            }
            room -= bytes.len();
            others.push((*accessor, components, out.len(), bytes.len()));
            out.extend_from_slice(&bytes);
        }
        // The decoded data as a buffer of its own, and the two accessors read from it.
        let buffer = buffers.len();
        let total = out.len();
        buffers.push(out);
        push(root, "buffers", json!({"byteLength": total}));
        let positions = push(
            root,
            "bufferViews",
            json!({"buffer": buffer, "byteOffset": 0, "byteLength": points * 12}),
        );
        let indices = push(
            root,
            "bufferViews",
            json!({"buffer": buffer, "byteOffset": points * 12, "byteLength": corners * 4}),
        );
        let mut rewrites = vec![
            (prim.position, positions, 5126),
            (prim.indices, indices, 5125),
        ];
        for (a, components, offset, len) in others {
            let view = push(
                root,
                "bufferViews",
                json!({"buffer": buffer, "byteOffset": offset, "byteLength": len}),
            );
            let kind = if components == 4 {
                "VEC4"
            } else if components == 3 {
                "VEC3"
            } else {
                "VEC2"
            };
            if let Some(acc) = root
                .pointer_mut(&format!("/accessors/{a}"))
                .and_then(Value::as_object_mut)
            {
                acc.insert("type".into(), json!(kind));
            }
            rewrites.push((a, view, 5126));
        }
        for (a, view, component) in rewrites {
            let acc = root
                .pointer_mut(&format!("/accessors/{a}"))
                .and_then(Value::as_object_mut)
                .ok_or_else(|| bad(format!("accessors[{a}] does not exist")))?;
            acc.insert("bufferView".into(), json!(view));
            acc.insert("byteOffset".into(), json!(0));
            acc.insert("componentType".into(), json!(component));
            acc.insert("normalized".into(), json!(false));
            acc.remove("sparse");
        }
    }
    Ok(())
}

/// A decoded attribute's values at each of `points` points as little-endian 32-bit floats
/// (integers divided by their type's largest value where the accessor is `normalized`, as
/// glTF's accessor table says): its component count (1 to 4) and the bytes.
fn floats(
    att: &draco_core::geometry_attribute::PointAttribute,
    points: usize,
    normalized: bool,
) -> Result<(usize, Vec<u8>), String> {
    use draco_core::draco_types::DataType as T;
    let n = att.num_components() as usize;
    if !(1..=4).contains(&n) {
        return Err(format!("it decodes to {n} components"));
    }
    let (size, read): (usize, fn(&[u8]) -> f64) = match att.data_type() {
        T::Float32 => (4, |b| f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64),
        T::Uint8 => (1, |b| b[0] as f64),
        T::Int8 => (1, |b| b[0] as i8 as f64),
        T::Uint16 => (2, |b| u16::from_le_bytes([b[0], b[1]]) as f64),
        T::Int16 => (2, |b| i16::from_le_bytes([b[0], b[1]]) as f64),
        other => return Err(format!("it decodes to {other:?} values")),
    };
    let scale = match (normalized, att.data_type()) {
        (true, T::Uint8) => 255.0,
        (true, T::Int8) => 127.0,
        (true, T::Uint16) => 65535.0,
        (true, T::Int16) => 32767.0,
        _ => 1.0,
    };
    let stride = att.byte_stride() as usize;
    if stride < n * size {
        return Err(format!("its stride {stride} is shorter than its values"));
    }
    let data = att.buffer().data();
    let mut out = Vec::with_capacity(points * n * 4);
    for i in 0..points {
        let v = att.mapped_index(PointIndex(i as u32)).0 as usize;
        let value = v
            .checked_mul(stride)
            .and_then(|s| data.get(s..s + n * size))
            .ok_or_else(|| format!("point {i}'s value lies outside the decoded data"))?;
        for k in 0..n {
            // Normalized signed values bottom out at −1 (the table's max(c / 127, −1)).
            let x = read(&value[k * size..]) / scale;
            let x = if scale > 1.0 { x.max(-1.0) } else { x };
            out.extend_from_slice(&(x as f32).to_le_bytes());
        }
    }
    Ok((n, out))
}

/// Appends `item` to `root[key]` (made if absent); its index.
fn push(root: &mut Value, key: &str, item: Value) -> usize {
    let list = root
        .as_object_mut()
        .map(|o| o.entry(key).or_insert_with(|| json!([])));
    match list.and_then(Value::as_array_mut) {
        Some(a) => {
            a.push(item);
            a.len() - 1
        }
        None => 0,
    }
}
