//! Building the tree.

use glam::DVec3;

use super::group::GROUP;
use super::split::{classify, split, Class};
use super::{corner_mean, Bsp, Fragment, Node, Plane, NONE};
use crate::geometry::Aabb;

/// How a node's splitting plane is chosen among the planes of its polygons.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SplitHeuristic {
    /// Score up to `candidates` planes, spread evenly over the node's polygons, by
    /// `(polygons split) + balance × |front − back|` and take the lowest: few splits first
    /// (every fragment is projected in every hemicube), balance as the tie-breaker (depth
    /// only costs traversal steps). Cost O(candidates × n) per node; polygon planes alone
    /// chain on curved meshes (each polygon of a convex object has all the others on one
    /// side: a 260k-triangle level went 56,133 deep).
    Sampled { candidates: usize, balance: f64 },
    /// The default. In nodes of more than `leaf` fragments, the sampled polygon planes and
    /// axis-aligned planes at the quartiles of the fragments' centroids compete, scored by
    /// cuts + 0.2 × imbalance with peeling planes charged the node's size;
    /// [`Sampled`](Self::Sampled) with `candidates` and `balance` below. Depth then grows like
    /// log n plus the leaf size (the 260k-triangle hall: 200, with 1.25 fragments per
    /// polygon; a room of large quads keeps its walls as splitters and splits nothing more).
    Spatial {
        leaf: usize,
        candidates: usize,
        balance: f64,
    },
    /// The first polygon's plane: the cheapest build, for scenes known to need no splits
    /// (and as a baseline for the heuristic).
    First,
}

impl Default for SplitHeuristic {
    fn default() -> Self {
        SplitHeuristic::Spatial {
            leaf: 64,
            candidates: 16,
            balance: 0.01,
        }
    }
}

impl SplitHeuristic {
    /// The heuristic for polygon planes (what [`Spatial`](Self::Spatial) uses below its leaf
    /// size).
    fn polygon_planes(self) -> SplitHeuristic {
        match self {
            SplitHeuristic::Spatial {
                candidates,
                balance,
                ..
            } => SplitHeuristic::Sampled {
                candidates,
                balance,
            },
            h => h,
        }
    }

    /// Nodes above this many fragments are scored for balance and may take axis-aligned
    /// planes.
    fn leaf(self) -> usize {
        match self {
            SplitHeuristic::Spatial { leaf, .. } => leaf.max(1),
            _ => usize::MAX,
        }
    }
}

/// Points within `EPSILON_REL × (scene extent)` of a plane count as in it. Distances carry
/// f64 rounding of about 1e-16 of the extent (coordinates are centred on the scene before the
/// build), and split points land that close to their plane; 1e-9 is seven orders above that
/// noise and far below any feature a scene would model.
pub const EPSILON_REL: f64 = 1e-9;

struct Work {
    fragments: Vec<u32>,
    /// Node whose child this becomes, and whether it is the front child.
    parent: Option<(u32, bool)>,
    depth: usize,
}

/// Builds a tree over convex polygons (`points`, unit `normal`), which should be centred near
/// the origin for the epsilon to be relative.
pub fn build(polygons: &[(Vec<DVec3>, DVec3)], heuristic: SplitHeuristic) -> Bsp {
    build_with_noise(polygons, heuristic, 0.0)
}

/// [`build_cancellable`] that is never cancelled.
pub fn build_with_noise(
    polygons: &[(Vec<DVec3>, DVec3)],
    heuristic: SplitHeuristic,
    noise: f64,
) -> Bsp {
    build_cancellable(polygons, heuristic, noise, &|| false).unwrap_or_default()
}

/// How many nodes are made between two looks at the cancel flag: a few milliseconds of work.
const NODES_PER_CANCEL_CHECK: usize = 256;

