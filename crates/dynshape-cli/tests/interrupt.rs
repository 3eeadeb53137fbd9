//! Ctrl-C on a spatial `dynshape plan`: a real SIGINT stops the search between batches, the plan
//! so far is written marked `interrupted` with exit status 130, a checkpoint is written, and
//! `--resume` continues it to the result of the search never interrupted; checkpoints of another
//! search, and `--resume` on the planar planner, are refused with exit status 2.
#![cfg(unix)]

use std::io::{BufRead, BufReader, Read};
use std::path::{Path, PathBuf};
use std::process::{Command, Output, Stdio};

fn dynshape() -> Command {
    Command::new(env!("CARGO_BIN_EXE_dynshape"))
}

fn run(args: &[&str]) -> Output {
    dynshape().args(args).output().expect("the binary runs")
}

fn text(bytes: &[u8]) -> String {
    String::from_utf8_lossy(bytes).into_owned()
}

fn temp_dir(tag: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("dynshape-interrupt-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).expect("temp dir");
    dir
}

fn json(o: &Output) -> serde_json::Value {
    serde_json::from_slice(&o.stdout).unwrap_or_else(|e| panic!("JSON on stdout ({e}); stderr: {}", text(&o.stderr)))
}

/// The parts of a plan that do not depend on the machine's speed.
fn result(v: &serde_json::Value) -> serde_json::Value {
    serde_json::json!({ "best": v["best"], "top": v["top"], "counts": v["counts"], "settings": v["settings"] })
}

/// A restricted `trifinger_peg` space, cheap in a debug build: the built-in's former default
/// (27 positions 5 mm apart x 7 orientations, contacts 6 mm apart: 189 poses x 397 force-closure
/// sets, 75,033 candidates in 24 batches, enumerated), without the refinement. The built-in's own
/// default (10^9 candidates, 100,000 sampled, then refined) takes 10 CPU-seconds in release and
/// far more in a debug build; this one still takes long enough there (24 batches) for a SIGINT
/// to arrive mid-search, which the test asserts.
const RESTRICTED: [&str; 10] = [
    "--set",
    "plan.position={ box = [[-0.005, 0.005], [-0.005, 0.005], [0.09, 0.1]], step = 0.005 }",
    "--set",
    "plan.orientation={ kind = \"cone\", axis = [0.0, 0.0, 1.0], cone_deg = 10.0, resolution_deg = 10.0 }",
    "--set",
    "plan.contacts.spacing=0.006",
    "--set",
    "plan.budget_evaluations=100000",
    "--set",
    "plan.refine_starts=0",
];

/// `dynshape plan trifinger_peg` on [`RESTRICTED`] with `args` after it.
fn plan_args<'a>(args: &[&'a str]) -> Vec<&'a str> {
    [&["plan", "trifinger_peg"][..], &RESTRICTED[..], args].concat()
}

fn path_str(p: &Path) -> &str {
    p.to_str().expect("a UTF-8 temporary path")
}

