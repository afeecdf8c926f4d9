//! A sparse accumulator for one form-factor row.

/// Dense values with a list of the entries touched, so clearing costs what was written.
#[derive(Clone, Debug)]
pub struct Accum {
    values: Vec<f64>,
    touched: Vec<u32>,
}

impl Accum {
    pub fn new(len: usize) -> Accum {
        Accum {
            values: vec![0.0; len],
            touched: Vec::new(),
        }
    }

    #[inline]
    pub fn add(&mut self, j: u32, v: f64) {
        let slot = &mut self.values[j as usize];
        if *slot == 0.0 {
            self.touched.push(j);
        }
        *slot += v;
    }

    pub fn get(&self, j: usize) -> f64 {
        self.values[j]
    }

    /// The non-zero entries in column order; the accumulator is left empty.
    pub fn drain_sorted(&mut self, out: &mut Vec<(u32, f64)>) {
        out.clear();
        self.touched.sort_unstable();
        for &j in &self.touched {
            let v = std::mem::take(&mut self.values[j as usize]);
            if v != 0.0 {
                out.push((j, v));
            }
        }
        self.touched.clear();
    }

    /// Sum of the entries.
    pub fn sum(&self) -> f64 {
        self.touched.iter().map(|&j| self.values[j as usize]).sum()
    }
}