/// [`build`] for polygons whose coordinates carry absolute rounding `noise` from before they
/// were centred (world coordinates far from the origin: about 1e-16 of their magnitude): the
/// epsilon is never below a few times that, or a polygon's own corners would fall outside its
/// plane. `None` when `cancelled` said so (it is asked every few hundred nodes).
pub fn build_cancellable(
    polygons: &[(Vec<DVec3>, DVec3)],
    heuristic: SplitHeuristic,
    noise: f64,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<Bsp> {
    build_unordered(polygons, &[], heuristic, noise, cancelled)
}

/// [`build_cancellable`] where `unordered[i]` names the convex shell polygon `i` is a face of
/// ([`NONE`] for none; an empty slice for no polygon): a node whose fragments all lie on one
/// convex shell is not split by planes but divided at the median of its fragments'
/// centroids, whole, into [`Node::unordered`] subtrees of at most [`GROUP`] fragments a leaf.
pub fn build_unordered(
    polygons: &[(Vec<DVec3>, DVec3)],
    unordered: &[u32],
    heuristic: SplitHeuristic,
    noise: f64,
    cancelled: &(dyn Fn() -> bool + Sync),
) -> Option<Bsp> {
    build_in_parts(polygons, unordered, heuristic, noise, cancelled, true)
}

/// [`build_cancellable`], with its subtrees built side by side where it is large enough
/// (`apart`) or the whole tree one node at a time.
fn build_in_parts(
    polygons: &[(Vec<DVec3>, DVec3)],
    unordered: &[u32],
    heuristic: SplitHeuristic,
    noise: f64,
    cancelled: &(dyn Fn() -> bool + Sync),
    apart: bool,
) -> Option<Bsp> {
    let extent: Aabb = polygons.iter().flat_map(|p| p.0.iter().copied()).collect();
    let epsilon = (EPSILON_REL * extent.diagonal())
        .max(8.0 * noise)
        .max(f64::MIN_POSITIVE);
    let mut points = Vec::new();
    let mut temp = Vec::new();
    let mut planes = Vec::with_capacity(polygons.len());
    for (i, (corners, normal)) in polygons.iter().enumerate() {
        temp.push(Fragment {
            first: points.len() as u32,
            count: corners.len() as u32,
            source: i as u32,
        });
        points.extend_from_slice(corners);
        planes.push(Plane {
            normal: *normal,
            offset: normal.dot(corners[0]),
        });
    }
    let mut bsp = Bsp {
        root: NONE,
        epsilon,
        ..Default::default()
    };
    let all = Work {
        fragments: (0..temp.len() as u32).collect(),
        parent: None,
        depth: 1,
    };
    let mut parts = Grow {
        temp,
        points,
        planes: &planes,
        unordered,
        epsilon,
        heuristic,
        cancelled,
    };
    // The top of the tree, one node at a time; the subtrees below it are independent, built
    // side by side and spliced in (see [`PARALLEL_BELOW`]).
    let total = all.fragments.len();
    let defer = if apart && total >= 2 * PARALLEL_BELOW {
        (total / SUBTREES_PER_THREAD / rayon::current_num_threads().max(1)).max(PARALLEL_BELOW)
    } else {
        0
    };
    let mut deferred = Vec::new();
    parts.grow(&mut bsp, vec![all], defer, &mut deferred)?;
    let built: Option<Vec<(Work, Bsp, Vec<DVec3>)>> = {
        use rayon::prelude::*;
        let parts = &parts;
        deferred
            .into_par_iter()
            .map(|w| {
                let (sub, sub_points) = parts.subtree(&w)?;
                Some((w, sub, sub_points))
            })
            .collect()
    };
    let mut points = parts.points;
    for (w, sub, sub_points) in built? {
        splice(&mut bsp, &mut points, &w, sub, sub_points);
    }
    bsp.points = points;
    compute_bounds(&mut bsp);
    bsp.group_fragments();
    bsp.order_points();
    bsp.mark_contained(&|_| false);
    Some(bsp)
}

/// Everything a build reads and grows: the fragments (`temp`, the input polygons first, then
/// the pieces splits make) and their points.
struct Grow<'a> {
    temp: Vec<Fragment>,
    points: Vec<DVec3>,
    planes: &'a [Plane],
    /// Each input polygon's convex shell, or [`NONE`] (empty: none).
    unordered: &'a [u32],
    epsilon: f64,
    heuristic: SplitHeuristic,
    cancelled: &'a (dyn Fn() -> bool + Sync),
}

