//! `dynshape plan --refine[=N]`: the flag alone asks for min(3, plan.top_k) starts; an explicit
//! number is used as given, and one above `plan.top_k` is a clear error, never silently lowered.

use std::process::{Command, Output};

/// A coarse grid so that each plan takes a fraction of a second even in a debug build.
const COARSE: [&str; 6] =
    ["--set", "plan.phi_step=0.14", "--set", "plan.contact_step=0.002", "--set", "plan.refine_evaluations=20"];

fn plan(extra: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynshape"))
        .args(["plan", "peg", "--quiet", "--json"])
        .args(COARSE)
        .args(extra)
        .output()
        .expect("the dynshape binary runs")
}

fn refine_starts(out: &Output) -> (u64, usize) {
    assert!(out.status.success(), "{}", String::from_utf8_lossy(&out.stderr));
    let v: serde_json::Value = serde_json::from_slice(&out.stdout).expect("JSON on stdout");
    let starts = v["scenario"]["plan"]["refine_starts"].as_u64().expect("plan.refine_starts recorded");
    let refined = v["refined"]["grasps"].as_array().map_or(0, Vec::len);
    (starts, refined)
}

#[test]
fn refine_alone_asks_for_three_starts_or_every_grasp_kept() {
    assert_eq!(refine_starts(&plan(&["--refine"])), (3, 3));
    assert_eq!(refine_starts(&plan(&["--top", "2", "--refine"])), (2, 2));
}

#[test]
fn an_explicit_number_of_starts_is_used_or_rejected() {
    assert_eq!(refine_starts(&plan(&["--top", "4", "--refine=4"])), (4, 4));
    // `--refine=3` with two grasps kept is refused, never lowered to 2.
    for args in [["--top", "2", "--refine=3"], ["--top", "2", "--set=plan.refine_starts=3"]] {
        let out = plan(&args);
        assert_eq!(out.status.code(), Some(2), "bad input: {args:?}");
        let err = String::from_utf8_lossy(&out.stderr);
        assert!(err.contains("field `plan.refine_starts`") && err.contains("fix:"), "{err}");
        assert!(out.stdout.is_empty(), "no result on bad input");
    }
}
