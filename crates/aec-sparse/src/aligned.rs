//! A growable `f32` buffer whose data starts on a 64-byte boundary.

use std::ops::{Deref, DerefMut};

use serde::{Deserialize, Deserializer, Serialize, Serializer};

/// Values per 64-byte line.
const LINE: usize = 16;

/// An `f32` buffer aligned to 64 bytes (one cache line, one AVX-512 vector), so that the kernels'
/// full-vector loads of a column that starts at a multiple of 16 values never split a cache line
/// (`Vec<f32>` from the system allocator is only 16-byte aligned). Dereferences to its `len()`
/// values; the alignment padding is not visible.
#[derive(Debug, Default)]
pub struct AlignedVec {
    buf: Vec<f32>,
    off: usize,
    len: usize,
}

impl AlignedVec {
    /// `len` zeros.
    pub fn zeros(len: usize) -> Self {
        let buf = vec![0.0f32; len + LINE - 1];
        let off = buf.as_ptr().align_offset(4 * LINE);
        // align_offset on a 4-byte-aligned pointer to a 64-byte boundary is < 16 elements.
        debug_assert!(off < LINE);
        Self { buf, off, len }
    }

    /// A copy of `data`.
    pub fn from_slice(data: &[f32]) -> Self {
        let mut v = Self::zeros(data.len());
        v.copy_from_slice(data);
        v
    }

    /// Makes the buffer at least `len` long (new values zero; old ones are not kept when it has
    /// to reallocate: a workspace).
    pub fn grow(&mut self, len: usize) {
        if self.len < len {
            *self = Self::zeros(len);
        }
    }
}

impl Clone for AlignedVec {
    /// A copy in a new, again aligned, allocation (`Vec::clone` would not keep the offset right).
    fn clone(&self) -> Self {
        Self::from_slice(self)
    }
}

impl Deref for AlignedVec {
    type Target = [f32];
    fn deref(&self) -> &[f32] {
        &self.buf[self.off..self.off + self.len]
    }
}

impl DerefMut for AlignedVec {
    fn deref_mut(&mut self) -> &mut [f32] {
        &mut self.buf[self.off..self.off + self.len]
    }
}

impl PartialEq for AlignedVec {
    fn eq(&self, other: &Self) -> bool {
        **self == **other
    }
}

impl From<Vec<f32>> for AlignedVec {
    fn from(v: Vec<f32>) -> Self {
        Self::from_slice(&v)
    }
}

impl Serialize for AlignedVec {
    /// As the `Vec<f32>` of its values (the same format, so checkpoints do not change).
    fn serialize<S: Serializer>(&self, serializer: S) -> Result<S::Ok, S::Error> {
        (**self).serialize(serializer)
    }
}

impl<'de> Deserialize<'de> for AlignedVec {
    fn deserialize<D: Deserializer<'de>>(deserializer: D) -> Result<Self, D::Error> {
        Vec::<f32>::deserialize(deserializer).map(Self::from)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn aligned_and_sized() {
        for len in [0usize, 1, 15, 16, 17, 1000] {
            let mut v = AlignedVec::zeros(len);
            assert_eq!(v.len(), len);
            assert_eq!(v.as_ptr() as usize % 64, 0);
            v.iter_mut().enumerate().for_each(|(i, x)| *x = i as f32);
            let c = v.clone();
            assert_eq!(c.as_ptr() as usize % 64, 0);
            assert_eq!(c, v);
            let bytes = bincode::serde::encode_to_vec(&v, bincode::config::standard()).unwrap();
            let plain =
                bincode::serde::encode_to_vec(v.to_vec(), bincode::config::standard()).unwrap();
            assert_eq!(bytes, plain);
            let (back, _): (AlignedVec, usize) =
                bincode::serde::decode_from_slice(&bytes, bincode::config::standard()).unwrap();
            assert_eq!(back, v);
            assert_eq!(back.as_ptr() as usize % 64, 0);
            v.grow(len + 5);
            assert_eq!(v.len(), len + 5);
            assert_eq!(v.as_ptr() as usize % 64, 0);
        }
    }
}