/// A tree of more than twice this many fragments builds its subtrees of at most
/// `max(this, fragments / (SUBTREES_PER_THREAD × threads))` fragments side by side, each on
/// its own copy of its fragments, and splices them in: the same tree as one node at a time
/// (a node's plane depends only on its own fragments, in their order), at a fraction of the
/// wall time (most of a dense level's build is below the leaf size, in the chains of curved
/// meshes, far from the root). Small enough to leave the top levels little to do alone,
/// large enough that the copies stay a small part of the work.
const PARALLEL_BELOW: usize = 4096;

/// Subtrees per thread, so that unequal subtrees still share the threads evenly.
const SUBTREES_PER_THREAD: usize = 8;

impl Grow<'_> {
    /// Builds the subtrees of `work` into `bsp`, one node at a time; items of at most `defer`
    /// fragments (when `defer > 0`) are left in `deferred` instead. `None` when cancelled.
    fn grow(
        &mut self,
        bsp: &mut Bsp,
        mut work: Vec<Work>,
        defer: usize,
        deferred: &mut Vec<Work>,
    ) -> Option<()> {
        let epsilon = self.epsilon;
        let (temp, points) = (&mut self.temp, &mut self.points);
        let (mut front_pts, mut back_pts) = (Vec::new(), Vec::new());
        while let Some(w) = work.pop() {
            if w.fragments.is_empty() {
                continue;
            }
            if w.fragments.len() <= defer {
                deferred.push(w);
                continue;
            }
            if bsp.nodes.len().is_multiple_of(NODES_PER_CANCEL_CHECK) && (self.cancelled)() {
                return None;
            }
            let shell = |f: &u32| {
                let source = temp[*f as usize].source as usize;
                self.unordered.get(source).copied().unwrap_or(NONE)
            };
            let one_shell = shell(&w.fragments[0]);
            if one_shell != NONE && w.fragments.iter().all(|f| shell(f) == one_shell) {
                let (plane, here, front, back) = divide_whole(w.fragments, temp, points);
                push_node(
                    bsp, &mut work, plane, here, front, back, true, w.parent, w.depth, temp,
                );
                continue;
            }
            let large = w.fragments.len() > self.heuristic.leaf();
            let h = self.heuristic.polygon_planes();
            let separating = separating_plane(&w.fragments, temp, points, self.unordered, epsilon);
            let polygon = match separating {
                Some(_) => (f64::INFINITY, w.fragments[0]),
                None => choose(&w.fragments, temp, points, self.planes, epsilon, h, large),
            };
            let median = separating.or_else(|| {
                large
                    .then(|| median_plane(&w.fragments, temp, points, epsilon, polygon.0))
                    .flatten()
            });
            // An axis-aligned plane belongs to no polygon: no fragment is kept by its source.
            let (plane, splitter) = match median {
                Some(plane) => (plane, u32::MAX),
                None => {
                    let splitter = temp[polygon.1 as usize].source;
                    (self.planes[splitter as usize], splitter)
                }
            };
            let (mut here, mut front, mut back) = (Vec::new(), Vec::new(), Vec::new());
            for &f in &w.fragments {
                let frag = temp[f as usize];
                // Pieces of the splitter's own polygon lie in its plane by definition, whatever
                // rounding says: so every node keeps at least one fragment and the build ends.
                if frag.source == splitter {
                    here.push(f);
                    continue;
                }
                let pts = &points[frag.first as usize..(frag.first + frag.count) as usize];
                match classify(pts, &plane, epsilon) {
                    Class::Coplanar => here.push(f),
                    Class::Front => front.push(f),
                    Class::Back => back.push(f),
                    Class::Spanning => {
                        front_pts.clear();
                        back_pts.clear();
                        split(pts, &plane, epsilon, &mut front_pts, &mut back_pts);
                        for (pts, list) in [(&front_pts, &mut front), (&back_pts, &mut back)] {
                            if pts.len() >= 3 {
                                list.push(temp.len() as u32);
                                temp.push(Fragment {
                                    first: points.len() as u32,
                                    count: pts.len() as u32,
                                    source: frag.source,
                                });
                                points.extend_from_slice(pts);
                            }
                        }
                    }
                }
            }
            push_node(
                bsp, &mut work, plane, here, front, back, false, w.parent, w.depth, temp,
            );
        }
        Some(())
    }

    /// The subtree of `w` built alone, on a copy of its fragments (renumbered in their
    /// order): the tree with its points, as [`splice`] takes it.
    fn subtree(&self, w: &Work) -> Option<(Bsp, Vec<DVec3>)> {
        let mut temp = Vec::with_capacity(w.fragments.len());
        let mut points = Vec::new();
        for &f in &w.fragments {
            let frag = self.temp[f as usize];
            temp.push(Fragment {
                first: points.len() as u32,
                ..frag
            });
            points.extend_from_slice(
                &self.points[frag.first as usize..(frag.first + frag.count) as usize],
            );
        }
        let mut local = Grow {
            temp,
            points,
            planes: self.planes,
            unordered: self.unordered,
            epsilon: self.epsilon,
            heuristic: self.heuristic,
            cancelled: self.cancelled,
        };
        let mut sub = Bsp {
            root: NONE,
            epsilon: self.epsilon,
            ..Default::default()
        };
        let all = Work {
            fragments: (0..w.fragments.len() as u32).collect(),
            parent: None,
            depth: 1,
        };
        local.grow(&mut sub, vec![all], 0, &mut Vec::new())?;
        Some((sub, local.points))
    }
}

