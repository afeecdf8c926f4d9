//! Clustering: input triangles smaller than the patch (element) size grouped into shooting
//! patches (receiving elements), so that patches and elements scale with area / size², not
//! with the triangle count (in the spirit of Smits, Arvo and Greenberg 1994 and Sillion 1995,
//! where a cluster of small surfaces stands for them all at a coarse level).
//!
//! A cluster is grown from a seed by region growing over shared vertices, nearest first:
//! a face joins when it belongs to the seed's region (one surface: one node, one primitive,
//! so one material; one side of the surface's contact lines, `mesh::contact`; and, for
//! elements, one patch), its normal is within [`CONE_COS`] of the
//! seed's, and all its corners lie within half the size of the seed's centroid (so a
//! cluster's extent is at most the size, as a bisected element's longest edge is). Seeds are
//! taken in input order, which follows the input's own locality.

use std::cmp::Reverse;
use std::collections::BinaryHeap;

use glam::DVec3;

/// A cluster's faces keep their normals within ~25.8° (cos = 0.9) of the seed's: gently
/// curved surfaces (a statue, a column) cluster, while a box edge or a wall corner (90°)
/// and facets at 30° or more start a new cluster, so a cluster is nearly flat and one normal
/// stands for it.
pub const CONE_COS: f64 = 0.9;

/// A face that takes part in clustering.
#[derive(Clone, Copy, Debug)]
pub(super) struct Unit {
    pub corners: [DVec3; 3],
    /// Welded vertex indices.
    pub vertices: [u32; 3],
    pub triangle: u32,
    pub normal: DVec3,
    pub centroid: DVec3,
    /// The leaf it is (see `mesh::refine`) and the element size it is grouped at: the
    /// surface's, halved by each refinement that made it.
    pub leaf: super::Leaf,
    pub size: f64,
}

/// The triangles around each welded vertex (compressed rows): clustering's units, or a
/// mesh's faces.
pub struct Adjacency {
    offsets: Vec<u32>,
    units: Vec<u32>,
}

impl Adjacency {
    pub(super) fn new(units: &[Unit], vertices: usize) -> Adjacency {
        Adjacency::of(units.iter().map(|u| u.vertices), vertices)
    }

    /// Of triangles given by their welded vertex indices (each below `vertices`).
    pub fn of(triangles: impl Iterator<Item = [u32; 3]> + Clone, vertices: usize) -> Adjacency {
        let mut offsets = vec![0u32; vertices + 1];
        for t in triangles.clone() {
            for v in t {
                offsets[v as usize + 1] += 1;
            }
        }
        for i in 0..vertices {
            offsets[i + 1] += offsets[i];
        }
        let mut fill = offsets.clone();
        let mut list = vec![0u32; offsets[vertices] as usize];
        for (k, t) in triangles.enumerate() {
            for v in t {
                list[fill[v as usize] as usize] = k as u32;
                fill[v as usize] += 1;
            }
        }
        Adjacency {
            offsets,
            units: list,
        }
    }

    /// How many vertices it has rows for.
    pub fn vertices(&self) -> u32 {
        (self.offsets.len() - 1) as u32
    }

    /// The triangles around vertex `v`.
    pub fn around(&self, v: u32) -> &[u32] {
        &self.units[self.offsets[v as usize] as usize..self.offsets[v as usize + 1] as usize]
    }
}

/// Grows clusters of at most `size` extent over units; one instance per level, so that a
/// unit is taken once per level.
pub(super) struct Grower<'a> {
    units: &'a [Unit],
    adjacency: &'a Adjacency,
    taken: Vec<bool>,
    /// The cluster each unit was last queued for: a unit next to several of a cluster's is
    /// queued once (whether it joins depends on the seed alone, not on which neighbour
    /// reached it).
    queued: Vec<u32>,
    clusters: u32,
    heap: BinaryHeap<Reverse<(u64, u32)>>,
}

impl<'a> Grower<'a> {
    pub fn new(units: &'a [Unit], adjacency: &'a Adjacency) -> Self {
        Grower {
            units,
            adjacency,
            taken: vec![false; units.len()],
            queued: vec![u32::MAX; units.len()],
            clusters: 0,
            heap: BinaryHeap::new(),
        }
    }

