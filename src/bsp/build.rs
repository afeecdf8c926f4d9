//! Building the tree.

use glam::DVec3;

use super::split::{classify, split, Class};
use super::{Bsp, Fragment, Node, Plane, NONE};
use crate::geometry::Aabb;

/// How a node's splitting plane is chosen among the planes of its polygons.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum SplitHeuristic {
    /// Score up to `candidates` planes, spread evenly over the node's polygons, by
    /// `(polygons split) + balance × |front − back|` and take the lowest: few splits first
    /// (every fragment is projected in every hemicube), balance as the tie-breaker (depth
    /// only costs traversal steps). The default; cost O(candidates × n) per node.
    Sampled { candidates: usize, balance: f64 },
    /// The first polygon's plane: the cheapest build, for scenes known to need no splits
    /// (and as a baseline for the heuristic).
    First,
}

impl Default for SplitHeuristic {
    fn default() -> Self {
        SplitHeuristic::Sampled {
            candidates: 16,
            balance: 0.01,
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

/// [`build`] for polygons whose coordinates carry absolute rounding `noise` from before they
/// were centred (world coordinates far from the origin: about 1e-16 of their magnitude): the
/// epsilon is never below a few times that, or a polygon's own corners would fall outside its
/// plane.
pub fn build_with_noise(
    polygons: &[(Vec<DVec3>, DVec3)],
    heuristic: SplitHeuristic,
    noise: f64,
) -> Bsp {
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
    let mut work = vec![Work {
        fragments: (0..temp.len() as u32).collect(),
        parent: None,
        depth: 1,
    }];
    let (mut front_pts, mut back_pts) = (Vec::new(), Vec::new());
    while let Some(w) = work.pop() {
        if w.fragments.is_empty() {
            continue;
        }
        let splitter =
            temp[choose(&w.fragments, &temp, &points, &planes, epsilon, heuristic) as usize].source;
        let plane = planes[splitter as usize];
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
        let index = bsp.nodes.len() as u32;
        bsp.nodes.push(Node {
            plane,
            first_fragment: bsp.fragments.len() as u32,
            fragment_count: here.len() as u32,
            front: NONE,
            back: NONE,
            bounds: Aabb::EMPTY,
        });
        bsp.fragments.extend(here.iter().map(|&f| temp[f as usize]));
        match w.parent {
            None => bsp.root = index,
            Some((p, true)) => bsp.nodes[p as usize].front = index,
            Some((p, false)) => bsp.nodes[p as usize].back = index,
        }
        bsp.depth = bsp.depth.max(w.depth);
        work.push(Work {
            fragments: back,
            parent: Some((index, false)),
            depth: w.depth + 1,
        });
        work.push(Work {
            fragments: front,
            parent: Some((index, true)),
            depth: w.depth + 1,
        });
    }
    bsp.points = points;
    compute_bounds(&mut bsp);
    bsp
}

/// Index (into `fragments`) of the fragment whose plane splits the node.
fn choose(
    fragments: &[u32],
    temp: &[Fragment],
    points: &[DVec3],
    planes: &[Plane],
    eps: f64,
    heuristic: SplitHeuristic,
) -> u32 {
    let SplitHeuristic::Sampled {
        candidates,
        balance,
    } = heuristic
    else {
        return fragments[0];
    };
    let k = candidates.clamp(1, fragments.len());
    let mut best = (f64::INFINITY, fragments[0]);
    for c in 0..k {
        let cand = fragments[c * fragments.len() / k];
        let plane = planes[temp[cand as usize].source as usize];
        let (mut f, mut b, mut s) = (0i64, 0i64, 0i64);
        for &g in fragments {
            let frag = temp[g as usize];
            match classify(
                &points[frag.first as usize..(frag.first + frag.count) as usize],
                &plane,
                eps,
            ) {
                Class::Front => f += 1,
                Class::Back => b += 1,
                Class::Spanning => s += 1,
                Class::Coplanar => {}
            }
        }
        let score = s as f64 + balance * (f - b).abs() as f64;
        if score < best.0 {
            best = (score, cand);
        }
    }
    best.1
}

/// Each node's bounds cover its own fragments and its subtree. Children are created after
/// their parents, so one pass in reverse creation order suffices.
fn compute_bounds(bsp: &mut Bsp) {
    for i in (0..bsp.nodes.len()).rev() {
        let node = bsp.nodes[i];
        let mut b = Aabb::EMPTY;
        for f in &bsp.fragments
            [node.first_fragment as usize..(node.first_fragment + node.fragment_count) as usize]
        {
            bsp.points[f.first as usize..(f.first + f.count) as usize]
                .iter()
                .for_each(|&p| b.add(p));
        }
        for child in [node.front, node.back] {
            if child != NONE {
                let c = bsp.nodes[child as usize].bounds;
                if !c.is_empty() {
                    b.add(c.min);
                    b.add(c.max);
                }
            }
        }
        bsp.nodes[i].bounds = b;
    }
}
