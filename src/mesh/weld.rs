//! Welding vertices by exact position.

use std::collections::HashMap;

use glam::DVec3;

/// Gives equal positions one index. Exact equality is enough: bisection makes shared
/// midpoints bit-identical (see the module documentation of `mesh`).
#[derive(Default)]
pub struct Welder {
    pub positions: Vec<DVec3>,
    index: HashMap<[u64; 3], u32>,
}

impl Welder {
    /// A welder with room for `n` vertices (capped: `n` is an upper bound that can be several
    /// times the welded count, so it only saves the first few reallocations).
    pub fn with_capacity(n: usize) -> Self {
        let n = n.min(1 << 20);
        Welder {
            positions: Vec::with_capacity(n),
            index: HashMap::with_capacity(n),
        }
    }

    pub fn index_of(&mut self, p: DVec3) -> u32 {
        *self.index.entry(key(p)).or_insert_with(|| {
            self.positions.push(p);
            (self.positions.len() - 1) as u32
        })
    }
}

/// The bits a position is welded by: `+ 0.0` turns -0.0 into +0.0 so the two zeros weld.
pub fn key(p: DVec3) -> [u64; 3] {
    [p.x + 0.0, p.y + 0.0, p.z + 0.0].map(f64::to_bits)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn equal_positions_and_signed_zeros_weld() {
        let mut w = Welder::default();
        let a = w.index_of(DVec3::new(0.0, 1.0, 2.0));
        let b = w.index_of(DVec3::new(-0.0, 1.0, 2.0));
        let c = w.index_of(DVec3::new(0.0, 1.0, 2.0 + 1e-15));
        assert_eq!(a, b);
        assert_ne!(a, c);
        assert_eq!(w.positions.len(), 2);
    }
}
