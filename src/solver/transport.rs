//! A kept transport: every patch's row once, from the geometry alone, and each punctual
//! light's direct factor per element. Radiosity is linear in the sources, so once these are
//! known any new set of emissions and light intensities is a solve without a hemicube or a
//! BSP tree: a relight.
//!
//! A bake with `keep_transport` solves with the rows it keeps (so a relight of it with the
//! same sources gives the same answer): each patch's hemicube is drawn once, at the patch's
//! sample points, turned by a seeded angle per patch, and every emission-dependent refinement
//! of the plain shooting is left out (a heavy source's 16 points, sample points moved off
//! the elements dark at a patch's first shot), since a relight may light the scene
//! otherwise.

use std::time::Instant;

use rayon::prelude::*;

use super::problem::Problem;
use super::shoot::{row_coefficients, RowSource, Rows, Slot, MEAN};
use super::{Control, Solution};
use crate::params::SolveParams;
use crate::visibility::Workspaces;

/// One transfer of a kept row: `receiver`'s `Σ F ΔB` grows by `coefficient × ΔB̄` of the
/// patch (`source` = [`MEAN`]) or by `coefficient × ΔB` of the patch's element `source`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Entry {
    pub receiver: u32,
    pub source: u32,
    pub coefficient: f32,
}

/// Bytes of one entry, in memory and on disk.
pub const ENTRY_BYTES: usize = 12;

impl Entry {
    pub(super) fn pack((receiver, source, c): (u32, u32, f64)) -> Entry {
        Entry {
            receiver,
            source,
            coefficient: c as f32,
        }
    }

    pub(super) fn unpack(&self) -> (u32, u32, f64) {
        (self.receiver, self.source, self.coefficient as f64)
    }
}

#[derive(Clone, Debug, PartialEq)]
pub struct Transport {
    pub elements: u32,
    pub patches: u32,
    /// Patch `p`'s entries are `entries[offsets[p]..offsets[p + 1]]`.
    pub offsets: Vec<u64>,
    pub entries: Vec<Entry>,
    /// The punctual lights' factors ([`super::light_factors`]): `lights` per element.
    pub lights: u32,
    pub light_factors: Vec<f64>,
}

impl Transport {
    /// Bytes held: what the status reports and the estimate bounds.
    pub fn bytes(&self) -> u64 {
        (self.offsets.len() * 8 + self.entries.len() * ENTRY_BYTES + self.light_factors.len() * 8)
            as u64
    }

    /// [`bytes`](Self::bytes) of a transport of `patches` rows of at most `per_row` entries
    /// each, and of `elements × lights` light factors: what the memory estimate charges.
    pub fn estimate_bytes(patches: u64, per_row: u64, elements: u64, lights: u64) -> u64 {
        let rows = patches
            .saturating_mul(per_row)
            .saturating_mul(ENTRY_BYTES as u64);
        ((patches + 1) * 8)
            .saturating_add(rows)
            .saturating_add(elements.saturating_mul(lights).saturating_mul(8))
    }

    /// Patch `pi`'s row.
    pub(super) fn row(&self, pi: usize) -> &[Entry] {
        &self.entries[self.offsets[pi] as usize..self.offsets[pi + 1] as usize]
    }

    /// Checks that this transport fits a mesh: the counts, every receiver an element, every
    /// source the patch's mean or one of its elements, offsets in order. What a decoded file
    /// must pass before it is used.
    pub fn check(&self, mesh: &crate::mesh::Mesh, lights: usize) -> Result<(), String> {
        if self.elements as usize != mesh.elements.len()
            || self.patches as usize != mesh.patches.len()
        {
            return Err(format!(
                "the transport is of {} elements in {} patches, the scene meshes to {} in {}",
                self.elements,
                self.patches,
                mesh.elements.len(),
                mesh.patches.len()
            ));
        }
        if self.lights as usize != lights
            || self.light_factors.len() != lights * mesh.elements.len()
        {
            return Err(format!(
                "the transport holds {} punctual lights, the scene has {lights}",
                self.lights
            ));
        }
        if self.offsets.len() != mesh.patches.len() + 1
            || self.offsets[0] != 0
            || self.offsets.windows(2).any(|w| w[0] > w[1])
            || *self.offsets.last().unwrap_or(&0) != self.entries.len() as u64
        {
            return Err("the transport's row offsets are out of order".into());
        }
        for (pi, patch) in mesh.patches.iter().enumerate() {
            let (a, b) = (self.offsets[pi] as usize, self.offsets[pi + 1] as usize);
            for e in &self.entries[a..b] {
                if e.receiver >= self.elements
                    || (e.source != MEAN && e.source >= patch.element_count)
                    || !e.coefficient.is_finite()
                    || e.coefficient < 0.0
                {
                    return Err(format!("patch {pi}'s row holds an entry out of range"));
                }
            }
        }
        if self
            .light_factors
            .iter()
            .any(|g| !(g.is_finite() && *g >= 0.0))
        {
            return Err("the transport's light factors are not all finite and ≥ 0".into());
        }
        Ok(())
    }

