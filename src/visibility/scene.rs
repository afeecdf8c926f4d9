//! What the hemicube sees: the receivers' polygons, centred on the scene, and their BSP tree.

use glam::DVec3;

use crate::bsp::{self, Bsp, SplitHeuristic};
use crate::geometry::Aabb;
use crate::mesh::Mesh;

/// The id of a face that belongs to no receiver: the back of a single-sided polygon. It hides
/// what lies behind it, and what lands on it is absorbed.
pub const ABSORBED: u32 = u32::MAX - 1;

/// One opaque polygon: a face of a mesh element (both sides of a double-sided one).
#[derive(Clone, Debug, PartialEq)]
pub struct Polygon {
    /// Corners of a convex polygon, relative to [`VisScene::centre`].
    pub corners: Vec<DVec3>,
    pub normal: DVec3,
    /// Receiver credited when the front is seen.
    pub front: u32,
    /// Receiver credited when the back is seen ([`ABSORBED`] for single-sided elements).
    pub back: u32,
    /// The closed shell it is on (`closed.rs`), or `u32::MAX`.
    pub shell: u32,
}

/// What the bit buffer reads of a fragment's polygon, for each fragment in the tree's order:
/// fragments are visited in about that order, so these are read in sequence, where the
/// polygons' own records, by source, are read at random (on the 260k-triangle hall, the
/// first read of a fragment's polygon was a third of the traversal's time).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct FragmentPolygon {
    pub normal: DVec3,
    /// The receivers credited when its front and its back are seen.
    pub front: u32,
    pub back: u32,
    pub shell: u32,
    /// Whether skipping this fragment alone changes no sum a hemicube reads: it is the whole
    /// of its polygon (the tree did not split it), or its polygon's covered pixels are never
    /// read (a loose polygon, `bsp/contained.rs`). The bit buffer's test of one polygon's
    /// rectangle skips only such fragments, as its subtree test skips only contained ones.
    pub whole: bool,
}

impl FragmentPolygon {
    #[inline]
    fn of(p: &Polygon, whole: bool) -> FragmentPolygon {
        FragmentPolygon {
            normal: p.normal,
            front: p.front,
            back: p.back,
            shell: p.shell,
            whole,
        }
    }

    /// The receiver credited when `side` is seen.
    #[inline]
    pub fn receiver(&self, side: crate::hemicube::Side) -> u32 {
        match side {
            crate::hemicube::Side::Front => self.front,
            crate::hemicube::Side::Back => self.back,
        }
    }
}

/// The occluders and receivers of one scene.
#[derive(Clone, Debug)]
pub struct VisScene {
    /// Subtracted from every position, so that coordinates and epsilons are relative to the
    /// scene's own extent, wherever it sits.
    pub centre: DVec3,
    pub polygons: Vec<Polygon>,
    pub bsp: Bsp,
    /// Number of receivers (mesh elements, or groups of them): the length of a form-factor
    /// row.
    pub receivers: usize,
    /// Absolute rounding of the world coordinates (their magnitude × f64 epsilon): what
    /// "in a plane" must allow for beyond any tolerance relative to the scene's size.
    pub noise: f64,
    /// Bounds of each closed shell, centred like the polygons.
    pub shells: Vec<Aabb>,
    /// Each convex closed shell's face planes `(normal, offset)`, empty for a shell that is not
    /// convex: where the tree keeps its faces whole and unordered, and how a hemicube tells
    /// an eye outside the solid from one inside it ([`VisScene::outside_shell`]).
    pub hulls: Vec<Vec<(DVec3, f64)>>,
    /// Each tree node's normal cone, for the nodes whose subtree lies on one closed shell
    /// (`closed.rs`); empty without a tree.
    pub cones: Vec<super::closed::Cone>,
    /// Each tree fragment's polygon (`bsp.fragments[i]`'s is entry `i`); empty without a tree.
    pub fragment_polygons: Vec<FragmentPolygon>,
    /// Whether the receivers are groups of elements ([`VisScene::grouped`]), not elements.
    pub grouped: bool,
}