/// Appends a node of `plane` holding fragments `here` (indices into `temp`) to `bsp`, as the
/// child its work item's `parent` names, and queues its `front` and `back` fragments as its
/// children's work.
#[allow(clippy::too_many_arguments)]
fn push_node(
    bsp: &mut Bsp,
    work: &mut Vec<Work>,
    plane: Plane,
    here: Vec<u32>,
    front: Vec<u32>,
    back: Vec<u32>,
    unordered: bool,
    parent: Option<(u32, bool)>,
    depth: usize,
    temp: &[Fragment],
) {
    let index = bsp.nodes.len() as u32;
    bsp.nodes.push(Node {
        plane,
        first_fragment: bsp.fragments.len() as u32,
        fragment_count: here.len() as u32,
        front: NONE,
        back: NONE,
        bounds: Aabb::EMPTY,
        contained: false,
        subtree_fragments: 0,
        tested: false,
        first_group: 0,
        group_count: 0,
        unordered,
    });
    bsp.fragments.extend(here.iter().map(|&f| temp[f as usize]));
    match parent {
        None => bsp.root = index,
        Some((p, true)) => bsp.nodes[p as usize].front = index,
        Some((p, false)) => bsp.nodes[p as usize].back = index,
    }
    bsp.depth = bsp.depth.max(depth);
    work.push(Work {
        fragments: back,
        parent: Some((index, false)),
        depth: depth + 1,
    });
    work.push(Work {
        fragments: front,
        parent: Some((index, true)),
        depth: depth + 1,
    });
}

