//! The long-running mutation fuzzer: cases generated around every built-in scenario
//! by `dynshape::fuzzing` (values pushed to extremes, swapped types, deleted and duplicated fields,
//! long arrays; mutated URDF and mesh files), run in-process under `catch_unwind` with a watchdog
//! time limit per case, counted per class, with the first reproducers of every bad class.
//!
//! ```text
//! cargo run --release -p dynshape --features fuzzing --example fuzz -- \
//!     --cases 1000000 --seed 1 --threads 2 [--timeout-ms 10000] [--summary fuzz.json] \
//!     [--known-open FRAGMENT,...] [--skip-known-open] [--focus FRAGMENT,...] [--only INDEX]
//! ```
//!
//! Speed (about 3 ms of one core per case on average, most cases are input errors):
//! - Every case runs under a small work budget, `dynshape::fuzzing::FUZZ_LIMITS`
//!   (`limits.max_work` = 1e9 units, about one second of one core, set before the case's own
//!   overrides and shown in its reproducer): a case that legitimately asks for a large job (a
//!   `disturbance` table replaced whole so that the tiny run's values are lost, a fine grid) ends
//!   as the budget's input error instead of as a hang.
//! - The parsed built-in URDFs and meshes are kept across cases by the library itself
//!   (`dynshape::scenario::assets::ParsedBuiltins`: a built-in file's bytes never change, so the
//!   parse is the same); the mutated-file cases parse their own mutated bytes every time.
//!
//! Case `i` is a function of `(seed, i)` alone, so the counts do not depend on the thread count
//! (except for hangs, which depend on the time limit and the machine's load). A case whose
//! override contains a known-open fragment (`dynshape::fuzzing::KNOWN_OPEN` and `--known-open`)
//! and ends badly is counted under `known_open`, not under its class; `--skip-known-open` does not
//! run such cases at all (they may hang: a hung case's thread cannot be stopped and keeps a core).
//! `--focus` runs only the scenario cases with an override containing one of the fragments (to
//! check one class of fix; the others are counted as `skipped_unfocused`).

use std::collections::BTreeMap;
use std::sync::atomic::{AtomicBool, AtomicU64, Ordering};
use std::sync::mpsc;
use std::sync::{Arc, Mutex};
use std::time::{Duration, Instant};

use dynshape::fuzzing::{
    self, AssetCase, Case, Class, Command, Targets, Verdict, case_rng, known_open_in, random_asset_case, random_case,
    run_asset_case, run_case,
};
use rand::RngExt;

/// Reproducers kept per class.
const KEEP: usize = 5;

struct Options {
    cases: u64,
    seed: u64,
    threads: usize,
    timeout: Duration,
    summary: Option<String>,
    known_open: Vec<String>,
    skip_known_open: bool,
    focus: Vec<String>,
    only: Option<u64>,
    max_hangs: u64,
}

fn options() -> Result<Options, String> {
    let mut o = Options {
        cases: 10_000,
        seed: 1,
        threads: 2,
        timeout: Duration::from_millis(10_000),
        summary: None,
        known_open: Vec::new(),
        skip_known_open: false,
        focus: Vec::new(),
        only: None,
        max_hangs: 8,
    };
    let mut args = std::env::args().skip(1);
    while let Some(a) = args.next() {
        let mut value = |name: &str| args.next().ok_or(format!("{name} needs a value"));
        let num = |v: String, name: &str| v.parse::<u64>().map_err(|e| format!("{name}: {e}"));
        match a.as_str() {
            "--cases" => o.cases = num(value("--cases")?, "--cases")?,
            "--seed" => o.seed = num(value("--seed")?, "--seed")?,
            "--threads" => o.threads = num(value("--threads")?, "--threads")?.max(1) as usize,
            "--timeout-ms" => o.timeout = Duration::from_millis(num(value("--timeout-ms")?, "--timeout-ms")?),
            "--summary" => o.summary = Some(value("--summary")?),
            "--known-open" => {
                o.known_open = value("--known-open")?.split(',').filter(|s| !s.is_empty()).map(String::from).collect()
            }
            "--skip-known-open" => o.skip_known_open = true,
            "--focus" => o.focus = value("--focus")?.split(',').filter(|s| !s.is_empty()).map(String::from).collect(),
            "--only" => o.only = Some(num(value("--only")?, "--only")?),
            "--max-hangs" => o.max_hangs = num(value("--max-hangs")?, "--max-hangs")?,
            other => return Err(format!("unknown argument `{other}` (see the example's documentation)")),
        }
    }
    Ok(o)
}

