//! Sparse assembly for Clarabel: triplets with a fixed pattern, turned into CSC once, with
//! the value slot of every pushed entry remembered so that later updates write in place; and
//! lists of lists kept in one allocation (`Ragged`).

use clarabel::algebra::CscMatrix;
use clarabel::solver::{DefaultSettings, DefaultSettingsBuilder};

/// Triplets in push order. Duplicate (row, col) pairs are summed into one slot.
#[derive(Debug, Clone, Default)]
pub(crate) struct Triplets {
    pub rows: usize,
    pub cols: usize,
    entries: Vec<(usize, usize, f64)>,
}

impl Triplets {
    pub fn new(rows: usize, cols: usize) -> Self {
        Triplets { rows, cols, entries: Vec::new() }
    }

    /// Adds an entry and returns its handle (the push index).
    pub fn push(&mut self, row: usize, col: usize, value: f64) -> usize {
        debug_assert!(row < self.rows && col < self.cols, "({row},{col}) outside {}x{}", self.rows, self.cols);
        self.entries.push((row, col, value));
        self.entries.len() - 1
    }

    /// The CSC matrix and, for each pushed entry, the index of its slot in `nzval`.
    pub fn to_csc(&self) -> (CscMatrix<f64>, Vec<usize>) {
        let mut order: Vec<usize> = (0..self.entries.len()).collect();
        order.sort_by_key(|&k| (self.entries[k].1, self.entries[k].0));
        let mut colptr = vec![0usize; self.cols + 1];
        let mut rowval = Vec::with_capacity(order.len());
        let mut nzval: Vec<f64> = Vec::with_capacity(order.len());
        let mut slot = vec![0usize; self.entries.len()];
        let mut last: Option<(usize, usize)> = None;
        for &k in &order {
            let (r, c, v) = self.entries[k];
            if last == Some((r, c)) {
                *nzval.last_mut().expect("a previous entry exists") += v;
            } else {
                rowval.push(r);
                nzval.push(v);
                colptr[c + 1] += 1;
                last = Some((r, c));
            }
            slot[k] = nzval.len() - 1;
        }
        for c in 0..self.cols {
            colptr[c + 1] += colptr[c];
        }
        (CscMatrix::new(self.rows, self.cols, colptr, rowval, nzval), slot)
    }
}

/// Interior-point settings exposed by ecotraj's planners (a subset of Clarabel's).
#[derive(Debug, Clone, Copy, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct ClarabelSettings {
    /// Feasibility and duality-gap tolerance (absolute and relative). Default 1e-8.
    pub tolerance: f64,
    /// Interior-point iteration limit. Default 300. The softened problems of long horizons
    /// (a leader extrapolated far beyond v_max, hundreds of metres over d_max at penalties of
    /// 1e3 a metre) need 100-300 iterations; at 100 they failed, and so did their plans: 235
    /// of the SQP's in the 36 standard runs at H = 50 s (flat, rolling, steep), none at 300.
    pub max_iter: u32,
    /// Iterative refinement of each KKT solve. Default true.
    pub iterative_refinement: bool,
    /// Ruiz equilibration of the data. Default true.
    pub equilibrate: bool,
}

impl Default for ClarabelSettings {
    fn default() -> Self {
        ClarabelSettings { tolerance: 1e-8, max_iter: 300, iterative_refinement: true, equilibrate: true }
    }
}

impl ClarabelSettings {
    /// Clarabel's settings with data updating allowed (no presolve, no zero dropping).
    pub(crate) fn to_clarabel(self) -> DefaultSettings<f64> {
        DefaultSettingsBuilder::default()
            .verbose(false)
            .presolve_enable(false)
            .input_sparse_dropzeros(false)
            .max_iter(self.max_iter)
            .tol_feas(self.tolerance)
            .tol_gap_abs(self.tolerance)
            .tol_gap_rel(self.tolerance)
            .tol_ktratio(1e-6)
            .iterative_refinement_enable(self.iterative_refinement)
            .equilibrate_enable(self.equilibrate)
            .build()
            .expect("ecotraj's Clarabel settings are valid")
    }

    pub(crate) fn validate(&self) -> crate::Result<()> {
        crate::error::positive("tolerance", self.tolerance)?;
        if self.max_iter == 0 {
            return Err(crate::EcoError::param("max_iter", "must be at least 1"));
        }
        Ok(())
    }
}

/// Lists of lists in one allocation, list i at `r[i]` (read in every factorisation: at
/// N = 1000 scattered small vectors cost cache misses).
pub(crate) struct Ragged<T> {
    start: Vec<usize>,
    items: Vec<T>,
}

impl<T: Clone> Ragged<T> {
    pub fn from(lists: Vec<Vec<T>>) -> Self {
        let mut start = Vec::with_capacity(lists.len() + 1);
        start.push(0);
        let mut items = Vec::with_capacity(lists.iter().map(Vec::len).sum());
        for l in lists {
            items.extend(l);
            start.push(items.len());
        }
        Ragged { start, items }
    }
}

impl<T> std::ops::Index<usize> for Ragged<T> {
    type Output = [T];
    #[inline]
    fn index(&self, i: usize) -> &[T] {
        &self.items[self.start[i]..self.start[i + 1]]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn duplicates_share_a_slot_and_columns_are_sorted() {
        let mut t = Triplets::new(3, 2);
        let a = t.push(2, 1, 1.0);
        let b = t.push(0, 0, 2.0);
        let c = t.push(2, 1, 3.0);
        let d = t.push(1, 1, 4.0);
        let (m, slot) = t.to_csc();
        assert_eq!(m.colptr, vec![0, 1, 3]);
        assert_eq!(m.rowval, vec![0, 1, 2]);
        assert_eq!(m.nzval, vec![2.0, 4.0, 4.0]);
        assert_eq!(slot[a], slot[c]);
        assert_eq!(slot[b], 0);
        assert_eq!(slot[d], 1);
    }
}
