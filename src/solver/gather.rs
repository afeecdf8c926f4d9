//! Full-matrix radiosity: every element's row `F(i → j)` is known, and Gauss–Seidel sweeps
//! solve `L_i = L_emit,i + ρ_i Σ_j F_ij L_j` in place.

use std::time::Instant;

use super::problem::Problem;
use super::{Control, Solution};
use crate::params::SolveParams;
use crate::visibility::FormFactorMatrix;

/// Sweeps when `max_shots` does not say: far more than any ρ < 1 needs (the error shrinks by
/// ρ_max per sweep), so only ρ = 1 runs into it.
const DEFAULT_MAX_SWEEPS: u64 = 100_000;

pub fn gauss_seidel(
    p: &Problem,
    f: &FormFactorMatrix,
    params: &SolveParams,
    control: &Control,
    start: Instant,
) -> Solution {
    let mesh = p.mesh;
    let ne = mesh.elements.len();
    let mut s = p.initial_solution();
    if s.stop.is_some() {
        return s;
    }
    let emitted = s.energy.emitted;
    s.history.push(1.0);
    let max_sweeps = params.max_shots.unwrap_or(DEFAULT_MAX_SWEEPS);
    let mut gathered = vec![[0.0f64; 3]; ne];
    loop {
        let mut change = 0.0;
        for i in 0..ne {
            let mut g = [0.0; 3];
            if p.channels == 1 {
                // Grey: one channel gathered, copied to the others.
                for (j, v) in f.row(i) {
                    g[0] += v * s.radiosity[j][0];
                }
                g = [g[0]; 3];
            } else {
                for (j, v) in f.row(i) {
                    for (gc, lc) in g.iter_mut().zip(s.radiosity[j]) {
                        *gc += v * lc;
                    }
                }
            }
            for c in 0..3 {
                let l = p.emission[i][c] + p.reflectance[i][c] * g[c];
                change += mesh.elements[i].area * (l - s.radiosity[i][c]).abs();
                s.radiosity[i][c] = l;
            }
            gathered[i] = g;
        }
        s.sweeps += 1;
        s.unshot_fraction = change / emitted;
        s.history.push(s.unshot_fraction);
        control.progress.update(
            s.sweeps,
            s.unshot_fraction,
            start.elapsed().as_millis() as u64,
        );
        if p.direct_only {
            // Nothing reflects: one sweep gathered the direct light, L = source exactly.
            s.stop = Some(super::StopReason::Converged);
            break;
        }
        s.stop = control.stop(
            s.unshot_fraction,
            params.tolerance,
            s.sweeps,
            Some(max_sweeps),
            params.time_limit,
            start,
        );
        if s.stop.is_some() {
            break;
        }
    }
    // Power accounting at the final state.
    let (mut received, mut leaving) = (0.0, 0.0);
    for (i, e) in mesh.elements.iter().enumerate() {
        for c in 0..3 {
            s.irradiance[i][c] = p.direct[i][c] + std::f64::consts::PI * gathered[i][c];
            received += e.area * gathered[i][c];
            leaving += e.area * (s.radiosity[i][c] - p.emission[i][c]);
            s.energy.absorbed += e.area * (1.0 - p.reflectance[i][c]) * gathered[i][c];
        }
    }
    // Light leaving = emitted + reflected; what is not received escapes.
    s.energy.escaped = (emitted + leaving - received).max(0.0);
    // The last sweep's change, in power: what is still moving.
    s.energy.unshot = s.unshot_fraction * s.energy.emitted;
    s
}