/// What case `index` is.
enum Job {
    Scenario(Case, bool),
    Asset(AssetCase),
}

impl Job {
    fn of(seed: u64, index: u64, targets: &Targets) -> Job {
        let mut rng = case_rng(seed, index);
        let pick = rng.random_range(0..100);
        let command = match pick {
            0..=64 => Command::Analyze,
            65..=76 => Command::Simulate,
            77..=86 => Command::Map,
            87..=94 => Command::Plan,
            _ => return Job::Asset(random_asset_case(&mut rng)),
        };
        let round_trip = command == Command::Analyze && rng.random_range(0..4) == 0;
        Job::Scenario(random_case(&mut rng, targets, command), round_trip)
    }

    fn run(&self) -> Verdict {
        let v = match self {
            Job::Scenario(case, round_trip) => run_case(case, *round_trip),
            Job::Asset(a) => run_asset_case(a),
        };
        if v.class == Class::Panic {
            let at = LAST_PANIC.with(|p| p.borrow().clone());
            return Verdict { detail: format!("{} (at {at})", v.detail), ..v };
        }
        v
    }

    fn reproducer(&self, seed: u64, index: u64) -> String {
        match self {
            Job::Scenario(case, round_trip) => {
                let check = if *round_trip { " (with the TOML round trip of the resolved scenario)" } else { "" };
                format!("{}{check}", case.command_line())
            }
            Job::Asset(a) => {
                format!("built-in file {} with {} (fuzz --seed {seed} --only {index})", a.path, a.mutation)
            }
        }
    }

    /// A scenario case with an override containing one of `fragments`.
    fn in_focus(&self, fragments: &[String]) -> bool {
        match self {
            Job::Scenario(case, _) => case.overrides.iter().any(|o| fragments.iter().any(|f| o.contains(f.as_str()))),
            Job::Asset(_) => false,
        }
    }

    fn known_open(&self, extra: &[String]) -> Option<String> {
        match self {
            Job::Scenario(case, _) => known_open_in(case, extra),
            Job::Asset(_) => None,
        }
    }
}

thread_local! {
    static LAST_PANIC: std::cell::RefCell<String> = const { std::cell::RefCell::new(String::new()) };
}

#[derive(Default)]
struct Tally {
    counts: BTreeMap<Class, u64>,
    known_open: BTreeMap<Class, u64>,
    skipped_known_open: u64,
    skipped_unfocused: u64,
    first: BTreeMap<Class, BTreeMap<u64, serde_json::Value>>,
    first_known_open: BTreeMap<Class, BTreeMap<u64, serde_json::Value>>,
}

impl Tally {
    fn record(&mut self, index: u64, job: &Job, v: &Verdict, seed: u64, extra: &[String]) {
        let open = if v.class.is_bad() { job.known_open(extra) } else { None };
        let (counts, first) = match &open {
            Some(_) => (&mut self.known_open, &mut self.first_known_open),
            None => (&mut self.counts, &mut self.first),
        };
        *counts.entry(v.class).or_default() += 1;
        if v.class.is_bad() {
            let list = first.entry(v.class).or_default();
            if list.len() < KEEP || list.keys().next_back().is_some_and(|&k| index < k) {
                let mut detail = v.detail.clone();
                detail.truncate(400);
                list.insert(
                    index,
                    serde_json::json!({
                        "case": index,
                        "reproduce": job.reproducer(seed, index),
                        "detail": detail,
                        "known_open": open,
                    }),
                );
                while list.len() > KEEP {
                    list.pop_last();
                }
            }
        }
    }

