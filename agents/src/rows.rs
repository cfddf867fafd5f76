//! Ragged observation rows: the one layout every consumer of observations
//! uses (policies, the inference batch, training samples, Python arrays).
//!
//! Ownship `k` has the row `own[k·8..(k+1)·8]` and the intruder rows
//! `offsets[k]..offsets[k + 1]` of `intruders` (rows of
//! [`INTRUDER_FEATURES`]). Invariant: `offsets` has one entry more than
//! there are ownships, starts at 0 and never decreases, and its last entry
//! is the number of intruder rows.
//!
//! ```
//! use agents::{ObsRows, INTRUDER_FEATURES, OWNSHIP_FEATURES};
//!
//! let mut rows = ObsRows::default();
//! rows.push(&[0.0; OWNSHIP_FEATURES], &[1.0; 2 * INTRUDER_FEATURES]);
//! rows.push(&[0.5; OWNSHIP_FEATURES], &[]);
//! assert_eq!((rows.len(), rows.intruder_count()), (2, 2));
//! assert_eq!(rows.intruder_range(0), 0..2);
//! assert!(rows.intruders_of(1).is_empty());
//! assert_eq!(rows.offsets, [0, 2, 2]);
//! ```

/// Values in an ownship row (the features: [`crate::obs`]).
pub const OWNSHIP_FEATURES: usize = 8;
/// Values in an intruder row.
pub const INTRUDER_FEATURES: usize = 10;

/// An aircraft's or a row's index as stored (u32): a sector file holds at
/// most 10,000 aircraft, with at most 256 intruders each.
pub(crate) fn index(i: usize) -> u32 {
    u32::try_from(i).expect("sector limits keep indices far below 2³²")
}
use std::ops::Range;

/// Ownship rows and their ragged intruder rows (see the module docs).
#[derive(Debug, Clone, PartialEq)]
pub struct ObsRows {
    /// Ownship rows, [`OWNSHIP_FEATURES`] values each.
    pub own: Vec<f32>,
    /// Intruder rows, [`INTRUDER_FEATURES`] values each, ownship-major.
    pub intruders: Vec<f32>,
    /// One more than the ownships, starting at 0.
    pub offsets: Vec<u32>,
}

impl Default for ObsRows {
    fn default() -> Self {
        Self { own: Vec::new(), intruders: Vec::new(), offsets: vec![0] }
    }
}

impl ObsRows {
    /// Ownships.
    pub fn len(&self) -> usize {
        self.own.len() / OWNSHIP_FEATURES
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.own.is_empty()
    }

    /// Intruder rows over all ownships.
    pub fn intruder_count(&self) -> usize {
        self.intruders.len() / INTRUDER_FEATURES
    }

    /// Empties the rows, keeping their memory.
    pub fn clear(&mut self) {
        self.own.clear();
        self.intruders.clear();
        self.offsets.clear();
        self.offsets.push(0);
    }

    /// Ownship `k`'s row.
    pub fn own_row(&self, k: usize) -> &[f32] {
        &self.own[k * OWNSHIP_FEATURES..(k + 1) * OWNSHIP_FEATURES]
    }

    /// The indices of ownship `k`'s intruder rows.
    pub fn intruder_range(&self, k: usize) -> Range<usize> {
        self.offsets[k] as usize..self.offsets[k + 1] as usize
    }

    /// Intruder row `r` (an index over all ownships).
    pub fn intruder_row(&self, r: usize) -> &[f32] {
        &self.intruders[r * INTRUDER_FEATURES..(r + 1) * INTRUDER_FEATURES]
    }

    /// Ownship `k`'s intruder rows, flat.
    pub fn intruders_of(&self, k: usize) -> &[f32] {
        let r = self.intruder_range(k);
        &self.intruders[r.start * INTRUDER_FEATURES..r.end * INTRUDER_FEATURES]
    }

    /// Appends one ownship with its intruder rows (flat).
    pub fn push(&mut self, own: &[f32], intruders: &[f32]) {
        debug_assert_eq!(own.len(), OWNSHIP_FEATURES);
        debug_assert_eq!(intruders.len() % INTRUDER_FEATURES, 0);
        self.own.extend_from_slice(own);
        self.intruders.extend_from_slice(intruders);
        self.end_ownship();
    }

    /// Closes the ownship whose row and intruder rows were last written
    /// into `own` and `intruders` directly (the encoder's way).
    pub fn end_ownship(&mut self) {
        self.offsets.push(index(self.intruder_count()));
    }

    /// Appends ownships `range` of `other`.
    pub fn extend_from(&mut self, other: &ObsRows, range: Range<usize>) {
        let (first, last) = (other.offsets[range.start], other.offsets[range.end]);
        let base = index(self.intruder_count());
        self.own.extend_from_slice(&other.own[range.start * OWNSHIP_FEATURES..range.end * OWNSHIP_FEATURES]);
        self.intruders.extend_from_slice(
            &other.intruders[first as usize * INTRUDER_FEATURES..last as usize * INTRUDER_FEATURES],
        );
        self.offsets.extend(other.offsets[range.start + 1..=range.end].iter().map(|r| r - first + base));
    }

    /// Appends every ownship of `other`.
    pub fn append(&mut self, other: &ObsRows) {
        self.extend_from(other, 0..other.len());
    }
}
