//! Sparse matrices by rows: the constraints' Jacobians ([`crate::plan::sqp::Nlp::jacobian`]).
//!
//! The entries of all rows are one buffer. At 2R 1000 points the banded problem's Jacobian has
//! 42 028 rows of 3 to 7 entries; as a `Vec` per row, the allocations, frees and pointer
//! chasing of those rows were about a quarter of each Jacobian's time and a tenth of the
//! interior-point solver's own (its finiteness scan of every entry).

use std::ops::{Index, IndexMut};

/// One sparse row: its `(column, value)` entries, columns ascending.
pub type SparseRow = [(usize, f64)];

/// A sparse matrix by rows: row `r` is its `(column, value)` entries, columns ascending.
///
/// A row is a span of one buffer of entries, so rows may be written in any order
/// ([`SparseRows::with_empty_rows`], then [`SparseRows::set`]) and written again (the old
/// entries then stay unused in the buffer until the matrix is dropped).
#[derive(Clone, Debug, Default)]
pub struct SparseRows {
    entries: Vec<(usize, f64)>,
    /// Each row's `start..end` in `entries`.
    spans: Vec<(usize, usize)>,
}

impl SparseRows {
    /// No rows.
    pub fn new() -> Self {
        Self::default()
    }

    /// `rows` empty rows, with room for `entries` entries in all.
    pub fn with_empty_rows(rows: usize, entries: usize) -> Self {
        Self {
            entries: Vec::with_capacity(entries),
            spans: vec![(0, 0); rows],
        }
    }

    /// `rows` rows of one entry each, NaN at column 0: the Jacobian of a point where the
    /// constraints are not differentiable, which the solvers treat as a failed evaluation.
    pub fn not_finite(rows: usize) -> Self {
        Self {
            entries: vec![(0, f64::NAN)],
            spans: vec![(0, 1); rows],
        }
    }

    /// Number of rows.
    pub fn len(&self) -> usize {
        self.spans.len()
    }

    /// Whether there are no rows.
    pub fn is_empty(&self) -> bool {
        self.spans.is_empty()
    }

    /// Number of entries in all rows.
    pub fn num_entries(&self) -> usize {
        self.spans.iter().map(|(a, b)| b - a).sum()
    }

    /// Appends a row.
    pub fn push(&mut self, row: impl IntoIterator<Item = (usize, f64)>) {
        let start = self.entries.len();
        self.entries.extend(row);
        self.spans.push((start, self.entries.len()));
    }

    /// Sets row `r` (which must exist) to `row`.
    pub fn set(&mut self, r: usize, row: impl IntoIterator<Item = (usize, f64)>) {
        let start = self.entries.len();
        self.entries.extend(row);
        self.spans[r] = (start, self.entries.len());
    }

    /// The rows in order.
    pub fn iter(&self) -> Rows<'_> {
        Rows {
            matrix: self,
            front: 0,
            back: self.spans.len(),
        }
    }

    /// Whether every entry of every row is finite.
    pub fn all_finite(&self) -> bool {
        self.iter().flatten().all(|e| e.1.is_finite())
    }
}

impl Index<usize> for SparseRows {
    type Output = SparseRow;

    fn index(&self, r: usize) -> &SparseRow {
        let (a, b) = self.spans[r];
        &self.entries[a..b]
    }
}

impl IndexMut<usize> for SparseRows {
    fn index_mut(&mut self, r: usize) -> &mut SparseRow {
        let (a, b) = self.spans[r];
        &mut self.entries[a..b]
    }
}

/// The rows of a [`SparseRows`], in order.
#[derive(Clone)]
pub struct Rows<'a> {
    matrix: &'a SparseRows,
    front: usize,
    back: usize,
}

impl<'a> Iterator for Rows<'a> {
    type Item = &'a SparseRow;

    fn next(&mut self) -> Option<&'a SparseRow> {
        (self.front < self.back).then(|| {
            self.front += 1;
            &self.matrix[self.front - 1]
        })
    }

    fn size_hint(&self) -> (usize, Option<usize>) {
        let n = self.back - self.front;
        (n, Some(n))
    }
}

impl DoubleEndedIterator for Rows<'_> {
    fn next_back(&mut self) -> Option<Self::Item> {
        (self.front < self.back).then(|| {
            self.back -= 1;
            &self.matrix[self.back]
        })
    }
}

impl ExactSizeIterator for Rows<'_> {}

impl<'a> IntoIterator for &'a SparseRows {
    type Item = &'a SparseRow;
    type IntoIter = Rows<'a>;

    fn into_iter(self) -> Rows<'a> {
        self.iter()
    }
}

impl PartialEq for SparseRows {
    /// The same rows (whatever the buffers hold besides them).
    fn eq(&self, other: &Self) -> bool {
        self.len() == other.len() && self.iter().zip(other).all(|(a, b)| a == b)
    }
}

impl FromIterator<Vec<(usize, f64)>> for SparseRows {
    fn from_iter<I: IntoIterator<Item = Vec<(usize, f64)>>>(rows: I) -> Self {
        let mut out = Self::new();
        for row in rows {
            out.push(row);
        }
        out
    }
}

impl<'r> FromIterator<&'r SparseRow> for SparseRows {
    fn from_iter<I: IntoIterator<Item = &'r SparseRow>>(rows: I) -> Self {
        let mut out = Self::new();
        for row in rows {
            out.push(row.iter().copied());
        }
        out
    }
}

impl From<Vec<Vec<(usize, f64)>>> for SparseRows {
    fn from(rows: Vec<Vec<(usize, f64)>>) -> Self {
        rows.into_iter().collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn rows_set_out_of_order_and_again_read_back_as_set() {
        let mut m = SparseRows::with_empty_rows(3, 4);
        m.set(2, [(0, 1.0), (4, 2.0)]);
        m.set(0, [(1, 3.0)]);
        m.set(2, [(3, 5.0)]);
        m[0][0].1 = 6.0;
        let expected: SparseRows = vec![vec![(1, 6.0)], vec![], vec![(3, 5.0)]].into();
        assert_eq!(m, expected);
        assert_eq!(m.num_entries(), 2);
        assert_eq!(m.iter().next_back(), Some(&[(3, 5.0)][..]));
        assert_eq!(m.iter().len(), 3);
        assert!(m.all_finite());
        m.set(1, [(0, f64::NAN)]);
        assert!(!m.all_finite());
    }
}
