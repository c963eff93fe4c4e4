//! The binocular spatio-temporal patch (section 2.3): the left and right eye's patches at `t`
//! and `t-1`, concatenated as `[left_t, right_t, left_t-1, right_t-1]`, each sub-field
//! `patch x patch` row-major (256 values for 8 x 8). This module is the one place that knows
//! the layout; the analysis uses [`BinocularLayout::sub_field`] to split atoms.

use std::ops::Range;

use serde::{Deserialize, Serialize};

use crate::error::{Result, check_len};
use crate::patches::MonocularPatches;

/// One of the four sub-fields of a binocular spatio-temporal patch, in layout order.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, PartialOrd, Ord, Serialize, Deserialize)]
pub enum SubField {
    /// Left eye, current time step `t`.
    LeftCurrent,
    /// Right eye, current time step `t`.
    RightCurrent,
    /// Left eye, previous time step `t-1`.
    LeftPrevious,
    /// Right eye, previous time step `t-1`.
    RightPrevious,
}

impl SubField {
    /// All sub-fields in layout order.
    pub const ALL: [SubField; 4] = [
        SubField::LeftCurrent,
        SubField::RightCurrent,
        SubField::LeftPrevious,
        SubField::RightPrevious,
    ];

    /// Position `k` of the sub-field in the layout (`0..4`).
    pub const fn index(self) -> usize {
        self as usize
    }

    /// The sub-field at position `k`, or `None` if `k >= 4`.
    pub const fn from_index(k: usize) -> Option<Self> {
        if k < 4 { Some(Self::ALL[k]) } else { None }
    }

    /// Whether this sub-field belongs to the left eye.
    pub const fn is_left(self) -> bool {
        matches!(self, SubField::LeftCurrent | SubField::LeftPrevious)
    }

    /// Whether this sub-field belongs to the current time step `t`.
    pub const fn is_current(self) -> bool {
        matches!(self, SubField::LeftCurrent | SubField::RightCurrent)
    }
}

/// The layout of binocular spatio-temporal patches built from `patch x patch` monocular patches:
/// `dim() = 4 * patch * patch` values `[left_t, right_t, left_t-1, right_t-1]`.
///
/// A batch of `P` patches is a `dim x P` column-major matrix: column `j` (patch `j`) is `dim`
/// contiguous values. This is what `aec-sparse` encodes.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
pub struct BinocularLayout {
    patch: usize,
}

impl Default for BinocularLayout {
    /// The paper's layout: 8 x 8 sub-fields, 256 values.
    fn default() -> Self {
        Self::new(8)
    }
}

impl BinocularLayout {
    /// The layout for `patch x patch` monocular patches.
    pub const fn new(patch: usize) -> Self {
        Self { patch }
    }

    /// Side of each sub-field.
    pub const fn patch(&self) -> usize {
        self.patch
    }

    /// Values per sub-field (`patch * patch`).
    pub const fn sub_len(&self) -> usize {
        self.patch * self.patch
    }

    /// Values per binocular patch (`4 * patch * patch`, 256 in the paper).
    pub const fn dim(&self) -> usize {
        4 * self.sub_len()
    }

    /// Offset of sub-field `sub` in a binocular patch.
    pub const fn offset(&self, sub: SubField) -> usize {
        sub.index() * self.sub_len()
    }

    /// Index range of sub-field `sub` in a binocular patch.
    pub const fn range(&self, sub: SubField) -> Range<usize> {
        self.offset(sub)..self.offset(sub) + self.sub_len()
    }

