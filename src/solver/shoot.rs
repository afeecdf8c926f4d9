//! Progressive refinement (Cohen, Chen, Wallace and Greenberg 1988): the patch with the most
//! unshot power shoots through a hemicube at its centre (or several sample points); every
//! element it reaches receives `ΔB_j = ρ_j ΔB_i F_ji`, and its parent patch's unshot
//! radiosity grows by the area-weighted share. Patches shoot, elements receive.
//!
//! `F_ji` comes from the shooter's hemicube `F_ij` (which knows visibility) and reciprocity.
//! [`Transfer::Hemicube`] is the classical `F_ji = F_ij · A_i / A_j`. It assumes the hemicube's
//! point value `F_ij` is the patch's average, which fails in the near field: next to a shared
//! edge, one point sees a neighbour at grazing angles that most of the patch does not.
//! [`Transfer::Analytic`] takes only visibility from the hemicube and the geometry from
//! closed forms: `F_ji = v_ij · F(x_j → P_i)`, the closed-form factor from the receiver's
//! centroid to the shooting patch times the fraction `v_ij` of the receiver the hemicube
//! sees (its visible pixels over all its pixels). In a closed room each receiver's factors
//! then sum to 1 exactly, so uniform emission gives uniform radiosity. For receivers too small
//! for the pixels, `v_ij` is the visible form factor over the closed-form one seen from the
//! shooter, which is right on average (what one pixel catches stands for all).

use std::time::Instant;

use rayon::prelude::*;

use super::problem::Problem;
use super::samples::{patch_samples, rotation};
use super::{Control, Solution};
use crate::geometry::point_to_outline;
use crate::hemicube::Frame;
use crate::params::{SolveParams, Transfer};
use crate::visibility::{Accum, Visibility, Workspaces};

