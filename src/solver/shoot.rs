//! Progressive refinement (Cohen, Chen, Wallace and Greenberg 1988): the patch with the most
//! unshot power shoots through a hemicube at its centre (or several sample points); every
//! element it reaches receives `ΔB_j = ρ_j ΔB_i F_ji` and keeps what it reflects as its own
//! unshot radiosity, which its patch shoots next time (the patch's power is the sum over its
//! elements). Patches shoot, elements receive.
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
//!
//! Two cases the one point of a hemicube cannot stand for, found against the path-traced
//! reference of `tests/reference`: receivers whose plane cuts the shooting patch
//! ([`fine_receivers`]: element by element, with an exact segment for visibility), and
//! patches holding much of the light ([`HEAVY_SOURCE`]: 16 points).

use std::time::Instant;

use rayon::prelude::*;

use super::problem::Problem;
use super::samples::{patch_samples, rotation};
use super::transport::{Entry, Transport, ENTRY_BYTES};
use super::{Control, Solution};
use crate::bsp::{classify, Class, Plane};
use crate::geometry::point_to_outline;
use crate::hemicube::Frame;
use crate::params::{SolveParams, Transfer};
use crate::visibility::{Accum, Visibility, Workspaces};
use glam::DVec3;

/// Shots per patch when `max_shots` is not given (see [`shoot`]).
pub const DEFAULT_SHOTS_PER_PATCH: u64 = 1000;

fn sum3(v: [f64; 3]) -> f64 {
    v[0] + v[1] + v[2]
}

/// A point part way through a shooting solve where its caller decides whether it ends
/// there: when the unshot fraction first falls to `at` (and the solve is not of direct
/// light alone, which runs until nothing is unshot), `stop(mesh, solution so far)` is asked;
/// true ends the solve there, converged at that fraction, false shoots on to the tolerance
/// with everything shot so far (and every row kept) still in place.
pub struct Checkpoint<'a> {
    pub at: f64,
    pub stop: &'a mut dyn FnMut(&crate::mesh::Mesh, &Solution) -> bool,
}

/// Runs progressive refinement to a stop (tolerance, max_shots, time limit, cancel, or the
/// `checkpoint`'s).
pub fn shoot(
    p: &Problem,
    params: &SolveParams,
    workspaces: &Workspaces,
    control: &Control,
    start: Instant,
    checkpoint: Option<Checkpoint>,
) -> Solution {
    let mesh = p.mesh;
    let emitted = p.emitted_power();
    // Patches that emit (or reflect of the punctual lights) a large share of the light:
    // decided once, from the sources, so that the answer does not depend on the shot order.
    let heavy: Vec<bool> = mesh
        .patches
        .iter()
        .map(|pt| {
            let w = patch_power(mesh, pt, |k| p.emission[k]);
            // The margin keeps a patch at exactly the threshold (a hundred equal emitters) on
            // one side of it whatever the rounding of the emission's scale.
            params.transfer == Transfer::Analytic && w > HEAVY_SOURCE * (1.0 + 1e-9) * emitted
        })
        .collect();
    let keep = super::memory::rows_bytes(
        mesh.patches.len() as u64,
        mesh.elements.len() as u64,
        params,
    );
    let draw = |pi: usize, shot: u64, slot: &mut Slot| {
        workspaces.with_stage(|ws, acc, stage| {
            let hemicube = Hemicube { ws, acc, stage };
            row_coefficients(p, params, pi, shot, hemicube, slot, heavy[pi], Rows::Kept);
        });
    };
    shoot_with(
        p,
        params,
        control,
        start,
        RowSource::Draw { draw: &draw, keep },
        checkpoint,
    )
}

/// Where a shooting solve's rows come from.
pub(super) enum RowSource<'a> {
    /// Drawn by `draw(patch, shot number, slot)` into `slot.coefs` at a patch's first shot
    /// (the patch's unshot radiance taken into `slot` already), in parallel over a batch, and
    /// kept for its later shots while the kept rows' bytes stay within `keep`.
    Draw {
        draw: &'a (dyn Fn(usize, u64, &mut Slot) + Sync),
        keep: u64,
    },
    /// A kept transport's rows: applied one after the other (a few microseconds each).
    Transport(&'a Transport),
}

/// The most bytes of rows a shooting solve keeps ([`shoot_with`], and the memory estimate's
/// bound below it): each patch's row is drawn at its first shot and applied again at its
/// later ones (the geometry does not change between shots; only the unshot radiance does),
/// while they fit. 3–5 shots per patch is typical, so this saves most hemicubes; on the
/// Cornell box at `high` the rows of all 1,440 patches take 194 MiB.
pub const ROW_CACHE_BYTES: u64 = 512 << 20;

