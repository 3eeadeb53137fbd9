//! Benchmark of the planner on the full Section V grid of the built-in peg (the paper's search:
//! 11 x 6 x 89 poses, contacts every 0.5 mm): with collision checks and paper-literal.
//!
//! `cargo bench -p dynshape --bench plan_peg` (release profile). Prints, per setting, the best
//! and median wall time of the library call over a few runs, the split between the force-closure
//! pairs, the parallel search and the re-analysis of the top K, and candidates per second. The
//! whole process (`dynshape plan peg --quiet`) adds start-up and output on top of this.
//! The hot loops run the widest copy the CPU has (AVX-512, AVX2 or the build target's baseline);
//! `DYNSHAPE_ISA=baseline|avx2|avx512` times another (see `planner/isa.rs`).

use std::time::Instant;

use dynshape::planner::planar as planner;
use dynshape::scenario;

fn main() {
    let runs: usize = std::env::var("DYNSHAPE_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(7);
    println!("threads: {}", rayon::current_num_threads());
    for literal in [true, false] {
        let overrides = vec![format!("plan.paper_literal={literal}")];
        let loaded = scenario::load("peg", &overrides).expect("built-in peg");
        let built = scenario::build(&loaded.scenario).expect("builds");
        let settings = dynshape::scenario::plan_settings(&loaded.scenario, &built.model).expect("settings");
        let options = built.analysis_options();
        let mut times = Vec::new();
        let mut last = None;
        for _ in 0..runs {
            let t = Instant::now();
            let p = planner::plan(&built.model, &settings, &options, dynshape::progress::SILENT).expect("plan");
            times.push((t.elapsed().as_secs_f64(), p.timings));
            last = Some(p);
        }
        times.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (best, bt) = times[0];
        let median = times[times.len() / 2].0;
        let Some(p) = last else { return };
        let c = &p.counts;
        println!(
            "peg, paper_literal = {literal}, {}: best {:.4} s, median {:.4} s over {runs} runs \
             (pairs {:.4} s, search {:.4} s, re-analysis {:.4} s)",
            bt.instruction_set, best, median, bt.pairs_s, bt.search_s, bt.report_s
        );
        println!(
            "  {} candidates, {} after force closure, {} reachable, {} evaluated by the pair kernel: \
             {:.3e} reachable candidates/s (search only)",
            c.candidates,
            c.force_closure,
            c.reachable,
            c.object_collision_free,
            c.reachable as f64 / bt.search_s
        );
        if let Some(b) = p.best() {
            println!("  best c = {:.4}, angle {:.3} deg", b.grasp.condition_number, b.grasp.angle_deg);
        }
    }
}