/// Shots per patch when `max_shots` is not given (see [`shoot`]).
pub const DEFAULT_SHOTS_PER_PATCH: u64 = 1000;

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
    let mut s = p.initial_solution();
    if s.stop.is_some() {
        return s;
    }
    let emitted = s.energy.emitted;
    // Without max_shots, a cap that only a room that never absorbs (reflectance 1) or barely
    // absorbs reaches: each patch shooting 1000 times is 1000 bounces, and ρ^1000 < 1e-4 for
    // every ρ ≤ 0.99.
    let max_shots = params.max_shots.or(Some(
        DEFAULT_SHOTS_PER_PATCH * mesh.patches.len().max(1) as u64,
    ));
    // Unshot radiance per patch: the area-weighted mean of its elements' sources (which
    // differ within a patch only where punctual lights light it unevenly).
    let mut unshot: Vec<[f64; 3]> = mesh
        .patches
        .iter()
        .map(|pt| {
            let first = pt.first_element as usize;
            let mut sum = [0.0; 3];
            for j in first..first + pt.element_count as usize {
                let a = mesh.elements[j].area / pt.area;
                for c in 0..3 {
                    sum[c] += a * p.emission[j][c];
                }
            }
            sum
        })
        .collect();
    // One slot of reused buffers per patch of a batch: nothing is allocated per shot once
    // the first batch has sized them.
    let mut slots: Vec<Slot> = (0..params.batch).map(|_| Slot::default()).collect();
    let mut chosen = Vec::with_capacity(params.batch as usize);
    loop {
        let unshot_power: f64 = mesh
            .patches
            .iter()
            .zip(&unshot)
            .map(|(pt, u)| pt.area * sum3(*u))
            .sum();
        s.energy.unshot = unshot_power;
        s.history.push(unshot_power / emitted);
        s.unshot_fraction = unshot_power / emitted;
        control.progress.update(
            s.shots,
            s.unshot_fraction,
            start.elapsed().as_millis() as u64,
        );
        // Direct light only: every source shoots once, so run until nothing is unshot.
        let tolerance = if p.direct_only { 0.0 } else { params.tolerance };
        let stop = control.stop(
            s.unshot_fraction,
            tolerance,
            s.shots,
            max_shots,
            params.time_limit,
            start,
        );
        if stop.is_some() {
            s.stop = stop;
            return s;
        }
        let room = max_shots.map_or(u64::MAX, |m| m - s.shots);
        select(
            &unshot,
            mesh,
            (params.batch as u64).min(room) as usize,
            &mut chosen,
        );
        let first_shot = s.shots;
        chosen
            .par_iter()
            .zip(slots.par_iter_mut())
            .enumerate()
            .for_each(|(k, (&pi, slot))| {
                workspaces
                    .with(|ws, acc| shoot_row(p, params, pi, first_shot + k as u64, ws, acc, slot))
            });
        for (&pi, slot) in chosen.iter().zip(&slots) {
            distribute(p, pi, &slot.row, &mut unshot, &mut s);
        }
        s.shots += chosen.len() as u64;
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

/// Reused buffers for one shot.
#[derive(Default)]
struct Slot {
    /// Hemicube positions and their normals.
    points: Vec<(glam::DVec3, glam::DVec3)>,
    coverage: Vec<(u32, f64, f64)>,
    scratch: Vec<glam::DVec3>,
    /// The shot's result: `(receiver, F(receiver → patch))`.
    row: Vec<(u32, f64)>,
}

/// Patch `pi`'s hemicubes (one per sample point) as shot number `shot`, turned into the row
/// of transfers in `slot.row`.
fn shoot_row(
    p: &Problem,
    params: &SolveParams,
    pi: usize,
    shot: u64,
    ws: &mut dyn Visibility,
    acc: &mut Accum,
    slot: &mut Slot,
) {
    let patch = &p.mesh.patches[pi];
    if p.closed_form {
        closed_form_row(p, pi, slot);
        return;
    }
    let side = (params.samples as f64).sqrt().round() as usize;
    patch_samples(p.mesh, pi, side, &mut slot.points);
    for (si, &(pt, normal)) in slot.points.iter().enumerate() {
        let angle = if params.rotate {
            rotation(params.seed, shot, si)
        } else {
            crate::hemicube::GENERIC_TURN
        };
        ws.form_factors(p.vis, &Frame::new(pt - p.vis.centre, normal, angle), acc);
    }
    acc.drain_with_coverage(&mut slot.coverage);
    let weight = 1.0 / slot.points.len() as f64;
    slot.row.clear();
    for &(j, f, covered) in &slot.coverage {
        let seen = Seen {
            visible: f * weight,
            covered: covered * weight,
        };
        let t = transfer(
            p,
            params,
            patch,
            &slot.points,
            j as usize,
            seen,
            &mut slot.scratch,
        );
        slot.row.push((j, t));
    }
}

/// The row of a shot where nothing can hide anything (the plan's `occlusion: false`): every
/// receiver outside the patch gets the closed-form factor from its centre to the patch, which
/// is what the analytic transfer gives with full visibility, with no hemicube drawn.
fn closed_form_row(p: &Problem, pi: usize, slot: &mut Slot) {
    let mesh = p.mesh;
    let patch = &mesh.patches[pi];
    let own = patch.elements();
    slot.row.clear();
    for (j, e) in mesh.elements.iter().enumerate() {
        if own.contains(&j) {
            continue;
        }
        let f = point_to_outline(
            e.centroid,
            e.normal,
            mesh.outline(patch.outline),
            &mut slot.scratch,
        );
        if f > 0.0 {
            slot.row.push((j as u32, f));
        }
    }
}

/// What a shot's hemicube says of one receiver (averaged over its sample points): the form
/// factor of the pixels it shows, and of all the pixels it covers, hidden or not.
#[derive(Clone, Copy, Debug)]
struct Seen {
    visible: f64,
    covered: f64,
}

/// A receiver is resolved by the hemicube when its closed-form factor is worth at least this
/// many of the largest pixels (the top face's centre, `(2/N)² / π`; elsewhere pixels are
/// smaller, so the count is a floor). With 16 or more pixels its visible fraction is read off
/// its own pixels (visible over covered). A smaller receiver takes the ratio of its visible
/// pixels to its closed-form factor instead, which is right on average whether a pixel centre
/// happens to fall on it or not. The choice depends on geometry alone, never on the pixels
/// caught, so neither branch is biased by it.
const RESOLVED_PIXELS: f64 = 16.0;

/// `F(j → patch)` for receiver `j`, which the patch's hemicube at `points` sees as `seen`.
fn transfer(
    p: &Problem,
    params: &SolveParams,
    patch: &crate::mesh::Patch,
    points: &[(glam::DVec3, glam::DVec3)],
    j: usize,
    seen: Seen,
    scratch: &mut Vec<glam::DVec3>,
) -> f64 {
    let resolution = params.resolution;
    let e = &p.mesh.elements[j];
    let classical = seen.visible * patch.area / e.area;
    // A curved cluster, shooting or receiving, is not what its outline says where part of it
    // faces away: its closed forms would understate (or, in the ratio, overstate) the
    // transfer, so it takes the hemicube's own, which conserves the power shot.
    if params.transfer == Transfer::Hemicube || !e.flat || !patch.flat {
        return classical;
    }
    let closed_form: f64 = points
        .iter()
        .map(|&(x, n)| point_to_outline(x, n, p.mesh.outline(e.outline), scratch))
        .sum::<f64>()
        / points.len() as f64;
    if closed_form <= 0.0 {
        return classical;
    }
    let largest_pixel = 4.0 / (std::f64::consts::PI * (resolution * resolution) as f64);
    // A cluster's covered pixels are not all counted: culling skips the hidden faces of a
    // partly visible cluster whole, so only its closed form measures all of it.
    let resolved = closed_form >= RESOLVED_PIXELS * largest_pixel && p.mesh.is_single(j);
    let visible = if resolved && seen.covered > 0.0 {
        seen.visible / seen.covered
    } else {
        seen.visible / closed_form
    };
    visible * point_to_outline(e.centroid, e.normal, p.mesh.outline(patch.outline), scratch)
}

/// Shoots patch `pi`'s unshot radiosity to the receivers of its row `(j, F(j → pi))`.
///
/// With the analytic transfer each receiver gets what the closed form says at its centroid,
/// so the power received can differ from the power shot by the centroid rule's quadrature
/// error (±1% per shot in the closed cube at 4 elements per edge, cancelling over the room).
/// Both directions are booked: `escaped` for the shortfall, `excess` for the surplus.
fn distribute(
    p: &Problem,
    pi: usize,
    row: &[(u32, f64)],
    unshot: &mut [[f64; 3]],
    s: &mut Solution,
) {
    let mesh = p.mesh;
    let dl = std::mem::take(&mut unshot[pi]);
    let shot = mesh.patches[pi].area * sum3(dl);
    let mut received = 0.0;
    for &(j, g) in row {
        let j = j as usize;
        let e = &mesh.elements[j];
        let parent = e.patch as usize;
        let share = e.area / mesh.patches[parent].area;
        let rho = p.reflectance[j];
        // Grey scenes (one channel): channel 0's update is the others' too.
        for c in 0..p.channels {
            let dg = g * dl[c];
            let r = rho[c] * dg;
            let copies = if p.channels == 1 { 0..3 } else { c..c + 1 };
            for k in copies {
                s.irradiance[j][k] += std::f64::consts::PI * dg;
                s.radiosity[j][k] += r;
                unshot[parent][k] += r * share;
                received += dg * e.area;
                s.energy.absorbed += (dg - r) * e.area;
            }
        }
    }
    s.energy.escaped += (shot - received).max(0.0);
    s.energy.excess += (received - shot).max(0.0);
}
