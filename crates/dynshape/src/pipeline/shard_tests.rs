//! Shards and their merge: the merged plan equals the unsharded one (N = 1, 2, 3, 7, shards in
//! any order; planar and 3-D, sampled and exhaustive), and the merge refuses shards of another
//! search, a shard given twice, a missing one, an edited one.

use serde_json::Value;

use super::*;
use crate::pipeline::command::Source;
use crate::pipeline::plan::{PlanRequest, plan};

fn input(name: &str, overrides: &[&str]) -> Input {
    Input { source: Source::Named(name.into()), overrides: overrides.iter().map(|s| s.to_string()).collect() }
}

/// The plan's JSON without what legitimately differs between runs: the timings.
fn without_timings(v: &Value) -> Value {
    match v {
        Value::Object(o) => Value::Object(
            o.iter()
                .filter(|(k, _)| !matches!(k.as_str(), "timings" | "elapsed_s" | "time_s"))
                .map(|(k, x)| (k.clone(), without_timings(x)))
                .collect(),
        ),
        Value::Array(a) => Value::Array(a.iter().map(without_timings).collect()),
        x => x.clone(),
    }
}

fn unsharded(name: &str, overrides: &[&str], flags: PlanFlags) -> Value {
    let request = PlanRequest {
        input: input(name, overrides),
        flags,
        budget: None,
        json: true,
        out: None,
        checkpoint: None,
        resume: None,
        keep_interrupted: false,
    };
    plan(&request, Hooks::SILENT).unwrap().json.unwrap()
}

fn shards(name: &str, overrides: &[&str], flags: PlanFlags, n: u64) -> Vec<(String, ShardFile)> {
    (0..n)
        .map(|i| {
            let request = ShardRequest {
                input: input(name, overrides),
                flags,
                budget: None,
                part: Part::new(i, n).unwrap(),
                out: None,
                json: false,
            };
            let file = plan_shard(&request, Hooks::SILENT).unwrap().value.unwrap();
            // Through its text, as a merge reads it.
            (format!("s{i}"), ShardFile::from_json("s", &file.to_json().unwrap()).unwrap())
        })
        .collect()
}

fn merged(shards: &[(String, ShardFile)]) -> Value {
    merge_shards(shards, true, None).unwrap().json.unwrap()
}

fn check_equal(name: &str, overrides: &[&str], flags: PlanFlags) -> Value {
    let whole = unsharded(name, overrides, flags);
    for n in [1, 2, 3, 7] {
        let mut s = shards(name, overrides, flags, n);
        // Any order: reversed, then rotated.
        s.reverse();
        s.rotate_left((n / 2) as usize);
        let m = merged(&s);
        assert_eq!(without_timings(&m), without_timings(&whole), "{name} N = {n}");
    }
    whole
}

// 100 sets a pose: 30 poses in 4 batches, so that the shards split the search.
const SAMPLED: [&str; 3] =
    ["plan.budget_evaluations=3000", "plan.sets_per_sampled_pose=100", "plan.refine_evaluations=100"];

#[test]
fn the_merged_shards_of_a_sampled_3d_search_give_the_unsharded_plan() {
    let whole = check_equal("trifinger_peg", &SAMPLED, PlanFlags::default());
    assert_eq!(whole["counts"]["exhaustive"], false);
    assert_eq!(whole["counts"]["evaluated"], 3000);
    assert_eq!(whole["top"].as_array().unwrap().len(), 5, "a plan with grasps");
    assert_eq!(whole["refined"]["grasps"].as_array().map(Vec::len), Some(5), "{}", whole["refined"]);
}

#[test]
fn the_merged_shards_of_an_exhaustive_3d_search_give_the_unsharded_plan() {
    let o = [
        "plan.position.step=0.01",
        "plan.orientation.resolution_deg=15.0",
        "plan.contacts.spacing=0.008",
        "plan.budget_evaluations=20000",
        "plan.refine_evaluations=100",
    ];
    let whole = check_equal("trifinger_peg", &o, PlanFlags::default());
    assert_eq!(whole["counts"]["exhaustive"], true);
    assert!(whole["counts"]["precision_direction"].as_u64().unwrap() > 5, "more survivors than top_k");
}