/// Progressive refinement with the rows of `source` (see [`shoot`] for `checkpoint`).
pub(super) fn shoot_with(
    p: &Problem,
    params: &SolveParams,
    control: &Control,
    start: Instant,
    source: RowSource,
    mut checkpoint: Option<Checkpoint>,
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
    let mut left = Unshot::new(p, &s);
    // One slot of reused buffers per patch of a batch: nothing is allocated per shot once
    // the first batch has sized them.
    let mut slots: Vec<Slot> = (0..params.batch).map(|_| Slot::default()).collect();
    let mut chosen = Vec::with_capacity(params.batch as usize);
    // The rows drawn and kept so far (with a transport, its own are used instead).
    let keep = match source {
        RowSource::Draw { keep, .. } => keep,
        RowSource::Transport(_) => 0,
    };
    let mut kept: Vec<Option<Box<[Entry]>>> = vec![None; mesh.patches.len()];
    let mut kept_bytes = 0u64;
    loop {
        let unshot_power: f64 = left.power.iter().sum();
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
        if let Some(c) = checkpoint
            .take_if(|c| !p.direct_only && s.unshot_fraction <= c.at && !control.cancelled())
        {
            left.finish(&mut s);
            if (c.stop)(mesh, &s) {
                s.stop = Some(super::StopReason::Converged);
                return s;
            }
        }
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
            left.finish(&mut s);
            return s;
        }
        let room = max_shots.map_or(u64::MAX, |m| m - s.shots);
        select(
            &left.power,
            (params.batch as u64).min(room) as usize,
            &mut chosen,
        );
        let first_shot = s.shots;
        let shared = &left;

        let one = |(k, (&pi, slot)): (usize, (&usize, &mut Slot))| {
            slot.take(mesh, pi, |k| shared.elements[k].unshot);
            slot.fresh = false;
            if let RowSource::Draw { draw, .. } = &source {
                if kept[pi].is_none() {
                    draw(pi, first_shot + k as u64, slot);
                    // Applied as they will be kept, so every shot of the patch uses one row.
                    for c in &mut slot.coefs {
                        c.2 = c.2 as f32 as f64;
                    }
                    slot.fresh = true;
                }
            }
        };
        if let RowSource::Draw { .. } = source {
            chosen
                .par_iter()
                .zip(slots.par_iter_mut())
                .enumerate()
                .for_each(one);
        } else {
            chosen
                .iter()
                .zip(slots.iter_mut())
                .enumerate()
                .for_each(one);
        }
        for (&pi, slot) in chosen.iter().zip(&slots) {
            match (&source, &kept[pi]) {
                (RowSource::Transport(t), _) => {
                    let (whole, fine) = t.row(pi);
                    // One transfer per receiver from the mean: nothing to gather.
                    let mean = slot.mean;
                    let whole = whole
                        .map(|(j, c)| (j, mean.map(|v| c * v)))
                        .filter(|(_, t)| t.iter().any(|&v| v > 0.0));
                    let transfers = whole.chain(slot.transfers(fine.iter().map(Entry::unpack)));
                    distribute(p, pi, slot, transfers, &mut left, &mut s);
                }
                (RowSource::Draw { .. }, Some(row)) => {
                    let transfers = slot.transfers(row.iter().map(Entry::unpack));
                    distribute(p, pi, slot, transfers, &mut left, &mut s);
                }
                (RowSource::Draw { .. }, None) => {
                    let transfers = slot.transfers(slot.coefs.iter().copied());
                    distribute(p, pi, slot, transfers, &mut left, &mut s);
                }
            }
        }
        for (&pi, slot) in chosen.iter().zip(&slots) {
            let bytes = (slot.coefs.len() * ENTRY_BYTES) as u64;
            if slot.fresh && kept_bytes + bytes <= keep {
                kept[pi] = Some(slot.coefs.iter().map(|&c| Entry::pack(c)).collect());
                kept_bytes += bytes;
            }
        }
        s.shots += chosen.len() as u64;
    }
}

/// One element's part of a shooting solve, side by side: a receiver's update reads and
/// writes all of it. Held apart (the solution's arrays, the reflectances, the elements) they
/// were six places to reach per receiver; side by side the hall's relight at `medium` went
/// from 0.085 to 0.077 s (at `high`, where it waits on the rows, packing this into one cache
/// line changed nothing).
#[derive(Clone, Copy)]
#[repr(align(64))]
struct Receiver {
    /// Its own share of what is unshot: what it received and reflected since its patch last
    /// shot.
    unshot: [f64; 3],
    radiosity: [f64; 3],
    irradiance: [f64; 3],
    reflectance: [f64; 3],
    area: f64,
    patch: u32,
}

/// What a shooting solve holds while it runs.
struct Unshot {
    elements: Vec<Receiver>,
    /// Per patch: `Σ A_k · ΔB_k` over its elements.
    power: Vec<f64>,
}

impl Unshot {
    /// All emission unshot, from the solution `s` starts with.
    fn new(p: &Problem, s: &Solution) -> Unshot {
        let elements: Vec<Receiver> = p
            .mesh
            .elements
            .iter()
            .enumerate()
            .map(|(k, e)| Receiver {
                unshot: p.emission[k],
                radiosity: s.radiosity[k],
                irradiance: s.irradiance[k],
                reflectance: p.reflectance[k],
                area: e.area,
                patch: e.patch,
            })
            .collect();
        let power = p
            .mesh
            .patches
            .iter()
            .map(|pt| patch_power(p.mesh, pt, |k| elements[k].unshot))
            .collect();
        Unshot { elements, power }
    }

    /// The radiosity and irradiance reached, into `s`.
    fn finish(&self, s: &mut Solution) {
        for (k, e) in self.elements.iter().enumerate() {
            s.radiosity[k] = e.radiosity;
            s.irradiance[k] = e.irradiance;
        }
    }
}

/// `Σ A_k (ΔB_k summed over channels)` over the elements of `patch`.
fn patch_power(
    mesh: &crate::mesh::Mesh,
    patch: &crate::mesh::Patch,
    unshot: impl Fn(usize) -> [f64; 3],
) -> f64 {
    patch
        .elements()
        .map(|k| mesh.elements[k].area * sum3(unshot(k)))
        .sum()
}

/// The `k` patches with the most unshot power (> 0), most first.
fn select(power: &[f64], k: usize, out: &mut Vec<usize>) {
    out.clear();
    for (i, &w) in power.iter().enumerate() {
        if w <= 0.0 {
            continue;
        }
        if out.len() < k {
            out.push(i);
        } else if w > power[out[k - 1]] {
            out[k - 1] = i;
        } else {
            continue;
        }
        // Keep `out` sorted by power, most first (k is small).
        let mut j = out.len() - 1;
        while j > 0 && power[out[j]] > power[out[j - 1]] {
            out.swap(j, j - 1);
            j -= 1;
        }
    }
}