/// An unordered node's parts (`Node::unordered`): up to [`GROUP`] fragments stay in the node
/// (its plane then is the first one's centroid plane along x, which orders nothing); more
/// are divided, whole, at the median of their centroids along the axis the centroids spread
/// most on, the plane through that median suggesting which half is nearer. Returns
/// `(plane, here, front, back)`.
fn divide_whole(
    fragments: Vec<u32>,
    temp: &[Fragment],
    points: &[DVec3],
) -> (Plane, Vec<u32>, Vec<u32>, Vec<u32>) {
    let mut centred: Vec<(DVec3, u32)> = fragments
        .iter()
        .map(|&f| {
            let frag = temp[f as usize];
            let p = &points[frag.first as usize..(frag.first + frag.count) as usize];
            (corner_mean(p), f)
        })
        .collect();
    if centred.len() <= GROUP {
        let plane = Plane {
            normal: DVec3::X,
            offset: centred[0].0.x,
        };
        return (plane, fragments, Vec::new(), Vec::new());
    }
    let bounds: Aabb = centred.iter().map(|c| c.0).collect();
    let axis = (bounds.max - bounds.min).max_position();
    let mid = centred.len() / 2;
    centred.select_nth_unstable_by(mid, |a, b| a.0[axis].total_cmp(&b.0[axis]));
    let mut normal = DVec3::ZERO;
    normal[axis] = 1.0;
    let plane = Plane {
        normal,
        offset: centred[mid].0[axis],
    };
    let (back, front) = centred.split_at(mid);
    let ids = |part: &[(DVec3, u32)]| part.iter().map(|c| c.1).collect();
    (plane, Vec::new(), ids(front), ids(back))
}

/// Appends `sub` (built by [`Grow::subtree`] for `w`, with its own points) to `bsp`: its
/// nodes after the tree's (children still after their parents), its fragments' points after
/// `points`, its root as the child `w` was to be.
fn splice(bsp: &mut Bsp, points: &mut Vec<DVec3>, w: &Work, sub: Bsp, sub_points: Vec<DVec3>) {
    if sub.root == NONE {
        return;
    }
    let (nodes, fragments, at) = (
        bsp.nodes.len() as u32,
        bsp.fragments.len() as u32,
        points.len() as u32,
    );
    let shift = |i: u32| if i == NONE { NONE } else { i + nodes };
    bsp.nodes.extend(sub.nodes.into_iter().map(|n| Node {
        first_fragment: n.first_fragment + fragments,
        front: shift(n.front),
        back: shift(n.back),
        ..n
    }));
    bsp.fragments
        .extend(sub.fragments.into_iter().map(|f| Fragment {
            first: f.first + at,
            ..f
        }));
    points.extend(sub_points);
    let root = sub.root + nodes;
    match w.parent {
        None => bsp.root = root,
        Some((p, true)) => bsp.nodes[p as usize].front = root,
        Some((p, false)) => bsp.nodes[p as usize].back = root,
    }
    bsp.depth = bsp.depth.max(w.depth - 1 + sub.depth);
}

/// Axis-aligned planes at the quartiles of the fragments' centroids along each axis: the one
/// that scores best, if it beats `to_beat` (the best polygon plane's score) and divides the
/// node (neither side keeps every fragment, counting the ones it cuts on both sides: so the
/// build always progresses).
fn median_plane(
    fragments: &[u32],
    temp: &[Fragment],
    points: &[DVec3],
    eps: f64,
    to_beat: f64,
) -> Option<Plane> {
    let pts = |f: u32| {
        let frag = temp[f as usize];
        &points[frag.first as usize..(frag.first + frag.count) as usize]
    };
    let centroids: Vec<DVec3> = fragments.iter().map(|&f| corner_mean(pts(f))).collect();
    let mut best: Option<(f64, Plane)> = None;
    let mut coords = Vec::with_capacity(centroids.len());
    for axis in 0..3 {
        coords.clear();
        coords.extend(centroids.iter().map(|c| c[axis]));
        for q in [1, 2, 3] {
            let k = (coords.len() * q / 4).min(coords.len() - 1);
            let (_, &mut offset, _) = coords.select_nth_unstable_by(k, f64::total_cmp);
            let mut normal = DVec3::ZERO;
            normal[axis] = 1.0;
            let plane = Plane { normal, offset };
            let sc = score(
                fragments,
                temp,
                points,
                &plane,
                eps,
                LARGE_NODE_BALANCE,
                true,
            );
            if sc < to_beat
                && best.is_none_or(|b| sc < b.0)
                && divides(fragments, &pts, &plane, eps)
            {
                best = Some((sc, plane));
            }
        }
    }
    best.map(|b| b.1)
}

