//! Reading accessors with every offset, stride and count checked against the bytes present.
//!
//! Written here rather than through `gltf`'s reader so that a lying count or offset is an
//! error naming the accessor, never a panic or an allocation the file did not pay for.

use gltf::json::accessor::{ComponentType, Type};
use gltf::json::validation::Checked;
use gltf::json::Root;

use super::buffers::Buffers;
use super::ImportError;

/// Which component types a use of an accessor allows.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Allowed {
    /// Vertex positions: float, or integers (normalized or not) as `KHR_mesh_quantization` allows.
    Positions,
    /// Triangle indices: unsigned byte, short or int, never normalized.
    Indices,
    /// `TEXCOORD_n`: VEC2 of float, or of (normalized) byte/short as `KHR_mesh_quantization`
    /// allows.
    TexCoords,
    /// `COLOR_n`: VEC3 or VEC4 of float, or of normalized unsigned byte/short.
    Colors,
    /// Any attribute a baked file carries over: every layout.
    Any,
}

struct Layout {
    component: ComponentType,
    dims: usize,
    normalized: bool,
}

fn component_size(c: ComponentType) -> usize {
    match c {
        ComponentType::I8 | ComponentType::U8 => 1,
        ComponentType::I16 | ComponentType::U16 => 2,
        ComponentType::U32 | ComponentType::F32 => 4,
    }
}

fn decode(c: ComponentType, normalized: bool, b: &[u8]) -> f64 {
    // Normalization as the glTF specification's table "Accessor data types" defines it.
    match c {
        ComponentType::I8 if normalized => (b[0] as i8 as f64 / 127.0).max(-1.0),
        ComponentType::I8 => b[0] as i8 as f64,
        ComponentType::U8 if normalized => b[0] as f64 / 255.0,
        ComponentType::U8 => b[0] as f64,
        ComponentType::I16 if normalized => {
            (i16::from_le_bytes([b[0], b[1]]) as f64 / 32767.0).max(-1.0)
        }
        ComponentType::I16 => i16::from_le_bytes([b[0], b[1]]) as f64,
        ComponentType::U16 if normalized => u16::from_le_bytes([b[0], b[1]]) as f64 / 65535.0,
        ComponentType::U16 => u16::from_le_bytes([b[0], b[1]]) as f64,
        ComponentType::U32 => u32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
        ComponentType::F32 => f32::from_le_bytes([b[0], b[1], b[2], b[3]]) as f64,
    }
}

fn dims_of(t: Type) -> usize {
    match t {
        Type::Scalar => 1,
        Type::Vec2 => 2,
        Type::Vec3 => 3,
        Type::Vec4 => 4,
        Type::Mat2 => 4,
        Type::Mat3 => 9,
        Type::Mat4 => 16,
    }
}

fn checked<T: Copy>(c: &Checked<T>, at: &str, field: &str) -> Result<T, ImportError> {
    match c {
        Checked::Valid(v) => Ok(*v),
        Checked::Invalid => Err(ImportError::invalid(at, format!("invalid {field}"))),
    }
}

/// The bytes of `count` elements of `elem` bytes each, `stride` apart, starting `offset` bytes
/// into buffer view `view`.
fn strided<'b>(
    root: &Root,
    buffers: &'b Buffers,
    view: usize,
    offset: u64,
    count: u64,
    elem: usize,
    at: &str,
) -> Result<(&'b [u8], usize), ImportError> {
    let v = root
        .buffer_views
        .get(view)
        .ok_or_else(|| ImportError::invalid(at, format!("bufferViews[{view}] does not exist")))?;
    let vat = format!("bufferViews[{view}]");
    let data = buffers.0.get(v.buffer.value()).ok_or_else(|| {
        ImportError::invalid(
            &vat,
            format!("buffers[{}] does not exist", v.buffer.value()),
        )
    })?;
    let v_off = v.byte_offset.map_or(0, |o| o.0);
    let v_len = v.byte_length.0;
    let v_end = v_off.checked_add(v_len).filter(|&e| e <= data.len() as u64);
    v_end.ok_or_else(|| {
        ImportError::invalid(
            &vat,
            format!(
                "byteOffset {v_off} + byteLength {v_len} exceeds buffers[{}] ({} bytes)",
                v.buffer.value(),
                data.len()
            ),
        )
    })?;
    let stride = v.byte_stride.map_or(elem, |s| s.0);
    if stride < elem {
        return Err(ImportError::invalid(
            &vat,
            format!("byteStride {stride} is smaller than the {elem}-byte elements of {at}"),
        ));
    }
    let span = match count {
        0 => Some(0),
        n => (n - 1)
            .checked_mul(stride as u64)
            .and_then(|s| s.checked_add(elem as u64)),
    };
    let end = span
        .and_then(|s| s.checked_add(offset))
        .filter(|&e| e <= v_len);
    let end = end.ok_or_else(|| {
        ImportError::invalid(
            at,
            format!(
                "byteOffset {offset} + {count} elements of {elem} bytes (stride {stride}) \
                 exceed {vat} ({v_len} bytes)"
            ),
        )
    })?;
    // Both sums are at most v_off + v_len, which was checked against the buffer's length.
    Ok((
        &data[(v_off + offset) as usize..(v_off + end) as usize],
        stride,
    ))
}