/// Reused buffers for one shot.
#[derive(Default)]
pub(super) struct Slot {
    /// The shooting patch's elements' unshot radiance when the shot was taken (what
    /// [`distribute`] takes from them), and its area-weighted mean over the patch.
    dl: Vec<[f64; 3]>,
    mean: [f64; 3],
    /// The farthest outline point from the patch's centroid (set when a row is drawn).
    radius: f64,
    /// Hemicube positions and their normals: those a shot's row was drawn from, once it is.
    points: Vec<(glam::DVec3, glam::DVec3)>,
    /// Positions tried and dropped or kept while a row is drawn (see [`row_coefficients`]).
    outside: Vec<(glam::DVec3, glam::DVec3)>,
    scratch_points: Vec<(glam::DVec3, glam::DVec3)>,
    coverage: Vec<(u32, f64, f64)>,
    /// What each of several points a row was drawn from shows on its own, for the visible
    /// fractions of the receivers it resolves ([`transfer`]).
    shown: Shown,
    scratch: Vec<glam::DVec3>,
    stack: Vec<u32>,
    /// Receivers taken element by element ([`fine_receivers`]); the near ones' squared
    /// distances while they are chosen, then an element transfer's factors.
    fine: Vec<u32>,
    near: Vec<(f64, u32)>,
    /// The shot's transfers, linear in the patch's unshot radiance: `(receiver, source,
    /// coefficient)`, the receiver's `Σ F ΔB` growing by `coefficient × ΔB̄` (the patch's
    /// mean) when `source` is [`MEAN`], else by `coefficient × ΔB` of the patch's element
    /// `source` (its index within the patch). A receiver's entries are consecutive.
    pub(super) coefs: Vec<(u32, u32, f64)>,
    /// Whether `coefs` were made for this shot (and may be kept).
    fresh: bool,
}

impl Slot {
    /// Takes patch `pi`'s elements' unshot radiance (`unshot(element)`) as this shot's.
    pub(super) fn take(
        &mut self,
        mesh: &crate::mesh::Mesh,
        pi: usize,
        unshot: impl Fn(usize) -> [f64; 3],
    ) {
        let patch = &mesh.patches[pi];
        self.dl.clear();
        self.dl.extend(patch.elements().map(unshot));
        self.mean = [0.0; 3];
        for (k, d) in patch.elements().zip(&self.dl) {
            let a = mesh.elements[k].area / patch.area;
            for c in 0..3 {
                self.mean[c] += a * d[c];
            }
        }
    }
}

/// A patch whose sources (emission, and what it reflects of the punctual lights) are at
/// least this share of all the sources samples every shot at no fewer than [`HEAVY_SIDE`]²
/// points, with the analytic transfer. One point stands for the whole patch, and the
/// analytic transfer takes from it only which receivers it sees, trusting the closed form
/// for the rest: where the patch is large and partly hidden from what it lights (a sky panel
/// over a roof opening, whose centre sees more of the hall than its edges do), that one point
/// overstates the light, and the emitters' first shots carry most of it. Measured on the
/// hall at `medium` (`examples/against_reference.rs hall`): received power 15.6% above the
/// power shot with one point per shot, 4.7% with this rule, 4.1% with 16 points on every
/// shot at 6.5× the time (before a shot's points gave each receiver its visible fraction one
/// by one, [`transfer`]; since then the hall at `high` receives 2.1% above what it shoots).
/// Fixed per patch (not by a shot's power), so the order of the shots does not change the
/// answer.
const HEAVY_SOURCE: f64 = 0.01;
const HEAVY_SIDE: usize = 4;

/// The most points per side a heavy patch samples (256 points).
const MAX_HEAVY_SIDE: usize = 16;

/// Sample points per side of a heavy patch's shots: [`HEAVY_SIDE`], or as many as the patch
/// size is finest elements (`element_size` halved by each refinement the mesh went through),
/// up to [`MAX_HEAVY_SIDE`]. A heavy patch's points are where the penumbrae of its shadows
/// are sampled from, `side` steps across a penumbra as wide as the patch makes it, so the
/// steps stay within an element (the default `patch_size` is 4 × `element_size`: 4).
/// Measured on the Cornell box at `medium` (`examples/adaptive.rs`, per point against the
/// path-traced reference): elements of half the size, uniform, 4.35% RMS with 16 points,
/// 3.21% with 64; one refinement pass 3.44% with 16, 3.21% with 64.
pub(super) fn heavy_side(mesh: &crate::mesh::Mesh) -> usize {
    let depth = mesh.faces.iter().map(|f| f.leaf.depth).max().unwrap_or(0);
    let finest = mesh.params.element_size / f64::from(1u32 << depth);
    let patch = mesh.params.patch_size;
    if !(finest > 0.0 && patch > finest) {
        return HEAVY_SIDE;
    }
    // 1e-9: a patch size of exactly k elements (the defaults' 4) is k, not k + 1.
    let steps = (patch / finest * (1.0 - 1e-9)).ceil();
    (steps.min(MAX_HEAVY_SIDE as f64) as usize).max(HEAVY_SIDE)
}

/// The source index of a transfer from the patch's mean unshot radiance (see [`Slot`]).
pub(super) const MEAN: u32 = u32::MAX;

/// What a row of coefficients is for.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub(super) enum Rows {
    /// Kept for the patch's later shots: sample points move off the elements dark at its
    /// first shot (every element of the patch facing a cut receiver takes its closed form,
    /// lit or not, in both kinds: what is dark now may be lit later).
    Kept,
    /// From the geometry alone, whatever the unshot radiance, for a transport that is reused
    /// with other sources: no sample point moves off a dark element.
    Geometric,
}

/// A hemicube workspace, the row's accumulator, and one for a single hemicube
/// ([`crate::visibility::Workspaces::with_stage`]).
pub(super) struct Hemicube<'a> {
    pub ws: &'a mut dyn Visibility,
    pub acc: &'a mut Accum,
    pub stage: &'a mut Accum,
}

/// A hemicube where backs that belong to no receiver take more than this share of the form
/// factor it finds on any surface (backs and receivers, not the empty sky) stands inside a
/// solid: there the backs of the solid's faces fill all of it but for seams along the
/// contact, and outside a closed room (a slab's end through its wall) the room's backs fill
/// all it sees of the scene. In the open only single-sided geometry turned away shows its
/// back, and a point with most of what it sees behind such a back (under a single-sided table
/// top) has little light to shoot. A ratio of form factors: it decides nothing about scale.
const INSIDE_ABSORBED: f64 = 0.5;

