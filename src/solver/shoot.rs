//! Progressive refinement (Cohen, Chen, Wallace and Greenberg 1988): the patch with the most
//! unshot power shoots through a hemicube at its centre (or several sample points); every
//! element it reaches receives `ΔB_j = ρ_j ΔB_i F_ji`, and its parent patch's unshot
//! radiosity grows by the area-weighted share. Patches shoot, elements receive.
//!
//! `F_ji` is either the classical reciprocal `F_ij A_i / A_j` of the shooter's hemicube
//! ([`Transfer::Hemicube`]), or ([`Transfer::Analytic`]) the closed-form factor from the
//! receiver's centroid to the shooting patch times the fraction of the receiver the hemicube
//! sees. A point hemicube at the shooter misjudges receivers close to it (near a shared edge
//! it sees them at grazing angles from one point); the closed form does not, and in a closed
//! room the analytic factors of each receiver sum to 1 exactly, so uniform emission gives
//! uniform radiosity.

use std::time::Instant;

use rayon::prelude::*;

use super::problem::Problem;
use super::samples::{rotation, sample_points};
use super::{Control, Energy, Solution, StopReason};
use crate::geometry::point_to_polygon;
use crate::hemicube::Frame;
use crate::params::{SolveParams, Transfer};
use crate::visibility::Workspaces;

fn sum3(v: [f64; 3]) -> f64 {
    v[0] + v[1] + v[2]
}

/// Runs progressive refinement to a stop (tolerance, max_shots, time limit or cancel).
pub fn shoot(
    p: &Problem,
    params: &SolveParams,
    workspaces: &Workspaces,
    control: &Control,
    start: Instant,
) -> Solution {
    let mesh = p.mesh;
    let ne = mesh.elements.len();
    let emitted = p.emitted_power();
    let mut s = Solution {
        radiosity: p.emission.clone(),
        irradiance: vec![[0.0; 3]; ne],
        history: vec![1.0],
        energy: Energy {
            emitted,
            unshot: emitted,
            ..Default::default()
        },
        unshot_fraction: if emitted > 0.0 { 1.0 } else { 0.0 },
        ..Default::default()
    };
    if emitted <= 0.0 {
        s.stop = Some(StopReason::NoLight);
        s.history = vec![0.0];
        return s;
    }
    // Unshot radiance per patch; a patch's elements share its triangle's material.
    let mut unshot: Vec<[f64; 3]> = mesh
        .patches
        .iter()
        .map(|pt| p.emission[pt.first_element as usize])
        .collect();
    let side = (params.samples as f64).sqrt().round() as usize;
    let weight = 1.0 / (side * side) as f64;
    let mut rows: Vec<Vec<(u32, f64, f64)>> = vec![Vec::new(); params.batch as usize];
    let mut chosen = Vec::with_capacity(params.batch as usize);
    loop {
        let unshot_power: f64 = mesh
            .patches
            .iter()
            .zip(&unshot)
            .map(|(pt, u)| pt.area * sum3(*u))
            .sum();
        s.energy.unshot = unshot_power;
        s.unshot_fraction = unshot_power / emitted;
        control.progress.update(
            s.shots,
            s.unshot_fraction,
            start.elapsed().as_millis() as u64,
        );
        let stop = if s.unshot_fraction <= params.tolerance {
            Some(StopReason::Converged)
        } else if control.cancelled() {
            Some(StopReason::Cancelled)
        } else if params.max_shots.is_some_and(|m| s.shots >= m) {
            Some(StopReason::MaxShots)
        } else if params
            .time_limit
            .is_some_and(|t| start.elapsed().as_secs_f64() >= t)
        {
            Some(StopReason::TimeLimit)
        } else {
            None
        };
        if stop.is_some() {
            s.stop = stop;
            return s;
        }
        let room = params.max_shots.map_or(u64::MAX, |m| m - s.shots);
        select(
            &unshot,
            mesh,
            (params.batch as u64).min(room) as usize,
            &mut chosen,
        );
        let first_shot = s.shots;
        chosen
            .par_iter()
            .zip(rows.par_iter_mut())
            .enumerate()
            .for_each(|(k, (&pi, row))| {
                let patch = &mesh.patches[pi];
                let shot = first_shot + k as u64;
                workspaces.with(|ws, acc| {
                    let mut points = Vec::with_capacity(side * side);
                    sample_points(&patch.corners, side, &mut points);
                    for (si, &pt) in points.iter().enumerate() {
                        let angle = if params.rotate {
                            rotation(params.seed, shot, si)
                        } else {
                            0.0
                        };
                        let frame = Frame::new(pt - p.vis.centre, patch.normal, angle);
                        ws.form_factors(p.vis, &frame, acc);
                    }
                    acc.drain_with_coverage(row);
                    let mut scratch = Vec::new();
                    for (j, f, covered) in row.iter_mut() {
                        let (v, u) = (*f * weight, *covered * weight);
                        *f = transfer(p, params.transfer, patch, *j as usize, v, u, &mut scratch);
                    }
                });
            });
        for (&pi, row) in chosen.iter().zip(&rows) {
            distribute(p, pi, row, &mut unshot, &mut s);
        }
        s.shots += chosen.len() as u64;
        let unshot_power: f64 = mesh
            .patches
            .iter()
            .zip(&unshot)
            .map(|(pt, u)| pt.area * sum3(*u))
            .sum();
        s.history.push(unshot_power / emitted);
    }
}

