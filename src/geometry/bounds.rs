//! Axis-aligned bounding boxes.

use glam::DVec3;
use serde::Serialize;

/// An axis-aligned box; empty until a point is added.
#[derive(Clone, Copy, Debug, PartialEq, Serialize)]
pub struct Aabb {
    pub min: DVec3,
    pub max: DVec3,
}

impl Default for Aabb {
    fn default() -> Self {
        Self::EMPTY
    }
}

impl Aabb {
    /// The box that contains nothing: adding any point makes it that point.
    pub const EMPTY: Aabb = Aabb {
        min: DVec3::INFINITY,
        max: DVec3::NEG_INFINITY,
    };

    pub fn is_empty(&self) -> bool {
        self.min.x > self.max.x
    }

    pub fn add(&mut self, p: DVec3) {
        self.min = self.min.min(p);
        self.max = self.max.max(p);
    }

    /// Whether `p` is inside (boundary included).
    pub fn contains(&self, p: DVec3) -> bool {
        p.cmpge(self.min).all() && p.cmple(self.max).all()
    }

    /// Length of the diagonal; 0 for an empty box.
    pub fn diagonal(&self) -> f64 {
        if self.is_empty() {
            0.0
        } else {
            (self.max - self.min).length()
        }
    }
}

impl FromIterator<DVec3> for Aabb {
    fn from_iter<I: IntoIterator<Item = DVec3>>(iter: I) -> Self {
        let mut b = Aabb::EMPTY;
        iter.into_iter().for_each(|p| b.add(p));
        b
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn empty_box_has_zero_diagonal_and_grows_from_points() {
        assert!(Aabb::EMPTY.is_empty());
        assert_eq!(Aabb::EMPTY.diagonal(), 0.0);
        let b: Aabb = [DVec3::ZERO, DVec3::new(3.0, 4.0, 0.0)]
            .into_iter()
            .collect();
        assert_eq!(b.diagonal(), 5.0);
        assert!(!b.is_empty());
    }
}