    /// Sub-field `sub` of a binocular patch or atom `v` (`dim()` values), `patch x patch`
    /// row-major.
    ///
    /// # Errors
    /// [`crate::Error::BufferLength`] if `v` does not have `dim()` values.
    pub fn sub_field<'a>(&self, v: &'a [f32], sub: SubField) -> Result<&'a [f32]> {
        check_len("binocular patch", self.dim(), v.len())?;
        Ok(&v[self.range(sub)])
    }

    /// Mutable sub-field `sub` of a binocular patch or atom `v`.
    ///
    /// # Errors
    /// [`crate::Error::BufferLength`] if `v` does not have `dim()` values.
    pub fn sub_field_mut<'a>(&self, v: &'a mut [f32], sub: SubField) -> Result<&'a mut [f32]> {
        check_len("binocular patch", self.dim(), v.len())?;
        Ok(&mut v[self.range(sub)])
    }

    /// Writes the `dim x P` column-major batch of binocular patches: column `j` is
    /// `[left_t[j], right_t[j], left_prev[j], right_prev[j]]`. All four sets must hold the same
    /// number `P` of `patch * patch` patches; `out` must have `dim() * P` values.
    ///
    /// # Errors
    /// [`crate::Error::PatchShape`] for a set of the wrong shape, [`crate::Error::BufferLength`] for `out`.
    pub fn assemble(
        &self,
        left_t: &MonocularPatches,
        right_t: &MonocularPatches,
        left_prev: &MonocularPatches,
        right_prev: &MonocularPatches,
        out: &mut [f32],
    ) -> Result<()> {
        let count = left_t.count();
        let sets = [
            ("left_t patches", left_t),
            ("right_t patches", right_t),
            ("left_t-1 patches", left_prev),
            ("right_t-1 patches", right_prev),
        ];
        for (what, set) in sets {
            set.check_shape(what, count, self.sub_len())?;
        }
        check_len("binocular batch", self.dim() * count, out.len())?;
        if self.sub_len() == 0 {
            return Ok(());
        }
        let n = self.sub_len();
        let columns = out.chunks_exact_mut(self.dim());
        let parts = left_t
            .iter()
            .zip(right_t.iter())
            .zip(left_prev.iter())
            .zip(right_prev.iter());
        for (column, (((a, b), c), d)) in columns.zip(parts) {
            for (k, part) in [a, b, c, d].into_iter().enumerate() {
                column[k * n..(k + 1) * n].copy_from_slice(part);
            }
        }
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::Error;

    #[test]
    fn paper_layout_offsets() {
        let l = BinocularLayout::default();
        assert_eq!((l.patch(), l.sub_len(), l.dim()), (8, 64, 256));
        let offsets: Vec<usize> = SubField::ALL.iter().map(|&s| l.offset(s)).collect();
        assert_eq!(offsets, [0, 64, 128, 192]);
        assert_eq!(l.range(SubField::RightPrevious), 192..256);
        for (k, s) in SubField::ALL.into_iter().enumerate() {
            assert_eq!(SubField::from_index(k), Some(s));
            assert_eq!(s.index(), k);
        }
        assert_eq!(SubField::from_index(4), None);
        assert!(SubField::LeftPrevious.is_left() && !SubField::LeftPrevious.is_current());
        assert!(!SubField::RightCurrent.is_left() && SubField::RightCurrent.is_current());
    }

    /// A patch set whose value encodes (set, patch, element).
    fn tagged(set: usize, count: usize, len: usize) -> MonocularPatches {
        let data: Vec<f32> = (0..count * len)
            .map(|i| (set * 100_000 + (i / len) * 100 + i % len) as f32)
            .collect();
        MonocularPatches::from_vec(count, len, data).unwrap()
    }

    #[test]
    fn assemble_writes_column_major_sub_fields_in_order() {
        let l = BinocularLayout::new(2);
        let sets: Vec<MonocularPatches> = (0..4).map(|s| tagged(s, 3, 4)).collect();
        let mut out = vec![0.0; l.dim() * 3];
        l.assemble(&sets[0], &sets[1], &sets[2], &sets[3], &mut out)
            .unwrap();
        for j in 0..3 {
            let column = &out[j * l.dim()..(j + 1) * l.dim()];
            for sub in SubField::ALL {
                let got = l.sub_field(column, sub).unwrap();
                assert_eq!(
                    got,
                    sets[sub.index()].patch(j).unwrap(),
                    "column {j} {sub:?}"
                );
            }
        }
    }

    #[test]
    fn assemble_rejects_mismatched_sets() {
        let l = BinocularLayout::new(2);
        let good = MonocularPatches::zeros(3, 4);
        let short = MonocularPatches::zeros(2, 4);
        let wide = MonocularPatches::zeros(3, 9);
        let mut out = vec![0.0; l.dim() * 3];
        assert!(matches!(
            l.assemble(&good, &good, &short, &good, &mut out),
            Err(Error::PatchShape {
                what: "left_t-1 patches",
                ..
            })
        ));
        assert!(matches!(
            l.assemble(&wide, &wide, &wide, &wide, &mut out),
            Err(Error::PatchShape { .. })
        ));
        assert!(matches!(
            l.assemble(&good, &good, &good, &good, &mut out[1..]),
            Err(Error::BufferLength { .. })
        ));
        assert!(matches!(
            l.sub_field(&out[..10], SubField::LeftCurrent),
            Err(Error::BufferLength {
                expected: 16,
                actual: 10,
                ..
            })
        ));
    }
}
