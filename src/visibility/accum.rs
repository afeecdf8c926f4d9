//! A sparse accumulator for one form-factor row.

/// Per receiver: the form factor of the pixels it shows (`visible`) and of all the pixels it
/// covers, occluded or not (`unoccluded`); their ratio is the fraction of it the hemicube sees.
/// Dense arrays with a list of the entries touched, so clearing costs what was written.
/// Beside the receivers, the form factor of the pixels that show the back of a single-sided
/// polygon ([`super::ABSORBED`]): what a hemicube inside a solid sees nearly all of.
#[derive(Clone, Debug)]
pub struct Accum {
    values: Vec<[f64; 2]>,
    touched: Vec<u32>,
    coverage: bool,
    absorbed: f64,
}

impl Default for Accum {
    /// An accumulator of no receivers, to be sized by [`Accum::fit`] when first used.
    fn default() -> Accum {
        Accum::new(0)
    }
}

impl Accum {
    /// An accumulator that takes both sums (see [`Accum::set_coverage`]).
    pub fn new(len: usize) -> Accum {
        Accum {
            values: vec![[0.0; 2]; len],
            touched: Vec::new(),
            coverage: true,
            absorbed: 0.0,
        }
    }

    /// Grows the accumulator to `len` receivers (it must be empty).
    pub fn fit(&mut self, len: usize) {
        debug_assert!(self.touched.is_empty());
        if self.values.len() < len {
            self.values.resize(len, [0.0; 2]);
        }
    }

    /// Adds form factor `v` of pixels that show a back that belongs to no receiver.
    #[inline]
    pub fn add_absorbed(&mut self, v: f64) {
        self.absorbed += v;
    }

    /// The form factor of the backs seen since the last call (see [`Accum::add_absorbed`]).
    pub fn take_absorbed(&mut self) -> f64 {
        std::mem::take(&mut self.absorbed)
    }

    /// Adds every entry of `self` to `into` (the same length or longer), leaving `self` empty.
    pub fn move_into(&mut self, into: &mut Accum) {
        for &j in &self.touched {
            let [v, u] = std::mem::take(&mut self.values[j as usize]);
            if v != 0.0 || u != 0.0 {
                let slot = into.slot(j);
                slot[0] += v;
                slot[1] += u;
            }
        }
        self.touched.clear();
        self.absorbed = 0.0;
    }

    /// [`move_into`](Self::move_into), listing in `list` (after what it holds) the entries
    /// with a visible part as `(receiver, visible, unoccluded)`, by receiver.
    pub fn move_into_listing(&mut self, into: &mut Accum, list: &mut Vec<(u32, f64, f64)>) {
        let start = list.len();
        for &j in &self.touched {
            let [v, u] = self.values[j as usize];
            if v != 0.0 {
                list.push((j, v, u));
            }
        }
        list[start..].sort_unstable_by_key(|e| e.0);
        self.move_into(into);
    }

    /// Empties the accumulator, dropping what it held.
    pub fn clear(&mut self) {
        for &j in &self.touched {
            self.values[j as usize] = [0.0; 2];
        }
        self.touched.clear();
        self.absorbed = 0.0;
    }

    /// Whether the hemicubes must add the unoccluded sums (on by default): a row of visible
    /// form factors alone (form-factor jobs, [`Accum::drain_sorted`]) does not need them, and
    /// the id-buffer methods then read no table for what each polygon covers (the bit buffer
    /// reads a span's two ends for its free runs anyway).
    pub fn set_coverage(&mut self, on: bool) {
        self.coverage = on;
    }

    /// Whether [`Accum::add_unoccluded`] is wanted.
    #[inline]
    pub fn wants_coverage(&self) -> bool {
        self.coverage
    }

    #[inline]
    fn slot(&mut self, j: u32) -> &mut [f64; 2] {
        let slot = &mut self.values[j as usize];
        if *slot == [0.0; 2] {
            self.touched.push(j);
        }
        slot
    }

    /// Adds form factor `v` that receiver `j` shows.
    #[inline]
    pub fn add(&mut self, j: u32, v: f64) {
        self.slot(j)[0] += v;
    }

    /// Adds form factor `u` that receiver `j` covers, whether or not it is hidden.
    #[inline]
    pub fn add_unoccluded(&mut self, j: u32, u: f64) {
        self.slot(j)[1] += u;
    }

    /// The non-zero visible entries in column order; the accumulator is left empty.
    pub fn drain_sorted(&mut self, out: &mut Vec<(u32, f64)>) {
        out.clear();
        self.touched.sort_unstable();
        for &j in &self.touched {
            let [v, _] = std::mem::take(&mut self.values[j as usize]);
            if v != 0.0 {
                out.push((j, v));
            }
        }
        self.touched.clear();
        self.absorbed = 0.0;
    }

    /// `(receiver, visible, unoccluded)` for every receiver with some visible part, in column
    /// order; the accumulator is left empty.
    pub fn drain_with_coverage(&mut self, out: &mut Vec<(u32, f64, f64)>) {
        debug_assert!(self.coverage, "the unoccluded sums were not taken");
        out.clear();
        self.touched.sort_unstable();
        for &j in &self.touched {
            let [v, u] = std::mem::take(&mut self.values[j as usize]);
            if v != 0.0 {
                out.push((j, v, u));
            }
        }
        self.touched.clear();
        self.absorbed = 0.0;
    }

    /// Sum of the visible entries.
    pub fn sum(&self) -> f64 {
        self.touched
            .iter()
            .map(|&j| self.values[j as usize][0])
            .sum()
    }
}
