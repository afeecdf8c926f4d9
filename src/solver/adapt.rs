//! Adaptive elements (the a-posteriori substructuring of Cohen, Greenberg, Immel and Brock
//! 1986): after a solve, the elements whose light differs most from a neighbour's, where a
//! shadow's edge, a contact or a highlight crosses, are marked to be halved, and the scene is
//! meshed and solved again; where light is smooth the elements stay as coarse as they were.
//!
//! Neighbours are elements sharing a vertex on one surface whose normals are within 30° (the
//! bake's crease, so a box's two faces never compare). Their contrast is
//! `|Y_i − Y_j| / max(Y_i, Y_j)`, with `Y` the element's irradiance summed over the channels:
//! irradiance, not exitant radiance, so a texture's own variation refines nothing. Both
//! elements of a pair above the threshold are marked, the highest contrasts first, within a
//! budget of elements.

use crate::mesh::{Adjacency, Mesh, Refinement};
use crate::scene::Scene;

use super::Solution;

/// See the module documentation: cos 30°, the bake's crease.
const NEIGHBOUR_COS: f64 = 0.866_025_403_784_438_6;

/// Pairs darker than this fraction of the brightest element's irradiance are not compared:
/// their light is below what a baked 8-bit colour resolves at any exposure that shows the
/// brightest (1/256 ≈ 4e-3), and comparing them would spend elements on the noise of
/// unlit corners.
const DARK: f64 = 4e-3;

/// Elements one halving may make of one, for the budget: a leaf bisected to half its size
/// is 4 leaves when its shape is bisection's own and up to 8 otherwise, and the closure cuts
/// the neighbours once per new midpoint on their edges (the mesh's element limit is the hard
/// bound; this keeps the marks within it).
pub const PER_MARK: usize = 8;

/// Most elements refinement may make, as a multiple of the unrefined mesh's: what the job's
/// memory estimate allows for.
pub const MAX_GROWTH: u64 = 4;

/// Marks into `refinement` the leaves of the elements of `mesh` whose contrast with a
/// neighbour exceeds `contrast`, highest first, while the mesh stays within `limit` elements
/// (one mark adding `PER_MARK - 1`). Elements that reflect nothing are skipped (their light
/// goes nowhere). Returns how many elements were marked.
pub(super) fn mark(
    scene: &Scene,
    mesh: &Mesh,
    solution: &Solution,
    contrast: f64,
    limit: usize,
    refinement: &mut Refinement,
) -> usize {
    let n = mesh.elements.len();
    let luminance: Vec<f64> = solution
        .irradiance
        .iter()
        .map(|e| e[0] + e[1] + e[2])
        .collect();
    let brightest = luminance.iter().copied().fold(0.0, f64::max);
    if brightest <= 0.0 || n == 0 {
        return 0;
    }
    let floor = DARK * brightest;
    let mut element_of_face = vec![0u32; mesh.faces.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        element_of_face[e.faces()].fill(i as u32);
    }
    let faces = Adjacency::of(mesh.faces.iter().map(|f| f.vertices), mesh.positions.len());
    let surface = |i: usize| scene.triangles[mesh.elements[i].triangle as usize].surface;
    // Elements on two sides of a contact line are not neighbours: the jump is meshed.
    let sectors = mesh.contact_sectors();
    let sector = |v: u32, f: usize| sectors.get(&(v, f as u32)).copied();
    let mut score = vec![0.0f64; n];
    for (i, e) in mesh.elements.iter().enumerate() {
        for f in e.faces() {
            for &v in &mesh.faces[f].vertices {
                for &k in faces.around(v) {
                    let j = element_of_face[k as usize] as usize;
                    if j <= i
                        || sector(v, f) != sector(v, k as usize)
                        || surface(i) != surface(j)
                        || e.normal.dot(mesh.elements[j].normal) < NEIGHBOUR_COS
                    {
                        continue;
                    }
                    let (a, b) = (luminance[i], luminance[j]);
                    let high = a.max(b);
                    if high <= floor {
                        continue;
                    }
                    let c = (a - b).abs() / high;
                    score[i] = score[i].max(c);
                    score[j] = score[j].max(c);
                }
            }
        }
    }
    let mut candidates: Vec<usize> = (0..n)
        .filter(|&i| score[i] > contrast)
        .filter(|&i| mesh.element_look(scene, i).0.iter().any(|&r| r > 0.0))
        .collect();
    // Highest contrast first; ties by index, so the marks are deterministic.
    candidates.sort_by(|&a, &b| score[b].total_cmp(&score[a]).then(a.cmp(&b)));
    let mut elements = n;
    let mut marked = 0;
    for i in candidates {
        if elements + PER_MARK - 1 > limit {
            break;
        }
        let mut any = false;
        for f in mesh.elements[i].faces() {
            any |= refinement.mark(mesh.faces[f].leaf);
        }
        if any {
            elements += PER_MARK - 1;
            marked += 1;
        }
    }
    marked
}