/// In a node where a convex shell has at least this many fragments beside others, a face of
/// the shell's bounds that cuts few of the others divides the node: its shell then ends up
/// alone in a node, kept whole (`Node::unordered`), instead of cut by the planes that
/// balance the node (the 260k-triangle hall's statue: 102,542 fragments of its 64,956
/// faces without this, none cut with it; the whole tree 152,485 fragments against 110,235).
const SEPARATE_FROM: usize = 2 * GROUP;

/// The face of the bounds of the node's largest convex shell (by fragments, if it has
/// [`SEPARATE_FROM`] of them and the node holds others) that cuts the fewest of the node's
/// fragments, if it divides the node (something on each side, or in it, beside the rest) and
/// cuts at most an eighth as many fragments as the shell has. No fragment of the shell is
/// cut: all lie within its bounds.
fn separating_plane(
    fragments: &[u32],
    temp: &[Fragment],
    points: &[DVec3],
    unordered: &[u32],
    eps: f64,
) -> Option<Plane> {
    if unordered.is_empty() {
        return None;
    }
    let key = |f: u32| {
        unordered
            .get(temp[f as usize].source as usize)
            .copied()
            .unwrap_or(NONE)
    };
    let mut counts: std::collections::HashMap<u32, usize> = Default::default();
    for &f in fragments {
        let k = key(f);
        if k != NONE {
            *counts.entry(k).or_default() += 1;
        }
    }
    let (&shell, &count) = counts
        .iter()
        .max_by_key(|(&k, &c)| (c, std::cmp::Reverse(k)))?;
    if count < SEPARATE_FROM || count == fragments.len() {
        return None;
    }
    let pts = |f: u32| {
        let frag = temp[f as usize];
        &points[frag.first as usize..(frag.first + frag.count) as usize]
    };
    let bounds: Aabb = fragments
        .iter()
        .filter(|&&f| key(f) == shell)
        .flat_map(|&f| pts(f).iter().copied())
        .collect();
    let mut best: Option<(usize, Plane)> = None;
    for axis in 0..3 {
        for offset in [bounds.min[axis], bounds.max[axis]] {
            let mut normal = DVec3::ZERO;
            normal[axis] = 1.0;
            let plane = Plane { normal, offset };
            let (mut front, mut back, mut cuts) = (0, 0, 0);
            for &f in fragments {
                match classify(pts(f), &plane, eps) {
                    Class::Front => front += 1,
                    Class::Back => back += 1,
                    Class::Spanning => cuts += 1,
                    Class::Coplanar => {}
                }
            }
            let n = fragments.len();
            let divides = front + cuts < n && back + cuts < n;
            if divides && 8 * cuts <= count && best.is_none_or(|b| cuts < b.0) {
                best = Some((cuts, plane));
            }
        }
    }
    best.map(|b| b.1)
}

/// Whether both sides of `plane` get at most three quarters of the node's fragments: a plane
/// that cuts nearly everything (fragments as large as the node) divides nothing.
fn divides<'a>(
    fragments: &[u32],
    pts: &impl Fn(u32) -> &'a [DVec3],
    plane: &Plane,
    eps: f64,
) -> bool {
    let (mut front, mut back) = (0, 0);
    for &f in fragments {
        match classify(pts(f), plane, eps) {
            Class::Front => front += 1,
            Class::Back => back += 1,
            Class::Spanning => {
                front += 1;
                back += 1;
            }
            Class::Coplanar => {}
        }
    }
    4 * front <= 3 * fragments.len() && 4 * back <= 3 * fragments.len()
}

