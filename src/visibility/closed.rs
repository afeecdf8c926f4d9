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
//!
//! A shell that is also convex (every edge folds outward, or lies flat) needs no order among
//! its own faces: from outside it a ray meets at most one front face (and its back faces,
//! hidden behind it, are skipped), from inside it exactly one back face. The BSP tree keeps
//! such a shell's faces whole, in subtrees that order nothing (`Node::unordered`), where a
//! dense sphere would otherwise be cut by the planes that balance the tree (the hall's
//! 65k-triangle statue became 111k fragments). A closed, connected surface that is convex
//! at every edge bounds a convex solid (Hadamard's theorem for locally convex surfaces),
//! so the test is per edge.

use std::collections::HashMap;

use glam::DVec3;

use crate::geometry::Aabb;
use crate::mesh::Mesh;

/// No shell.
pub const NO_SHELL: u32 = u32::MAX;

/// An edge folds inward (the shell is not convex there) when the far corner of the face
/// across it lies in front of this face's plane by more than this many times the larger
/// coordinate of the two corners: glTF stores positions as f32, rounded to 6e-8 of their
/// magnitude, and a dense sphere's faces near its poles fold by less than that rounding
/// (the hall's 65k-triangle statue: folds inward up to ~1e-6 m at 17 m from the origin).
/// Four roundings is a shell convex as far as its input can say: where two of its faces
/// could overlap in a view, the overlap is within that distance of their edge, 4.8e-7 of
/// the coordinates' magnitude (8e-6 m at 17 m): under a pixel of the finest hemicube
/// (N = 4096, ~5e-4 rad at the top face's centre) from any eye farther from it than a
/// thousandth of that magnitude.
const FOLD_ROUNDING: f64 = 4.0 * f32::EPSILON as f64;

/// The closed shells of a mesh (`closed_shells`).
#[derive(Clone, Debug, Default, PartialEq)]
pub struct Shells {
    /// Each element's shell ([`NO_SHELL`] when it is on none, or double-sided).
    pub of_element: Vec<u32>,
    /// Each shell's bounds, relative to the centre given.
    pub bounds: Vec<Aabb>,
    /// Whether each shell is convex (no edge folds inward by more than [`FOLD_ROUNDING`]).
    pub convex: Vec<bool>,
}

