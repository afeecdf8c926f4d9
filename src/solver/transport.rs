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
use super::shoot::{row_coefficients, Hemicube, RowSource, Rows, Slot, MEAN};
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

/// Bytes of one entry, in memory and on disk (of a transfer from the patch's mean, which
/// most are, 8: see [`Transport`]).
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

/// A transfer from the patch's mean unshot radiance ([`Entry`] with `source` = [`MEAN`]).
#[derive(Clone, Copy, Debug, PartialEq)]
struct Whole {
    receiver: u32,
    coefficient: f32,
}

/// One kind of entry of every row: patch `p`'s are `items[offsets[p]..offsets[p + 1]]`.
#[derive(Clone, Debug, PartialEq)]
struct Part<T> {
    offsets: Vec<u64>,
    items: Vec<T>,
}

impl<T> Part<T> {
    fn new(patches: usize) -> Part<T> {
        let mut offsets = Vec::with_capacity(patches + 1);
        offsets.push(0);
        Part {
            offsets,
            items: Vec::new(),
        }
    }

    fn push_row(&mut self, row: impl IntoIterator<Item = T>) {
        self.items.extend(row);
        self.offsets.push(self.items.len() as u64);
    }

    fn row(&self, pi: usize) -> &[T] {
        &self.items[self.offsets[pi] as usize..self.offsets[pi + 1] as usize]
    }

    /// Offsets for `patches` rows, ascending, ending at the item count.
    fn ordered(&self, patches: usize) -> bool {
        self.offsets.len() == patches + 1
            && self.offsets[0] == 0
            && self.offsets.windows(2).all(|w| w[0] <= w[1])
            && self.offsets[patches] == self.items.len() as u64
    }
}

/// Its parts agree with each other (every receiver an element, every source the patch's mean
/// or one of its elements, offsets in order): by construction when a solve builds it, checked
/// when it is decoded. So a transport in hand is whole, and using one costs no pass over its
/// entries; [`check`](Transport::check) says whether it fits a mesh.
///
/// A row is its transfers from the patch's mean (receivers its hemicube saw), then those from
/// single elements of the patch (receivers whose plane cuts it), as the shot makes them; the
/// first kind, most of every row, are held without a source, in 8 bytes instead of 12 (a
/// relight reads every row 3–5 times, and reads are most of its time).
#[derive(Clone, Debug, PartialEq)]
pub struct Transport {
    elements: u32,
    /// Each patch's element count.
    sizes: Vec<u32>,
    whole: Part<Whole>,
    fine: Part<Entry>,
    /// The punctual lights' factors ([`super::light_factors`]): `lights` per element.
    lights: u32,
    pub(super) light_factors: Vec<f64>,
}

impl Transport {
    /// Bytes held: what the status reports and the estimate bounds.
    pub fn bytes(&self) -> u64 {
        (self.sizes.len() * 4
            + (self.whole.offsets.len() + self.fine.offsets.len()) * 8
            + self.whole.items.len() * 8
            + self.fine.items.len() * ENTRY_BYTES
            + self.light_factors.len() * 8) as u64
    }

    /// The number of patches (of rows).
    pub fn patches(&self) -> usize {
        self.sizes.len()
    }

    /// A bound on the [`bytes`](Self::bytes) of a transport of `patches` rows of at most
    /// `per_row` entries each, and of `elements × lights` light factors: what the memory
    /// estimate charges (every entry at 12 bytes).
    pub fn estimate_bytes(patches: u64, per_row: u64, elements: u64, lights: u64) -> u64 {
        let rows = patches
            .saturating_mul(per_row)
            .saturating_mul(ENTRY_BYTES as u64);
        (patches * 4 + (patches + 1) * 16)
            .saturating_add(rows)
            .saturating_add(elements.saturating_mul(lights).saturating_mul(8))
    }

    /// Patch `pi`'s row, as the shot made it: `(receiver, coefficient)` of the transfers from
    /// the patch's mean (one per receiver), then the transfers from its elements.
    pub(super) fn row(&self, pi: usize) -> (impl Iterator<Item = (u32, f64)> + '_, &[Entry]) {
        let whole = self.whole.row(pi).iter();
        let whole = whole.map(|w| (w.receiver, w.coefficient as f64));
        (whole, self.fine.row(pi))
    }

    /// Checks that this transport fits a mesh and its punctual lights: the element count and
    /// each patch's (what its entries were checked against), and the lights'.
    pub fn check(&self, mesh: &crate::mesh::Mesh, lights: usize) -> Result<(), String> {
        if self.elements as usize != mesh.elements.len()
            || self.sizes.len() != mesh.patches.len()
            || self
                .sizes
                .iter()
                .zip(&mesh.patches)
                .any(|(&n, p)| n != p.element_count)
        {
            return Err(format!(
                "the transport is of {} elements in {} patches, the scene meshes to {} in {}{}",
                self.elements,
                self.sizes.len(),
                mesh.elements.len(),
                mesh.patches.len(),
                if self.sizes.len() == mesh.patches.len() {
                    " of other sizes"
                } else {
                    ""
                }
            ));
        }
        if self.lights as usize != lights {
            return Err(format!(
                "the transport holds {} punctual lights, the scene has {lights}",
                self.lights
            ));
        }
        Ok(())
    }

