//! Benchmark of the spatial planner's criterion kernel (`planner::spatial::kernel::evaluate`) on
//! the built-in `trifinger_peg` (3 square fingers, gravity, precision plane, time-scaled `N`):
//! candidates per second on one thread and on every thread (rayon), the floating-point
//! operations per candidate (counted by hand from the algorithm, see `flops`)
//! and the fraction of the machine's peak that this is.
//!
//! `cargo bench -p dynshape --bench plan_spatial_kernel` (release profile). The candidates are
//! the nominal grasp at object poses shifted on a seeded random grid of +-2 mm (fingers placed by
//! the general path's inverse kinematics); the per (pose, finger, contact) tables are built
//! before the timing, as the planner builds them once per reachable contact. Each setting is
//! timed `DYNSHAPE_BENCH_RUNS` times (default 7): best and median. The peak is
//! `cores x clock x 2 FMA units x 8 doubles (AVX-512) x 2 flops`, from /proc/cpuinfo's first
//! "cpu MHz" (the nominal clock: turbo is not counted).

use std::hint::black_box;
use std::time::Instant;

use dynshape::planner::Isa;
use dynshape::planner::spatial::kernel::{FingerContactTable, PoseTerms};
use dynshape::scenario;
use dynshape::system::configuration::configure;
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use rayon::prelude::*;

// The counts, by hand from the code of `planner/spatial/kernel.rs` (a multiply, an add, a
// division or a square root is one flop; the kernel is built for the SSE2 baseline, without
// fused multiply-adds), for `nf` fingers and the position output (d = 3):
// - the sums of the per-finger packed 6 x 6 tables (M_eff and S_c): 2 x 21 adds per finger;
// - two 6 x 6 Cholesky factorisations (`cholesky6`): 97 each (55 for the columns, 30 for the
//   pivots, 6 square roots and 6 divisions);
// - the root X = L_M^-T (L_M^-1 L_S): 91 (the lower-triangular inner solve) + 216;
// - with gravity: the 3 x 3 Schur complement of W W^T and the rest force y: 162; per finger f0
//   12, S_i 54, its sandwich 117, Gamma 26 (209); Gamma into K_w 9; A' = L_S^-1 (-s K_w X) 684;
// - F_0 = P X: 108 (P's 3 non-zeros a row);
// - per block the upper triangle of F F^T, 78; per block but the last F A', 216;
// - the 3 x 3 Jacobi: 73 a rotation (the rotation's scalars 16, the two-sided update 36, the
//   vectors 18, the test 3), `JACOBI_ROTATIONS` of them (the mean on this benchmark's candidates,
//   counted once with a counter in the rotation loop) and a last sweep of 3 tests of 3 flops;
// - the sort, the signs, 3 square roots, c, and the precision plane's angle: about 120.
/// Mean Jacobi rotations per candidate on this benchmark's candidates (with and without gravity).
const JACOBI_ROTATIONS: [f64; 2] = [9.0, 9.0];

/// Floating-point operations per candidate of `nf` fingers, d = 3, by hand (see above).
fn flops(nf: usize, gravity: bool) -> f64 {
    let nf = nf as f64;
    let blocks = if gravity { 3.0 * nf } else { 1.0 };
    let rotations = JACOBI_ROTATIONS[usize::from(!gravity)];
    let mut f = 2.0 * 21.0 * nf + 2.0 * 97.0 + 91.0 + 216.0 + 108.0;
    if gravity {
        f += 162.0 + 209.0 * nf + 9.0 + 684.0;
    }
    f += 78.0 * blocks + 216.0 * (blocks - 1.0);
    f += 73.0 * rotations + 9.0 + 120.0;
    f
}

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// CPU time of this process so far (user + system, every thread), s, from /proc/self/stat (clock
/// ticks of 1/100 s): with the machine shared, candidates per CPU-second say what an idle core
/// would do.
fn cpu_seconds() -> f64 {
    let stat = std::fs::read_to_string("/proc/self/stat").unwrap_or_default();
    // Fields after the parenthesised command name: state is field 3, utime 14, stime 15.
    let rest = stat.rsplit_once(')').map_or("", |(_, r)| r);
    let f: Vec<f64> = rest.split_whitespace().map(|v| v.parse().unwrap_or(0.0)).collect();
    (f.get(11).copied().unwrap_or(0.0) + f.get(12).copied().unwrap_or(0.0)) / 100.0
}

/// The machine's peak, flop/s: `cores x clock x 2 FMA units x lanes x 2` with the widest vector
/// the CPU reports (8 doubles with AVX-512, 4 with AVX2 and FMA, 2 otherwise), the clock from
/// /proc/cpuinfo's first "cpu MHz" (the nominal clock: turbo is not counted). Also the clock, the
/// cores and the lanes.
fn peak_flops() -> (f64, f64, usize, f64) {
    let text = std::fs::read_to_string("/proc/cpuinfo").unwrap_or_default();
    let mhz = text
        .lines()
        .find(|l| l.starts_with("cpu MHz"))
        .and_then(|l| l.split(':').nth(1))
        .and_then(|v| v.trim().parse::<f64>().ok())
        .unwrap_or(0.0);
    let cores = text.lines().filter(|l| l.starts_with("processor")).count().max(1);
    let lanes = if text.contains(" avx512f") {
        8.0
    } else if text.contains(" avx2") && text.contains(" fma") {
        4.0
    } else {
        2.0
    };
    (cores as f64 * mhz * 1e6 * 2.0 * lanes * 2.0, mhz, cores, lanes)
}