/// The transfers of patch `pi`'s shot number `shot` as coefficients, in `slot.coefs` (the
/// patch taken into `slot` already), for `rows`.
///
/// A sample point inside a solid (part of a wall inside a slab that meets it, of a floor
/// under a crate standing on it: [`INSIDE_ABSORBED`]) sees nothing but the solid's backs, and
/// its share of the shot would be lost, though the patch's light is all in the part outside
/// (the part inside receives none). Its hemicube is dropped and the patch shoots from the
/// points outside. Where every point is inside, a finer stratification of the patch is
/// tried (twice the points per side, [`HEAVY_SIDE`] to [`MAX_HEAVY_SIDE`]), so that a patch
/// whose one point, its centroid, falls inside shoots from where it is lit; a patch wholly
/// inside shoots from its own points, as it would without the test. With `resample`, a row
/// drawn from one point that its element transfers disagree with is drawn again from four
/// ([`ROW_MISMATCH`]).
#[allow(clippy::too_many_arguments)]
pub(super) fn row_coefficients(
    p: &Problem,
    params: &SolveParams,
    pi: usize,
    shot: u64,
    hemicube: Hemicube<'_>,
    slot: &mut Slot,
    heavy: bool,
    rows: Rows,
) {
    let Hemicube { ws, acc, stage } = hemicube;
    let patch = &p.mesh.patches[pi];
    slot.coefs.clear();
    slot.fine.clear();
    slot.radius = p
        .mesh
        .outline(patch.outline)
        .flatten()
        .map(|q| q.distance(patch.centroid))
        .fold(0.0, f64::max);
    if p.closed_form {
        closed_form_row(p, pi, slot);
        return;
    }
    let mut side = (params.samples as f64).sqrt().round() as usize;
    if heavy {
        side = side.max(p.heavy_side);
    }
    draw_row(
        p,
        params,
        pi,
        shot,
        (&mut *ws, &mut *acc, &mut *stage),
        slot,
        side,
        rows,
    );
    if params.resample && side == 1 && disagrees(p, patch, slot) {
        draw_row(p, params, pi, shot, (ws, acc, stage), slot, 2, rows);
    }
}

/// With `resample`, a one-point row is drawn again from 2 × 2 points when its near
/// receivers' element transfers ([`element_transfer`], each element of the patch seen by
/// itself) and what its one hemicube drew of those receivers differ by more than this share
/// of the hemicube's whole row: the one point then stands where the patch's near geometry
/// looks other than from most of the patch, and what it shows of the far field (behind a
/// crate that a sliver of floor runs along, or across a gallery slab from a wall patch that
/// straddles it) is as unrepresentative. A ratio of form factors: it decides nothing by
/// scale. Measured against the path-traced reference (`examples/against_reference.rs`), the
/// hall lit by its sky at `high`, per node: 1.66% RMS → 1.43% (2% here; 5% left most rows
/// alone and gave 1.61%), the Cornell box at `high` unchanged (0.52% per surface), each at
/// 1.3–1.4× the time. At `medium` it made the hall worse (2.55% → 3.28%): its coarser
/// rows' shortfalls on patches that straddle occluders had been offsetting the surplus of
/// others. With the presets' `object_elements` since: `high` 1.38% → 1.10%, `medium`
/// 2.29% → 2.19% at twice the time, so the presets turn it on from `high`
/// (`params::Quality`).
const ROW_MISMATCH: f64 = 0.02;

/// Whether the row in `slot`, drawn from one point, disagrees with its element transfers by
/// more than [`ROW_MISMATCH`] (see there).
fn disagrees(p: &Problem, patch: &crate::mesh::Patch, slot: &Slot) -> bool {
    if slot.points.is_empty() || slot.fine.is_empty() {
        return false;
    }
    let mesh = p.mesh;
    let weight = 1.0 / slot.points.len() as f64;
    let drawn: f64 = slot.coverage.iter().map(|c| c.1).sum::<f64>() * weight;
    let near_drawn: f64 = slot
        .coverage
        .iter()
        .filter(|c| slot.fine.binary_search(&c.0).is_ok())
        .map(|c| c.1)
        .sum::<f64>()
        * weight;
    let near: f64 = slot
        .coefs
        .iter()
        .filter(|c| c.1 != MEAN)
        .map(|&(j, _, c)| c * mesh.elements[j as usize].area)
        .sum::<f64>()
        / patch.area;
    (near - near_drawn).abs() > ROW_MISMATCH * drawn
}

