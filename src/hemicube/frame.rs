//! A hemicube's frame: apex, normal and tangents.

use glam::DVec3;

/// The turn about the normal of every hemicube that is not turned at random (rows of
/// form factors, bakes with `rotate=false`): no special angle (the golden section of a
/// radian), so that axis-aligned geometry, which rooms and boxes are, does not project its
/// edges exactly through rows, columns or diagonals of pixel centres. There the top-left rule
/// decides a whole row of pixels by the last bit of a coordinate, and a scene in other units
/// (rounded differently) got other factors: 1.6% on the unit cube scaled by 1e4.
pub const GENERIC_TURN: f64 = 0.618_033_988_749_894_9;

/// An orthonormal frame `(u, v, n)` at `apex`; the hemicube's top face looks along `n`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Frame {
    pub apex: DVec3,
    pub u: DVec3,
    pub v: DVec3,
    pub n: DVec3,
}

impl Frame {
    /// A frame at `apex` looking along `normal` (normalised here), turned by `rotation`
    /// radians about it. The tangent comes from Duff et al., "Building an Orthonormal Basis,
    /// Revisited" (JCGT 2017): continuous everywhere except one sign switch, and never near
    /// degenerate, unlike a cross product with a fixed axis.
    pub fn new(apex: DVec3, normal: DVec3, rotation: f64) -> Frame {
        let n = normal.normalize();
        let sign = 1f64.copysign(n.z);
        let a = -1.0 / (sign + n.z);
        let b = n.x * n.y * a;
        let u0 = DVec3::new(1.0 + sign * n.x * n.x * a, sign * b, -sign * n.x);
        let v0 = DVec3::new(b, sign + n.y * n.y * a, -n.y);
        let (s, c) = rotation.sin_cos();
        let u = u0 * c + v0 * s;
        let v = n.cross(u);
        Frame { apex, u, v, n }
    }

    /// `p` in frame coordinates: (along u, along v, along n), relative to the apex.
    #[inline]
    pub fn to_local(&self, p: DVec3) -> DVec3 {
        let d = p - self.apex;
        DVec3::new(d.dot(self.u), d.dot(self.v), d.dot(self.n))
    }

    /// A direction in frame coordinates.
    #[inline]
    pub fn dir_to_local(&self, d: DVec3) -> DVec3 {
        DVec3::new(d.dot(self.u), d.dot(self.v), d.dot(self.n))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn frames_are_orthonormal_and_right_handed_for_any_normal() {
        let normals = [
            DVec3::Z,
            -DVec3::Z,
            DVec3::X,
            DVec3::new(1e-12, -1e-12, -1.0),
            DVec3::new(0.3, -0.4, 0.5),
            DVec3::new(-1.0, 1e-300, 0.0),
        ];
        for n in normals {
            for rot in [0.0, 0.7, -2.0] {
                let f = Frame::new(DVec3::ONE, n, rot);
                let tol = 1e-14;
                assert!((f.u.length() - 1.0).abs() < tol && (f.v.length() - 1.0).abs() < tol);
                assert!(
                    f.u.dot(f.v).abs() < tol
                        && f.u.dot(f.n).abs() < tol
                        && f.v.dot(f.n).abs() < tol
                );
                assert!((f.u.cross(f.v) - f.n).length() < tol, "{n}");
                assert!((f.n - n.normalize()).length() < tol);
            }
        }
    }

    #[test]
    fn local_coordinates_measure_along_the_axes() {
        let f = Frame::new(DVec3::new(1.0, 2.0, 3.0), DVec3::Z, 0.0);
        let l = f.to_local(DVec3::new(1.0, 2.0, 5.0));
        assert!((l - DVec3::new(0.0, 0.0, 2.0)).length() < 1e-15);
    }
}