fn check_layout(l: &Layout, allowed: Allowed, at: &str) -> Result<(), ImportError> {
    let ok = match allowed {
        Allowed::Positions => l.dims == 3 && (l.component != ComponentType::U32),
        Allowed::Indices => l.dims == 1 && !l.normalized && l.component != ComponentType::F32,
        Allowed::TexCoords => l.dims == 2 && l.component != ComponentType::U32,
        Allowed::Colors => {
            (l.dims == 3 || l.dims == 4)
                && (l.component == ComponentType::F32
                    || (l.normalized
                        && matches!(l.component, ComponentType::U8 | ComponentType::U16)))
        }
        Allowed::Any => true,
    };
    if ok {
        return Ok(());
    }
    let want = match allowed {
        Allowed::Positions => "VEC3 of float, or of (normalized) byte/short",
        Allowed::Indices => "SCALAR of unsigned byte, short or int, not normalized",
        Allowed::TexCoords => "VEC2 of float, or of (normalized) byte/short",
        Allowed::Colors => "VEC3 or VEC4 of float, or of normalized unsigned byte/short",
        Allowed::Any => unreachable!("every layout is allowed"),
    };
    Err(ImportError::invalid(
        at,
        format!("has {} × {:?}; expected {want}", l.dims, l.component),
    ))
}

/// Reads accessor `index` for a use described by `allowed`: its components as f64, element
/// after element, sparse substitution applied. `max_count` bounds the elements an
/// accessor without a buffer view may ask to allocate. `user` names the referring element.
pub fn read(
    root: &Root,
    buffers: &Buffers,
    index: usize,
    allowed: Allowed,
    max_count: u64,
    user: &str,
) -> Result<Vec<f64>, ImportError> {
    let at = format!("accessors[{index}] ({user})");
    let a = root
        .accessors
        .get(index)
        .ok_or_else(|| ImportError::invalid(user, format!("accessors[{index}] does not exist")))?;
    let layout = Layout {
        component: checked(&a.component_type, &at, "componentType")?.0,
        dims: dims_of(checked(&a.type_, &at, "type")?),
        normalized: a.normalized,
    };
    check_layout(&layout, allowed, &at)?;
    let count = a.count.0;
    if count > max_count {
        return Err(ImportError::invalid(
            &at,
            format!("count {count} exceeds the importer's limit of {max_count}"),
        ));
    }
    let csize = component_size(layout.component);
    let elem = csize * layout.dims;
    let mut data = match a.buffer_view {
        Some(view) => {
            let offset = a.byte_offset.map_or(0, |o| o.0);
            let (bytes, stride) = strided(root, buffers, view.value(), offset, count, elem, &at)?;
            gather(bytes, stride, count as usize, &layout)
        }
        None => vec![0.0; count as usize * layout.dims],
    };
    if let Some(sparse) = &a.sparse {
        apply_sparse(root, buffers, sparse, &layout, count, &mut data, &at)?;
    }
    Ok(data)
}

fn gather(bytes: &[u8], stride: usize, count: usize, l: &Layout) -> Vec<f64> {
    let csize = component_size(l.component);
    let mut out = Vec::with_capacity(count * l.dims);
    for i in 0..count {
        for k in 0..l.dims {
            let at = i * stride + k * csize;
            out.push(decode(l.component, l.normalized, &bytes[at..at + csize]));
        }
    }
    out
}

fn apply_sparse(
    root: &Root,
    buffers: &Buffers,
    sparse: &gltf::json::accessor::sparse::Sparse,
    l: &Layout,
    count: u64,
    data: &mut [f64],
    at: &str,
) -> Result<(), ImportError> {
    let n = sparse.count.0;
    if n > count {
        return Err(ImportError::invalid(
            at,
            format!("sparse.count {n} exceeds the accessor's count {count}"),
        ));
    }
    let idx_type = checked(
        &sparse.indices.component_type,
        at,
        "sparse.indices.componentType",
    )?
    .0;
    let idx_layout = Layout {
        component: idx_type,
        dims: 1,
        normalized: false,
    };
    check_layout(
        &idx_layout,
        Allowed::Indices,
        &format!("{at} sparse.indices"),
    )?;
    let isize = component_size(idx_type);
    let (ib, istride) = strided(
        root,
        buffers,
        sparse.indices.buffer_view.value(),
        sparse.indices.byte_offset.0,
        n,
        isize,
        &format!("{at} sparse.indices"),
    )?;
    let elem = component_size(l.component) * l.dims;
    let (vb, vstride) = strided(
        root,
        buffers,
        sparse.values.buffer_view.value(),
        sparse.values.byte_offset.0,
        n,
        elem,
        &format!("{at} sparse.values"),
    )?;
    let indices = gather(ib, istride, n as usize, &idx_layout);
    let values = gather(vb, vstride, n as usize, l);
    let mut previous = None;
    for (s, &target) in indices.iter().enumerate() {
        if target >= count as f64 || previous.is_some_and(|p| target <= p) {
            return Err(ImportError::invalid(
                at,
                format!(
                    "sparse index {target} (entry {s}) is out of range for count {count} \
                     or does not strictly increase"
                ),
            ));
        }
        previous = Some(target);
        let t = target as usize * l.dims;
        data[t..t + l.dims].copy_from_slice(&values[s * l.dims..(s + 1) * l.dims]);
    }
    Ok(())
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn normalized_integers_decode_as_the_specification_says() {
        assert_eq!(decode(ComponentType::I8, true, &[0x81]), -1.0);
        assert_eq!(decode(ComponentType::I8, true, &[0x80]), -1.0);
        assert_eq!(decode(ComponentType::U8, true, &[255]), 1.0);
        assert_eq!(
            decode(ComponentType::I16, true, &0x7fffi16.to_le_bytes()),
            1.0
        );
        assert_eq!(
            decode(ComponentType::U16, false, &513u16.to_le_bytes()),
            513.0
        );
        assert_eq!(
            decode(ComponentType::F32, false, &1.5f32.to_le_bytes()),
            1.5
        );
    }
}
