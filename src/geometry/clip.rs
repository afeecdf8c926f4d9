//! Sutherland–Hodgman clipping of a convex polygon by half-spaces `f(p) ≥ 0`.

use glam::DVec3;

/// Clips `input` by `f ≥ 0` into `out` (cleared first). Edge intersections are computed from
/// the endpoint that sorts first, so an edge shared by two polygons is cut at a bit-identical
/// point whichever way each polygon walks it.
pub fn clip(input: &[DVec3], f: impl Fn(DVec3) -> f64, out: &mut Vec<DVec3>) {
    out.clear();
    let n = input.len();
    if n == 0 {
        return;
    }
    let mut prev = input[n - 1];
    let mut fp = f(prev);
    for &cur in input {
        let fc = f(cur);
        if (fp >= 0.0) != (fc >= 0.0) {
            out.push(crossing(prev, fp, cur, fc));
        }
        if fc >= 0.0 {
            out.push(cur);
        }
        prev = cur;
        fp = fc;
    }
}

/// The point where the segment crosses `f = 0`, computed from the lexicographically smaller
/// endpoint.
fn crossing(p: DVec3, fp: f64, q: DVec3, fq: f64) -> DVec3 {
    let (s, fs, e, fe) = if p.to_array() <= q.to_array() {
        (p, fp, q, fq)
    } else {
        (q, fq, p, fp)
    };
    let t = fs / (fs - fe);
    s + (e - s) * t
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn clips_a_square_to_a_half() {
        let sq = [DVec3::ZERO, DVec3::X, DVec3::new(1.0, 1.0, 0.0), DVec3::Y];
        let mut out = Vec::new();
        clip(&sq, |p| 0.5 - p.x, &mut out);
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|p| p.x <= 0.5));
        clip(&sq, |p| p.x - 2.0, &mut out);
        assert!(out.is_empty());
    }

    #[test]
    fn shared_edges_cut_at_the_same_point_both_ways() {
        let (a, b) = (DVec3::new(0.1, -0.3, 0.7), DVec3::new(0.9, 0.8, -0.2));
        let f = |p: DVec3| p.x + 0.3 * p.y - 0.45;
        assert_eq!(crossing(a, f(a), b, f(b)), crossing(b, f(b), a, f(a)));
    }
}