    fn merge(&mut self, other: Tally) {
        for (c, n) in other.counts {
            *self.counts.entry(c).or_default() += n;
        }
        for (c, n) in other.known_open {
            *self.known_open.entry(c).or_default() += n;
        }
        self.skipped_known_open += other.skipped_known_open;
        self.skipped_unfocused += other.skipped_unfocused;
        for (dst, src) in [(&mut self.first, other.first), (&mut self.first_known_open, other.first_known_open)] {
            for (c, m) in src {
                let list = dst.entry(c).or_default();
                list.extend(m);
                while list.len() > KEEP {
                    list.pop_last();
                }
            }
        }
    }
}

/// A thread that runs jobs and answers on a channel; replaced when a job hangs.
struct Runner {
    jobs: mpsc::Sender<Arc<Job>>,
    verdicts: mpsc::Receiver<Verdict>,
}

impl Runner {
    fn new() -> Runner {
        let (jobs, job_rx) = mpsc::channel::<Arc<Job>>();
        let (verdict_tx, verdicts) = mpsc::channel();
        std::thread::spawn(move || {
            // A rayon pool of the runner's own: a hung case's parallel work must not hold up the
            // cases after it (they would time out behind it in the global pool).
            let pool = rayon::ThreadPoolBuilder::new().num_threads(1).build();
            for job in job_rx {
                let v = match &pool {
                    Ok(p) => p.install(|| job.run()),
                    Err(_) => job.run(),
                };
                if verdict_tx.send(v).is_err() {
                    break;
                }
            }
        });
        Runner { jobs, verdicts }
    }
}