#[test]
fn the_merged_shards_of_a_planar_search_give_the_unsharded_plan_and_its_refinement() {
    let flags = PlanFlags { refine: Some(crate::pipeline::plan::RefineRequest::Starts(2)), ..PlanFlags::default() };
    let whole = check_equal("peg", &["plan.refine_evaluations=200"], flags);
    assert_eq!(whole["top"].as_array().map(Vec::len), whole["settings"]["top_k"].as_u64().map(|k| k as usize));
    assert_eq!(whole["refined"]["grasps"].as_array().map(Vec::len), Some(2), "{}", whole["refined"]);
}

fn refusal(shards: &[(String, ShardFile)]) -> String {
    match merge_shards(shards, true, None) {
        Err(e) => crate::pipeline::error_text(&e),
        Ok(_) => panic!("the merge is refused"),
    }
}

#[test]
fn the_merge_refuses_shards_of_another_search_twice_given_missing_or_edited() {
    let s = shards("peg", &[], PlanFlags::default(), 3);
    let e = refusal(&s[..2]);
    assert!(e.contains("1 of the 3 shards") && e.contains("missing: 2/3"), "{e}");
    let e = refusal(&[s[0].clone(), s[1].clone(), s[1].clone()]);
    assert!(e.contains("s1 and s1 are both shard 1/3"), "{e}");
    let four = shards("peg", &[], PlanFlags::default(), 4);
    let e = refusal(&[s[0].clone(), four[1].clone(), s[2].clone()]);
    assert!(e.contains("is shard 1/4 but") && e.contains("shard 0/3"), "{e}");
    let other = shards("peg", &["plan.top_k=3"], PlanFlags::default(), 3);
    let e = refusal(&[s[0].clone(), other[1].clone(), s[2].clone()]);
    assert!(e.contains("another search") && e.contains("`plan.top_k` is 3 there"), "{e}");
    let e = refusal(&[]);
    assert!(e.contains("no shard"), "{e}");

    // Another program version (the fingerprints made consistent, as that program would write them).
    let mut old = s[1].1.clone();
    old.program_version = "0.0.1".into();
    old.search_fingerprint = ShardFile::search_fingerprint_of("0.0.1", &old.resolved_scenario);
    old.content_fingerprint = old.content_fingerprint_now();
    let e = refusal(&[s[0].clone(), ("old".into(), old), s[2].clone()]);
    assert!(e.contains("shard old was written by dynshape 0.0.1"), "{e}");

    // An edited count, an edited scenario, another format version, not a shard file.
    let text = s[1].1.to_json().unwrap();
    let ranked = format!(
        "\"ranked\":{}",
        match &s[1].1.search {
            ShardSearch::Planar(p) => p.counts.ranked,
            ShardSearch::Spatial(_) => unreachable!("peg is planar"),
        }
    );
    assert!(text.contains(&ranked), "{text}");
    let e = ShardFile::from_json("x", &text.replace(&ranked, "\"ranked\":999999")).unwrap_err().to_string();
    assert!(e.contains("content_fingerprint") && e.contains("edited"), "{e}");
    let e = ShardFile::from_json("x", &text.replace("\"format_version\":1", "\"format_version\":7")).unwrap_err();
    assert!(e.to_string().contains("format_version`: 7"), "{e}");
    let e = ShardFile::from_json("x", "{\"format\": \"dynshape spatial plan checkpoint\"}").unwrap_err();
    assert!(e.to_string().contains("not a shard file"), "{e}");
    let e = ShardFile::from_json("x", "{").unwrap_err();
    assert!(e.to_string().contains("not JSON"), "{e}");
}

#[test]
fn a_shard_refuses_a_wall_clock_budget() {
    let request = ShardRequest {
        input: input("trifinger_peg", &SAMPLED),
        flags: PlanFlags::default(),
        budget: Some(PlanBudget::Seconds(5.0)),
        part: Part::new(0, 2).unwrap(),
        out: None,
        json: false,
    };
    let e = match plan_shard(&request, Hooks::SILENT) {
        Err(e) => crate::pipeline::error_text(&e),
        Ok(_) => panic!("refused"),
    };
    assert!(e.contains("plan.budget_s") && e.contains("whole part"), "{e}");
}