/// The row of [`row_coefficients`] drawn from `side`² points of the patch.
#[allow(clippy::too_many_arguments)]
fn draw_row(
    p: &Problem,
    params: &SolveParams,
    pi: usize,
    shot: u64,
    (ws, acc, stage): (&mut dyn Visibility, &mut Accum, &mut Accum),
    slot: &mut Slot,
    side: usize,
    rows: Rows,
) {
    let patch = &p.mesh.patches[pi];
    slot.coefs.clear();
    slot.fine.clear();
    patch_samples(p.mesh, pi, side, &mut slot.points);
    if rows == Rows::Kept {
        move_off_dark_elements(p.mesh, patch, &slot.dl, &slot.mean, &mut slot.points);
    }
    acc.set_coverage(true);
    stage.set_coverage(true);
    let vis = p.vis();
    // Only the analytic transfer from a flat patch reads what each point showed.
    let listed = params.transfer == Transfer::Analytic && patch.flat;
    let mut draw = |si: usize, (pt, normal): (DVec3, DVec3), into: &mut Accum| {
        let angle = if params.rotate {
            rotation(params.seed, shot, si)
        } else {
            crate::hemicube::GENERIC_TURN
        };
        let frame = Frame::new(pt - vis.centre, normal, angle);
        ws.form_factors(vis, &frame, into);
    };
    // Draws `points` (sample numbers from `first`), each into the stage first: kept in
    // `outside` and added to the row if it is outside every solid (or `all`). Where there
    // are several and they are `listed`, what each kept one shows is listed in `shown`, in
    // the order of `outside`.
    let mut draw_outside = |points: &[(DVec3, DVec3)],
                            first: usize,
                            all: bool,
                            outside: &mut Vec<_>,
                            shown: &mut Shown| {
        for (si, &point) in points.iter().enumerate() {
            draw(first + si, point, stage);
            let backs = stage.take_absorbed();
            if !all && backs > INSIDE_ABSORBED * (backs + stage.sum()) {
                stage.clear();
                continue;
            }
            if listed && points.len() > 1 {
                stage.move_into_listing(acc, &mut shown.entries);
                shown.ends.push(shown.entries.len());
            } else {
                stage.move_into(acc);
            }
            outside.push(point);
        }
    };
    let mut outside = std::mem::take(&mut slot.outside);
    outside.clear();
    let mut shown = std::mem::take(&mut slot.shown);
    shown.clear();
    draw_outside(&slot.points, 0, false, &mut outside, &mut shown);
    if outside.is_empty() && patch.element_count > 1 {
        // Every point is inside: a finer stratification of the patch, numbered after them.
        let mut finer = std::mem::take(&mut slot.scratch_points);
        patch_samples(
            p.mesh,
            pi,
            (2 * side).clamp(HEAVY_SIDE, MAX_HEAVY_SIDE),
            &mut finer,
        );
        if rows == Rows::Kept {
            move_off_dark_elements(p.mesh, patch, &slot.dl, &slot.mean, &mut finer);
        }
        draw_outside(&finer, slot.points.len(), false, &mut outside, &mut shown);
        slot.scratch_points = finer;
    }
    if outside.is_empty() {
        // Wholly inside: its own points, as drawn without the test.
        draw_outside(&slot.points, 0, true, &mut outside, &mut shown);
    }
    std::mem::swap(&mut slot.points, &mut outside);
    slot.outside = outside;
    slot.shown = shown;
    acc.drain_with_coverage(&mut slot.coverage);
    let weight = 1.0 / slot.points.len() as f64;
    if params.transfer == Transfer::Analytic && patch.flat && patch.element_count > 1 {
        fine_receivers(p, pi, slot);
    }
    for k in 0..slot.coverage.len() {
        let (j, f, covered) = slot.coverage[k];
        if slot.fine.binary_search(&j).is_ok() {
            continue;
        }
        let seen = Seen {
            visible: f * weight,
            covered: covered * weight,
        };
        let c = transfer(p, params, patch, slot, j as usize, seen);
        slot.coefs.push((j, MEAN, c));
    }
    for k in 0..slot.fine.len() {
        let j = slot.fine[k];
        element_transfer(p, patch, slot, j as usize);
    }
}

impl Slot {
    /// The shot's transfers from the row `coefs` (`(receiver, source, coefficient)`, a
    /// receiver's consecutive) and the unshot radiance taken: `(receiver, Σ_k F(receiver → k)
    /// ΔB_k)` per channel, the radiance the receiver's irradiance grows by over π; receivers
    /// with nothing to receive left out.
    fn transfers<I: Iterator<Item = (u32, u32, f64)>>(&self, coefs: I) -> Transfers<'_, I> {
        Transfers {
            dl: &self.dl,
            mean: self.mean,
            coefs: coefs.peekable(),
        }
    }
}

/// See [`Slot::transfers`].
struct Transfers<'a, I: Iterator> {
    dl: &'a [[f64; 3]],
    mean: [f64; 3],
    coefs: std::iter::Peekable<I>,
}

impl<I: Iterator<Item = (u32, u32, f64)>> Iterator for Transfers<'_, I> {
    type Item = (u32, [f64; 3]);

    fn next(&mut self) -> Option<(u32, [f64; 3])> {
        loop {
            let (j, source, c) = self.coefs.next()?;
            let radiance = |source: u32| {
                if source == MEAN {
                    self.mean
                } else {
                    self.dl[source as usize]
                }
            };
            let mut t = radiance(source).map(|v| c * v);
            while let Some(&(k, source, c)) = self.coefs.peek() {
                if k != j {
                    break;
                }
                let d = radiance(source);
                for ch in 0..3 {
                    t[ch] += c * d[ch];
                }
                self.coefs.next();
            }
            if t.iter().any(|&v| v > 0.0) {
                return Some((j, t));
            }
        }
    }
}