    /// Partitions `members` (in seed order) into clusters of extent ≤ `size(seed)` whose
    /// units share `region[u]` (so a region's units should share a size); each cluster is
    /// listed seed first.
    pub fn grow(
        &mut self,
        members: &[u32],
        region: &[u32],
        size: impl Fn(u32) -> f64,
    ) -> Vec<Vec<u32>> {
        let mut clusters = Vec::new();
        for &seed in members {
            if self.taken[seed as usize] {
                continue;
            }
            let radius2 = (size(seed) / 2.0).powi(2);
            let s = self.units[seed as usize];
            let key = region[seed as usize];
            self.taken[seed as usize] = true;
            self.clusters += 1;
            let mut cluster = vec![seed];
            self.push_around(seed, s.centroid);
            while let Some(Reverse((_, u))) = self.heap.pop() {
                let unit = &self.units[u as usize];
                if self.taken[u as usize]
                    || region[u as usize] != key
                    || s.normal.dot(unit.normal) < CONE_COS
                    || unit
                        .corners
                        .iter()
                        .any(|c| c.distance_squared(s.centroid) > radius2)
                {
                    continue;
                }
                self.taken[u as usize] = true;
                cluster.push(u);
                self.push_around(u, s.centroid);
            }
            clusters.push(cluster);
        }
        clusters
    }

    fn push_around(&mut self, u: u32, centre: DVec3) {
        for &v in &self.units[u as usize].vertices {
            for &n in self.adjacency.around(v) {
                if !self.taken[n as usize] && self.queued[n as usize] != self.clusters {
                    self.queued[n as usize] = self.clusters;
                    // Non-negative f64s order like their bits.
                    let d = self.units[n as usize].centroid.distance_squared(centre);
                    self.heap.push(Reverse((d.to_bits(), n)));
                }
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// An `n × n` grid of unit squares in the plane z = 0, two units per square.
    fn grid(n: u32) -> (Vec<Unit>, usize) {
        let id = |i: u32, j: u32| i * (n + 1) + j;
        let at = |v: u32| DVec3::new((v % (n + 1)) as f64, (v / (n + 1)) as f64, 0.0);
        let mut units = Vec::new();
        for i in 0..n {
            for j in 0..n {
                let (a, b, c, d) = (id(i, j), id(i, j + 1), id(i + 1, j + 1), id(i + 1, j));
                for vertices in [[a, b, c], [a, c, d]] {
                    let corners = vertices.map(at);
                    units.push(Unit {
                        corners,
                        vertices,
                        triangle: units.len() as u32,
                        normal: DVec3::Z,
                        centroid: (corners[0] + corners[1] + corners[2]) / 3.0,
                        leaf: super::super::Leaf::of(&corners, 0),
                        size: 1.0,
                    });
                }
            }
        }
        (units, ((n + 1) * (n + 1)) as usize)
    }

    #[test]
    fn clusters_partition_the_units_within_the_size() {
        let (units, vertices) = grid(20);
        let adjacency = Adjacency::new(&units, vertices);
        let members: Vec<u32> = (0..units.len() as u32).collect();
        let region = vec![0; units.len()];
        let clusters = Grower::new(&units, &adjacency).grow(&members, &region, |_| 4.0);
        let mut seen = vec![0; units.len()];
        for c in &clusters {
            for &u in c {
                seen[u as usize] += 1;
                for corner in units[u as usize].corners {
                    assert!(corner.distance(units[c[0] as usize].centroid) <= 2.0 + 1e-12);
                }
            }
        }
        assert!(
            seen.iter().all(|&n| n == 1),
            "every unit in exactly one cluster"
        );
        // 400 m² in clusters of at most π · 2² ≈ 12.6 m²: far fewer clusters than units.
        assert!(
            clusters.len() > 400 / 13 && clusters.len() < units.len() / 4,
            "{}",
            clusters.len()
        );
    }

    #[test]
    fn regions_and_creases_are_never_crossed() {
        let (mut units, vertices) = grid(6);
        // Fold the right half up: its normals turn 90° away.
        for u in units.iter_mut().filter(|u| u.centroid.x > 3.0) {
            u.normal = DVec3::X;
        }
        let adjacency = Adjacency::new(&units, vertices);
        let members: Vec<u32> = (0..units.len() as u32).collect();
        // Two regions: the lower and the upper rows.
        let region: Vec<u32> = units.iter().map(|u| (u.centroid.y > 3.0) as u32).collect();
        for c in Grower::new(&units, &adjacency).grow(&members, &region, |_| 100.0) {
            let s = units[c[0] as usize];
            for &u in &c {
                assert_eq!(region[u as usize], region[c[0] as usize]);
                assert_eq!(units[u as usize].normal, s.normal);
            }
        }
    }
}
