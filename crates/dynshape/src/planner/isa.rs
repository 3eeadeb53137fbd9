//! The instruction set of the planners' hot loops (the planar [`kernel::finger_table`] and
//! [`kernel::gram_block`], the spatial [`spatial_kernel::evaluate`] and
//! [`spatial_kernel::evaluate_screened`]), chosen at run time: the one place that decides.
//!
//! Why: the program is built for the target's baseline (plain x86-64, SSE2, on x86-64), so the
//! release binary runs on every x86-64 CPU. The loops are plain arithmetic on small fixed-size
//! arrays that the compiler vectorises (the spatial kernel's rows of six: three SSE2 registers,
//! or one AVX2 register and a half), so they are compiled three times, and [`Isa::detect`] picks
//! the widest copy whose every compiled-in feature the CPU reports ([`is_x86_feature_detected!`]):
//!
//! | path       | compiled with                                   | lanes (`f64`) |
//! |------------|-------------------------------------------------|---------------|
//! | `baseline` | the build target's features (SSE2 on x86-64)    | 2             |
//! | `avx2`     | `avx2,fma`                                      | 4             |
//! | `avx512`   | `avx512f,avx512vl,avx512dq,avx512bw,fma`        | 8             |
//!
//! The results are bit-identical on every path: every lane performs the scalar kernel's
//! operations in its order, and IEEE add, multiply, divide and square root are exactly rounded
//! whatever the vector width. The planar kernel's fused multiply-adds are explicit
//! ([`f64::mul_add`]; Rust never fuses `a * b + c` by itself): with FMA they are one instruction,
//! on the SSE2 baseline a call to the C library's `fma`, which is correctly rounded too (same
//! bits, slower); the spatial kernel has none. Tests compare each path this CPU runs with the
//! baseline on the built-in peg (planar) and on random trifinger candidates (spatial).
//!
//! `DYNSHAPE_ISA=baseline|avx2|avx512` in the environment forces a path (for comparisons and
//! timings). A forced path this CPU cannot run, or an unknown name, is an error naming the
//! variable, the missing features and the paths that would run: never a silent fallback (a
//! timing or comparison would then measure something other than what was asked for) and never
//! an illegal instruction.
//!
//! The only `unsafe` of the project: calling a function compiled for features the caller was not
//! compiled with. It is sound because an [`Isa`] is only made by [`Isa::baseline`] (nothing beyond
//! the build target) or by [`Isa::checked`] after the CPU reported every feature of the copy.

#![allow(unsafe_code)]

use super::planar::kernel::{self, FingerTable, GramOut, PairBlock, PlanarFinger, PoseFrame};
use super::spatial::kernel::{self as spatial_kernel, Criterion, FingerContactTable, KernelError, PoseTerms, Screened};
use crate::error::Error;

/// Every path this CPU runs, narrowest first (for the tests that compare them).
#[cfg(test)]
pub(crate) fn paths_this_cpu_runs() -> Vec<Isa> {
    Path::ALL.into_iter().filter_map(Isa::checked).collect()
}

/// The environment variable that forces a path.
const ISA_VARIABLE: &str = "DYNSHAPE_ISA";

/// One compiled copy of the hot loops.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) enum Path {
    /// The build target's features only (SSE2 on x86-64): runs on every CPU of the target.
    Baseline,
    /// AVX2 and FMA (x86-64 CPUs from 2013 on).
    Avx2,
    /// AVX-512 F, VL, DQ and BW with FMA.
    Avx512,
}

impl Path {
    /// Every path, narrowest first.
    pub(crate) const ALL: [Path; 3] = [Path::Baseline, Path::Avx2, Path::Avx512];

    /// The name in `DYNSHAPE_ISA` and in the plan's `timings.instruction_set`.
    pub(crate) fn name(self) -> &'static str {
        match self {
            Path::Baseline => "baseline",
            Path::Avx2 => "avx2",
            Path::Avx512 => "avx512",
        }
    }

    /// The CPU features the copy is compiled with that this CPU does not report (empty: it runs
    /// here). Must list every feature of the copy's `#[target_feature]`, and the features those
    /// imply in rustc (`avx512f` implies `avx2`, `fma` and `f16c`; `avx2` and `fma` imply `avx`).
    pub(crate) fn missing_features(self) -> Vec<&'static str> {
        #[cfg(target_arch = "x86_64")]
        {
            use std::arch::is_x86_feature_detected as has;
            let checks: &[(&'static str, bool)] = match self {
                Path::Baseline => &[],
                Path::Avx2 => &[("avx", has!("avx")), ("avx2", has!("avx2")), ("fma", has!("fma"))],
                Path::Avx512 => &[
                    ("avx", has!("avx")),
                    ("avx2", has!("avx2")),
                    ("fma", has!("fma")),
                    ("f16c", has!("f16c")),
                    ("avx512f", has!("avx512f")),
                    ("avx512vl", has!("avx512vl")),
                    ("avx512dq", has!("avx512dq")),
                    ("avx512bw", has!("avx512bw")),
                ],
            };
            checks.iter().filter(|(_, present)| !present).map(|(name, _)| *name).collect()
        }
        #[cfg(not(target_arch = "x86_64"))]
        match self {
            Path::Baseline => Vec::new(),
            Path::Avx2 | Path::Avx512 => vec!["x86_64"],
        }
    }
}

