//! The SIMD levels of the AEC crates, detected once per process.
//!
//! # The big picture
//!
//! aec-sparse, aec-render and aec-nac each have kernels for several instruction sets. They
//! name them with one [`Level`], choose the widest one this CPU runs with
//! [`Level::detected`] (the CPU is asked once, then the answer is cached), and test every
//! level a machine has with [`levels_in_test`], which reports the levels it cannot run.
//!
//! Two kinds of kernels use the levels:
//!
//! - **Streaming element-wise kernels** (an axpy, a scaling, a dot product with a fixed set of
//!   accumulators) are written once, generic over [`pulp::Simd`], and run through
//!   [`Level::vectorize`].
//! - **Register-blocked kernels** (a GEMM micro-kernel, in-register transposes, gathers,
//!   masked AVX-512 tails) are written per level with `std::arch` intrinsics, behind a
//!   `match` on the level.
//!
//! # pulp's levels
//!
//! [`Level::vectorize`] runs pulp's `V3` (AVX2 + FMA, 8 `f32` lanes) for both [`Level::Avx2`]
//! and [`Level::Avx512`]: pulp's AVX-512 type needs its `x86-v4` feature, and Cargo features
//! are additive, so enabling it would also switch faer's own kernels (faer uses the same pulp)
//! to AVX-512 on such CPUs and change the bits of the model's matrix products. The kernels
//! that need 16 lanes therefore stay hand-written.
//!
//! # Example
//!
//! ```
//! use aec_simd::Level;
//!
//! let level = Level::detected();
//! assert!(level.runs_here() && Level::Portable.runs_here());
//! // Every level up to the detected one runs here, none above it.
//! assert!(Level::ALL.iter().all(|l| l.runs_here() == (*l <= level)));
//! println!("the kernels run at the {level} level");
//! ```

use std::fmt;
use std::sync::OnceLock;

use serde::{Deserialize, Serialize};

mod testing;

pub use testing::levels_in_test;

/// A family of kernels, in increasing order of width. Kernels of one level need the same CPU
/// features; a wider level includes the features of the narrower ones.
#[derive(Debug, Clone, Copy, PartialEq, Eq, PartialOrd, Ord, Hash, Serialize, Deserialize)]
#[non_exhaustive]
pub enum Level {
    /// Plain Rust, any CPU (auto-vectorised by the compiler for the baseline target).
    Portable,
    /// x86-64-v3: AVX2 and FMA (with BMI1/2, LZCNT and POPCNT, as pulp's `V3` checks), 8 `f32`
    /// lanes.
    Avx2,
    /// x86-64-v3 plus AVX-512 F, BW and VL, 16 `f32` lanes and masked tails.
    Avx512,
}

impl Level {
    /// Every level, narrowest first.
    pub const ALL: [Level; 3] = [Level::Portable, Level::Avx2, Level::Avx512];

    /// The widest level this CPU runs, detected on the first call and cached.
    pub fn detected() -> Self {
        static DETECTED: OnceLock<Level> = OnceLock::new();
        *DETECTED.get_or_init(detect)
    }

    /// Whether this CPU runs the level's kernels (never a SIMD level off x86-64). Calling a
    /// level's `#[target_feature]` kernels is sound only if this is `true`.
    pub fn runs_here(self) -> bool {
        self <= Self::detected()
    }

    /// The level's name: `portable`, `avx2` or `avx512` (as in `AEC_REQUIRE_SIMD`).
    pub fn name(self) -> &'static str {
        match self {
            Level::Portable => "portable",
            Level::Avx2 => "avx2",
            Level::Avx512 => "avx512",
        }
    }

    /// The CPU features the level needs, for messages.
    fn needs(self) -> &'static str {
        match self {
            Level::Portable => "nothing",
            Level::Avx2 => "avx2, fma and the rest of x86-64-v3",
            Level::Avx512 => "avx512f, avx512bw, avx512vl and x86-64-v3",
        }
    }

    /// Runs the pulp kernel `op` with the SIMD type of this level: pulp's `V3` (8 `f32` lanes)
    /// for [`Level::Avx2`] and [`Level::Avx512`] when this CPU runs them (see the crate docs for
    /// why not 16 lanes), else `pulp::Scalar`. `pulp::Scalar` fuses `mul_add` in software, so
    /// a kernel that must match plain `a * b + c` code uses `mul` and `add`.
    #[inline(always)]
    pub fn vectorize<Op: pulp::WithSimd>(self, op: Op) -> Op::Output {
        use pulp::Simd;
        #[cfg(target_arch = "x86_64")]
        if self >= Level::Avx2 && self.runs_here() {
            // SAFETY: `detect` returns `Avx2` or wider only after `V3::try_new` succeeded.
            return Simd::vectorize(unsafe { pulp::x86::V3::new_unchecked() }, op);
        }
        Simd::vectorize(pulp::Scalar, op)
    }
}

impl fmt::Display for Level {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

/// Asks the CPU.
fn detect() -> Level {
    #[cfg(target_arch = "x86_64")]
    if pulp::x86::V3::try_new().is_some() {
        use std::arch::is_x86_feature_detected as has;
        return if has!("avx512f") && has!("avx512bw") && has!("avx512vl") {
            Level::Avx512
        } else {
            Level::Avx2
        };
    }
    Level::Portable
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The detection agrees with the CPU flags of Linux, so the kernel tests of the other
    /// crates run every level this machine has (they would silently test fewer otherwise).
    #[cfg(all(target_arch = "x86_64", target_os = "linux"))]
    #[test]
    fn detection_matches_the_cpu_flags() {
        let info = std::fs::read_to_string("/proc/cpuinfo").unwrap();
        let flags: Vec<&str> = info
            .lines()
            .find(|l| l.starts_with("flags"))
            .unwrap()
            .split_whitespace()
            .collect();
        let has_all = |fs: &[&str]| fs.iter().all(|f| flags.contains(f));
        // `abm` is LZCNT in /proc/cpuinfo.
        let v3 = ["avx2", "fma", "bmi1", "bmi2", "abm", "popcnt"];
        let expected = if has_all(&v3) && has_all(&["avx512f", "avx512bw", "avx512vl"]) {
            Level::Avx512
        } else if has_all(&v3) {
            Level::Avx2
        } else {
            Level::Portable
        };
        assert_eq!(Level::detected(), expected);
    }

    #[test]
    fn names_and_order() {
        let names: Vec<String> = Level::ALL.iter().map(|l| l.to_string()).collect();
        assert_eq!(names, ["portable", "avx2", "avx512"]);
        assert!(Level::ALL.is_sorted());
    }
}
