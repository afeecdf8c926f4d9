//! Closed-form configuration factors between finite rectangles (Howell, "A Catalog of
//! Radiation Heat Transfer Configuration Factors", 3rd ed.): the exact answers the tests
//! and the accuracy study measure the hemicube against.

use std::f64::consts::PI;

/// Howell C-11: directly opposed parallel rectangles a × b, distance c.
pub fn parallel_rectangles(a: f64, b: f64, c: f64) -> f64 {
    let (x, y) = (a / c, b / c);
    let (x1, y1) = (1.0 + x * x, 1.0 + y * y);
    2.0 / (PI * x * y)
        * ((x1 * y1 / (1.0 + x * x + y * y)).sqrt().ln()
            + x * y1.sqrt() * (x / y1.sqrt()).atan()
            + y * x1.sqrt() * (y / x1.sqrt()).atan()
            - x * x.atan()
            - y * y.atan())
}

/// Parallel rectangles with parallel sides in any position, distance z apart (Howell C-12,
/// from the superposition of corner factors): `r1 = [x1, x2, y1, y2]`, `r2 = [ξ1, ξ2, η1, η2]`.
pub fn parallel_offset_rectangles(r1: [f64; 4], r2: [f64; 4], z: f64) -> f64 {
    let g = |x: f64, y: f64| {
        let (xz, yz) = ((x * x + z * z).sqrt(), (y * y + z * z).sqrt());
        (x * yz * (x / yz).atan() + y * xz * (y / xz).atan()
            - z * z / 2.0 * (x * x + y * y + z * z).ln())
            / (2.0 * PI)
    };
    let mut sum = 0.0;
    for (i, x) in [r1[0], r1[1]].into_iter().enumerate() {
        for (j, y) in [r1[2], r1[3]].into_iter().enumerate() {
            for (k, xi) in [r2[0], r2[1]].into_iter().enumerate() {
                for (l, eta) in [r2[2], r2[3]].into_iter().enumerate() {
                    let sign = if (i + j + k + l) % 2 == 0 { 1.0 } else { -1.0 };
                    sum += sign * g(x - xi, y - eta);
                }
            }
        }
    }
    sum / ((r1[1] - r1[0]) * (r1[3] - r1[2]))
}

/// Howell C-14: rectangles at right angles with a common edge of length l; from the one of
/// width w to the one of height h.
pub fn perpendicular_rectangles(l: f64, w: f64, h: f64) -> f64 {
    let (h, w) = (h / l, w / l);
    let hw = h * h + w * w;
    let a = (1.0 + w * w) * (1.0 + h * h) / (1.0 + hw);
    let b = (w * w * (1.0 + hw) / ((1.0 + w * w) * hw)).powf(w * w);
    let c = (h * h * (1.0 + hw) / ((1.0 + h * h) * hw)).powf(h * h);
    (w * (1.0 / w).atan() + h * (1.0 / h).atan() - hw.sqrt() * (1.0 / hw.sqrt()).atan()
        + 0.25 * (a * b * c).ln())
        / (PI * w)
}