impl VisScene {
    /// Each element's polygons in [`polygons`](Self::polygons) as `(first, count)`: they are
    /// contiguous (a double-sided pair shares them); `(u32::MAX, 0)` for an element without
    /// any.
    pub fn element_spans(&self) -> Vec<(u32, u32)> {
        let n = self.receivers;
        let mut spans = vec![(u32::MAX, 0u32); n];
        for (k, p) in self.polygons.iter().enumerate() {
            for r in [p.front, p.back] {
                if (r as usize) < n {
                    let span = &mut spans[r as usize];
                    if span.0 == u32::MAX {
                        span.0 = k as u32;
                    }
                    span.1 += 1;
                }
            }
        }
        spans
    }

    pub fn new(mesh: &Mesh, heuristic: SplitHeuristic) -> VisScene {
        VisScene::cancellable(mesh, heuristic, &|| false)
            .unwrap_or_else(|| VisScene::without_tree(mesh))
    }

    /// [`new`](Self::new), or `None` as soon as `cancelled` says so during the tree's build.
    pub fn cancellable(
        mesh: &Mesh,
        heuristic: SplitHeuristic,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<VisScene> {
        let mut v = VisScene::without_tree(mesh);
        v.grow_tree(mesh, heuristic, cancelled)?;
        Some(v)
    }

    /// Builds the tree of [`new`](Self::new) for `mesh` (this scene's), `None` when cancelled.
    fn grow_tree(
        &mut self,
        mesh: &Mesh,
        heuristic: SplitHeuristic,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<()> {
        self.set_tree(self.tree(heuristic, cancelled)?);
        // A cluster's covered pixels are never read (its visible fraction is taken against
        // its closed form), so its split faces need not stop a hidden subtree's skip.
        if mesh.elements.iter().any(|e| e.face_count > 1) {
            let loose: Vec<bool> = (self.polygons.iter())
                .map(|p| !mesh.is_single(p.front as usize))
                .collect();
            self.set_loose(&|s| loose[s as usize]);
        }
        Some(())
    }

    /// Forgets which closed shells are convex and builds the tree again for `mesh` (this
    /// scene's), ordering their faces as any other's: the tree without unordered subtrees,
    /// that tests compare them against.
    pub fn order_convex_shells(&mut self, mesh: &Mesh, heuristic: SplitHeuristic) {
        self.hulls.iter_mut().for_each(Vec::clear);
        self.grow_tree(mesh, heuristic, &|| false);
    }

    /// The scene whose receivers are groups of elements (`group[i]` is element `i`'s, of
    /// `groups`), for rows of visible form factors to groups (`aggregate=node`): each group's
    /// faces, by plane, merged into convex polygons across its elements (a floor cut into
    /// 16 × 16 quads is drawn as a few polygons, not 256 quads), which cover the same points
    /// and credit the same group, so the rows to groups are those of the elements summed,
    /// up to the pixels whose centres lie on an edge between two groups. Covered pixels are
    /// not read from it (no receiver is one element), so every polygon is loose for culling.
    /// `None` when `cancelled` says so during the tree's build.
    pub fn grouped(
        mesh: &Mesh,
        group: &[usize],
        groups: usize,
        heuristic: SplitHeuristic,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<VisScene> {
        let centre = centre_of(mesh);
        let shells = super::closed::closed_shells(mesh, centre);
        let shell = &shells.of_element;
        // Faces by (front group, back group, shell), in order of first appearance.
        let mut keys: std::collections::HashMap<(u32, u32, u32), usize> = Default::default();
        let mut sets: Vec<((u32, u32, u32), Vec<usize>)> = Vec::new();
        for (i, e) in mesh.elements.iter().enumerate() {
            let back = match e.twin {
                Some(t) if (t as usize) < i => continue,
                Some(t) => group[t as usize] as u32,
                None => ABSORBED,
            };
            let key = (group[i] as u32, back, shell[i]);
            let k = *keys.entry(key).or_insert_with(|| {
                sets.push((key, Vec::new()));
                sets.len() - 1
            });
            sets[k].1.push(i);
        }
        let mut polygons = Vec::new();
        for ((front, back, shell), elements) in sets {
            let faces = elements.iter().flat_map(|&i| mesh.faces_of(i));
            for (corners, normal) in super::merge::merged_polygons(mesh, faces) {
                polygons.push(Polygon {
                    corners: corners.into_iter().map(|p| p - centre).collect(),
                    normal,
                    front,
                    back,
                    shell,
                });
            }
        }
        let mut v = VisScene::assemble(centre, polygons, groups, &shells);
        v.grouped = true;
        v.set_tree(v.tree(heuristic, cancelled)?);
        v.set_loose(&|_| true);
        Some(v)
    }

    /// The BSP tree of the polygons.
    fn tree(
        &self,
        heuristic: SplitHeuristic,
        cancelled: &(dyn Fn() -> bool + Sync),
    ) -> Option<Bsp> {
        let input: Vec<(Vec<DVec3>, DVec3)> = self
            .polygons
            .iter()
            .map(|p| (p.corners.clone(), p.normal))
            .collect();
        // A convex shell's faces are kept whole and unordered (`closed.rs`).
        let unordered: Vec<u32> = self
            .polygons
            .iter()
            .map(|p| match self.hulls.get(p.shell as usize) {
                Some(hull) if !hull.is_empty() => p.shell,
                _ => bsp::NONE,
            })
            .collect();
        bsp::build_unordered(&input, &unordered, heuristic, self.noise, cancelled)
    }

    /// Whether closed shell `shell` is convex (its faces are unordered in the tree).
    #[inline]
    pub fn is_convex(&self, shell: u32) -> bool {
        self.hulls
            .get(shell as usize)
            .is_some_and(|h| !h.is_empty())
    }

    /// Whether `eye` is outside closed shell `shell`'s solid: outside its bounds, or, for a
    /// convex shell, in front of one of its faces' planes by more than rounding. Then the
    /// shell's back faces are hidden behind its front faces and may be skipped (`closed.rs`).
    /// `false` for a shell that is not convex seen from inside its bounds (its back faces are
    /// then drawn in the tree's order). The margin, 8 × the coordinates' rounding, is above
    /// the rounding of the plane distance and below the projector's edge-on threshold (16 ×
    /// it), so an eye taken for inside that is not sees the shell's front faces edge-on only,
    /// and they are drawn as nothing.
    pub fn outside_shell(&self, shell: u32, eye: DVec3) -> bool {
        let s = shell as usize;
        !self.shells[s].contains(eye)
            || self.hulls[s]
                .iter()
                .any(|&(n, d)| n.dot(eye) - d > 8.0 * self.noise)
    }

    /// Takes `bsp` as the scene's tree, with what is derived from it and the polygons: the
    /// normal cones and the fragments' polygons.
    fn set_tree(&mut self, bsp: Bsp) {
        self.bsp = bsp;
        self.cones = self.cones();
        self.fragment_polygons = self.fragment_polygons();
    }

    /// [`fragment_polygons`](Self::fragment_polygons) of the tree.
    fn fragment_polygons(&self) -> Vec<FragmentPolygon> {
        let mut pieces = vec![0u32; self.polygons.len()];
        for f in &self.bsp.fragments {
            pieces[f.source as usize] += 1;
        }
        self.bsp
            .fragments
            .iter()
            .map(|f| {
                let s = f.source as usize;
                FragmentPolygon::of(&self.polygons[s], pieces[s] == 1)
            })
            .collect()
    }

    /// The tree's [`Bsp::set_loose`], and the fragments of loose polygons marked whole.
    fn set_loose(&mut self, loose: &dyn Fn(u32) -> bool) {
        self.bsp.set_loose(loose);
        for (fp, f) in self.fragment_polygons.iter_mut().zip(&self.bsp.fragments) {
            fp.whole |= loose(f.source);
        }
    }

    /// The tree's normal cones (`closed::subtree_cones`).
    fn cones(&self) -> Vec<super::closed::Cone> {
        let p = &self.polygons;
        super::closed::subtree_cones(&self.bsp, |s| p[s as usize].shell, |s| p[s as usize].normal)
    }

    /// Whether every fragment in the subtree of node `index` (with bounds `bounds`) is a back
    /// face of one closed shell, seen from `eye` outside that shell's bounds: what the bit
    /// buffer would skip fragment by fragment (`closed.rs`).
    #[inline]
    pub fn subtree_faces_away(&self, index: u32, bounds: &Aabb, eye: DVec3) -> bool {
        self.cones.get(index as usize).is_some_and(|c| {
            c.shell != super::closed::NO_SHELL
                && !self.shells[c.shell as usize].contains(eye)
                && c.faces_away(bounds, eye)
        })
    }

    /// The polygons with an empty tree: for scenes where nothing can hide anything (the
    /// plan's `occlusion: false`), which no hemicube is drawn for.
    pub fn without_tree(mesh: &Mesh) -> VisScene {
        let centre = centre_of(mesh);
        let shells = super::closed::closed_shells(mesh, centre);
        let shell = &shells.of_element;
        let mut polygons = Vec::new();
        for (i, e) in mesh.elements.iter().enumerate() {
            let back = match e.twin {
                Some(t) if (t as usize) < i => continue,
                Some(t) => t,
                None => ABSORBED,
            };
            // Every face of a cluster is seen, and credits the cluster; a flat cluster's
            // faces are merged into a few convex polygons first.
            for (corners, normal) in super::merge::element_polygons(mesh, i) {
                polygons.push(Polygon {
                    corners: corners.into_iter().map(|p| p - centre).collect(),
                    normal,
                    front: i as u32,
                    back,
                    shell: shell[i],
                });
            }
        }
        VisScene::assemble(centre, polygons, mesh.elements.len(), &shells)
    }

    /// A scene of `polygons` (centred on `centre`) with an empty tree.
    fn assemble(
        centre: DVec3,
        polygons: Vec<Polygon>,
        receivers: usize,
        shells: &super::closed::Shells,
    ) -> VisScene {
        let mut hulls = vec![Vec::new(); shells.bounds.len()];
        for p in &polygons {
            if let (Some(hull), Some(&c)) = (hulls.get_mut(p.shell as usize), p.corners.first()) {
                if shells.convex[p.shell as usize] {
                    hull.push((p.normal, p.normal.dot(c)));
                }
            }
        }
        // World coordinates carry rounding of ~1.1e-16 of their magnitude, which centring
        // does not remove: far from the origin it can exceed any epsilon relative to the
        // scene's own size.
        let magnitude = centre.abs().max_element()
            + polygons
                .iter()
                .flat_map(|p| p.corners.iter())
                .map(|c| c.abs().max_element())
                .fold(0.0, f64::max);
        VisScene {
            centre,
            polygons,
            bsp: Bsp::default(),
            receivers,
            noise: magnitude * f64::EPSILON,
            shells: shells.bounds.clone(),
            hulls,
            cones: Vec::new(),
            fragment_polygons: Vec::new(),
            grouped: false,
        }
    }

    /// The receiver a polygon credits when seen from `side`.
    #[inline]
    pub fn receiver(&self, polygon: u32, side: crate::hemicube::Side) -> u32 {
        FragmentPolygon::of(&self.polygons[polygon as usize], true).receiver(side)
    }
}

/// The centre of the mesh's bounds (the origin of an empty mesh).
fn centre_of(mesh: &Mesh) -> DVec3 {
    let bounds: Aabb = mesh.positions.iter().copied().collect();
    if bounds.is_empty() {
        DVec3::ZERO
    } else {
        (bounds.min + bounds.max) / 2.0
    }
}

/// Whether a box lies wholly on or below the plane through `apex` with normal `n` (nothing in
/// it can be seen by a hemicube there).
#[inline]
pub fn below(bounds: &Aabb, apex: DVec3, n: DVec3) -> bool {
    if bounds.is_empty() {
        return true;
    }
    let support = DVec3::select(n.cmpgt(DVec3::ZERO), bounds.max, bounds.min);
    n.dot(support - apex) <= 0.0
}