    /// The little-endian file form: `HBTRANS1`, elements, patches, lights (u32), the entry
    /// count (u64), the offsets (u64), the entries (u32, u32, f32) and the light factors (f64).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.bytes() as usize + 32);
        out.extend_from_slice(MAGIC);
        for v in [self.elements, self.patches, self.lights] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        out.extend_from_slice(&(self.entries.len() as u64).to_le_bytes());
        for o in &self.offsets {
            out.extend_from_slice(&o.to_le_bytes());
        }
        for e in &self.entries {
            out.extend_from_slice(&e.receiver.to_le_bytes());
            out.extend_from_slice(&e.source.to_le_bytes());
            out.extend_from_slice(&e.coefficient.to_le_bytes());
        }
        for g in &self.light_factors {
            out.extend_from_slice(&g.to_le_bytes());
        }
        out
    }

    /// Reads [`to_bytes`](Self::to_bytes)' form, sizes checked against the bytes there are
    /// before anything is allocated; [`check`](Self::check) it against the mesh before use.
    pub fn from_bytes(bytes: &[u8]) -> Result<Transport, String> {
        let bad = || "not a hemibake transport (or a damaged one)".to_string();
        let rest = bytes.strip_prefix(MAGIC).ok_or_else(bad)?;
        let mut r = Reader(rest);
        let (elements, patches, lights) = (r.u32()?, r.u32()?, r.u32()?);
        let count = r.u64()?;
        let need = (patches as u128 + 1) * 8
            + count as u128 * ENTRY_BYTES as u128
            + elements as u128 * lights as u128 * 8;
        if need != r.0.len() as u128 {
            return Err(bad());
        }
        let offsets = (0..=patches).map(|_| r.u64()).collect::<Result<_, _>>()?;
        let entries = (0..count)
            .map(|_| {
                Ok(Entry {
                    receiver: r.u32()?,
                    source: r.u32()?,
                    coefficient: f32::from_bits(r.u32()?),
                })
            })
            .collect::<Result<_, String>>()?;
        let light_factors = (0..elements as u64 * lights as u64)
            .map(|_| r.u64().map(f64::from_bits))
            .collect::<Result<_, _>>()?;
        Ok(Transport {
            elements,
            patches,
            offsets,
            entries,
            lights,
            light_factors,
        })
    }
}

const MAGIC: &[u8; 8] = b"HBTRANS1";

struct Reader<'a>(&'a [u8]);

impl Reader<'_> {
    fn take<const N: usize>(&mut self) -> Result<[u8; N], String> {
        let (head, rest) = self
            .0
            .split_first_chunk::<N>()
            .ok_or_else(|| "the transport ends early".to_string())?;
        self.0 = rest;
        Ok(*head)
    }
    fn u32(&mut self) -> Result<u32, String> {
        self.take::<4>().map(u32::from_le_bytes)
    }
    fn u64(&mut self) -> Result<u64, String> {
        self.take::<8>().map(u64::from_le_bytes)
    }
}

/// Patches drawn between two looks at the cancel flag and the progress.
const CHUNK: usize = 64;

/// Every patch's row from the geometry alone, in parallel over patches (each hemicube turned
/// by the angle of "shot" number = the patch's index); `None` when cancelled. The light
/// factors are the problem's.
pub(super) fn build(
    p: &Problem,
    params: &SolveParams,
    workspaces: &Workspaces,
    light_factors: Vec<f64>,
    lights: usize,
    control: &Control,
    start: Instant,
) -> Option<Transport> {
    let mesh = p.mesh;
    let n = mesh.patches.len();
    let mut offsets = Vec::with_capacity(n + 1);
    offsets.push(0u64);
    let mut entries: Vec<Entry> = Vec::new();
    for first in (0..n).step_by(CHUNK) {
        if control.cancelled() {
            return None;
        }
        let rows: Vec<Vec<Entry>> = (first..(first + CHUNK).min(n))
            .into_par_iter()
            .map_init(Slot::default, |slot, pi| {
                workspaces.with(|ws, acc| {
                    slot.take(mesh, pi, &p.emission);
                    let rows = Rows::Geometric;
                    row_coefficients(p, params, pi, pi as u64, ws, acc, slot, false, rows);
                    slot.coefs.iter().map(|&c| Entry::pack(c)).collect()
                })
            })
            .collect();
        for row in rows {
            entries.extend(row);
            offsets.push(entries.len() as u64);
        }
        control.progress.update(
            offsets.len() as u64 - 1,
            1.0,
            start.elapsed().as_millis() as u64,
        );
    }
    Some(Transport {
        elements: mesh.elements.len() as u32,
        patches: n as u32,
        offsets,
        entries,
        lights: lights as u32,
        light_factors,
    })
}

/// Progressive refinement on the kept rows: [`super::shoot::shoot`] with no hemicube.
pub(super) fn solve(
    p: &Problem,
    params: &SolveParams,
    transport: &Transport,
    control: &Control,
    start: Instant,
) -> Solution {
    super::shoot::shoot_with(p, params, control, start, RowSource::Transport(transport))
}
