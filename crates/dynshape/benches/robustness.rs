//! Benchmark of `dynshape robustness` on the built-ins `trifinger_peg` and `peg` at their default
//! draws (`uncertainty.draws`): the wall time of the library call (the command without start-up
//! and output), best and median over a few runs, and the time per draw.
//!
//! `cargo bench -p dynshape --bench robustness` (release profile); `DYNSHAPE_BENCH_RUNS` sets the
//! number of runs (default 3).

use std::time::Instant;

use dynshape::pipeline::{Hooks, Input, RobustnessRequest, Source, robustness};

fn main() {
    let runs: usize = std::env::var("DYNSHAPE_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(3);
    println!("threads: {}", rayon::current_num_threads());
    for name in ["trifinger_peg", "peg"] {
        let request = RobustnessRequest {
            input: Input { source: Source::Named(name.into()), overrides: Vec::new() },
            draws: None,
            seed: None,
            json: false,
            out: None,
        };
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..runs.max(1) {
            let t = Instant::now();
            let done = robustness(&request, Hooks::SILENT).expect("robustness of a built-in");
            times.push(t.elapsed().as_secs_f64());
            last = done.value;
        }
        times.sort_by(f64::total_cmp);
        let Some(r) = last else { return };
        let d = &r.distributions;
        println!(
            "{name}: {} draws, best {:.3} s, median {:.3} s over {} runs ({:.2} ms per draw); {:.1} % feasible, median c {:?}",
            d.draws,
            times[0],
            times[times.len() / 2],
            times.len(),
            1e3 * times[0] / d.draws as f64,
            100.0 * d.feasible_fraction,
            d.condition_number.quantiles.get(2)
        );
    }
}