/// The mesh's closed shells, with bounds relative to `centre`.
pub fn closed_shells(mesh: &Mesh, centre: DVec3) -> Shells {
    let faces = &mesh.faces;
    let mut owner = vec![u32::MAX; faces.len()];
    for (i, e) in mesh.elements.iter().enumerate() {
        if e.twin.is_none() {
            for f in e.faces() {
                owner[f] = i as u32;
            }
        }
    }
    // Directed edges of the single-sided faces, within one object (a slab's end flush with a
    // wall shares its edges with the wall's pieces once contact meshing cuts the wall along
    // it); an edge used twice the same way is not manifold, and its faces can be on no shell.
    let object = |f: usize| mesh.objects.get(faces[f].triangle as usize).copied();
    let mut edges: HashMap<(Option<u32>, u32, u32), u32> = HashMap::with_capacity(faces.len() * 3);
    let mut broken = vec![false; faces.len()];
    for (f, face) in faces.iter().enumerate() {
        if owner[f] == u32::MAX {
            continue;
        }
        for k in 0..3 {
            let key = (object(f), face.vertices[k], face.vertices[(k + 1) % 3]);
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
    let mut folds_in = vec![false; faces.len()];
    let position = |v: u32| mesh.positions[v as usize] - centre;
    for (f, face) in faces.iter().enumerate() {
        if owner[f] == u32::MAX {
            continue;
        }
        let [p0, p1, p2] = face.vertices.map(position);
        let normal = (p1 - p0).cross(p2 - p0);
        for k in 0..3 {
            let (a, b) = (face.vertices[k], face.vertices[(k + 1) % 3]);
            match edges.get(&(object(f), b, a)) {
                Some(&g) => {
                    let (x, y) = (root(&mut parent, f as u32), root(&mut parent, g));
                    parent[x as usize] = y;
                    // The corner of the face across the edge that is on neither end of it.
                    if let Some(far) = faces[g as usize]
                        .vertices
                        .into_iter()
                        .find(|&v| v != a && v != b)
                    {
                        let world = |v: u32| mesh.positions[v as usize].abs().max_element();
                        let magnitude = world(a).max(world(far));
                        let d = position(far) - position(a);
                        folds_in[f] |= normal.dot(d) > FOLD_ROUNDING * magnitude * normal.length();
                    }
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
    let mut concave = vec![false; faces.len()];
    let mut volume = vec![0.0f64; faces.len()];
    for (f, face) in faces.iter().enumerate() {
        if owner[f] == u32::MAX {
            continue;
        }
        let r = root(&mut parent, f as u32) as usize;
        if open[f] || broken[f] {
            bad[r] = true;
        }
        concave[r] |= folds_in[f];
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
    let mut convex = Vec::new();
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
            convex.push(!concave[r as usize]);
        }
        for f in e.faces() {
            for w in faces[f].vertices {
                bounds[s as usize].add(mesh.positions[w as usize] - centre);
            }
        }
        shells[i] = s;
    }
    Shells {
        of_element: shells,
        bounds,
        convex,
    }
}

/// Whether a hemicube's eye is outside each closed shell's solid
/// ([`VisScene::outside_shell`](super::VisScene::outside_shell)): asked per back face,
/// worked out once per shell and hemicube where the eye is inside the shell's bounds (the
/// plane test of a convex shell reads every face).
#[derive(Clone, Debug, Default)]
pub struct ShellSides {
    /// Per shell: 0 not asked yet this hemicube, 1 outside, 2 inside.
    known: Vec<u8>,
}

impl ShellSides {
    /// Forgets the last hemicube's answers.
    pub fn begin(&mut self, scene: &super::VisScene) {
        self.known.clear();
        self.known.resize(scene.shells.len(), 0);
    }

    /// Whether a face of closed shell `shell` (a corner `corner`, normal `normal`; any face
    /// for [`NO_SHELL`]: no) is a back face hidden behind the shell's front faces from `eye`:
    /// seen from behind, from outside the solid.
    #[inline]
    pub fn hides_back(
        &mut self,
        scene: &super::VisScene,
        shell: u32,
        normal: DVec3,
        corner: DVec3,
        eye: DVec3,
    ) -> bool {
        shell != NO_SHELL && normal.dot(eye - corner) < 0.0 && self.outside(scene, shell, eye)
    }

    /// Whether `eye` (this hemicube's, the same since [`begin`](Self::begin)) is outside
    /// shell `shell`'s solid.
    #[inline]
    fn outside(&mut self, scene: &super::VisScene, shell: u32, eye: DVec3) -> bool {
        let s = shell as usize;
        if !scene.shells[s].contains(eye) {
            return true;
        }
        match self.known[s] {
            1 => true,
            2 => false,
            _ => {
                let outside = scene.outside_shell(shell, eye);
                self.known[s] = if outside { 1 } else { 2 };
                outside
            }
        }
    }
}

/// The normals of a BSP subtree's fragments when they all lie on one closed shell: every
/// one within the angle whose cosine and sine are `cos` and `sin` of `axis` (Shirman and
/// Abi-Ezzi's normal cone). A subtree whose fragments all face away from an eye outside
/// their shell's bounds is skipped whole, as each of its fragments would be on its own (the
/// module documentation): on a dense statue seen from across a hall, its far half's
/// subtrees, which the front half's pixels do not always hide whole, cost one test each
/// instead of a traversal down to every back face.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Cone {
    /// The shell, or [`NO_SHELL`]: some fragment is on none or on another, or the normals
    /// spread over a quarter turn or more (no eye outside the bounds sees them all from behind).
    pub shell: u32,
    pub axis: DVec3,
    pub cos: f64,
    pub sin: f64,
}

/// Added to every cone's half-angle: `acos` near 1 turns the dot product's rounding (1e-16)
/// into up to 1.5e-8 rad, and each level of the tree adds its children's; 1e-7 rad per level
/// covers that over any depth the build makes (≤ 200 levels stay below 2e-5 rad) and skips
/// nothing a wider cone would keep.
const ANGLE_SLACK: f64 = 1e-7;

impl Cone {
    const NONE: Cone = Cone {
        shell: NO_SHELL,
        axis: DVec3::ZERO,
        cos: -1.0,
        sin: 0.0,
    };

    /// Whether every fragment under this cone, inside `bounds`, has `eye` strictly behind its
    /// plane: for every point `p` of the bounds' sphere and normal `n` in the cone,
    /// `n · (eye − p) < 0`. The directions from the sphere to the eye lie within `β`
    /// (`sin β = r / |d|`, `d` from the sphere's centre to the eye) of `d`, so it holds when
    /// the angle from the axis to `d` exceeds a quarter turn plus the cone's half-angle and
    /// `β`: `axis · d < −sin(θ + β) |d|`, with a margin of 1e-9 |d| for the rounding of the
    /// products.
    pub fn faces_away(&self, bounds: &Aabb, eye: DVec3) -> bool {
        let r2 = 0.25 * (bounds.max - bounds.min).length_squared();
        let d = eye - 0.5 * (bounds.min + bounds.max);
        let l2 = d.length_squared();
        // The eye inside the sphere (or a NaN) decides nothing.
        if self.shell == NO_SHELL || l2.partial_cmp(&r2) != Some(std::cmp::Ordering::Greater) {
            return false;
        }
        let l = l2.sqrt();
        let (sin_b, cos_b) = ((r2 / l2).sqrt(), (1.0 - r2 / l2).sqrt());
        // θ + β must stay under a quarter turn.
        if self.cos * cos_b - self.sin * sin_b <= 0.0 {
            return false;
        }
        let sin_sum = self.sin * cos_b + self.cos * sin_b;
        self.axis.dot(d) < -(sin_sum + 1e-9) * l
    }
}

/// Each BSP node's [`Cone`] over its subtree's fragments, whose polygons have normal
/// `normal(source)` and lie on shell `shell(source)`. Children come after their parents, so
/// one pass in reverse builds every cone from its own fragments and its children's cones.
pub fn subtree_cones(
    bsp: &crate::bsp::Bsp,
    shell: impl Fn(u32) -> u32,
    normal: impl Fn(u32) -> DVec3,
) -> Vec<Cone> {
    let n = bsp.nodes.len();
    let mut cones = vec![Cone::NONE; n];
    // Per node: the sum of its subtree's normals and its cone's half-angle.
    let mut sums = vec![DVec3::ZERO; n];
    let mut angles = vec![0.0f64; n];
    for i in (0..n).rev() {
        let node = &bsp.nodes[i];
        let own = &bsp.fragments
            [node.first_fragment as usize..(node.first_fragment + node.fragment_count) as usize];
        let children = [node.front, node.back]
            .into_iter()
            .filter(|&c| c != crate::bsp::NONE);
        // The one shell of everything below, if there is one.
        let mut common = None;
        let mut one = true;
        for s in own
            .iter()
            .map(|f| shell(f.source))
            .chain(children.clone().map(|c| cones[c as usize].shell))
        {
            one &= s != NO_SHELL && common.is_none_or(|c| c == s);
            common = Some(s);
        }
        let Some(s) = common.filter(|_| one) else {
            continue;
        };
        let sum: DVec3 = own.iter().map(|f| normal(f.source)).sum::<DVec3>()
            + children.clone().map(|c| sums[c as usize]).sum::<DVec3>();
        let axis = sum.normalize_or_zero();
        if axis == DVec3::ZERO {
            continue;
        }
        let angle = own
            .iter()
            .map(|f| axis.dot(normal(f.source)).clamp(-1.0, 1.0).acos())
            .chain(children.map(|c| {
                axis.dot(cones[c as usize].axis).clamp(-1.0, 1.0).acos() + angles[c as usize]
            }))
            .fold(0.0, f64::max)
            + ANGLE_SLACK;
        if angle >= std::f64::consts::FRAC_PI_2 {
            continue;
        }
        sums[i] = sum;
        angles[i] = angle;
        cones[i] = Cone {
            shell: s,
            axis,
            cos: angle.cos(),
            sin: angle.sin(),
        };
    }
    cones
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
    fn a_subtree_said_to_face_away_holds_only_back_faces() {
        // The hall's statue (a 32 × 64 sphere, one closed shell) and its plinth (another).
        let mut spec = crate::scenes::hall(4);
        spec.surfaces
            .retain(|s| s.name == "statue" || s.name.starts_with("plinth"));
        spec.lights.clear();
        let m = mesh(&spec, 0.2);
        let v = super::super::VisScene::new(&m, Default::default());
        assert_eq!(v.cones.len(), v.bsp.nodes.len());
        let centre = DVec3::new(15.0, 2.0, 7.5) - v.centre;
        let (mut skipped, mut seen) = (0usize, 0usize);
        for k in 0..64 {
            // Eyes around the statue, 1.5 to 4 radii from its centre, above and below.
            let (a, b) = (k as f64 * 2.399, (k as f64 / 64.0 - 0.5) * 2.8);
            let r = 1.5 + (k % 5) as f64 * 0.6;
            let eye = centre + r * DVec3::new(b.cos() * a.cos(), b.sin(), b.cos() * a.sin());
            let mut stack = vec![(v.bsp.root, false)];
            while let Some((i, under)) = stack.pop() {
                let node = &v.bsp.nodes[i as usize];
                let away = under || v.subtree_faces_away(i, &node.bounds, eye);
                let own = node.first_fragment as usize
                    ..(node.first_fragment + node.fragment_count) as usize;
                for f in &v.bsp.fragments[own] {
                    seen += 1;
                    if away {
                        skipped += 1;
                        let p = &v.polygons[f.source as usize];
                        assert!(!v.shells[p.shell as usize].contains(eye));
                        for q in v.bsp.fragment_points(f) {
                            assert!(p.normal.dot(eye - *q) < 0.0, "eye {eye:?}: a front face");
                        }
                    }
                }
                for c in [node.front, node.back] {
                    if c != crate::bsp::NONE {
                        stack.push((c, away));
                    }
                }
            }
        }
        // About half of a sphere faces away from any eye outside it; the cones find most of it.
        let share = skipped as f64 / seen as f64;
        assert!(share > 0.25, "{share}");
        // From inside the shell's bounds nothing is skipped.
        let inside = (0..v.bsp.nodes.len() as u32)
            .filter(|&i| v.subtree_faces_away(i, &v.bsp.nodes[i as usize].bounds, centre))
            .count();
        assert_eq!(inside, 0);
    }

    /// An octahedron (centred at (3, 4, 5), radius 1), its top apex at height `top` above
    /// the centre, wound outward.
    fn octahedron(top: f64) -> crate::scenes::SceneSpec {
        let mut s = crate::scenes::SceneSpec::default();
        let m = s.material("grey", [0.5; 3], [0.0; 3]);
        let c = [3.0, 4.0, 5.0];
        let at = |x: f64, y: f64, z: f64| [c[0] + x, c[1] + y, c[2] + z];
        let positions = vec![
            at(1.0, 0.0, 0.0),
            at(0.0, 0.0, 1.0),
            at(-1.0, 0.0, 0.0),
            at(0.0, 0.0, -1.0),
            at(0.0, top, 0.0),
            at(0.0, -1.0, 0.0),
        ];
        let mut indices = Vec::new();
        for i in 0..4u32 {
            let j = (i + 1) % 4;
            // Counter-clockwise seen from outside: the upper faces (i+1, i, top), the
            // lower (i, i+1, bottom).
            indices.extend([j, i, 4, i, j, 5]);
        }
        s.triangles("octahedron", positions, indices, m);
        s
    }

    #[test]
    fn a_convex_solid_is_convex_and_a_dented_one_is_not() {
        let convex = closed_shells(&mesh(&octahedron(1.0), 0.0), DVec3::ZERO);
        assert_eq!((convex.bounds.len(), convex.convex), (1, vec![true]));
        // The top apex pushed down to half way into the solid: its four faces fold inward.
        let dented = closed_shells(&mesh(&octahedron(-0.5), 0.0), DVec3::ZERO);
        assert_eq!((dented.bounds.len(), dented.convex), (1, vec![false]));
        // The hall's statue, a 32 × 64 sphere stored as f32: convex within its rounding.
        let mut spec = crate::scenes::hall(4);
        spec.surfaces.retain(|s| s.name == "statue");
        let statue = closed_shells(&mesh(&spec, 0.2), DVec3::new(15.0, 2.0, 7.5));
        assert_eq!(statue.convex, [true]);
    }

    #[test]
    fn a_solid_box_is_one_shell_and_a_room_and_open_squares_are_none() {
        let spec = crate::scenes::slab_through_wall();
        let scene = mesh(&spec, 0.3);
        let Shells {
            of_element: shells,
            bounds,
            convex,
        } = closed_shells(&scene, DVec3::splat(2.0));
        // A box: convex.
        assert_eq!(convex, [true]);
        // The slab faces out; the room, closed too, faces in.
        assert_eq!(bounds.len(), 1);
        // glTF stores f32 positions: a few units' coordinates are within 1e-6.
        let near = |a: DVec3, b: [f64; 3]| (a - DVec3::from(b)).abs().max_element() < 1e-6;
        assert!(near(bounds[0].min, [-2.0, -0.2, -2.2]), "{:?}", bounds[0]);
        assert!(near(bounds[0].max, [2.0, 0.6, -1.0]), "{:?}", bounds[0]);
        let on_shell = shells.iter().filter(|&&s| s == 0).count();
        assert!(on_shell > 0 && shells.iter().all(|&s| s == 0 || s == NO_SHELL));
        let room = mesh(&crate::scenes::closed_cube(0.5, 1.0), 0.3);
        let Shells {
            of_element: shells,
            bounds,
            ..
        } = closed_shells(&room, DVec3::splat(0.5));
        assert!(bounds.is_empty() && shells.iter().all(|&s| s == NO_SHELL));
        let squares = mesh(&crate::scenes::parallel_squares(1.0), 0.3);
        let Shells {
            of_element: shells,
            bounds,
            ..
        } = closed_shells(&squares, DVec3::ZERO);
        assert!(bounds.is_empty() && shells.iter().all(|&s| s == NO_SHELL));
    }
}
