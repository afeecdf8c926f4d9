//! The node hierarchy of one glTF scene, composed into world transforms in f64.
//!
//! Node transforms are read again from the JSON as f64: `gltf-json` stores them as f32, which
//! would round a translation of 1e5 to about 1e-2.

use glam::{DMat4, DQuat, DVec3};
use serde::Deserialize;

use super::{ImportError, LocalTransform, NodeInfo};

#[derive(Deserialize, Default)]
struct RawRoot {
    #[serde(default)]
    nodes: Vec<RawNode>,
}

#[derive(Deserialize, Default)]
struct RawNode {
    matrix: Option<[f64; 16]>,
    translation: Option<[f64; 3]>,
    rotation: Option<[f64; 4]>,
    scale: Option<[f64; 3]>,
}

/// Each node's local transform, by node index, read from the glTF JSON: as a matrix, and as
/// the file wrote it.
pub fn local_transforms(json: &[u8]) -> Result<Vec<(DMat4, LocalTransform)>, ImportError> {
    let raw: RawRoot =
        serde_json::from_slice(json).map_err(|e| ImportError::Json(e.to_string()))?;
    raw.nodes
        .iter()
        .enumerate()
        .map(|(i, n)| {
            let m = local(n).map_err(|d| ImportError::invalid(format!("nodes[{i}]"), d))?;
            let as_written = match n.matrix {
                Some(m) => LocalTransform::Matrix(m),
                None => LocalTransform::Trs {
                    translation: n.translation,
                    rotation: n.rotation,
                    scale: n.scale,
                },
            };
            Ok((m, as_written))
        })
        .collect()
}

fn local(n: &RawNode) -> Result<DMat4, String> {
    if let Some(m) = n.matrix {
        if n.translation.is_some() || n.rotation.is_some() || n.scale.is_some() {
            return Err("has both matrix and translation/rotation/scale".into());
        }
        return Ok(DMat4::from_cols_array(&m));
    }
    let t = DVec3::from(n.translation.unwrap_or([0.0; 3]));
    let s = DVec3::from(n.scale.unwrap_or([1.0; 3]));
    let [x, y, z, w] = n.rotation.unwrap_or([0.0, 0.0, 0.0, 1.0]);
    let q = DQuat::from_xyzw(x, y, z, w);
    let len = q.length();
    // A quaternion of length far from 1 is not a rotation; glTF requires unit quaternions and
    // exporters round to f32, so renormalise only what is within f32 rounding of unit length.
    if !len.is_finite() || (len - 1.0).abs() > 1e-3 {
        return Err(format!(
            "rotation [{x}, {y}, {z}, {w}] is not a unit quaternion"
        ));
    }
    Ok(DMat4::from_scale_rotation_translation(s, q / len, t))
}

/// Walks the scene from `roots`, composing world transforms. Refuses a hierarchy that is not
/// a forest (a cycle, or a node with two parents) instead of looping or duplicating work.
pub fn walk(
    roots: &[usize],
    children: &dyn Fn(usize) -> Vec<usize>,
    name: &dyn Fn(usize) -> Option<String>,
    locals: &[(DMat4, LocalTransform)],
) -> Result<Vec<NodeInfo>, ImportError> {
    let mut seen = vec![false; locals.len()];
    let mut out = Vec::new();
    let mut stack: Vec<(usize, Option<usize>, DMat4)> = roots
        .iter()
        .rev()
        .map(|&r| (r, None, DMat4::IDENTITY))
        .collect();
    while let Some((node, parent, parent_world)) = stack.pop() {
        let local = locals
            .get(node)
            .ok_or_else(|| ImportError::invalid(format!("nodes[{node}]"), "does not exist"))?;
        if std::mem::replace(&mut seen[node], true) {
            return Err(ImportError::invalid(
                format!("nodes[{node}]"),
                "appears twice in the scene's hierarchy (a cycle, or two parents)",
            ));
        }
        let world = parent_world * local.0;
        if !world.is_finite() {
            return Err(ImportError::invalid(
                format!("nodes[{node}]"),
                "world transform is not finite",
            ));
        }
        out.push(NodeInfo {
            index: node,
            name: name(node).unwrap_or_else(|| format!("node{node}")),
            parent,
            local: local.1.clone(),
            world,
        });
        for c in children(node).into_iter().rev() {
            stack.push((c, Some(node), world));
        }
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn trs_is_translation_times_rotation_times_scale() {
        let json = br#"{"nodes":[{"translation":[1,2,3],"rotation":[0,0,0.7071067811865476,0.7071067811865476],"scale":[2,2,2]}]}"#;
        let m = local_transforms(json).unwrap()[0].0;
        let p = m.transform_point3(DVec3::X);
        assert!((p - DVec3::new(1.0, 4.0, 3.0)).length() < 1e-12, "{p}");
    }

    #[test]
    fn translations_keep_f64_precision() {
        let json = br#"{"nodes":[{"translation":[100000.123456789,0,0]}]}"#;
        let m = local_transforms(json).unwrap()[0].0;
        assert_eq!(m.w_axis.x, 100000.123456789);
    }

    #[test]
    fn bad_transforms_name_the_node() {
        let json = br#"{"nodes":[{},{"rotation":[0,0,0,0]}]}"#;
        let e = local_transforms(json).err().unwrap().to_string();
        assert!(e.starts_with("nodes[1]: rotation"), "{e}");
        let json = br#"{"nodes":[{"matrix":[1,0,0,0,0,1,0,0,0,0,1,0,0,0,0,1],"scale":[1,1,1]}]}"#;
        let e = local_transforms(json).err().unwrap().to_string();
        assert!(e.starts_with("nodes[0]: has both"), "{e}");
    }

    #[test]
    fn cycles_are_refused() {
        let trs = LocalTransform::Trs {
            translation: None,
            rotation: None,
            scale: None,
        };
        let locals = vec![(DMat4::IDENTITY, trs); 2];
        let children = |n: usize| vec![1 - n];
        let e = walk(&[0], &children, &|_| None, &locals)
            .err()
            .unwrap()
            .to_string();
        assert!(e.contains("nodes[0]: appears twice"), "{e}");
    }
}