#[test]
fn a_sigint_writes_the_plan_so_far_and_a_checkpoint_that_resumes_to_the_uninterrupted_result() {
    let dir = temp_dir("sigint");
    let ck = dir.join("ck.json");
    let mut child = dynshape()
        .args(plan_args(&["--json", "--checkpoint", path_str(&ck)]))
        .stdout(Stdio::piped())
        .stderr(Stdio::piped())
        .spawn()
        .expect("the binary starts");
    // The line that says the search runs (printed after the handler is installed, once the first
    // pose is done): then a real SIGINT, as a terminal's Ctrl-C sends.
    let mut stderr = BufReader::new(child.stderr.take().expect("piped"));
    let mut seen = String::new();
    loop {
        let mut line = String::new();
        let n = stderr.read_line(&mut line).expect("stderr");
        assert!(n > 0, "the search ended before saying it runs; stderr: {seen}");
        seen.push_str(&line);
        if line.contains("Ctrl-C (SIGINT)") {
            break;
        }
    }
    assert!(seen.contains(path_str(&ck)), "the line names the checkpoint: {seen}");
    let kill = Command::new("kill").args(["-INT", &child.id().to_string()]).status().expect("kill runs");
    assert!(kill.success());
    let rest = std::thread::spawn(move || {
        let mut s = String::new();
        stderr.read_to_string(&mut s).map(|_| s).unwrap_or_default()
    });
    let out = child.wait_with_output().expect("the binary ends");
    let err = seen + &rest.join().expect("stderr thread");
    assert_eq!(out.status.code(), Some(130), "{err}");
    let partial = json(&out);
    let g = &partial["interrupted"];
    let (done, batches) = (g["batches_done"].as_u64().unwrap(), g["batches"].as_u64().unwrap());
    assert!(done < batches, "stopped early: {g}");
    assert_eq!(g["poses_done"], partial["counts"]["poses_visited"]);
    assert_eq!(g["candidates_done"], partial["counts"]["evaluated"]);
    assert!(err.contains("interrupted after") && err.contains(&format!("--resume {}", ck.display())), "{err}");
    assert!(ck.exists(), "{err}");
    assert!(std::fs::read_dir(&dir).unwrap().all(|e| !e.unwrap().file_name().to_string_lossy().contains(".tmp-")));

    // Resumed on one thread, it ends as the search never interrupted (on every thread).
    let resumed = dynshape()
        .args(plan_args(&["--json", "--quiet", "--resume", path_str(&ck)]))
        .env("RAYON_NUM_THREADS", "1")
        .output()
        .expect("the binary runs");
    assert_eq!(resumed.status.code(), Some(0), "{}", text(&resumed.stderr));
    assert!(text(&resumed.stderr).contains(&format!("resumed from {}", ck.display())));
    let resumed = json(&resumed);
    assert!(resumed.get("interrupted").is_none());
    let full = run(&plan_args(&["--json", "--quiet"]));
    assert_eq!(full.status.code(), Some(0), "{}", text(&full.stderr));
    assert_eq!(result(&resumed), result(&json(&full)));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn a_checkpoint_of_another_search_or_file_is_refused_with_exit_status_2_naming_the_file_and_the_fix() {
    let dir = temp_dir("refuse");
    let ck = dir.join("ck.json");
    // A time budget too short for one batch stops the search before it starts: with --checkpoint
    // it writes one (exit 0, it was not interrupted).
    let budget = plan_args(&["--quiet", "--budget", "0.000001s"]);
    let o = run(&[&budget[..], &["--json", "--checkpoint", path_str(&ck)]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));
    assert_eq!(json(&o)["stopped_by_time"], true);
    assert!(ck.exists() && text(&o.stderr).contains("stopped by the time budget"));

    let o = run(&[&budget[..], &["--set", "plan.seed=2", "--resume", path_str(&ck)]].concat());
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains(path_str(&ck)) && e.contains("plan.seed") && e.contains("fix"), "{e}");
    assert!(!e.contains("panicked"), "{e}");

    let not_a_checkpoint = dir.join("plan.json");
    std::fs::write(&not_a_checkpoint, "{\"best\": null}").unwrap();
    let o = run(&[&budget[..], &["--resume", path_str(&not_a_checkpoint)]].concat());
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("plan.json") && e.contains("checkpoint.format") && e.contains("fix"), "{e}");

    let o = run(&[&budget[..], &["--resume", path_str(&dir.join("missing.json"))]].concat());
    assert_eq!(o.status.code(), Some(2));
    assert!(text(&o.stderr).contains("cannot read the checkpoint"), "{}", text(&o.stderr));

    // The same search resumes (and, with the same tiny budget, stops again before its first batch).
    let o = run(&[&budget[..], &["--json", "--resume", path_str(&ck)]].concat());
    assert_eq!(o.status.code(), Some(0), "{}", text(&o.stderr));

    // The planar planner keeps no checkpoint: refused, saying why.
    let o = run(&["plan", "peg", "--quiet", "--resume", path_str(&ck)]);
    assert_eq!(o.status.code(), Some(2));
    let e = text(&o.stderr);
    assert!(e.contains("peg") && e.contains("spatial scenarios") && e.contains("without them"), "{e}");
    let _ = std::fs::remove_dir_all(&dir);
}