/// The receivers of patch `pi` taken element by element ([`element_transfer`]), in
/// `slot.fine` (ascending): those whose plane cuts through the patch, and those near it.
///
/// The hemicube sees a receiver whose plane cuts the patch from one side of that plane only,
/// while part of the patch lies on the other: from behind, it sees nothing of a receiver
/// that part of the patch lights (a floor patch whose centre lies beside a block, or under
/// it, behind the plane of the block's side, which the floor around the block's foot
/// lights); from the front, it sees all of the receiver and credits it with the whole patch.
/// Measured on the Cornell box at `medium` against the path-traced reference: the block
/// sides were 5–11% too dark, and are within 5% (most within 2.5%) with these receivers
/// taken element by element.
///
/// A receiver within [`NEAR_RADII`] of the patch's radius sees the patch under a wide angle,
/// so which of its elements it sees, and what each holds, matters: the link refinement of
/// hierarchical radiosity (Hanrahan, Salzman and Aupperle 1991), with the patch's elements
/// as the finer level. Measured against the path-traced reference
/// (`examples/against_reference.rs`): `crate_by_pillar`'s crate side between the pillar
/// and the floor −37% → 0%; the hall lit by its sky, per node, 4.6% → 2.7% RMS at `medium`
/// and 2.4% → 1.1% at `high`; the Cornell box, per surface, 1.8% → 1.25% at `medium` and
/// 0.99% → 0.77% at `high`. The near receivers are the nearest first, within
/// [`NEAR_BUDGET`] element transfers per patch.
fn fine_receivers(p: &Problem, pi: usize, slot: &mut Slot) {
    let mesh = p.mesh;
    let patch = &mesh.patches[pi];
    let own = patch.elements();
    // "In a plane" within 1e-9 of the patch's radius: relative, so unit-free, and far above
    // the rounding of the plane distances (~1e-16 of the coordinates, which the scene's
    // centring keeps within a few radii' worth of the scene).
    let tol = 1e-9 * slot.radius;
    let near2 = (NEAR_RADII * slot.radius).powi(2);
    let cuts = |e: &crate::mesh::Element| {
        let plane = Plane {
            normal: e.normal,
            offset: e.normal.dot(e.centroid),
        };
        classify(mesh.outline(patch.outline).flatten(), &plane, tol) == Class::Spanning
    };
    slot.near.clear();
    for (j, e) in mesh.elements.iter().enumerate() {
        if own.contains(&j) || !e.flat {
            continue;
        }
        // Behind the patch's plane, nothing of the patch reaches it.
        if (e.centroid - patch.centroid).dot(patch.normal) <= tol {
            continue;
        }
        let d2 = e.centroid.distance_squared(patch.centroid);
        if d2 < near2 {
            slot.near.push((d2, j as u32));
            continue;
        }
        // A plane farther from the centroid than the radius cannot cut the patch.
        if (patch.centroid - e.centroid).dot(e.normal).abs() < slot.radius && cuts(e) {
            slot.fine.push(j as u32);
        }
    }
    let most = (NEAR_BUDGET / patch.element_count as usize).max(1);
    if slot.near.len() > most {
        slot.near
            .select_nth_unstable_by(most, |a, b| a.0.total_cmp(&b.0));
        // The farther ones keep the patch as a whole, unless their plane cuts it.
        for &(_, j) in &slot.near[most..] {
            if cuts(&mesh.elements[j as usize]) {
                slot.fine.push(j);
            }
        }
        slot.near.truncate(most);
    }
    slot.fine.extend(slot.near.iter().map(|&(_, j)| j));
    slot.fine.sort_unstable();
}

/// A receiver nearer to the shooting patch's centroid than this many of the patch's radii
/// takes the patch element by element ([`fine_receivers`]): the patch then subtends more
/// than about 50° from it. 1 and 1.5 were measured too (the hall at `high`, per node: 1.60%
/// and 1.45% RMS against 1.39% at 2, before the factors were scaled to the patch's closed
/// form), at about the same time.
const NEAR_RADII: f64 = 2.0;

/// The most element transfers a patch's near receivers take ([`fine_receivers`]): with the
/// presets' 16 elements per patch, 4,096 near receivers (more than any preset's patch has),
/// while a patch of thousands of elements (a `patch_size` far above the `element_size`)
/// refines only its nearest receivers instead of costing elements × receivers segment
/// tests and row entries.
pub(super) const NEAR_BUDGET: usize = 1 << 16;

/// Beyond this many times the square root of its area, an element's form factor is the
/// differential one, `cos θ_j cos θ_k A_k / (π r²)`: within 1% of the closed form there (the
/// element subtends under 15°), at a tenth of its cost.
const FAR_ELEMENT: f64 = 4.0;

/// `Σ_k v_k F(j → k) ΔB_k` over the shooting patch's elements `k` in front of receiver `j`
/// and facing it, pushed per element: each element weighted by its own unshot radiance and
/// seen or hidden by itself, `v_k` being the exact visibility, through the BSP tree, of the
/// segment from `k`'s anchor to `j`'s centroid (their own polygons skipped against rounding
/// at the ends). For receivers whose plane cuts the patch ([`fine_receivers`]) and those
/// near it ([`NEAR_RADII`]): the hemicube sees the patch from one point, and a near receiver
/// sees different parts of it differently (a crate's side sees the floor on its own side of
/// the crate, and the hemicube may stand on the other). One segment for all the elements, as
/// this took before, left a crate's side between a column and the floor with nothing where
/// the segment met the column (the hall's `crate_0`, 35–50% dark on two sides).
fn element_transfer(p: &Problem, patch: &crate::mesh::Patch, slot: &mut Slot, j: usize) {
    let mesh = p.mesh;
    let e = &mesh.elements[j];
    let vis = p.vis();
    let (jl, jc) = p.spans[j];
    let first = patch.first_element as usize;
    // Each facing element's factor, closed or differential, in `slot.near` (free once the
    // receivers are chosen): (factor, element within the patch).
    slot.near.clear();
    let mut sum = 0.0;
    for k in patch.elements() {
        let ek = &mesh.elements[k];
        let r = ek.anchor - e.centroid;
        if r.dot(ek.normal) >= 0.0 || r.dot(e.normal) <= 0.0 {
            continue;
        }
        let r2 = r.length_squared();
        let f = if r2 > FAR_ELEMENT * FAR_ELEMENT * ek.area {
            e.normal.dot(r) * -ek.normal.dot(r) * ek.area / (std::f64::consts::PI * r2 * r2)
        } else {
            point_to_outline(
                e.centroid,
                e.normal,
                mesh.outline(ek.outline),
                &mut slot.scratch,
            )
        };
        if f > 0.0 {
            sum += f;
            slot.near.push((f, (k - first) as u32));
        }
    }
    if sum <= 0.0 {
        return;
    }
    // Scaled to the closed form to the whole patch, which the elements' outlines tile: where
    // nothing hides anything the transfer is the patch's exactly, whatever the differential
    // factors' error (up to 1% each; unscaled, the closed cube's rows moved by 4e-3).
    let whole = point_to_outline(
        e.centroid,
        e.normal,
        mesh.outline(patch.outline),
        &mut slot.scratch,
    );
    let scale = whole / sum;
    for i in 0..slot.near.len() {
        let (f, k) = slot.near[i];
        let (kl, kc) = p.spans[first + k as usize];
        let own = |s: u32| (s >= kl && s - kl < kc) || (s >= jl && s - jl < jc);
        let from = mesh.elements[first + k as usize].anchor - vis.centre;
        if !vis
            .bsp
            .segment_blocked(from, e.centroid - vis.centre, own, &mut slot.stack)
        {
            slot.coefs.push((j as u32, k, f * scale));
        }
    }
}

