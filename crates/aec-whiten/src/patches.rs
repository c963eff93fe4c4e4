//! The normalised patches of one eye, one time step and one scale: what a [`Scale`](crate::Scale)
//! extracts and what [`BinocularLayout::assemble`](crate::BinocularLayout::assemble) combines.

use serde::{Deserialize, Serialize};

use crate::error::{Error, Result, check_len};

/// The normalised patches of one eye at one time step for one scale: `count` patches of `len`
/// values, patch `j` contiguous at `j * len ..`.
///
/// The agent keeps the set of the previous iteration and reuses it as the `t-1` half of the
/// binocular patches (swap the current and previous sets instead of copying).
#[derive(Debug, PartialEq, Serialize, Deserialize)]
pub struct MonocularPatches {
    count: usize,
    len: usize,
    data: Vec<f32>,
}

impl Clone for MonocularPatches {
    fn clone(&self) -> Self {
        Self {
            count: self.count,
            len: self.len,
            data: self.data.clone(),
        }
    }

    /// Copies `source` into this set's buffer, allocating only if it is too small (a derived
    /// `clone_from` would allocate a new one: the agent copies a frame's patches into the
    /// previous frame's at every episode start).
    fn clone_from(&mut self, source: &Self) {
        self.count = source.count;
        self.len = source.len;
        self.data.clone_from(&source.data);
    }
}

impl MonocularPatches {
    /// `count` all-zero patches of `len` values each.
    pub fn zeros(count: usize, len: usize) -> Self {
        Self {
            count,
            len,
            data: vec![0.0; count * len],
        }
    }

    /// Wraps `data` (`count * len` values, patch after patch) as a patch set.
    ///
    /// # Errors
    /// [`Error::BufferLength`] if `data` does not have `count * len` values.
    pub fn from_vec(count: usize, len: usize, data: Vec<f32>) -> Result<Self> {
        check_len("patch data", count * len, data.len())?;
        Ok(Self { count, len, data })
    }

    /// Number of patches.
    pub fn count(&self) -> usize {
        self.count
    }

    /// Values per patch.
    pub fn patch_len(&self) -> usize {
        self.len
    }

    /// Patch `j`, or `None` if out of range.
    pub fn patch(&self, j: usize) -> Option<&[f32]> {
        (j < self.count).then(|| &self.data[j * self.len..(j + 1) * self.len])
    }

    /// Iterator over the patches in order.
    pub fn iter(&self) -> std::slice::ChunksExact<'_, f32> {
        self.data.chunks_exact(self.len.max(1))
    }

    /// All values, patch after patch.
    pub fn as_slice(&self) -> &[f32] {
        &self.data
    }

    /// All values, patch after patch, to write (a [`Scale`](crate::Scale) extracts into them).
    pub(crate) fn as_mut_slice(&mut self) -> &mut [f32] {
        &mut self.data
    }

    pub(crate) fn check_shape(&self, what: &'static str, count: usize, len: usize) -> Result<()> {
        if self.count == count && self.len == len {
            Ok(())
        } else {
            Err(Error::PatchShape {
                what,
                expected_count: count,
                expected_len: len,
                actual_count: self.count,
                actual_len: self.len,
            })
        }
    }
}
