//! A receiver id per pixel on each face, and the summation after drawing that the id-buffer
//! methods share.

use super::{Accum, ABSORBED};
use crate::hemicube::{DeltaTable, Face, Span, FACES};

/// The delta form factors of a span's pixels.
#[inline]
pub fn span_form_factor(table: &DeltaTable, s: &Span) -> f64 {
    let pre = table.row_prefix(s.face.is_top(), s.row);
    pre[s.c1] - pre[s.c0]
}

/// No polygon covers the pixel.
pub const EMPTY: u32 = u32::MAX;

pub struct IdBuffer {
    n: usize,
    /// Per face, row-major, `rows × n`.
    pub faces: [Vec<u32>; 5],
}

impl IdBuffer {
    pub fn new(n: usize) -> IdBuffer {
        let faces = FACES.map(|f| vec![EMPTY; f.rows(n) * n]);
        IdBuffer { n, faces }
    }

    pub fn clear(&mut self) {
        self.faces.iter_mut().for_each(|f| f.fill(EMPTY));
    }

    /// The pixels of a span.
    #[inline]
    pub fn span_mut(&mut self, s: &Span) -> &mut [u32] {
        let row = s.row * self.n;
        &mut self.faces[s.face.index()][row + s.c0..row + s.c1]
    }

    pub fn bytes(&self) -> usize {
        self.faces.iter().map(|f| f.len() * 4).sum()
    }

    /// Adds every pixel's delta form factor to the receiver it shows (or to the absorbed
    /// sum, where it shows a back that belongs to no receiver).
    pub fn sum(&self, table: &DeltaTable, out: &mut Accum) {
        let n = self.n;
        for face in FACES {
            let ids = &self.faces[face.index()];
            for row in 0..face.rows(n) {
                let pre = table.row_prefix(face == Face::Top, row);
                for (c, &id) in ids[row * n..(row + 1) * n].iter().enumerate() {
                    if id < ABSORBED {
                        out.add(id, pre[c + 1] - pre[c]);
                    } else if id == ABSORBED {
                        out.add_absorbed(pre[c + 1] - pre[c]);
                    }
                }
            }
        }
    }
}