/// A sample point whose nearest element has (next to) no unshot radiance is moved to the
/// centroid (anchor) of the nearest element that has some: a patch part of which lies under
/// a block standing on it, or in a shadow, shoots from where its power is, never from inside
/// the solid, whose hemicube would see only the solid's back faces and lose the shot.
/// "Next to none" is below 1e-6 of the patch's mean: relative, so unit-free, and far below
/// any radiance a lit element holds.
fn move_off_dark_elements(
    mesh: &crate::mesh::Mesh,
    patch: &crate::mesh::Patch,
    dl: &[[f64; 3]],
    mean: &[f64; 3],
    points: &mut [(glam::DVec3, glam::DVec3)],
) {
    if patch.element_count < 2 {
        return;
    }
    let dark = 1e-6 * sum3(*mean);
    let first = patch.first_element as usize;
    let nearest = |x: glam::DVec3, lit_only: bool| {
        (0..dl.len())
            .filter(|&k| !lit_only || sum3(dl[k]) > dark)
            .min_by(|&a, &b| {
                let d = |k: usize| mesh.elements[first + k].centroid.distance_squared(x);
                d(a).total_cmp(&d(b))
            })
    };
    for pt in points.iter_mut() {
        let Some(k) = nearest(pt.0, false) else {
            continue;
        };
        if sum3(dl[k]) > dark {
            continue;
        }
        if let Some(k) = nearest(pt.0, true) {
            let e = &mesh.elements[first + k];
            *pt = (e.anchor, e.anchor_normal);
        }
    }
}

/// The row of a shot where nothing can hide anything (the plan's `occlusion: false`): every
/// receiver outside the patch gets the closed-form factor from its centre to the patch, which
/// is what the analytic transfer gives with full visibility, with no hemicube drawn.
fn closed_form_row(p: &Problem, pi: usize, slot: &mut Slot) {
    let mesh = p.mesh;
    let patch = &mesh.patches[pi];
    let own = patch.elements();
    for j in 0..mesh.elements.len() {
        if own.contains(&j) {
            continue;
        }
        let c = incident(mesh, patch, slot, j, 1.0);
        if c > 0.0 {
            slot.coefs.push((j as u32, MEAN, c));
        }
    }
}

/// `F(j → patch)` times `visible` (the fraction of the patch receiver `j` sees): the closed
/// form to the whole patch, the coefficient of its mean unshot radiance.
///
/// Taken at the receiver's centroid for every shooter alike (here and as the total of the
/// element transfers, [`element_transfer`]), so a receiver's factors to all the patches
/// around it sum to exactly what its centroid sees (1 in a closed room): a uniform closed
/// room comes out exact whatever the elements. What the centroid rule does not keep is a
/// row's sum, the power one shot delivers (±1% per patch in the closed cube at 4 elements
/// per edge). Tried on 2026-12-24 and left out, each against the path tracer and the closed
/// cube of `tests/solve.rs`:
/// - more points on receivers near the shooter only (4 or 16 per triangle by distance): a
///   receiver then takes near and far shooters at different points, its factors no longer
///   sum to 1, and the cube at ρ = 0.9 comes out 1.2% dark;
/// - 4 points on every single-loop receiver, for every shooter (and as the element
///   transfers' total): the cube stays exact, the sky-lit hall at `high` goes from 1.66% to
///   1.56% per node and the Cornell box at `medium` from 0.71% to 0.74% per surface, at
///   1.5–2× the time;
/// - each shot's closed forms capped at what its hemicube drew: the hall 1.29%, but
///   clipping the rows' errors on one side darkens the cube (ρ = 0.9: −1.1%) and the Cornell
///   box (`medium` 0.85%); scaled to the hemicube's row sum both ways: the hall 1.83%, the
///   Cornell box at `high` 0.52% → 0.66%.
///
/// The hall's surplus (1.4% of the emitted power delivered beyond what was shot) is not in
/// the receivers taken whole: on a shaft wall's patch beside the sky panel, which books 3%
/// more than it shoots, those give 0.4709 of its power against the hemicube's 0.4714; it is
/// in the near receivers' element transfers.
fn incident(
    mesh: &crate::mesh::Mesh,
    patch: &crate::mesh::Patch,
    slot: &mut Slot,
    j: usize,
    visible: f64,
) -> f64 {
    let e = &mesh.elements[j];
    let f = point_to_outline(
        e.centroid,
        e.normal,
        mesh.outline(patch.outline),
        &mut slot.scratch,
    );
    visible * f
}

/// What each of a row's points showed on its own: `(receiver, visible, covered)` of the
/// receivers with some visible part, by receiver, point after point; point `i`'s end at
/// `ends[i]`.
#[derive(Default)]
struct Shown {
    entries: Vec<(u32, f64, f64)>,
    ends: Vec<usize>,
}

impl Shown {
    fn clear(&mut self) {
        self.entries.clear();
        self.ends.clear();
    }

