//! Closed shells: connected single-sided surfaces without boundary (every edge shared by
//! exactly two faces wound against each other), such as a statue's sphere or a closed box.
//!
//! A ray from a point outside a closed shell that reaches the shell enters it through a face
//! seen from the front, so from there a back face of the shell is always behind one of the
//! shell's own front faces: nearest first, its pixels are occupied before it is drawn, and it
//! adds nothing (a single-sided back face receives nothing either). The bit buffer skips
//! such back faces without projecting them when the eye lies outside the shell's bounds.
//!
//! That holds for a shell wound outward, a solid (positive enclosed volume). A shell wound
//! inward is a room: from outside it, a ray meets a back face first, and that back must
//! stop it (a slab that goes through the room's wall has its outer part out there). Such
//! shells are none.

use std::collections::HashMap;

use glam::DVec3;

use crate::geometry::Aabb;
use crate::mesh::Mesh;

/// No shell.
pub const NO_SHELL: u32 = u32::MAX;

/// Each element's closed shell ([`NO_SHELL`] when it is on none, or double-sided), and each
/// shell's bounds, relative to `centre`.
pub fn closed_shells(mesh: &Mesh, centre: DVec3) -> (Vec<u32>, Vec<Aabb>) {
    let faces = &mesh.faces;
    let mut owner = vec![u32::MAX; faces.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        if e.twin.is_none() {
            for f in e.faces() {
                owner[f] = i as u32;
            }
        }
    }
    // Directed edges of the single-sided faces; an edge used twice the same way is not
    // manifold, and its faces can be on no shell.
    let mut edges: HashMap<(u32, u32), u32> = HashMap::with_capacity(faces.len() * 3);
    let mut broken = vec![false; faces.len()];
    for (f, face) in faces.iter().enumerate() {
        if owner[f] == u32::MAX {
            continue;
        }
        for k in 0..3 {
            let key = (face.vertices[k], face.vertices[(k + 1) % 3]);
            if let Some(&g) = edges.get(&key) {
                broken[f] = true;
                broken[g as usize] = true;
            } else {
                edges.insert(key, f as u32);
            }
        }
    }
    let mut parent: Vec<u32> = (0..faces.len() as u32).collect();
    fn root(parent: &mut [u32], mut x: u32) -> u32 {
        while parent[x as usize] != x {
            parent[x as usize] = parent[parent[x as usize] as usize];
            x = parent[x as usize];
        }
        x
    }
    let mut open = vec![false; faces.len()];
    for (f, face) in faces.iter().enumerate() {
        if owner[f] == u32::MAX {
            continue;
        }
        for k in 0..3 {
            let (a, b) = (face.vertices[k], face.vertices[(k + 1) % 3]);
            match edges.get(&(b, a)) {
                Some(&g) => {
                    let (x, y) = (root(&mut parent, f as u32), root(&mut parent, g));
                    parent[x as usize] = y;
                }
                None => open[f] = true,
            }
        }
    }
    // A component is a shell when none of its faces is open or broken, and it encloses a
    // positive volume (six times it: the sum of each face's triple product, relative to
    // `centre` to keep the terms small). Its sign is all that is read: a closed shell's
    // volume is no rounding residue unless the shell is flat, and a flat one culls nothing.
    let mut bad = vec![false; faces.len()];
    let mut volume = vec![0.0f64; faces.len()];
    for (f, face) in faces.iter().enumerate() {
        if owner[f] == u32::MAX {
            continue;
        }
        let r = root(&mut parent, f as u32) as usize;
        if open[f] || broken[f] {
            bad[r] = true;
        }
        let [a, b, c] = face.vertices.map(|v| mesh.positions[v as usize] - centre);
        volume[r] += a.dot(b.cross(c));
    }
    for (r, v) in volume.iter().enumerate() {
        if *v <= 0.0 {
            bad[r] = true;
        }
    }
    let mut shell_of_root: HashMap<u32, u32> = HashMap::new();
    let mut bounds: Vec<Aabb> = Vec::new();
    let mut shells = vec![NO_SHELL; mesh.elements.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        if e.twin.is_some() {
            continue;
        }
        let r = root(&mut parent, e.first_face);
        if bad[r as usize] || e.faces().any(|f| root(&mut parent, f as u32) != r) {
            continue;
        }
        let next = bounds.len() as u32;
        let s = *shell_of_root.entry(r).or_insert(next);
        if s == next {
            bounds.push(Aabb::EMPTY);
        }
        for f in e.faces() {
            for w in faces[f].vertices {
                bounds[s as usize].add(mesh.positions[w as usize] - centre);
            }
        }
        shells[i] = s;
    }
    (shells, bounds)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{subdivide, MeshParams};

    fn mesh(spec: &crate::scenes::SceneSpec, size: f64) -> Mesh {
        let scene = crate::scene::import(&spec.to_glb(), &Default::default()).unwrap();
        subdivide(
            &scene,
            &MeshParams::resolve(Some(size), Some(0.0), 1.0).unwrap(),
        )
        .unwrap()
    }

    #[test]
    fn a_solid_box_is_one_shell_and_a_room_and_open_squares_are_none() {
        let spec = crate::scenes::slab_through_wall();
        let scene = mesh(&spec, 0.3);
        let (shells, bounds) = closed_shells(&scene, DVec3::splat(2.0));
        // The slab faces out; the room, closed too, faces in.
        assert_eq!(bounds.len(), 1);
        // glTF stores f32 positions: a few units' coordinates are within 1e-6.
        let near = |a: DVec3, b: [f64; 3]| (a - DVec3::from(b)).abs().max_element() < 1e-6;
        assert!(near(bounds[0].min, [-2.0, -0.2, -2.2]), "{:?}", bounds[0]);
        assert!(near(bounds[0].max, [2.0, 0.6, -1.0]), "{:?}", bounds[0]);
        let on_shell = shells.iter().filter(|&&s| s == 0).count();
        assert!(on_shell > 0 && shells.iter().all(|&s| s == 0 || s == NO_SHELL));
        let room = mesh(&crate::scenes::closed_cube(0.5, 1.0), 0.3);
        let (shells, bounds) = closed_shells(&room, DVec3::splat(0.5));
        assert!(bounds.is_empty() && shells.iter().all(|&s| s == NO_SHELL));
        let squares = mesh(&crate::scenes::parallel_squares(1.0), 0.3);
        let (shells, bounds) = closed_shells(&squares, DVec3::ZERO);
        assert!(bounds.is_empty() && shells.iter().all(|&s| s == NO_SHELL));
    }
}