/// The `k` patches with the most unshot power (> 0), most first.
fn select(unshot: &[[f64; 3]], mesh: &crate::mesh::Mesh, k: usize, out: &mut Vec<usize>) {
    out.clear();
    let power = |i: usize| mesh.patches[i].area * sum3(unshot[i]);
    for i in 0..unshot.len() {
        let w = power(i);
        if w <= 0.0 {
            continue;
        }
        if out.len() < k {
            out.push(i);
        } else if w > power(out[k - 1]) {
            out[k - 1] = i;
        } else {
            continue;
        }
        // Keep `out` sorted by power, most first (k is small).
        let mut j = out.len() - 1;
        while j > 0 && power(out[j]) > power(out[j - 1]) {
            out.swap(j, j - 1);
            j -= 1;
        }
    }
}

/// `F(j → patch)` for receiver `j`, which the patch's hemicube sees with form factor `f` out
/// of `covered` (its unoccluded share).
fn transfer(
    p: &Problem,
    how: Transfer,
    patch: &crate::mesh::Patch,
    j: usize,
    f: f64,
    covered: f64,
    scratch: &mut Vec<glam::DVec3>,
) -> f64 {
    let e = &p.mesh.elements[j];
    match how {
        Transfer::Hemicube => f * patch.area / e.area,
        Transfer::Analytic => {
            let seen = if covered > 0.0 {
                (f / covered).min(1.0)
            } else {
                0.0
            };
            seen * point_to_polygon(e.centroid, e.normal, &patch.corners, scratch)
        }
    }
}

/// Shoots patch `pi`'s unshot radiosity to the receivers of its row `(j, F(j → pi), _)`.
///
/// With the analytic transfer each receiver gets what the closed form says at its centroid,
/// so the power received can differ from the power shot by the centroid rule's quadrature
/// error (±1% per shot in the closed cube at 4 elements per edge, cancelling over the room).
/// Both directions are booked: `escaped` for the shortfall, `excess` for the surplus.
fn distribute(
    p: &Problem,
    pi: usize,
    row: &[(u32, f64, f64)],
    unshot: &mut [[f64; 3]],
    s: &mut Solution,
) {
    let mesh = p.mesh;
    let dl = std::mem::take(&mut unshot[pi]);
    let shot = mesh.patches[pi].area * sum3(dl);
    let mut received = 0.0;
    for &(j, g, _) in row {
        let j = j as usize;
        let e = &mesh.elements[j];
        let parent = e.patch as usize;
        let share = e.area / mesh.patches[parent].area;
        let rho = p.reflectance[j];
        for c in 0..3 {
            let dg = g * dl[c];
            let r = rho[c] * dg;
            s.irradiance[j][c] += std::f64::consts::PI * dg;
            s.radiosity[j][c] += r;
            unshot[parent][c] += r * share;
            received += dg * e.area;
            s.energy.absorbed += (dg - r) * e.area;
        }
    }
    s.energy.escaped += (shot - received).max(0.0);
    s.energy.excess += (received - shot).max(0.0);
}