fn main() {
    let o = match options() {
        Ok(o) => o,
        Err(e) => {
            eprintln!("error: {e}");
            std::process::exit(2);
        }
    };
    // Panics are classified from catch_unwind; the hook only remembers where, quietly.
    std::panic::set_hook(Box::new(|info| {
        let at = info.location().map(|l| format!("{}:{}", l.file(), l.line())).unwrap_or_default();
        LAST_PANIC.with(|p| *p.borrow_mut() = at);
    }));
    let targets = Arc::new(Targets::new());

    if let Some(index) = o.only {
        let job = Job::of(o.seed, index, &targets);
        let v = job.run();
        println!(
            "{}",
            serde_json::to_string_pretty(&serde_json::json!({
                "case": index,
                "reproduce": job.reproducer(o.seed, index),
                "class": v.class.name(),
                "detail": v.detail,
            }))
            .unwrap_or_default()
        );
        return;
    }

    let next = Arc::new(AtomicU64::new(0));
    let hangs = Arc::new(AtomicU64::new(0));
    let stop = Arc::new(AtomicBool::new(false));
    let done = Arc::new(AtomicU64::new(0));
    let tally = Arc::new(Mutex::new(Tally::default()));
    let start = Instant::now();
    let mut workers = Vec::new();
    for _ in 0..o.threads {
        let (next, hangs, stop, done, tally, targets) =
            (next.clone(), hangs.clone(), stop.clone(), done.clone(), tally.clone(), targets.clone());
        let (seed, cases, timeout, extra, skip, max_hangs, focus) =
            (o.seed, o.cases, o.timeout, o.known_open.clone(), o.skip_known_open, o.max_hangs, o.focus.clone());
        workers.push(std::thread::spawn(move || {
            let mut local = Tally::default();
            let mut runner = Runner::new();
            loop {
                if stop.load(Ordering::Relaxed) {
                    break;
                }
                let index = next.fetch_add(1, Ordering::Relaxed);
                if index >= cases {
                    break;
                }
                let job = Arc::new(Job::of(seed, index, &targets));
                if !focus.is_empty() && !job.in_focus(&focus) {
                    local.skipped_unfocused += 1;
                    done.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                if skip && job.known_open(&extra).is_some() {
                    local.skipped_known_open += 1;
                    done.fetch_add(1, Ordering::Relaxed);
                    continue;
                }
                let v = if runner.jobs.send(job.clone()).is_err() {
                    runner = Runner::new();
                    Verdict { class: Class::Panic, detail: "the runner thread died".into() }
                } else {
                    match runner.verdicts.recv_timeout(timeout) {
                        Ok(v) => v,
                        Err(_) => {
                            // The hung thread cannot be stopped: leave it, start another.
                            runner = Runner::new();
                            if hangs.fetch_add(1, Ordering::Relaxed) + 1 >= max_hangs {
                                stop.store(true, Ordering::Relaxed);
                            }
                            Verdict { class: Class::Hang, detail: format!("no verdict within {timeout:?}") }
                        }
                    }
                };
                local.record(index, &job, &v, seed, &extra);
                done.fetch_add(1, Ordering::Relaxed);
            }
            tally.lock().map(|mut t| t.merge(local)).ok();
        }));
    }
    // Progress on stderr every 10 s.
    let mut last = Instant::now();
    while workers.iter().any(|w| !w.is_finished()) {
        std::thread::sleep(Duration::from_millis(200));
        if last.elapsed() >= Duration::from_secs(10) {
            last = Instant::now();
            let n = done.load(Ordering::Relaxed);
            let rate = n as f64 / start.elapsed().as_secs_f64();
            eprintln!("{n} of {} cases, {rate:.0} cases/s, {} hangs", o.cases, hangs.load(Ordering::Relaxed));
        }
    }
    for w in workers {
        let _ = w.join();
    }
    let elapsed = start.elapsed().as_secs_f64();
    let run = done.load(Ordering::Relaxed);
    let t = tally.lock().map(|mut t| std::mem::take(&mut *t)).unwrap_or_default();
    let by_class = |m: &BTreeMap<Class, u64>| -> serde_json::Value {
        Class::ALL.iter().map(|c| (c.name().to_string(), serde_json::json!(m.get(c).copied().unwrap_or(0)))).collect()
    };
    let firsts = |m: &BTreeMap<Class, BTreeMap<u64, serde_json::Value>>| -> serde_json::Value {
        m.iter().map(|(c, l)| (c.name().to_string(), serde_json::json!(l.values().collect::<Vec<_>>()))).collect()
    };
    let summary = serde_json::json!({
        "seed": o.seed,
        "cases_requested": o.cases,
        "cases_done": run,
        "stopped_early": stop.load(Ordering::Relaxed),
        "threads": o.threads,
        "timeout_ms": o.timeout.as_millis() as u64,
        "elapsed_s": elapsed,
        "rate_cases_per_s": run as f64 / elapsed.max(1e-9),
        "counts": by_class(&t.counts),
        "known_open_fragments": fuzzing::KNOWN_OPEN.iter().map(|s| s.to_string()).chain(o.known_open.iter().cloned()).collect::<Vec<_>>(),
        "known_open": by_class(&t.known_open),
        "skipped_known_open": t.skipped_known_open,
        "focus": o.focus,
        "skipped_unfocused": t.skipped_unfocused,
        "first": firsts(&t.first),
        "first_known_open": firsts(&t.first_known_open),
    });
    let text = serde_json::to_string_pretty(&summary).unwrap_or_default();
    match &o.summary {
        Some(path) => {
            if let Err(e) = dynshape::output::write(std::path::Path::new(path), format!("{text}\n")) {
                eprintln!("error: cannot write {path}: {e}");
                std::process::exit(2);
            }
            eprintln!("wrote {path}");
        }
        None => println!("{text}"),
    }
    let bad = t.counts.iter().any(|(c, n)| c.is_bad() && *n > 0);
    // Hung threads may still run: end the process.
    std::process::exit(if bad { 1 } else { 0 });
}
