//! Benchmark of the 3-D planner on the built-in `trifinger_peg` with its default `[plan]` space,
//! its figures of speed and convergence. The space: 34,749 poses (891 positions
//! 2.5 mm apart x 39 orientations within 15 deg, 5 deg apart) x 30,300 force-closure contact sets
//! (candidates 3 mm apart) = 1,052,894,700 candidates, of which the default budget
//! (`plan.budget_evaluations`) draws a sample with `plan.seed`, clustered by pose
//! (`plan.sets_per_sampled_pose` contact sets at each drawn pose); the five reported grasps are
//! then refined continuously (`refine_starts = 5`).
//! The plan's best `c` below is the larger of the discrete search's best and the best refined
//! grasp (the refinement never lowers a start's `c`); the discrete search's own is shown beside it.
//!
//! * (a) the whole default plan (`dynshape plan trifinger_peg`, library call): wall time (target:
//!   at most 60 s on 2 cores), the split setup / search / report / refinement, candidates per
//!   second of the search, the best `c` and angle, and how many candidates took the fast kernel;
//! * (b) `--budget 5s` (`plan.budget_s = 5`): its best `c` relative to (a)'s, b/a (target:
//!   at least 90 %);
//! * (c) 10 times the default budget (the work limit raised to fit): (c_10x - c_a) / c_10x
//!   (target: at most 2 %);
//! * (d) five seeds (`plan.seed` = 1..5) at the default budget: each best `c` and their spread
//!   (max - min) / max.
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
    // As `dynshape plan`: the scenario's settings and, under `plan.collisions`, its collision
    // geometry, then the refinement of `plan.refine_starts` grasps.
    let t = Instant::now();
    let plan = dynshape::pipeline::plan_spatial_scenario(&built, dynshape::progress::SILENT).expect("plan");
    (plan, t.elapsed().as_secs_f64())
}

/// The discrete search's best `c` and angle (deg).
fn discrete(p: &SpatialPlan) -> (f64, f64) {
    p.best().map_or((f64::NAN, f64::NAN), |b| (b.condition_number, b.angle_deg))
}

/// The plan's best `c` and angle (deg): the best refined grasp when the refinement ran and found
/// one, else the discrete search's.
fn best(p: &SpatialPlan) -> (f64, f64) {
    let refined = p.refined.as_ref().and_then(|r| r.best_grasp()).map(|g| (g.condition_number, g.grasp.angle_deg));
    match refined {
        Some(r) if r.0 >= discrete(p).0 => r,
        _ => discrete(p),
    }
}

fn refine_s(p: &SpatialPlan) -> f64 {
    p.refined.as_ref().map_or(0.0, |r| r.time_s)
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
            times.push((wall, p.timings, refine_s(&p)));
            reference = Some(p);
        }
        times.sort_by(|a, b| a.0.total_cmp(&b.0));
        let (fastest, t, refine) = times[0];
        let median = times[times.len() / 2].0;
        let Some(p) = reference.as_ref() else { return };
        let c = &p.counts;
        println!(
            "(a) default plan: best {fastest:.3} s, median {median:.3} s over {runs} runs (setup {:.3} s, search {:.3} s, \
             report {:.3} s, refinement {refine:.3} s); target <= 60 s: {}; load average {}",
            t.setup_s,
            t.search_s,
            t.report_s,
            if median <= 60.0 { "yes" } else { "NO" },
            load_average()
        );
        println!(
            "    {} poses x {} force-closure sets = {} candidates, {} ({}) evaluated: {:.3e} candidates/s of search; \
             criterion: {} through the kernel ({} finger tables), {} through the general path; {} grasps re-analysed, \
             {} reported",
            c.poses,
            c.force_closure_sets,
            c.space,
            c.evaluated,
            if c.exhaustive { "the whole space" } else { "sampled" },
            c.evaluated as f64 / t.search_s,
            c.criterion_kernel,
            c.kernel_tables,
            c.criterion_general,
            c.grip_tested,
            c.reported
        );
        let (dc, da) = discrete(p);
        let (bc, ba) = best(p);
        println!("    best c = {bc:.6}, angle {ba:.4} deg (discrete search's best: c = {dc:.6}, angle {da:.4} deg)");
        if let Some(r) = &p.refined {
            let tried: u64 = r.grasps.iter().map(|g| g.counts.tried).sum();
            let converged = r.grasps.iter().filter(|g| g.converged).count();
            println!("    refinement: {} starts, {tried} trial grasps, {converged} converged", r.grasps.len());
        }
    }
    let (reference_c, reference_discrete) =
        reference.as_ref().map_or((f64::NAN, f64::NAN), |p| (best(p).0, discrete(p).0));
    if part("b") {
        let (p, wall) = run(&["plan.budget_s=5.0".into()]);
        let (c, dc) = (best(&p).0, discrete(&p).0);
        println!(
            "(b) budget 5 s: {wall:.3} s (refinement {:.3} s), {} evaluated{}; best c = {c:.6} (discrete {dc:.6}); \
             b/a = {:.3} % (discrete {:.3} %); target >= 90 %: {}; load average {}",
            refine_s(&p),
            p.counts.evaluated,
            if p.stopped_by_time { ", stopped by the time budget" } else { "" },
            100.0 * c / reference_c,
            100.0 * dc / reference_discrete,
            if c >= 0.9 * reference_c { "yes" } else { "NO" },
            load_average()
        );
    }
    if part("c") {
        // 10x the default's `plan.budget_evaluations`, past the default work limit.
        let budget = 10 * reference.as_ref().map_or(0, |p| p.settings.budget_evaluations);
        let (p, wall) = run(&[format!("plan.budget_evaluations={budget}"), "limits.max_work=100000000000000".into()]);
        let (c, dc) = (best(&p).0, discrete(&p).0);
        let gap = (c - reference_c) / c;
        println!(
            "(c) budget {budget} evaluations, 10x the default ({}): {wall:.3} s, {} evaluated; best c = {c:.6} \
             (discrete {dc:.6}); (c_10x - c_a) / c_10x = {gap:.3e} (discrete {:.3e}); target <= 2 %: {}; load average {}",
            if p.counts.exhaustive { "the whole space" } else { "sampled" },
            p.counts.evaluated,
            (dc - reference_discrete) / dc,
            if gap <= 0.02 { "yes" } else { "NO" },
            load_average()
        );
    }
    if part("d") {
        let mut cs = Vec::new();
        let mut ds = Vec::new();
        for seed in 1..=5u64 {
            let (p, wall) = run(&[format!("plan.seed={seed}")]);
            let ((c, angle), (dc, _)) = (best(&p), discrete(&p));
            println!("(d) seed {seed}: best c = {c:.6}, angle {angle:.4} deg (discrete {dc:.6}) ({wall:.3} s)");
            cs.push(c);
            ds.push(dc);
        }
        let stats = |v: &[f64]| {
            let (lo, hi) = v.iter().fold((f64::INFINITY, f64::NEG_INFINITY), |(l, h), &c| (l.min(c), h.max(c)));
            (lo, hi, v.iter().sum::<f64>() / v.len() as f64)
        };
        let ((lo, hi, mean), (dlo, dhi, _)) = (stats(&cs), stats(&ds));
        println!(
            "(d) five seeds at the default budget: min {lo:.6}, max {hi:.6}, mean {mean:.6}; spread (max - min) / max = \
             {:.3e} (discrete: {dlo:.6} to {dhi:.6}, {:.3e}); load average {}",
            (hi - lo) / hi,
            (dhi - dlo) / dhi,
            load_average()
        );
    }
}