    /// Checks the parts against each other (see [`Transport`]): what a decoded file must pass.
    fn whole(self) -> Result<Transport, String> {
        let patches = self.sizes.len();
        if !self.whole.ordered(patches) || !self.fine.ordered(patches) {
            return Err("the transport's row offsets are out of order".into());
        }
        let coefficient = |c: f32| c.is_finite() && c >= 0.0;
        for (pi, &size) in self.sizes.iter().enumerate() {
            let whole = self.whole.row(pi).iter();
            let fine = self.fine.row(pi).iter();
            if whole
                .clone()
                .any(|w| w.receiver >= self.elements || !coefficient(w.coefficient))
                || fine.clone().any(|e| {
                    e.receiver >= self.elements || e.source >= size || !coefficient(e.coefficient)
                })
            {
                return Err(format!("patch {pi}'s row holds an entry out of range"));
            }
        }
        if self.light_factors.len() as u64 != self.elements as u64 * self.lights as u64
            || self
                .light_factors
                .iter()
                .any(|g| !(g.is_finite() && *g >= 0.0))
        {
            return Err("the transport's light factors are not all finite and ≥ 0".into());
        }
        Ok(self)
    }

    /// The little-endian file form: `HBTRANS2`; elements, patches, lights (u32); the counts
    /// of transfers from patches' means and from their elements (u64); each patch's element
    /// count (u32); the offsets of the first kind, then of the second (u64); the first kind
    /// (receiver u32, coefficient f32), the second (receiver u32, source u32, coefficient
    /// f32); the light factors (f64).
    pub fn to_bytes(&self) -> Vec<u8> {
        let mut out = Vec::with_capacity(self.bytes() as usize + 40);
        out.extend_from_slice(MAGIC);
        for v in [self.elements, self.sizes.len() as u32, self.lights] {
            out.extend_from_slice(&v.to_le_bytes());
        }
        for n in [self.whole.items.len(), self.fine.items.len()] {
            out.extend_from_slice(&(n as u64).to_le_bytes());
        }
        for n in &self.sizes {
            out.extend_from_slice(&n.to_le_bytes());
        }
        for o in self.whole.offsets.iter().chain(&self.fine.offsets) {
            out.extend_from_slice(&o.to_le_bytes());
        }
        for w in &self.whole.items {
            out.extend_from_slice(&w.receiver.to_le_bytes());
            out.extend_from_slice(&w.coefficient.to_le_bytes());
        }
        for e in &self.fine.items {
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
    /// before anything is allocated, and the parts against each other.
    pub fn from_bytes(bytes: &[u8]) -> Result<Transport, String> {
        let bad = || "not a hemibake transport (or a damaged one)".to_string();
        let rest = bytes.strip_prefix(MAGIC).ok_or_else(bad)?;
        let mut r = Reader(rest);
        let (elements, patches, lights) = (r.u32()?, r.u32()?, r.u32()?);
        let (wholes, fines) = (r.u64()?, r.u64()?);
        let need = patches as u128 * 4
            + (patches as u128 + 1) * 16
            + wholes as u128 * 8
            + fines as u128 * ENTRY_BYTES as u128
            + elements as u128 * lights as u128 * 8;
        if need != r.0.len() as u128 {
            return Err(bad());
        }
        let sizes = (0..patches).map(|_| r.u32()).collect::<Result<_, _>>()?;
        let mut offsets = || {
            (0..=patches)
                .map(|_| r.u64())
                .collect::<Result<Vec<_>, _>>()
        };
        let (whole_offsets, fine_offsets) = (offsets()?, offsets()?);
        let whole = (0..wholes)
            .map(|_| {
                Ok(Whole {
                    receiver: r.u32()?,
                    coefficient: f32::from_bits(r.u32()?),
                })
            })
            .collect::<Result<_, String>>()?;
        let fine = (0..fines)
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
        Transport {
            elements,
            sizes,
            whole: Part {
                offsets: whole_offsets,
                items: whole,
            },
            fine: Part {
                offsets: fine_offsets,
                items: fine,
            },
            lights,
            light_factors,
        }
        .whole()
    }
}

const MAGIC: &[u8; 8] = b"HBTRANS2";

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
    let (mut whole, mut fine) = (Part::new(n), Part::new(n));
    for first in (0..n).step_by(CHUNK) {
        if control.cancelled() {
            return None;
        }
        let rows: Vec<Vec<(u32, u32, f64)>> = (first..(first + CHUNK).min(n))
            .into_par_iter()
            .map_init(Slot::default, |slot, pi| {
                workspaces.with_stage(|ws, acc, stage| {
                    slot.take(mesh, pi, |k| p.emission[k]);
                    let rows = Rows::Geometric;
                    let hemicube = Hemicube { ws, acc, stage };
                    row_coefficients(p, params, pi, pi as u64, hemicube, slot, false, rows);
                    slot.coefs.clone()
                })
            })
            .collect();
        for row in rows {
            // The transfers from the mean come first in a row (see `row_coefficients`).
            let split = row.partition_point(|c| c.1 == MEAN);
            debug_assert!(row[split..].iter().all(|c| c.1 != MEAN));
            whole.push_row(row[..split].iter().map(|&(receiver, _, c)| Whole {
                receiver,
                coefficient: c as f32,
            }));
            fine.push_row(row[split..].iter().map(|&c| Entry::pack(c)));
        }
        control.progress.update(
            whole.offsets.len() as u64 - 1,
            1.0,
            start.elapsed().as_millis() as u64,
        );
    }
    Some(Transport {
        elements: mesh.elements.len() as u32,
        sizes: mesh.patches.iter().map(|p| p.element_count).collect(),
        whole,
        fine,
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
    super::shoot::shoot_with(
        p,
        params,
        control,
        start,
        RowSource::Transport(transport),
        None,
    )
}