fn main() {
    let runs: usize = std::env::var("DYNSHAPE_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(7);
    let (peak, mhz, cores, lanes) = peak_flops();
    println!(
        "threads: {}; assumed peak {:.1} GFlop/s ({} cores x {:.0} MHz x 2 FMA units x {lanes} doubles x 2); \
         load average {}",
        rayon::current_num_threads(),
        peak * 1e-9,
        cores,
        mhz,
        load_average()
    );
    // The path the planner takes here (`DYNSHAPE_ISA` forces one), and the baseline for comparison.
    let detected = Isa::detect().expect("DYNSHAPE_ISA names a path this CPU runs");
    let isas: Vec<Isa> = if detected == Isa::baseline() { vec![detected] } else { vec![detected, Isa::baseline()] };
    for (label, overrides, gravity) in [
        ("trifinger_peg (gravity)", vec![], true),
        ("trifinger_peg without gravity", vec!["gravity=[0.0, 0.0, 0.0]".to_string()], false),
    ] {
        let flops = flops(3, gravity);
        let loaded = scenario::load("trifinger_peg", &overrides).expect("built-in trifinger_peg");
        let built = scenario::build(&loaded.scenario).expect("builds");
        let model = &built.model;
        let options = built.analysis_options();
        let mut rng = ChaCha8Rng::seed_from_u64(10);
        let mut sets: Vec<(PoseTerms, Vec<FingerContactTable>)> = Vec::new();
        while sets.len() < 64 {
            let mut pose = built.pose;
            for k in 0..3 {
                pose.position[k] += 0.002 * (2.0 * rng.random::<f64>() - 1.0);
            }
            let Ok(config) = configure(model, &pose, None) else { continue };
            let terms = PoseTerms::new(model, &pose, &options).expect("fast path");
            let tables: Result<Vec<_>, _> = (0..model.hand.fingers.len())
                .map(|i| {
                    FingerContactTable::new(
                        model,
                        i,
                        &config.finger_angles[i],
                        &config.contact_points[i],
                        &pose.position,
                    )
                })
                .collect();
            if let Ok(t) = tables {
                sets.push((terms, t));
            }
        }
        let per_run: usize =
            std::env::var("DYNSHAPE_BENCH_CANDIDATES").ok().and_then(|v| v.parse().ok()).unwrap_or(2_000_000);
        for (isa, parallel) in isas.iter().flat_map(|&isa| [(isa, false), (isa, true)]) {
            let eval = |i: usize| -> f64 {
                let (terms, t) = &sets[i % sets.len()];
                let refs = [&t[0], &t[1], &t[2]];
                match isa.spatial_evaluate(black_box(terms), black_box(&refs)) {
                    Ok(c) => c.condition_number.unwrap_or(0.0) + c.precision_angle_deg.unwrap_or(0.0),
                    Err(_) => 0.0,
                }
            };
            let mut rates = Vec::new();
            let mut cpu_rates = Vec::new();
            let mut checksum = 0.0;
            for _ in 0..runs {
                let t = Instant::now();
                let cpu0 = cpu_seconds();
                checksum = if parallel {
                    (0..per_run).into_par_iter().with_min_len(4096).map(eval).sum::<f64>()
                } else {
                    (0..per_run).map(eval).sum::<f64>()
                };
                rates.push(per_run as f64 / t.elapsed().as_secs_f64());
                cpu_rates.push(per_run as f64 / (cpu_seconds() - cpu0).max(0.01));
            }
            cpu_rates.sort_by(|a, b| b.total_cmp(a));
            rates.sort_by(|a, b| b.total_cmp(a));
            let best = rates[0];
            let median = rates[rates.len() / 2];
            let worst = rates[rates.len() - 1];
            let cpu_best = cpu_rates[0];
            println!(
                "{label}, {} path, {}: wall clock best {:.3e} candidates/s, median {:.3e}, worst {:.3e} over {runs} runs of \
                 {per_run}; per CPU-second best {:.3e} (x {cores} cores = {:.3e}/s on an idle machine); \
                 {flops:.0} flops/candidate -> {:.2} GFlop/s per core = {:.2}% of the peak per core; load average {} \
                 (checksum {:.6e})",
                isa.name(),
                if parallel { "all threads" } else { "1 thread" },
                best,
                median,
                worst,
                cpu_best,
                cpu_best * cores as f64,
                cpu_best * flops * 1e-9,
                100.0 * cpu_best * flops * cores as f64 / peak,
                load_average(),
                checksum
            );
        }
    }
}