/// Calls the copy of `$name` that `$isa`'s path selects (one module per path, made by
/// [`compiled_copies!`]).
macro_rules! on_path {
    ($isa:ident, $name:ident($($arg:expr),*)) => {
        match $isa.path {
            Path::Baseline => baseline::$name($($arg),*),
            // SAFETY (both): an `Isa` on this path is only made by `checked`, after the CPU
            // reported every feature the copy is compiled with.
            #[cfg(target_arch = "x86_64")]
            Path::Avx2 => unsafe { avx2::$name($($arg),*) },
            #[cfg(target_arch = "x86_64")]
            Path::Avx512 => unsafe { avx512::$name($($arg),*) },
            #[cfg(not(target_arch = "x86_64"))]
            Path::Avx2 | Path::Avx512 => unreachable!("`checked` refuses x86 paths on other targets"),
        }
    };
}
/// One module per path (`baseline`, `avx2`, `avx512`) holding a copy of each hot loop compiled
/// with the path's `#[target_feature]` (the baseline with none); `LANES` in a body is the path's
/// lane count. Each body is written once here, so the copies cannot drift apart.
macro_rules! compiled_copies {
    ($(fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? $body:block)*) => {
        mod baseline {
            use super::*;
            #[allow(dead_code)]
            const LANES: usize = BASELINE_LANES;
            $(#[inline]
            pub(super) fn $name($($arg: $ty),*) $(-> $ret)? $body)*
        }
        #[cfg(target_arch = "x86_64")]
        mod avx2 {
            use super::*;
            #[allow(dead_code)]
            const LANES: usize = AVX2_LANES;
            $(#[target_feature(enable = "avx2,fma")]
            pub(super) fn $name($($arg: $ty),*) $(-> $ret)? $body)*
        }
        #[cfg(target_arch = "x86_64")]
        mod avx512 {
            use super::*;
            #[allow(dead_code)]
            const LANES: usize = AVX512_LANES;
            $(#[target_feature(enable = "avx512f,avx512vl,avx512dq,avx512bw,fma")]
            pub(super) fn $name($($arg: $ty),*) $(-> $ret)? $body)*
        }
    };
}

/// Which copy of the hot loops runs. Only [`Isa::baseline`] and [`Isa::checked`] make one, so
/// holding an `Isa` proves that its copy runs on this CPU.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Isa {
    path: Path,
}

/// Lanes of the baseline copy: one SSE2 register of `f64`.
const BASELINE_LANES: usize = 2;
/// Lanes of the AVX2 copy: one AVX2 register of `f64`.
#[cfg(target_arch = "x86_64")]
const AVX2_LANES: usize = 4;
/// Lanes of the AVX-512 copy ([`kernel::MAX_LANES`] is the largest of the three).
#[cfg(target_arch = "x86_64")]
const AVX512_LANES: usize = kernel::MAX_LANES;

impl Isa {
    /// The path `DYNSHAPE_ISA` asks for, or else the widest this CPU runs.
    ///
    /// # Errors
    /// [`Error::InvalidField`] on `DYNSHAPE_ISA` when it names an unknown path or one this CPU
    /// cannot run.
    pub fn detect() -> Result<Self, Error> {
        let value = std::env::var(ISA_VARIABLE).ok();
        Self::choose(value.as_deref(), Self::checked)
    }

    /// [`Isa::detect`] for the value `forced` of `DYNSHAPE_ISA` (`None` or empty: not set) and the
    /// CPU check `check` (separate so that the tests can play a CPU without AVX).
    fn choose(forced: Option<&str>, check: impl Fn(Path) -> Option<Isa>) -> Result<Self, Error> {
        let forced = forced.map(str::trim).filter(|v| !v.is_empty());
        let Some(name) = forced else {
            // Widest first; the baseline always runs.
            return Ok(Path::ALL.iter().rev().find_map(|&p| check(p)).unwrap_or_else(Isa::baseline));
        };
        let runnable =
            || Path::ALL.iter().filter(|&&p| check(p).is_some()).map(|p| p.name()).collect::<Vec<_>>().join(", ");
        let Some(path) = Path::ALL.into_iter().find(|p| p.name().eq_ignore_ascii_case(name)) else {
            return Err(Error::invalid(
                ISA_VARIABLE,
                format!("`{name}` is not an instruction set of the planner (baseline, avx2, avx512)"),
                format!("unset {ISA_VARIABLE}, or set it to one this CPU runs: {}", runnable()),
            ));
        };
        check(path).ok_or_else(|| {
            Error::invalid(
                ISA_VARIABLE,
                format!("`{}` was asked for, but this CPU lacks {}", path.name(), path.missing_features().join(", ")),
                format!("unset {ISA_VARIABLE} to take the widest path this CPU runs, or choose one of: {}", runnable()),
            )
        })
    }

