//! The five faces of a hemicube and their view coordinates.

use glam::DVec3;

/// One face. View coordinates of a frame-local point `(x, y, z)`: `d` is the depth along the
/// face's axis, `a` its column axis and `b` its row axis; the face sees `|a| ≤ d`, and
/// `|b| ≤ d` (top) or `0 ≤ b ≤ d` (sides: only the half above the base plane z = 0).
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Face {
    /// Looks along +z (the normal); N × N pixels.
    Top,
    /// Look along ±x and ±y; N columns × N/2 rows, row 0 at the horizon.
    PosX,
    NegX,
    PosY,
    NegY,
}

pub const FACES: [Face; 5] = [Face::Top, Face::PosX, Face::NegX, Face::PosY, Face::NegY];

impl Face {
    /// `(a, b, d)` of a frame-local point.
    #[inline]
    pub fn view(self, p: DVec3) -> DVec3 {
        match self {
            Face::Top => DVec3::new(p.x, p.y, p.z),
            Face::PosX => DVec3::new(p.y, p.z, p.x),
            Face::NegX => DVec3::new(-p.y, p.z, -p.x),
            Face::PosY => DVec3::new(-p.x, p.z, p.y),
            Face::NegY => DVec3::new(p.x, p.z, -p.y),
        }
    }

    pub fn is_top(self) -> bool {
        self == Face::Top
    }

    /// Index 0..5, for per-face arrays.
    pub fn index(self) -> usize {
        self as usize
    }

    /// Rows of this face at resolution `n`.
    pub fn rows(self, n: usize) -> usize {
        if self.is_top() {
            n
        } else {
            n / 2
        }
    }
}
