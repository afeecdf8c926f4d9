//! Triangle assembly: TRIANGLES, TRIANGLE_STRIP and TRIANGLE_FAN, indexed or not.

use gltf::mesh::Mode;

use super::ImportError;

/// How many triangles `n` vertices (or indices) make in `mode`; `None` for modes without
/// triangles.
pub fn triangle_count(mode: Mode, n: usize) -> Option<usize> {
    match mode {
        Mode::Triangles => Some(n / 3),
        Mode::TriangleStrip | Mode::TriangleFan => Some(n.saturating_sub(2)),
        _ => None,
    }
}

/// Vertex-index triples of the primitive's triangles, in glTF's order and winding
/// (specification §3.7.2.1: strips alternate, fans pivot on the first vertex).
/// `indices = None` means the vertices themselves, in order.
pub fn assemble(
    mode: Mode,
    indices: Option<Vec<u32>>,
    vertex_count: usize,
    at: &str,
    warnings: &mut Vec<String>,
) -> Result<Vec<[u32; 3]>, ImportError> {
    let idx: Vec<u32> = match indices {
        Some(i) => i,
        None => (0..vertex_count as u32).collect(),
    };
    if let Some(&bad) = idx.iter().find(|&&i| i as usize >= vertex_count) {
        return Err(ImportError::invalid(
            at,
            format!("index {bad} out of range for {vertex_count} vertices"),
        ));
    }
    let tris: Vec<[u32; 3]> = match mode {
        Mode::Triangles => {
            if !idx.len().is_multiple_of(3) {
                warnings.push(format!(
                    "{at}: {} indices is not a multiple of 3; the last {} ignored",
                    idx.len(),
                    idx.len() % 3
                ));
            }
            idx.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect()
        }
        Mode::TriangleStrip => idx
            .windows(3)
            .enumerate()
            .map(|(i, w)| {
                if i % 2 == 0 {
                    [w[0], w[1], w[2]]
                } else {
                    [w[0], w[2], w[1]]
                }
            })
            .collect(),
        Mode::TriangleFan => idx
            .windows(2)
            .skip(1)
            .map(|w| [w[0], w[1], idx[0]])
            .collect(),
        _ => Vec::new(),
    };
    Ok(tris)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn run(mode: Mode, idx: Option<Vec<u32>>, n: usize) -> Vec<[u32; 3]> {
        assemble(mode, idx, n, "m", &mut Vec::new()).unwrap()
    }

    #[test]
    fn strips_alternate_winding() {
        let t = run(Mode::TriangleStrip, None, 5);
        assert_eq!(t, vec![[0, 1, 2], [1, 3, 2], [2, 3, 4]]);
        assert_eq!(triangle_count(Mode::TriangleStrip, 5), Some(3));
    }

    #[test]
    fn fans_pivot_on_the_first_vertex() {
        let t = run(Mode::TriangleFan, Some(vec![7, 1, 2, 3]), 8);
        assert_eq!(t, vec![[1, 2, 7], [2, 3, 7]]);
    }

    #[test]
    fn out_of_range_index_is_named() {
        let e = assemble(
            Mode::Triangles,
            Some(vec![0, 1, 812]),
            600,
            "meshes[2].primitives[0]",
            &mut Vec::new(),
        );
        assert_eq!(
            e.unwrap_err().to_string(),
            "meshes[2].primitives[0]: index 812 out of range for 600 vertices"
        );
    }

    #[test]
    fn trailing_indices_warn() {
        let mut w = Vec::new();
        let t = assemble(Mode::Triangles, None, 4, "m", &mut w).unwrap();
        assert_eq!(t.len(), 1);
        assert_eq!(w.len(), 1);
    }
}