    /// The build target's copy: runs everywhere the program does.
    pub fn baseline() -> Self {
        Isa { path: Path::Baseline }
    }

    /// The copy `path` if this CPU reports every feature it is compiled with.
    pub(crate) fn checked(path: Path) -> Option<Self> {
        path.missing_features().is_empty().then_some(Isa { path })
    }

    /// `"baseline"`, `"avx2"` or `"avx512"`, for the plan's timings.
    pub fn name(self) -> &'static str {
        self.path.name()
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
        on_path!(self, finger_table(f, px, py, frame, min_ratio, out))
    }

    /// [`kernel::gram_block`] on this instruction set.
    pub(crate) fn gram_block(self, frame: &PoseFrame, block: &PairBlock<'_>, out: &mut GramOut) -> usize {
        on_path!(self, gram_block(frame, block, out))
    }

    /// [`spatial_kernel::evaluate`] (the spatial criterion of one candidate) on this instruction
    /// set.
    ///
    /// # Errors
    /// As [`spatial_kernel::evaluate`].
    pub fn spatial_evaluate(self, pose: &PoseTerms, fingers: &[&FingerContactTable]) -> Result<Criterion, KernelError> {
        on_path!(self, spatial_evaluate(pose, fingers))
    }

    /// [`spatial_kernel::evaluate_screened`] (as the spatial planner calls the kernel) on this
    /// instruction set.
    ///
    /// # Errors
    /// As [`spatial_kernel::evaluate_screened`].
    pub fn spatial_evaluate_screened(
        self,
        pose: &PoseTerms,
        fingers: &[&FingerContactTable],
    ) -> Result<Screened, KernelError> {
        on_path!(self, spatial_evaluate_screened(pose, fingers))
    }
}

compiled_copies! {
    fn finger_table(
        f: &PlanarFinger,
        px: &[f64],
        py: &[f64],
        frame: &PoseFrame,
        min_ratio: f64,
        out: &mut FingerTable,
    ) {
        kernel::finger_table(f, px, py, frame, min_ratio, out)
    }
    fn gram_block(frame: &PoseFrame, block: &PairBlock<'_>, out: &mut GramOut) -> usize {
        kernel::gram_block::<LANES>(frame, block, out)
    }
    fn spatial_evaluate(pose: &PoseTerms, fingers: &[&FingerContactTable]) -> Result<Criterion, KernelError> {
        spatial_kernel::evaluate(pose, fingers)
    }
    fn spatial_evaluate_screened(pose: &PoseTerms, fingers: &[&FingerContactTable]) -> Result<Screened, KernelError> {
        spatial_kernel::evaluate_screened(pose, fingers)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A CPU that runs exactly the paths in `runs`.
    fn cpu(runs: &'static [Path]) -> impl Fn(Path) -> Option<Isa> {
        move |p| runs.contains(&p).then_some(Isa { path: p })
    }

    #[test]
    fn unset_takes_the_widest_path_the_cpu_runs() {
        assert_eq!(Isa::choose(None, cpu(&Path::ALL)).unwrap().path, Path::Avx512);
        assert_eq!(Isa::choose(Some(" "), cpu(&Path::ALL)).unwrap().path, Path::Avx512);
        assert_eq!(Isa::choose(None, cpu(&[Path::Baseline, Path::Avx2])).unwrap().path, Path::Avx2);
        assert_eq!(Isa::choose(None, cpu(&[Path::Baseline])).unwrap().path, Path::Baseline);
    }

    #[test]
    fn a_forced_path_runs_when_available_and_is_an_error_otherwise() {
        let nehalem = cpu(&[Path::Baseline]);
        assert_eq!(Isa::choose(Some("baseline"), &nehalem).unwrap().path, Path::Baseline);
        assert_eq!(Isa::choose(Some("AVX2"), cpu(&Path::ALL)).unwrap().path, Path::Avx2);
        for asked in ["avx2", "avx512"] {
            let e = Isa::choose(Some(asked), &nehalem).unwrap_err().to_string();
            assert!(e.contains("DYNSHAPE_ISA") && e.contains(asked) && e.contains("choose one of: baseline"), "{e}");
        }
        let e = Isa::choose(Some("sse9"), &nehalem).unwrap_err().to_string();
        assert!(
            e.contains("`sse9` is not an instruction set") && e.contains("set it to one this CPU runs: baseline"),
            "{e}"
        );
    }

    #[test]
    fn the_checked_paths_agree_with_the_cpu_report() {
        assert!(Isa::checked(Path::Baseline).is_some());
        for p in Path::ALL {
            assert_eq!(Isa::checked(p).is_some(), p.missing_features().is_empty(), "{p:?}");
            if let Some(isa) = Isa::checked(p) {
                assert_eq!((isa.path, isa.name()), (p, p.name()));
            }
        }
        // A CPU with AVX-512 has AVX2 (the wider path's features include the narrower's).
        if Isa::checked(Path::Avx512).is_some() {
            assert!(Isa::checked(Path::Avx2).is_some());
        }
    }
}
