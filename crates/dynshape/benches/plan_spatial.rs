//! Benchmark of the 3-D planner on the built-in `trifinger_peg` with its default `[plan]` space
//! (189 poses, 397 force-closure contact sets, 75,033 candidates, all enumerated by its budget of
//! 100,000 evaluations):
//!
//! * (a) the whole default search (`dynshape plan trifinger_peg`, library call): wall time, the
//!   split setup / search / report, candidates per second of the search, the best `c` and angle,
//!   and how many candidates took the fast kernel and the general path;
//! * (b) the `--budget 5s` equivalent (`plan.budget_s = 5`): its best `c` relative to (a)'s;
//! * (c) the 10x convergence: best `c` at 10 times the default budget (1,000,000 evaluations)
//!   against (a): relative difference (the issue asks <= 2 %);
//! * (d) five seeds (1..5), each drawing 20,000 of the candidates (about a quarter of the space):
//!   the best `c` of each and their spread, the sampled regime of larger spaces.
//!
//! `cargo bench -p dynshape --bench plan_spatial` (release profile). `DYNSHAPE_BENCH_PARTS`
//! selects the parts (default `a,b,c,d`; e.g. `a,b`); `DYNSHAPE_BENCH_RUNS` the runs of (a)
//! (default 3: best and median). On a shared machine the wall times are pessimistic: the load
//! average is printed with them.

use std::time::Instant;

use dynshape::planner::spatial::SpatialPlan;
use dynshape::scenario;

fn load_average() -> String {
    std::fs::read_to_string("/proc/loadavg")
        .map(|s| s.split_whitespace().take(3).collect::<Vec<_>>().join(" "))
        .unwrap_or_else(|_| "unknown".into())
}

/// One library call of `plan trifinger_peg` with `overrides`: the plan and its wall time, s.
fn run(overrides: &[String]) -> (SpatialPlan, f64) {
    let loaded = scenario::load("trifinger_peg", overrides).expect("built-in trifinger_peg");
    let built = scenario::build(&loaded.scenario).expect("builds");
    // As `dynshape plan`: the scenario's settings and, under `plan.collisions`, its collision geometry.
    let t = Instant::now();
    let plan = dynshape::pipeline::plan_spatial_scenario(&built, dynshape::progress::SILENT).expect("plan");
    (plan, t.elapsed().as_secs_f64())
}

fn best_c(p: &SpatialPlan) -> f64 {
    p.best().map_or(f64::NAN, |b| b.condition_number)
}

fn main() {
    let parts = std::env::var("DYNSHAPE_BENCH_PARTS").unwrap_or_else(|_| "a,b,c,d".into());
    let part = |x: &str| parts.split(',').any(|p| p.trim() == x);
    let runs: usize = std::env::var("DYNSHAPE_BENCH_RUNS").ok().and_then(|v| v.parse().ok()).unwrap_or(3).max(1);
    println!("trifinger_peg, default [plan] space; threads: {}", rayon::current_num_threads());
    // (a) is the reference of (b) and (c): run it whenever one of them is asked for.
    let mut reference = None;
    if part("a") || part("b") || part("c") {
        let mut times = Vec::new();
        for _ in 0..runs {
            let (p, wall) = run(&[]);
            times.push((wall, p.timings));
            reference = Some(p);
        }
        times.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (best, t) = times[0];
        let median = times[times.len() / 2].0;
        let Some(p) = reference.as_ref() else { return };
        let c = &p.counts;
        println!(
            "(a) default search: best {best:.3} s, median {median:.3} s over {runs} runs (setup {:.3} s, search {:.3} s, \
             report {:.3} s); load average {}",
            t.setup_s,
            t.search_s,
            t.report_s,
            load_average()
        );
        println!(
            "    {} of {} candidates evaluated: {:.3e} candidates/s of search; criterion: {} through the kernel \
             ({} finger tables), {} through the general path; {} grasps re-analysed, {} reported",
            c.evaluated,
            c.space,
            c.evaluated as f64 / t.search_s,
            c.criterion_kernel,
            c.kernel_tables,
            c.criterion_general,
            c.grip_tested,
            c.reported
        );
        if let Some(b) = p.best() {
            println!(
                "    best c = {:.6} (search's c {:.6}), angle {:.4} deg",
                b.condition_number, b.search_condition_number, b.angle_deg
            );
        }
    }
    let reference_c = reference.as_ref().map_or(f64::NAN, best_c);
    if part("b") {
        let (p, wall) = run(&["plan.budget_s=5.0".into()]);
        let c = best_c(&p);
        println!(
            "(b) budget 5 s: {wall:.3} s, {} evaluated{}; best c = {c:.6}, {:.3} % of (a)'s; load average {}",
            p.counts.evaluated,
            if p.stopped_by_time { ", stopped by the time budget" } else { "" },
            100.0 * c / reference_c,
            load_average()
        );
    }
    if part("c") {
        let (p, wall) = run(&["plan.budget_evaluations=1000000".into()]);
        let c = best_c(&p);
        println!(
            "(c) budget 1,000,000 evaluations, 10x the default ({}): {wall:.3} s, {} evaluated; best c = {c:.6}; \
             (c_10x - c_default) / c_10x = {:.3e}; load average {}",
            if p.counts.exhaustive { "the whole space" } else { "sampled" },
            p.counts.evaluated,
            (c - reference_c) / c,
            load_average()
        );
    }
    if part("d") {
        let mut cs = Vec::new();
        for seed in 1..=5u64 {
            // 20000 evaluations: a sample of about a quarter of the built-in space, which the
            // default budget enumerates whole.
            let (p, wall) = run(&[format!("plan.seed={seed}"), "plan.budget_evaluations=20000".into()]);
            let c = best_c(&p);
            let angle = p.best().map_or(f64::NAN, |b| b.angle_deg);
            println!("(d) seed {seed}: best c = {c:.6}, angle {angle:.4} deg ({wall:.3} s)");
            cs.push(c);
        }
        let (lo, hi) = cs.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &c| (l.min(c), h.max(c)));
        let mean = cs.iter().sum::<f64>() / cs.len() as f64;
        println!(
            "(d) five seeds, 20000 evaluations each: min {lo:.6}, max {hi:.6}, mean {mean:.6}; spread (max - min) / max = {:.3e}; load average {}",
            (hi - lo) / hi,
            load_average()
        );
    }
}
