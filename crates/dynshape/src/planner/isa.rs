//! The instruction set of the planner's two hot loops ([`kernel::finger_table`] and
//! [`search::gram_block`]), chosen at run time.
//!
//! Why: both loops are written as plain element-wise arithmetic that the compiler vectorises; the
//! build's baseline (x86-64-v3, `.cargo/config.toml`) gives 4-wide AVX2, while the AVX-512 CPUs of
//! this machine kind run 8 lanes. Compiling a second copy of each loop with AVX-512 enabled and
//! picking it after checking the CPU keeps one binary that runs everywhere the baseline does. The
//! results are bit-identical on either path: every lane performs the scalar kernel's operations
//! in its order (IEEE add, multiply, divide, square root and fused multiply-add are exactly
//! rounded whatever the vector width); a test checks it on the built-in peg.
//!
//! The only `unsafe` of the project: calling a function compiled for features the caller was not
//! compiled with. It is sound because an [`Isa`] that selects AVX-512 is only made by
//! [`Isa::detect`] after the CPU reported every feature the copy was compiled for.
//!
//! `DYNSHAPE_ISA=baseline` in the environment forces the baseline path (for comparisons).

#![allow(unsafe_code)]

use super::kernel::{self, FingerTable, PlanarFinger, PoseFrame};
use super::search::{self, GramOut, PairBlock};

/// Which copy of the hot loops runs. Only [`Isa::detect`] and [`Isa::baseline`] make one.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Isa {
    avx512: bool,
}

/// Lanes of the baseline copy: one AVX2 register of `f64`.
const BASELINE_LANES: usize = 4;
/// Lanes of the AVX-512 copy ([`search::MAX_LANES`] is the larger of the two).
#[cfg(target_arch = "x86_64")]
const AVX512_LANES: usize = search::MAX_LANES;

impl Isa {
    /// The widest copy this CPU runs, unless `DYNSHAPE_ISA=baseline`.
    pub fn detect() -> Self {
        if std::env::var("DYNSHAPE_ISA").is_ok_and(|v| v.eq_ignore_ascii_case("baseline")) {
            return Self::baseline();
        }
        #[cfg(target_arch = "x86_64")]
        let avx512 = std::arch::is_x86_feature_detected!("avx512f")
            && std::arch::is_x86_feature_detected!("avx512vl")
            && std::arch::is_x86_feature_detected!("avx512dq")
            && std::arch::is_x86_feature_detected!("avx512bw")
            && std::arch::is_x86_feature_detected!("fma");
        #[cfg(not(target_arch = "x86_64"))]
        let avx512 = false;
        Isa { avx512 }
    }

    /// The build's baseline copy.
    pub fn baseline() -> Self {
        Isa { avx512: false }
    }

    /// `"avx512"` or `"baseline"`, for the plan's timings.
    pub fn name(self) -> &'static str {
        if self.avx512 { "avx512" } else { "baseline" }
    }

    /// [`kernel::finger_table`] on this instruction set.
    pub fn finger_table(
        self,
        f: &PlanarFinger,
        px: &[f64],
        py: &[f64],
        frame: &PoseFrame,
        min_ratio: f64,
        out: &mut FingerTable,
    ) {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: `avx512` is only true when `detect` found every feature `finger_table_avx512`
            // is compiled with.
            unsafe { finger_table_avx512(f, px, py, frame, min_ratio, out) };
            return;
        }
        kernel::finger_table(f, px, py, frame, min_ratio, out);
    }

    /// [`search::gram_block`] on this instruction set.
    pub fn gram_block(self, frame: &PoseFrame, block: &PairBlock<'_>, out: &mut GramOut) -> usize {
        #[cfg(target_arch = "x86_64")]
        if self.avx512 {
            // SAFETY: as in `finger_table`.
            return unsafe { gram_block_avx512(frame, block, out) };
        }
        search::gram_block::<BASELINE_LANES>(frame, block, out)
    }
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,fma")]
fn finger_table_avx512(
    f: &PlanarFinger,
    px: &[f64],
    py: &[f64],
    frame: &PoseFrame,
    min_ratio: f64,
    out: &mut FingerTable,
) {
    kernel::finger_table(f, px, py, frame, min_ratio, out);
}

#[cfg(target_arch = "x86_64")]
#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,fma")]
fn gram_block_avx512(frame: &PoseFrame, block: &PairBlock<'_>, out: &mut GramOut) -> usize {
    search::gram_block::<AVX512_LANES>(frame, block, out)
}
