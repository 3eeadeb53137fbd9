//! Benchmark of the spatial planner's criterion kernel (`planner::spatial::kernel::evaluate`) on
//! the built-in `trifinger_peg` (3 square fingers, gravity, precision plane, time-scaled `N`):
//! candidates per second on one thread and on every thread (rayon), the floating-point
//! operations per candidate (counted by hand from the algorithm, see `FLOPS_GRAVITY`)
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

use dynshape::planner::spatial::kernel::{FingerContactTable, PoseTerms, evaluate};
use dynshape::scenario;
use dynshape::system::configuration::configure;
use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};
use rayon::prelude::*;

// The counts (a multiply, an add, a division or a square root is one flop; an FMA two), for
// 3 fingers and the position output (d = 3):
// - `sandwich` (W_i X W_i^T from a 3 x 3 and rho): 9 cross products of 9 flops = 81, + 36 to
//   accumulate; per finger M_eff and S_c: 2 x 117 = 234.
// - Cholesky of M_eff: 6^3/3 + 6 square roots and divisions ~ 90; the root of Q,
//   X = M^-1 L (S_c = L L^T): Cholesky of S_c 90 and one solve with 6 right-hand sides 432.
// - gravity: W W^T in closed form 3 x 51 = 153, its Cholesky 90 and one solve 72; per finger
//   f0 12, S_i 54, its sandwich 117, Gamma 26: 3 x 209 = 627; 9 for Gamma; K = M^-1 K_w: 432.
// - blocks: -sK 36; per block V X 198, the upper triangle of (V X)(V X)^T and its accumulation
//   6 x 12 = 72 (9 blocks), V A 198 (8 times).
// - Jacobi 3 x 3: about 12 rotations of 70 flops + tests = 890; sorting, signs, square roots,
//   the plane's principal angle: about 150.
/// Floating-point operations per candidate without gravity (one block of `N`), by hand.
const FLOPS_NO_GRAVITY: f64 = 3.0 * 234.0 + 90.0 + 90.0 + 432.0 + (198.0 + 72.0) + 890.0 + 150.0;
/// Floating-point operations per candidate with gravity (3 fingers: 9 blocks of `N`), by hand.
const FLOPS_GRAVITY: f64 = 3.0 * 234.0
    + 90.0
    + 90.0
    + 432.0
    + (153.0 + 90.0 + 72.0 + 627.0 + 9.0 + 432.0)
    + 36.0
    + 9.0 * (198.0 + 72.0)
    + 8.0 * 198.0
    + 890.0
    + 150.0;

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

fn peak_flops() -> (f64, f64, usize) {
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
    } else if text.contains(" avx2") {
        4.0
    } else {
        2.0
    };
    (cores as f64 * mhz * 1e6 * 2.0 * lanes * 2.0, mhz, cores)
}

fn main() {
    let runs: usize = std::env::var("DYNSHAPE_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(7);
    let (peak, mhz, cores) = peak_flops();
    println!(
        "threads: {}; peak {:.1} GFlop/s ({} cores x {:.0} MHz x 2 FMA units x 8 doubles x 2)",
        rayon::current_num_threads(),
        peak * 1e-9,
        cores,
        mhz
    );
    for (label, overrides, flops) in [
        ("trifinger_peg (gravity)", vec![], FLOPS_GRAVITY),
        ("trifinger_peg without gravity", vec!["gravity=[0.0, 0.0, 0.0]".to_string()], FLOPS_NO_GRAVITY),
    ] {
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
        let eval = |i: usize| -> f64 {
            let (terms, t) = &sets[i % sets.len()];
            let refs = [&t[0], &t[1], &t[2]];
            match evaluate(black_box(terms), black_box(&refs)) {
                Ok(c) => c.condition_number.unwrap_or(0.0) + c.precision_angle_deg.unwrap_or(0.0),
                Err(_) => 0.0,
            }
        };
        for parallel in [false, true] {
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
                "{label}, {}: wall clock best {:.3e} candidates/s, median {:.3e}, worst {:.3e} over {runs} runs of \
                 {per_run}; per CPU-second best {:.3e} (x {cores} cores = {:.3e}/s on an idle machine); \
                 {flops:.0} flops/candidate -> {:.2} GFlop/s per core = {:.2}% of the peak per core (checksum {:.6e})",
                if parallel { "all threads" } else { "1 thread" },
                best,
                median,
                worst,
                cpu_best,
                cpu_best * cores as f64,
                cpu_best * flops * 1e-9,
                100.0 * cpu_best * flops * cores as f64 / peak,
                checksum
            );
        }
    }
}