    /// The fraction of receiver `j` that point `i` sees: 0 where it shows none of it.
    fn fraction(&self, i: usize, j: u32) -> f64 {
        let start = if i == 0 { 0 } else { self.ends[i - 1] };
        let point = &self.entries[start..self.ends[i]];
        match point.binary_search_by_key(&j, |e| e.0) {
            Ok(k) if point[k].2 > 0.0 => point[k].1 / point[k].2,
            _ => 0.0,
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
/// smaller, so the count is a floor), from each sample point on average. With 16 or more
/// pixels its visible fraction is read off its own pixels: each point's visible over covered,
/// the points weighted by their closed forms to it ([`Shown`]). A smaller receiver takes the ratio of its visible
/// pixels to its closed-form factor instead, which is right on average whether a pixel centre
/// happens to fall on it or not. The choice depends on geometry alone, never on the pixels
/// caught, so neither branch is biased by it.
const RESOLVED_PIXELS: f64 = 16.0;

/// The coefficient of the patch's mean unshot radiance in receiver `j`'s `Σ F(j → k) ΔB_k`,
/// which the patch's hemicube at `slot.points` sees as `seen`.
fn transfer(
    p: &Problem,
    params: &SolveParams,
    patch: &crate::mesh::Patch,
    slot: &mut Slot,
    j: usize,
    seen: Seen,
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
    // A cluster's covered pixels are not all counted: culling skips the hidden faces of a
    // partly visible cluster whole, so only its closed form measures all of it.
    let single = p.mesh.is_single(j);
    // Each point's visible fraction of the receiver, weighted by its closed form. Culling
    // skips a receiver wholly hidden from a point, covered pixels and all, so the points'
    // sums of covered pixels would leave those points out and overstate the fraction (a sky
    // panel's points under a shaft's wall: 2.3% more power received than shot). One point's
    // fraction is the row's own.
    let points = slot.points.len();
    let fraction = |i: usize| match points {
        1 if seen.covered > 0.0 => seen.visible / seen.covered,
        1 => 0.0,
        _ => slot.shown.fraction(i, j as u32),
    };
    let (mut closed_form, mut shown) = (0.0, 0.0);
    for (i, &(x, n)) in slot.points.iter().enumerate() {
        let f = point_to_outline(x, n, p.mesh.outline(e.outline), &mut slot.scratch);
        closed_form += f;
        if single && f > 0.0 {
            shown += f * fraction(i);
        }
    }
    if closed_form <= 0.0 {
        return classical;
    }
    let mean = closed_form / points as f64;
    let largest_pixel = 4.0 / (std::f64::consts::PI * (resolution * resolution) as f64);
    let visible = if single && mean >= RESOLVED_PIXELS * largest_pixel {
        shown / closed_form
    } else {
        seen.visible / mean
    };
    incident(p.mesh, patch, slot, j, visible)
}

/// Shoots patch `pi`'s unshot radiosity as the shot in `slot` took it to the receivers of its
/// `transfers` ([`Slot::transfers`]).
///
/// With the analytic transfer each receiver gets what the closed form says at its centroid,
/// so the power received can differ from the power shot by the centroid rule's quadrature
/// error (±1% per shot in the closed cube at 4 elements per edge, cancelling over the room).
/// Both directions are booked: `escaped` for the shortfall, `excess` for the surplus.
fn distribute(
    p: &Problem,
    pi: usize,
    slot: &Slot,
    transfers: impl Iterator<Item = (u32, [f64; 3])>,
    left: &mut Unshot,
    s: &mut Solution,
) {
    let mesh = p.mesh;
    let patch = &mesh.patches[pi];
    // What the shot took; what the patch received from shots of the same batch stays.
    let mut shot = 0.0;
    for (k, d) in patch.elements().zip(&slot.dl) {
        shot += mesh.elements[k].area * sum3(*d);
        for c in 0..3 {
            let u = &mut left.elements[k].unshot[c];
            *u = (*u - d[c]).max(0.0);
        }
    }
    left.power[pi] = patch_power(mesh, patch, |k| left.elements[k].unshot);
    let mut received = 0.0;
    let grey = p.channels == 1;
    for (j, dg) in transfers {
        let j = j as usize;
        let e = &mut left.elements[j];
        let mut rho = e.reflectance;
        // Grey scenes (the plan's one channel): channel 0's update is the others' too.
        let dg = if grey {
            rho = [rho[0]; 3];
            [dg[0]; 3]
        } else {
            dg
        };
        let r: [f64; 3] = std::array::from_fn(|c| rho[c] * dg[c]);
        for c in 0..3 {
            e.irradiance[c] += std::f64::consts::PI * dg[c];
            e.radiosity[c] += r[c];
            e.unshot[c] += r[c];
        }
        let reflected = r[0] + r[1] + r[2];
        let incident = dg[0] + dg[1] + dg[2];
        received += incident * e.area;
        s.energy.absorbed += (incident - reflected) * e.area;
        let (area, owner) = (e.area, e.patch as usize);
        left.power[owner] += reflected * area;
    }
    s.energy.escaped += (shot - received).max(0.0);
    s.energy.excess += (received - shot).max(0.0);
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::mesh::{subdivide, MeshParams};
    use crate::scene::{import, ImportLimits};

    #[test]
    fn a_sample_on_a_dark_element_moves_to_the_nearest_lit_one() {
        let glb = crate::scenes::parallel_squares(1.0).to_glb();
        let scene = import(&glb, &ImportLimits::default()).unwrap();
        let params = MeshParams::resolve(Some(0.25), Some(1.5), 1.0).unwrap();
        let mesh = subdivide(&scene, &params).unwrap();
        let patch = mesh
            .patches
            .iter()
            .find(|p| p.element_count >= 4)
            .expect("a patch of several elements");
        let (first, n) = (patch.first_element as usize, patch.element_count as usize);
        // Only the last element holds unshot light.
        let mut dl = vec![[0.0; 3]; n];
        dl[n - 1] = [2.0, 1.0, 0.5];
        let mean = dl[n - 1].map(|v| v * mesh.elements[first + n - 1].area / patch.area);
        let on = |k: usize| (mesh.elements[first + k].centroid, patch.normal);
        let mut points = vec![on(0), on(n - 1)];
        move_off_dark_elements(&mesh, patch, &dl, &mean, &mut points);
        let lit = &mesh.elements[first + n - 1];
        assert_eq!(
            points[0],
            (lit.anchor, lit.anchor_normal),
            "moved off the dark one"
        );
        assert_eq!(points[1], on(n - 1), "a point on the lit element stays");
        // Light everywhere: nothing moves.
        let dl = vec![[1.0; 3]; n];
        let mut points = vec![on(0)];
        move_off_dark_elements(&mesh, patch, &dl, &[1.0; 3], &mut points);
        assert_eq!(points, vec![on(0)]);
    }
}
