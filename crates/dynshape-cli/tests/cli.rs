//! The `dynshape` binary end to end: JSON output, exit statuses, error messages.

use std::process::{Command, Output};

fn dynshape(args: &[&str]) -> Output {
    Command::new(env!("CARGO_BIN_EXE_dynshape")).args(args).output().expect("the binary runs")
}

fn stderr(o: &Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

#[test]
fn analyze_json_has_the_documented_fields() {
    let o = dynshape(&["analyze", "hexagon", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let text = String::from_utf8(o.stdout).expect("utf-8");
    let v: serde_json::Value = serde_json::from_str(&text).expect("one JSON object on stdout");
    for key in [
        "condition_number",
        "singular_values",
        "max_singular_vector",
        "min_singular_vector",
        "force_closure",
        "joint_angles",
        "joint_torques",
        "scenario",
        "program",
        "feasible",
        "n_convention",
        "stiffness_model",
    ] {
        assert!(v.get(key).is_some(), "missing `{key}`");
    }
    let sv: Vec<f64> = serde_json::from_value(v["singular_values"].clone()).expect("numbers");
    assert!(sv.windows(2).all(|w| w[0] >= w[1]), "descending");
    let c = v["condition_number"].as_f64().expect("a number");
    assert!((c - sv[0] / sv[1]).abs() < 1e-9 * c);
    for key in ["max_singular_vector", "min_singular_vector"] {
        let u: Vec<f64> = serde_json::from_value(v[key].clone()).expect("numbers");
        assert!((u.iter().map(|x| x * x).sum::<f64>() - 1.0).abs() < 1e-12, "{key} is a unit vector");
    }
    assert_eq!(v["program"]["version"], env!("CARGO_PKG_VERSION"));
    assert!(!text.contains("NaN"));
}

#[test]
fn overrides_are_recorded_and_applied() {
    let o = dynshape(&["analyze", "hexagon", "--json", "--set", "grasp.contacts.0.point.1=0.015"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["overrides"][0], "grasp.contacts.0.point.1=0.015");
    assert_eq!(v["scenario"]["grasp"]["contacts"][0]["point"][1], 0.015);
}

#[test]
fn bad_input_exits_non_zero_naming_file_and_field() {
    let o = dynshape(&["analyze", "hexagon", "--set", "hand.fingers.0.links.0.length=0"]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("hexagon") && e.contains("hand.fingers.0.links.0.length") && e.contains("fix"), "{e}");
    assert!(!e.contains("panicked"));

    let dir = std::env::temp_dir().join(format!("dynshape-cli-test-{}", std::process::id()));
    std::fs::create_dir_all(&dir).expect("temp dir");
    let path = dir.join("broken.toml");
    std::fs::write(&path, "name = \"broken\"\n[hand\n").expect("write");
    let o = dynshape(&["analyze", path.to_str().expect("utf-8 path")]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert!(e.contains("broken.toml") && e.contains("line 2"), "{e}");
}

#[test]
fn infeasible_grasp_is_reported_with_exit_status_3() {
    let o = dynshape(&["analyze", "hexagon", "--json", "--set", "object.pose.position=[0.0, 0.25]"]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("the report is still written");
    assert_eq!(v["feasible"], false);
    assert_eq!(v["reasons"][0]["field"], "grasp.contacts.0");
    assert!(stderr(&o).contains("out of reach"));
}

#[test]
fn scenarios_and_help_are_complete() {
    let o = dynshape(&["scenarios"]);
    assert!(o.status.success());
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("hexagon") && text.contains("three_finger_prism"));
    let o = dynshape(&["scenarios", "--show", "hexagon"]);
    assert!(String::from_utf8_lossy(&o.stdout).contains("[object]"));
    for args in [&["--help"][..], &["analyze", "--help"], &["scenarios", "--help"]] {
        let o = dynshape(args);
        assert!(o.status.success());
        assert!(String::from_utf8_lossy(&o.stdout).contains("Usage"));
    }
}

fn temp_dir(tag: &str) -> std::path::PathBuf {
    let dir = std::env::temp_dir().join(format!("dynshape-cli-{tag}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    dir
}

#[test]
fn simulate_is_reproducible_from_its_seed() {
    let run = || {
        let o = dynshape(&["simulate", "hexagon", "--runs", "3", "--seed", "7", "--json"]);
        assert!(o.status.success(), "{}", stderr(&o));
        let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
        v
    };
    let (a, b) = (run(), run());
    assert_eq!(a["monte_carlo"], b["monte_carlo"], "same seed, same result");
    assert_eq!(a["scenario"]["disturbance"]["seed"], 7);
    assert_eq!(a["monte_carlo"]["displacements_m"].as_array().map(Vec::len), Some(3));
}

#[test]
fn map_writes_its_figure_and_nodes() {
    let dir = temp_dir("map");
    let d = dir.to_str().expect("utf-8");
    let o =
        dynshape(&["map", "hexagon", "--x-range", "-0.01:0.01:0.01", "--y-range", "0:0.01:0.01", "--json", "--out", d]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["nodes"].as_array().map(Vec::len), Some(6));
    for f in ["map.svg", "map.png", "map.json"] {
        assert!(dir.join(f).exists(), "{f} written");
    }
    assert_no_temporaries(&dir);
    let o = dynshape(&["map", "hexagon", "--x-range", "0:1:0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--x-range"));
    // A 3-D scenario has no default axes (the planar contact heights would map nothing meant).
    let o = dynshape(&["map", "trifinger_peg"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("field `--x`") && stderr(&o).contains("--x FIELD --y FIELD"), "{}", stderr(&o));
}

#[test]
fn map_exits_0_with_a_feasible_node_and_3_with_none() {
    // Infeasible nodes are reported in the map; exit 3 only when no node is feasible.
    let axes = ["--x", "grasp.mu", "--y", "grasp.internal_force", "--y-range", "10:10:1", "--json"];
    let some = dynshape(&[&["map", "hexagon", "--x-range", "0:0.5:0.5"][..], &axes].concat());
    assert_eq!(some.status.code(), Some(0), "{}", stderr(&some));
    let v: serde_json::Value = serde_json::from_slice(&some.stdout).expect("JSON");
    let feasible: Vec<bool> =
        v["nodes"].as_array().expect("nodes").iter().map(|n| n["feasible"].as_bool().expect("bool")).collect();
    assert_eq!(feasible, [false, true], "mu = 0 cannot hold the hexagon, mu = 0.5 can");
    let none = dynshape(&[&["map", "hexagon", "--x-range", "0:0:1"][..], &axes].concat());
    assert_eq!(none.status.code(), Some(3), "{}", stderr(&none));
    let v: serde_json::Value = serde_json::from_slice(&none.stdout).expect("the map is still written");
    assert_eq!(v["nodes"][0]["feasible"], false);
    assert!(stderr(&none).contains("no node of the map is feasible"), "{}", stderr(&none));
}

#[test]
fn reproduce_writes_every_figure_and_the_report() {
    let dir = temp_dir("reproduce");
    let o = dynshape(&["reproduce", "--out", dir.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in [
        "fig3a_grasp.svg",
        "fig3a_grasp.png",
        "fig3b_scatter.svg",
        "fig3b_scatter.png",
        "fig4a_grasp.png",
        "fig4b_scatter.png",
        "fig5_map.svg",
        "fig5_map.png",
        "report.md",
        "report.json",
    ] {
        assert!(dir.join(f).exists(), "{f} written");
    }
    let report: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(dir.join("report.json")).expect("read")).expect("JSON");
    let c3 = report["configurations"][0]["condition_number"].as_f64().expect("c");
    assert!((c3 - 2.0).abs() < 0.01);
    let md = std::fs::read_to_string(dir.join("report.md")).expect("read");
    assert!(md.contains("| Fig. 5 |"));
    assert!(!dir.join("INCOMPLETE").exists(), "a finished run removes its marker");
    assert_no_temporaries(&dir);
}

/// Every output file is written to a temporary name and renamed: none is left after a run.
fn assert_no_temporaries(dir: &std::path::Path) {
    for entry in std::fs::read_dir(dir).expect("the output directory") {
        let name = entry.expect("entry").file_name().to_string_lossy().into_owned();
        assert!(!name.contains(".tmp-"), "temporary file {name} left in {}", dir.display());
    }
}

#[test]
fn plan_writes_the_best_grasp_and_its_scatter() {
    let dir = temp_dir("plan");
    let d = dir.to_str().expect("utf-8");
    let coarse = ["--set", "plan.phi_step=0.175", "--set", "plan.contact_step=0.002", "--set", "disturbance.runs=4"];
    let mut args = vec!["plan", "peg", "--quiet", "--json", "--out", d];
    args.extend(coarse);
    let o = dynshape(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    for key in ["best", "top", "counts", "elapsed_s", "scenario", "program"] {
        assert!(v.get(key).is_some(), "missing `{key}`");
    }
    assert!(v["best"]["condition_number"].as_f64().is_some_and(|c| c >= 1.0));
    for f in ["best_grasp.svg", "best_grasp.png", "best_scatter.svg", "best_scatter.png", "plan.json"] {
        assert!(dir.join(f).exists(), "{f} written");
    }
}

#[test]
fn plan_refine_reports_refined_grasps_beside_the_grid() {
    let args = ["plan", "peg", "--json", "--quiet", "--refine=2", "--set", "plan.contact_step=0.001"];
    let o = dynshape(&args);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("one JSON object on stdout");
    assert_eq!(v["scenario"]["plan"]["refine_starts"].as_u64(), Some(2));
    let grasps = v["refined"]["grasps"].as_array().expect("refined grasps");
    assert_eq!(grasps.len(), 2);
    for g in grasps {
        let (grid, refined) = (g["grid_condition_number"].as_f64().unwrap(), g["condition_number"].as_f64().unwrap());
        assert!(refined >= grid, "{refined} < {grid}");
        assert_eq!(g["verified"].as_bool(), Some(true));
        for key in ["object_pose", "contacts", "angle_deg", "evaluations", "improvement", "shift", "analyze_overrides"]
        {
            assert!(g.get(key).is_some(), "missing `{key}`");
        }
    }
    // Without the flag: no `refined`; more starts than grasps kept: an error naming the field.
    let o = dynshape(&["plan", "peg", "--json", "--quiet", "--set", "plan.contact_step=0.001"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert!(v["refined"].is_null());
    let o = dynshape(&["plan", "peg", "--quiet", "--top", "1", "--refine=2"]);
    assert!(!o.status.success());
    assert!(stderr(&o).contains("plan.refine_starts"), "{}", stderr(&o));
}

#[test]
fn simulate_writes_replayable_runs() {
    let dir = temp_dir("runs");
    let runs = dir.join("runs");
    let o = dynshape(&[
        "simulate",
        "hexagon",
        "--runs",
        "2",
        "--set",
        "disturbance.horizon_s=0.0005",
        "--write-runs",
        runs.to_str().expect("utf-8 path"),
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let index: serde_json::Value =
        serde_json::from_str(&std::fs::read_to_string(runs.join("runs.json")).expect("index")).expect("json");
    assert_eq!(index["runs"].as_array().map(Vec::len), Some(2));
    let csv = std::fs::read_to_string(runs.join("run_0001_disturbance.csv")).expect("disturbance file");
    assert!(csv.contains("run 1, seed 1") && csv.contains("\ntime_s,"), "{csv}");
    assert!(runs.join("run_0001_trajectory.csv").exists());
    // The written disturbance, replayed from a scenario file next to it, gives one deterministic
    // run that ends where run 1 ended.
    let text = dynshape(&["scenarios", "--show", "hexagon"]).stdout;
    let scenario = runs.join("replay.toml");
    std::fs::write(&scenario, text).expect("scenario file");
    let o = dynshape(&[
        "simulate",
        scenario.to_str().expect("utf-8 path"),
        "--json",
        "--set",
        "disturbance.horizon_s=0.0005",
        "--set",
        "disturbance.kind=\"series\"",
        "--set",
        "disturbance.series_file=\"run_0001_disturbance.csv\"",
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("json");
    let replayed = &v["monte_carlo"]["deterministic"]["nonlinear_displacement_m"];
    let trajectory = std::fs::read_to_string(runs.join("run_0001_trajectory.csv")).expect("trajectory");
    let rows: Vec<Vec<f64>> = trajectory
        .lines()
        .filter(|l| !l.starts_with('#'))
        .skip(1)
        .map(|l| l.split(',').map(|c| c.parse().expect("number")).collect())
        .collect();
    let (first, last) = (&rows[0], &rows[rows.len() - 1]);
    for k in 0..2 {
        let written = last[1 + k] - first[1 + k];
        let dx = replayed[k].as_f64().expect("displacement");
        assert!((dx - written).abs() <= 1e-12 * written.abs().max(1e-9), "{dx} vs {written}");
    }
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn analyze_and_simulate_write_the_three_dimensional_figures_of_a_spatial_scenario() {
    let dir = temp_dir("spatial");
    let d = dir.to_str().expect("utf-8");
    let o = dynshape(&["analyze", "three_finger_prism", "--out", d]);
    assert!(o.status.success(), "{}", stderr(&o));
    for f in ["grasp.svg", "grasp.png", "grasp.html", "analysis.json"] {
        assert!(std::fs::metadata(dir.join(f)).map(|m| m.len() > 1000).unwrap_or(false), "{f} written");
    }
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("analysis.json")).expect("json")).expect("JSON");
    assert_eq!(v["figures"].as_array().map(Vec::len), Some(3));
    assert!(v["condition_number"].as_f64().is_some());
    let html = std::fs::read_to_string(dir.join("grasp.html")).expect("html");
    assert!(!html.contains("http://") && !html.contains("https://"));

    let o = dynshape(&[
        "simulate",
        "three_finger_prism",
        "--runs",
        "4",
        "--set",
        "disturbance.horizon_s=0.0005",
        "--out",
        d,
    ]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value =
        serde_json::from_slice(&std::fs::read(dir.join("simulate.json")).expect("json")).expect("JSON");
    let names: Vec<&str> = v["figures"].as_array().expect("figures").iter().filter_map(|f| f.as_str()).collect();
    for f in ["grasp.svg", "grasp.png", "scatter.svg", "scatter.png", "grasp.html"] {
        assert!(names.iter().any(|n| n.ends_with(f)), "{f} in {names:?}");
    }
    let svg = std::fs::read_to_string(dir.join("scatter.svg")).expect("svg");
    assert!(svg.contains("principal plane (e1, e2)"));

    // A planar scenario: `analyze --out` draws the planar grasp figure (no HTML).
    let planar = temp_dir("planar-analyze");
    let o = dynshape(&["analyze", "hexagon", "--out", planar.to_str().expect("utf-8")]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(planar.join("grasp.svg").exists() && planar.join("grasp.png").exists());
    assert!(!planar.join("grasp.html").exists());
    let _ = std::fs::remove_dir_all(&dir);
    let _ = std::fs::remove_dir_all(&planar);
}

#[test]
fn a_closed_stdout_ends_the_run_quietly_with_status_141() {
    use std::process::Stdio;
    for args in [&["analyze", "hexagon", "--json"][..], &["analyze", "three_finger_prism"][..]] {
        // The reader goes away before the child can write anything, as `| head -0` would: the
        // pipe's read end is closed before the spawn, so every write of the child fails.
        let (reader, writer) = std::io::pipe().expect("a pipe");
        drop(reader);
        let o = Command::new(env!("CARGO_BIN_EXE_dynshape"))
            .args(args)
            .stdout(writer)
            .stderr(Stdio::piped())
            .output()
            .expect("the binary runs");
        assert_eq!(o.status.code(), Some(141), "{args:?}: {}", stderr(&o));
        assert!(stderr(&o).is_empty(), "{args:?}: nothing on stderr, no panic: {}", stderr(&o));
    }
}

#[test]
fn deep_override_paths_and_deeply_nested_files_are_input_errors() {
    let path = vec!["a"; 60_000].join(".");
    let o = dynshape(&["analyze", "hexagon", "--set", &format!("{path}=1")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    let e = stderr(&o);
    assert!(e.contains("`--set` paths are limited to 64") && e.len() < 1000, "{e}");

    let dir = temp_dir("deep");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("deep.toml");
    std::fs::write(&file, format!("a = {}{}\n", "[".repeat(100_000), "]".repeat(100_000))).expect("write");
    let o = dynshape(&["analyze", file.to_str().expect("utf-8 path")]);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("deep.toml") && !stderr(&o).contains("panicked"));
    std::fs::remove_dir_all(&dir).expect("clean up");
}

#[test]
fn an_os_error_is_said_once() {
    // The output directory under a plain file: cannot be created.
    let dir = temp_dir("oserror");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let file = dir.join("a_file");
    std::fs::write(&file, "not a directory").expect("write");
    let out = file.join("out");
    let o = dynshape(&["analyze", "hexagon", "--out", out.to_str().expect("utf-8 path")]);
    assert_eq!(o.status.code(), Some(2));
    let e = stderr(&o);
    assert_eq!(e.matches("os error").count(), 1, "{e}");
    std::fs::remove_dir_all(&dir).expect("clean up");
}

/// Every case exits 2 (bad input, naming the field) or 3 (infeasible), fast:
/// each is refused before any heavy work, so none of these allocates or runs for long.
#[test]
fn oversized_and_overflowing_inputs_exit_2_naming_the_field() {
    let cases: &[(&[&str], &str)] = &[
        (&["analyze", "hexagon", "--set", "gravity.0=1e300"], "`gravity`"),
        (&["analyze", "three_finger_prism", "--set", "gravity.1=-1e300"], "`gravity`"),
        (&["analyze", "hexagon", "--set", "object.shape.sides=4611686018427387904"], "`object.shape.sides`"),
        (&["analyze", "hexagon", "--set", "object.shape.sides=1000000000"], "`object.shape.sides`"),
        (&["analyze", "hexagon", "--set", "object.shape.sides=1000000"], "`object.shape.sides`"),
        (&["simulate", "hexagon", "--set", "disturbance.runs=4611686018427387904"], "`disturbance.runs`"),
        (&["simulate", "hexagon", "--runs", "1000000000"], "`disturbance.runs`"),
        (&["simulate", "hexagon", "--set", "disturbance.runs=2147483648"], "`disturbance.runs`"),
        (&["plan", "peg", "--quiet", "--set", "plan.x.0=-1e300"], "`plan.x_step`"),
        (&["plan", "peg", "--quiet", "--set", "plan.phi.1=1e300"], "`plan.phi_step`"),
        (&["plan", "peg", "--quiet", "--set", "plan.x_step=1e-300"], "`plan.x_step`"),
        (&["plan", "peg", "--quiet", "--set", "plan.x_step=1e-8"], "`plan.x_step`"),
        (&["plan", "peg", "--quiet", "--set", "plan.contact_step=1e-9"], "`plan.contact_step`"),
        (&["plan", "peg", "--quiet", "--json", "--set", "plan.y_step=1e-300"], "`plan.y_step`"),
        (&["plan", "peg", "--quiet", "--json", "--set", "plan.contact_step=1e-300"], "`plan.contact_step`"),
        (
            &["map", "hexagon", "--x-range", "-0.015:0.015:3e-6", "--y-range", "-0.015:0.015:3e-6"],
            "`--x-range, --y-range`",
        ),
        (&["map", "hexagon", "--json", "--x-range", "-0.015:0.015:1e-300"], "`--x-range`"),
        (
            &[
                "analyze",
                "three_finger_prism",
                "--set",
                r#"analysis.convention={kind="time_scaled",time_unit_s=1e300}"#,
            ],
            "`analysis.convention.time_unit_s`",
        ),
        (
            &[
                "analyze",
                "three_finger_prism",
                "--set",
                r#"analysis.convention={kind="time_scaled",time_unit_s=0.01,bogus_field=1}"#,
            ],
            "bogus_field",
        ),
        (
            &["simulate", "hexagon", "--runs", "2", "--set", "disturbance.seed=18446744073709551615"],
            "9223372036854775807",
        ),
        (&["plan", "peg", "--quiet", "--refine=18446744073709551615"], "9223372036854775807"),
    ];
    for (args, needle) in cases {
        let o = dynshape(args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains(needle), "{args:?} should name {needle}: {e}");
        assert!(!e.contains("panicked") && !e.contains("0000000000000000"), "{args:?}: {e}");
    }
    // A refused budget says how to raise it; the flag raises it.
    let o = dynshape(&["analyze", "hexagon", "--set", "object.shape.sides=1000000"]);
    assert!(stderr(&o).contains("--max-work"), "{}", stderr(&o));
    let o = dynshape(&["analyze", "hexagon", "--max-work", "100", "--json"]);
    assert_eq!(o.status.code(), Some(2), "6 sides are 360 units: {}", stderr(&o));
    // A seed past 2^63 - 1 is refused by the flag itself, with the range.
    let o = dynshape(&["simulate", "hexagon", "--runs", "2", "--seed", "18446744073709551615"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("9223372036854775807"), "{}", stderr(&o));
    // A huge horizon prints as 1e300, not 301 digits.
    let o = dynshape(&["simulate", "hexagon", "--runs", "2", "--set", "disturbance.horizon_s=1e300"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("1e300") && !stderr(&o).contains("00000000000"), "{}", stderr(&o));
    // The OS error is said once.
    let o = dynshape(&["analyze", "hexagon", "--out", "/proc/dynshape-no-such-dir"]);
    assert_eq!(o.status.code(), Some(2));
    assert_eq!(stderr(&o).matches("os error").count(), 1, "{}", stderr(&o));
}

#[test]
fn an_infeasible_grasp_exits_3_from_analyze_and_simulate_alike() {
    for set in ["object.pose.position.1=0.5", "grasp.mu=0.0"] {
        for cmd in ["analyze", "simulate"] {
            let o = match cmd {
                "analyze" => dynshape(&[cmd, "hexagon", "--set", set]),
                _ => dynshape(&[cmd, "hexagon", "--runs", "2", "--set", set]),
            };
            assert_eq!(o.status.code(), Some(3), "{cmd} {set}: {}", stderr(&o));
            assert!(stderr(&o).contains("infeasible"), "{}", stderr(&o));
        }
    }
    // An overflowing linear prediction (1000 s) is reported, never null in the JSON.
    let o = dynshape(&[
        "simulate",
        "hexagon",
        "--json",
        "--runs",
        "1",
        "--set",
        "disturbance.horizon_s=1000.0",
        "--set",
        "disturbance.sample_period_s=0.01",
        "--set",
        "simulation.step_s=0.01",
    ]);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    assert!(stderr(&o).contains("disturbance.horizon_s"), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["feasible"], false);
    assert!(v.get("prediction").is_none_or(|p| p.is_null()), "no prediction with NaN in it");
}

#[test]
fn analyze_checks_collisions_and_reports_a_penetration_beyond_the_margin_with_exit_status_3() {
    // On by default in 3-D (the built-in's JSON has the collision report), off when asked.
    let o = dynshape(&["analyze", "trifinger_peg", "--json"]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["collisions"]["report"]["collision_free"], serde_json::json!(true));
    let o = dynshape(&["analyze", "trifinger_peg", "--json", "--set", "analysis.check_collisions=false"]);
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert!(v.get("collisions").is_none());
    // trifinger_peg's grasp clears everything by about 11 mm (two fingers' lower links).
    let asked = |margin: &str, json: bool| {
        let mut args = vec!["analyze", "trifinger_peg", "--set", "analysis.check_collisions=true", "--set", margin];
        if json {
            args.push("--json");
        }
        dynshape(&args)
    };
    let o = asked("analysis.collision_margin=-0.005", true);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    let least = &v["collisions"]["least"];
    let c = least["min_clearance_m"].as_f64().expect("a least clearance");
    assert!((0.005..0.02).contains(&c), "{least}");
    assert_eq!(least["colliding"], serde_json::json!(false));
    assert_eq!(v["collisions"]["report"]["collision_free"], serde_json::json!(true));
    assert_eq!(v["feasible"], serde_json::json!(true));
    // Demanding a gap beyond it (a negative margin) makes the grasp infeasible: exit 3, the
    // reason names the bodies and the field.
    let o = asked(&format!("analysis.collision_margin={:?}", -(c + 0.001)), false);
    assert_eq!(o.status.code(), Some(3), "{}", stderr(&o));
    let text = String::from_utf8_lossy(&o.stdout);
    assert!(text.contains("collisions:          COLLIDING"), "{text}");
    assert!(stderr(&o).contains("mm apart") && stderr(&o).contains("grasp.contacts"), "{}", stderr(&o));
    // A margin out of range is bad input: exit 2, naming the field.
    let o = asked("analysis.collision_margin=0.5", false);
    assert_eq!(o.status.code(), Some(2), "{}", stderr(&o));
    assert!(stderr(&o).contains("analysis.collision_margin"), "{}", stderr(&o));
}

/// The built-in `trifinger_peg` as a scenario file in `dir`, its URDF and mesh named by absolute
/// paths into `crates/dynshape/data/`; `edit` changes its text first.
fn trifinger_file(dir: &std::path::Path, edit: impl Fn(String) -> String) -> std::path::PathBuf {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../dynshape");
    let data = root.join("data");
    let text = std::fs::read_to_string(root.join("scenarios/trifinger_peg.toml")).expect("built-in text");
    let text = text
        .replace("\"hands/", &format!("\"{}/hands/", data.display()))
        .replace("\"objects/", &format!("\"{}/objects/", data.display()));
    let path = dir.join("scene.toml");
    std::fs::write(&path, edit(text)).expect("write the scenario");
    path
}

#[test]
fn devices_fifos_and_directories_are_refused_quickly_with_exit_2() {
    let dir = temp_dir("special-files");
    std::fs::create_dir_all(&dir).expect("the test directory");
    let fifo = dir.join("pipe");
    assert!(Command::new("mkfifo").arg(&fifo).status().expect("mkfifo").success());
    std::os::unix::fs::symlink("/dev/zero", dir.join("zero.obj")).expect("symlink");
    let scene = trifinger_file(&dir, |t| t);
    let scene = scene.to_str().unwrap();
    let series = ["--set", "disturbance.kind=\"series\"", "--set"];
    let cases: Vec<Vec<String>> = vec![
        vec!["analyze".into(), scene.into(), "--set".into(), "hand.urdf=\"/dev/urandom\"".into()],
        vec!["analyze".into(), scene.into(), "--set".into(), "hand.urdf=\"pipe\"".into()],
        vec!["analyze".into(), scene.into(), "--set".into(), "object.shape.file=\"zero.obj\"".into()],
        vec!["analyze".into(), scene.into(), "--set".into(), "hand.urdf=\"/tmp\"".into()],
        [&["simulate", scene][..], &series[..], &["disturbance.series_file=\"/dev/urandom\""]]
            .concat()
            .iter()
            .map(|s| s.to_string())
            .collect(),
        vec!["analyze".into(), fifo.to_str().unwrap().into()],
        vec!["plan".into(), scene.into(), "--resume".into(), fifo.to_str().unwrap().into()],
    ];
    for args in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let start = std::time::Instant::now();
        let o = dynshape(&args);
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(e.contains("not a regular file") && e.contains("fix:"), "{args:?}: {e}");
        assert!(start.elapsed().as_secs() < 20, "{args:?} took {:?}", start.elapsed());
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn error_messages_never_print_a_files_content() {
    let dir = temp_dir("no-echo");
    std::fs::create_dir_all(&dir).expect("the test directory");
    let secret = "s3cr3t-token-0123456789abcdef";
    let scene = trifinger_file(&dir, |t| t);
    let scene = scene.to_str().unwrap();
    // The process environment (NUL-separated) and secret-looking lines in text files.
    std::fs::write(dir.join("env.csv"), format!("time_s,DYNSHAPE_SECRET={secret}\n0,{secret}\n")).unwrap();
    std::fs::write(dir.join("cell.csv"), format!("time_s,j0,j1,j2,j3,j4,j5,j6,j7,j8\n0,{secret},0,0,0,0,0,0,0,0\n"))
        .unwrap();
    std::fs::write(dir.join("bad.obj"), format!("v 0 0 0\nv 1 0 0\nv 0 1 {secret}\nf 1 2 3\n")).unwrap();
    std::fs::write(dir.join("face.obj"), format!("v 0 0 0\nv 1 0 0\nv 0 1 0\nf 1 2 {secret}\n")).unwrap();
    std::fs::write(dir.join("hand.urdf"), format!("DYNSHAPE_SECRET={secret}\n")).unwrap();
    let series = |file: &str| {
        vec![
            "simulate".to_string(),
            scene.into(),
            "--set".into(),
            "disturbance.kind=\"series\"".into(),
            "--set".into(),
            format!("disturbance.series_file=\"{file}\""),
        ]
    };
    let cases = vec![
        series("/proc/self/environ"),
        series("env.csv"),
        series("cell.csv"),
        vec!["analyze".into(), scene.into(), "--set".into(), "object.shape.file=\"bad.obj\"".into()],
        vec!["analyze".into(), scene.into(), "--set".into(), "object.shape.file=\"face.obj\"".into()],
        vec!["analyze".into(), scene.into(), "--set".into(), "hand.urdf=\"hand.urdf\"".into()],
    ];
    for args in cases {
        let args: Vec<&str> = args.iter().map(String::as_str).collect();
        let o = Command::new(env!("CARGO_BIN_EXE_dynshape"))
            .args(&args)
            .env("DYNSHAPE_SECRET", secret)
            .output()
            .expect("the binary runs");
        let e = stderr(&o);
        assert_eq!(o.status.code(), Some(2), "{args:?}: {e}");
        assert!(!e.contains("s3cr3t") && !e.contains("DYNSHAPE_SECRET") && !e.contains("PATH="), "{args:?}: {e}");
        assert!(e.contains("fix:"), "{args:?}: {e}");
    }
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn plan_shards_merge_into_the_unsharded_plan_and_a_missing_shard_is_refused() {
    let dir = temp_dir("shards");
    let d = dir.to_str().expect("utf-8 path");
    // 100 sets a pose: 20 poses in 3 batches, split between the shards.
    let set = [
        "--set",
        "plan.budget_evaluations=2000",
        "--set",
        "plan.sets_per_sampled_pose=100",
        "--set",
        "plan.refine_evaluations=50",
    ];
    let whole = dynshape(&[&["plan", "trifinger_peg", "--json", "--quiet"][..], &set].concat());
    assert!(whole.status.success(), "{}", stderr(&whole));
    for i in ["0/2", "1/2"] {
        let o = dynshape(&[&["plan", "trifinger_peg", "--quiet", "--shard", i, "--out", d][..], &set].concat());
        assert!(o.status.success(), "{}", stderr(&o));
    }
    let (s0, s1) = (dir.join("shard-0-of-2.json"), dir.join("shard-1-of-2.json"));
    let (s0, s1) = (s0.to_str().expect("utf-8"), s1.to_str().expect("utf-8"));
    let merged = dynshape(&["merge", s1, s0, "--json"]);
    assert!(merged.status.success(), "{}", stderr(&merged));
    let parse = |o: &Output| {
        let mut v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
        for k in ["timings", "elapsed_s"] {
            v.as_object_mut().expect("an object").remove(k);
        }
        v["refined"].as_object_mut().expect("refined").remove("time_s");
        v
    };
    assert_eq!(parse(&merged), parse(&whole));
    let o = dynshape(&["merge", s0]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("1 of the 2 shards") && stderr(&o).contains("missing: 1/2"), "{}", stderr(&o));
    let o = dynshape(&["plan", "trifinger_peg", "--shard", "2/2"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("field `shard`"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn plan_batch_takes_the_plan_flags_records_a_failure_and_resumes() {
    let dir = temp_dir("batch");
    std::fs::create_dir_all(&dir).expect("temp dir");
    let bad = dir.join("bad.toml");
    std::fs::write(&bad, "[hand\n").expect("write");
    let bad = bad.to_str().expect("utf-8");
    let read = |path: std::path::PathBuf| -> serde_json::Value {
        serde_json::from_str(&std::fs::read_to_string(&path).expect("a plan file")).expect("JSON")
    };
    let lines = |out: &std::path::Path| -> Vec<serde_json::Value> {
        let text = std::fs::read_to_string(out.join("results.jsonl")).expect("results");
        text.lines().map(|l| serde_json::from_str(l).expect("a JSON line")).collect()
    };
    let flags = ["--top", "2", "--refine=1", "--set", "plan.refine_evaluations=30"];
    // A planar object and a broken file; then a 3-D one with a search budget.
    let (planar, spatial) = (dir.join("planar"), dir.join("spatial"));
    let (p, s) = (planar.to_str().expect("utf-8"), spatial.to_str().expect("utf-8"));
    let batch_p = [&["plan-batch", "peg", bad][..], &flags, &["--out", p]].concat();
    let batch_s = [&["plan-batch", "trifinger_peg", "--budget", "1500"][..], &flags, &["--out", s]].concat();
    for (args, summary) in [(&batch_p, "2 objects: 1 planned, 1 failed"), (&batch_s, "1 objects: 1 planned, 0 failed")]
    {
        let o = dynshape(args);
        assert!(o.status.success(), "{}", stderr(&o));
        assert!(String::from_utf8_lossy(&o.stdout).contains(summary), "{}", String::from_utf8_lossy(&o.stdout));
    }
    let (lp, ls) = (lines(&planar), lines(&spatial));
    assert_eq!((lp.len(), ls.len()), (2, 1));
    for (line, out, name) in [(&lp[0], &planar, "peg"), (&ls[0], &spatial, "trifinger_peg")] {
        assert_eq!((line["object"].as_str(), line["status"].as_str()), (Some(name), Some("planned")), "{line}");
        // The flags reach the object's plan: 2 reported, 1 refined.
        assert_eq!(line["reported"], 2, "{line}");
        let plan = read(out.join(format!("{name}.json")));
        assert_eq!(plan["top"].as_array().map(Vec::len), Some(2));
        assert_eq!(plan["refined"]["grasps"].as_array().map(Vec::len), Some(1), "{name}");
        assert_eq!(plan["best_is_refined"], line["best_is_refined"]);
    }
    assert_eq!(read(spatial.join("trifinger_peg.json"))["settings"]["budget_evaluations"], 1500);
    assert_eq!(lp[1]["status"], "failed");
    assert!(lp[1]["error"].as_str().is_some_and(|e| e.contains("bad.toml")), "{}", lp[1]);
    // Run again: nothing is planned twice.
    let again = dynshape(&batch_p);
    assert!(again.status.success(), "{}", stderr(&again));
    assert!(String::from_utf8_lossy(&again.stdout).contains("0 planned, 0 failed, 2 already done"));
    let o = dynshape(&["plan-batch", "trifinger_peg", "--budget", "soon", "--out", s]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("--budget soon"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}

#[test]
fn robustness_reports_its_draws_seed_and_figure_and_refuses_a_bad_deviation() {
    let dir = temp_dir("robustness");
    let d = dir.to_str().expect("utf-8");
    let o = dynshape(&["robustness", "peg", "--draws", "6", "--seed", "5", "--json", "--out", d]);
    assert!(o.status.success(), "{}", stderr(&o));
    let v: serde_json::Value = serde_json::from_slice(&o.stdout).expect("JSON");
    assert_eq!(v["robustness"]["seed"], 5);
    assert_eq!(v["scenario"]["uncertainty"]["seed"], 5);
    assert_eq!(v["robustness"]["per_draw"].as_array().map(Vec::len), Some(6));
    assert_eq!(
        v["robustness"]["distributions"]["condition_number"]["quantile_levels"].as_array().map(Vec::len),
        Some(5)
    );
    for f in ["robustness.svg", "robustness.png", "robustness.json"] {
        assert!(dir.join(f).exists(), "{f} written");
    }
    assert_no_temporaries(&dir);
    let o = dynshape(&["robustness", "peg", "--draws", "2"]);
    assert!(o.status.success(), "{}", stderr(&o));
    assert!(String::from_utf8_lossy(&o.stdout).contains("quantiles 5 / 25 / 50 / 75 / 95 %"));
    let o = dynshape(&["robustness", "peg", "--set", "uncertainty.mu=-1.0"]);
    assert_eq!(o.status.code(), Some(2));
    assert!(stderr(&o).contains("uncertainty.mu"), "{}", stderr(&o));
    let _ = std::fs::remove_dir_all(&dir);
}