/// In a node above the leaf size, a fragment of imbalance costs this much against one cut:
/// there a chain is what must be avoided (a convex object's polygons would otherwise be split
/// off one at a time), while cuts still cost every hemicube a fragment. With 0.2 the
/// 260k-triangle hall builds in 1.2 s to depth 200 with 1.25 fragments per polygon; weights
/// of 0.05 and below chained (depth 929 at 0.05).
const LARGE_NODE_BALANCE: f64 = 0.2;

/// The score and the fragment (an index into `temp`) whose plane splits the node best. In a
/// `large` node balance weighs [`LARGE_NODE_BALANCE`].
fn choose(
    fragments: &[u32],
    temp: &[Fragment],
    points: &[DVec3],
    planes: &[Plane],
    eps: f64,
    heuristic: SplitHeuristic,
    large: bool,
) -> (f64, u32) {
    let (candidates, balance) = match heuristic {
        SplitHeuristic::Sampled {
            candidates,
            balance,
        }
        | SplitHeuristic::Spatial {
            candidates,
            balance,
            ..
        } => (candidates, balance),
        SplitHeuristic::First => return (f64::INFINITY, fragments[0]),
    };
    let k = candidates.clamp(1, fragments.len());
    let mut best = (f64::INFINITY, fragments[0]);
    for c in 0..k {
        let cand = fragments[c * fragments.len() / k];
        let plane = planes[temp[cand as usize].source as usize];
        let score = score(fragments, temp, points, &plane, eps, balance, large);
        if score < best.0 {
            best = (score, cand);
        }
    }
    best
}

/// `(fragments cut) + balance × |front − back|` for `plane`; in a `large` node, unless the
/// plane holds a sixteenth of it, the balance weighs [`LARGE_NODE_BALANCE`] and a peel costs
/// the node's size.
fn score(
    fragments: &[u32],
    temp: &[Fragment],
    points: &[DVec3],
    plane: &Plane,
    eps: f64,
    balance: f64,
    large: bool,
) -> f64 {
    let (mut f, mut b, mut s) = (0i64, 0i64, 0i64);
    for &g in fragments {
        let frag = temp[g as usize];
        match classify(
            &points[frag.first as usize..(frag.first + frag.count) as usize],
            plane,
            eps,
        ) {
            Class::Front => f += 1,
            Class::Back => b += 1,
            Class::Spanning => s += 1,
            Class::Coplanar => {}
        }
    }
    let n = fragments.len() as i64;
    let here = n - f - b - s;
    // A plane that holds a good share of the node (a wall of a room) progresses whatever its
    // balance; one that holds a few fragments and leaves less than a quarter on one side
    // peels, and peeling a convex object's polygons one plane at a time is the chain that
    // large nodes must avoid.
    if !large || 16 * here >= n {
        return s as f64 + balance * (f - b).abs() as f64;
    }
    let peel = if 4 * f.min(b) < n { n as f64 } else { 0.0 };
    s as f64 + LARGE_NODE_BALANCE * (f - b).abs() as f64 + peel
}

/// Each node's bounds cover its own fragments and its subtree. Children are created after
/// their parents, so one pass in reverse creation order suffices.
fn compute_bounds(bsp: &mut Bsp) {
    for i in (0..bsp.nodes.len()).rev() {
        let node = bsp.nodes[i];
        let mut b = Aabb::EMPTY;
        let mut count = node.fragment_count;
        for f in &bsp.fragments
            [node.first_fragment as usize..(node.first_fragment + node.fragment_count) as usize]
        {
            bsp.points[f.first as usize..(f.first + f.count) as usize]
                .iter()
                .for_each(|&p| b.add(p));
        }
        for child in [node.front, node.back] {
            if child != NONE {
                count += bsp.nodes[child as usize].subtree_fragments;
                let c = bsp.nodes[child as usize].bounds;
                if !c.is_empty() {
                    b.add(c.min);
                    b.add(c.max);
                }
            }
        }
        bsp.nodes[i].bounds = b;
        bsp.nodes[i].subtree_fragments = count;
    }
    // Children come after their parents: a forward pass sees each parent's anchor (the
    // fragment count of its nearest tested ancestor, itself included) first.
    let mut anchor = vec![u32::MAX; bsp.nodes.len()];
    for i in 0..bsp.nodes.len() {
        let count = bsp.nodes[i].subtree_fragments;
        if anchor[i] == u32::MAX || 2 * count as u64 <= anchor[i] as u64 {
            bsp.nodes[i].tested = true;
            anchor[i] = count;
        }
        for child in [bsp.nodes[i].front, bsp.nodes[i].back] {
            if child != NONE {
                anchor[child as usize] = anchor[i];
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The subtrees built side by side make the tree of one node at a time, node for node:
    /// the same planes, bounds, flags and fragments (their corners bit for bit).
    #[test]
    fn subtrees_built_side_by_side_make_the_same_tree() {
        let spec = crate::scenes::hall(4);
        let scene = crate::scene::import(&spec.to_glb(), &Default::default()).unwrap();
        let params = crate::mesh::MeshParams::resolve(Some(1.0), Some(0.0), 1.0).unwrap();
        let mesh = crate::mesh::subdivide(&scene, &params).unwrap();
        let b = scene.bounds();
        let centre = (b.min + b.max) / 2.0;
        let polys: Vec<(Vec<DVec3>, DVec3)> = (0..mesh.faces.len())
            .map(|f| {
                let corners = mesh.face_corners(f).map(|p| p - centre).to_vec();
                (corners, mesh.faces[f].normal)
            })
            .collect();
        assert!(polys.len() > 2 * PARALLEL_BELOW, "{} polygons", polys.len());
        let h = SplitHeuristic::default();
        let apart = build_in_parts(&polys, &[], h, 0.0, &|| false, true).unwrap();
        let whole = build_in_parts(&polys, &[], h, 0.0, &|| false, false).unwrap();
        assert_eq!(apart.depth, whole.depth);
        assert_eq!(apart.nodes.len(), whole.nodes.len());
        assert_eq!(apart.fragments.len(), whole.fragments.len());
        let frags = |t: &Bsp, n: &Node| {
            (n.first_fragment..n.first_fragment + n.fragment_count)
                .map(|i| {
                    let f = t.fragments[i as usize];
                    (f.source, t.fragment_points(&f).to_vec())
                })
                .collect::<Vec<_>>()
        };
        let groups = |t: &Bsp, n: &Node| {
            t.groups[n.first_group as usize..(n.first_group + n.group_count) as usize]
                .iter()
                .map(|g| (g.count, g.bounds, g.contained))
                .collect::<Vec<_>>()
        };
        let mut stack = vec![(apart.root, whole.root)];
        let mut visited = 0;
        while let Some((a, b)) = stack.pop() {
            assert_eq!(a == NONE, b == NONE);
            if a == NONE {
                continue;
            }
            visited += 1;
            let (na, nb) = (&apart.nodes[a as usize], &whole.nodes[b as usize]);
            assert_eq!(na.plane, nb.plane);
            assert_eq!(na.bounds, nb.bounds);
            assert_eq!(na.subtree_fragments, nb.subtree_fragments);
            assert_eq!((na.tested, na.contained), (nb.tested, nb.contained));
            assert_eq!(frags(&apart, na), frags(&whole, nb));
            assert_eq!(groups(&apart, na), groups(&whole, nb));
            stack.push((na.front, nb.front));
            stack.push((na.back, nb.back));
        }
        assert_eq!(visited, whole.nodes.len());
    }
}
