//! Bounded work, finite intermediates. Every case is refused before any heavy
//! work (these tests would otherwise allocate gigabytes or run for minutes), with the field named;
//! an infeasible outcome is reported, never a panic or a NaN.

use super::{build, load, plan_settings, refine_settings};
use crate::analysis::analyze;
use crate::error::Error;
use crate::sweep::{SweepAxis, check_map_budget};

/// The field of the error of loading and building `name` with `overrides` (panics when it
/// succeeds).
fn build_error(name: &str, overrides: &[&str]) -> (String, String) {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = match load(name, &ov) {
        Ok(s) => s,
        Err(e) => return (e.field(), e.to_string()),
    };
    match build(&s.scenario) {
        Err(e) => (field_of(&e), e.to_string()),
        Ok(_) => panic!("{name} {overrides:?}: expected an error"),
    }
}

fn field_of(e: &Error) -> String {
    match e {
        Error::InvalidField { field, .. } | Error::Geometry { field, .. } => field.clone(),
        #[allow(unreachable_patterns)]
        _ => String::new(),
    }
}

fn plan_error(name: &str, overrides: &[&str]) -> (String, String) {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = load(name, &ov).expect("loads");
    let b = build(&s.scenario).expect("builds");
    let e = plan_settings(&s.scenario, &b.model).expect_err("refused");
    (field_of(&e), e.to_string())
}

#[test]
fn huge_gravity_is_an_input_error_naming_gravity() {
    // Case 1 and 11: every planar built-in, both signs, either component.
    for name in ["hexagon", "three_finger_prism", "peg", "peg_offset", "l_shape_x", "l_shape_y"] {
        for o in ["gravity.0=1e300", "gravity.0=-1e300", "gravity.1=1e300"] {
            let (field, text) = build_error(name, &[o]);
            assert_eq!(field, "gravity", "{name} {o}: {text}");
            assert!(text.contains("1e300") && !text.contains("00000000000"), "{text}");
        }
    }
    // The bound is |g| <= 1e3 m/s^2: 100 g is accepted.
    let s = load("hexagon", &["gravity.1=-981.0".into()]).expect("loads");
    assert!(build(&s.scenario).is_ok());
}

#[test]
fn huge_polygons_are_refused_before_they_are_made() {
    // Cases 2, 7 and 13: 2^62, 2^63 - 1, 1e9 and 1e6 sides.
    for sides in ["4611686018427387904", "9223372036854775807", "1000000000", "1000000"] {
        let (field, text) = build_error("hexagon", &[&format!("object.shape.sides={sides}")]);
        assert_eq!(field, "object.shape.sides", "{text}");
        assert!(text.contains("--max-work") || text.contains("--max-memory"), "{text}");
    }
    // The limit is the scenario's (the default prediction takes 1e6 units): 20 sides (4000 units)
    // pass 2e6 units, 500 (2.5e6) do not.
    let ok = load("hexagon", &["object.shape.sides=20".into(), "limits.max_work=2000000".into()]).expect("loads");
    assert!(
        !matches!(build(&ok.scenario), Err(Error::InvalidField { ref field, .. }) if field == "object.shape.sides")
    );
    let (field, text) = build_error("hexagon", &["object.shape.sides=500", "limits.max_work=2000000"]);
    assert_eq!(field, "object.shape.sides", "{text}");
    assert!(text.contains("2500000") && text.contains("2000000"), "{text}");
}

#[test]
fn huge_time_units_are_an_input_error() {
    // Case 12: block k of N carries time_unit^(2k).
    let (field, text) =
        build_error("three_finger_prism", &[r#"analysis.convention={kind="time_scaled",time_unit_s=1e300}"#]);
    assert_eq!(field, "analysis.convention.time_unit_s", "{text}");
    let (field, _) =
        build_error("three_finger_prism", &[r#"analysis.convention={kind="time_scaled",time_unit_s=1e-300}"#]);
    assert_eq!(field, "analysis.convention.time_unit_s");
}

#[test]
fn unknown_fields_of_the_convention_are_errors() {
    // Case 18.
    let (field, text) = build_error(
        "three_finger_prism",
        &[r#"analysis.convention={kind="time_scaled",time_unit_s=0.01,bogus_field=1}"#],
    );
    assert!(field.starts_with("analysis.convention"), "{field}: {text}");
    assert!(text.contains("bogus_field"), "{text}");
}

#[test]
fn pose_grids_never_saturate_or_wrap() {
    // Case 4: huge ranges and tiny steps on every axis.
    for (o, field) in [
        ("plan.x.0=-1e300", "plan.x_step"),
        ("plan.x.1=1e300", "plan.x_step"),
        ("plan.y.0=-1e300", "plan.y_step"),
        ("plan.phi.0=-1e300", "plan.phi_step"),
        ("plan.phi.1=1e300", "plan.phi_step"),
        ("plan.x_step=1e-300", "plan.x_step"),
        ("plan.phi_step=1e-300", "plan.phi_step"),
        // Case 15: a y grid that would collapse to one node at 9e-282.
        ("plan.y_step=1e-300", "plan.y_step"),
    ] {
        let (f, text) = plan_error("peg", &[o]);
        assert_eq!(f, field, "{o}: {text}");
    }
}

#[test]
fn the_product_of_the_pose_axes_is_bounded() {
    // Case 14: every axis is within its own cap, their product is not.
    let (field, text) = plan_error("peg", &["plan.x_step=1e-7", "plan.y_step=1e-6"]);
    assert_eq!(field, "plan.x_step, plan.y_step, plan.phi_step", "{text}");
    assert!(text.contains("work estimate") && text.contains("--max-work"), "{text}");
}

#[test]
fn fine_contact_steps_are_refused_before_the_candidates_are_made() {
    // Case 8 and 15.
    for step in ["1e-9", "1e-300"] {
        let (field, text) = plan_error("peg", &[&format!("plan.contact_step={step}")]);
        assert_eq!(field, "plan.contact_step", "{step}: {text}");
    }
    // The refinement's evaluations are counted too.
    let s = load("peg", &["plan.top_k=100000".into(), "plan.refine_starts=100000".into()]).expect("loads");
    assert_eq!(field_of(&refine_settings(&s.scenario).expect_err("refused")), "plan.refine_evaluations");
}

#[test]
fn the_default_plans_fit_the_default_budget() {
    for name in ["peg", "peg_offset", "l_shape_x", "l_shape_y"] {
        let s = load(name, &[]).expect("loads");
        let b = build(&s.scenario).expect("builds");
        assert!(plan_settings(&s.scenario, &b.model).is_ok(), "{name}");
        assert!(refine_settings(&s.scenario).is_ok(), "{name}");
    }
}

#[test]
fn map_axes_are_checked_alone_and_as_a_product() {
    // Case 16: a step below the resolution of the range.
    let e = SweepAxis::parse("f", "-0.015:0.015:1e-300", "--x-range").expect_err("degenerate");
    assert_eq!(field_of(&e), "--x-range");
    // Case 9: each axis within its cap (10001 values), the product (1e8 analyses) is not.
    let a = SweepAxis::parse("f", "-0.015:0.015:3e-6", "--x-range").expect("one axis is fine");
    assert_eq!(a.values.len(), 10_001);
    let e = check_map_budget(&crate::budget::WorkBudget::default(), &a, &a).expect_err("refused");
    assert_eq!(field_of(&e), "--x-range, --y-range");
    // The default map of Fig. 5 fits.
    let d = SweepAxis::parse("f", "-0.015:0.015:0.0015", "--x-range").expect("valid");
    assert!(check_map_budget(&crate::budget::WorkBudget::default(), &d, &d).is_ok());
}

#[test]
fn huge_monte_carlo_runs_are_refused_before_any_run() {
    // Cases 3 and 6.
    for runs in ["4611686018427387904", "2147483648", "1000000000"] {
        let s = load("hexagon", &[format!("disturbance.runs={runs}")]).expect("loads");
        let b = build(&s.scenario).expect("builds");
        let e = crate::pipeline::check_simulation_budget(&b).expect_err("refused");
        assert_eq!(field_of(&e), "disturbance.runs", "{runs}: {e}");
    }
    let s = load("hexagon", &[]).expect("loads");
    assert!(crate::pipeline::check_simulation_budget(&build(&s.scenario).expect("builds")).is_ok());
}

#[test]
fn an_overflowing_prediction_is_an_infeasibility_not_a_null() {
    // Case 17: over 1000 s the linearised hexagon's prediction overflows.
    let ov = ["disturbance.horizon_s=1000.0", "disturbance.sample_period_s=0.01", "simulation.step_s=0.01"];
    let s = load("hexagon", &ov.map(String::from)).expect("loads");
    let b = build(&s.scenario).expect("builds");
    // Refused before the run (1e5 steps), with the field to change.
    match crate::pipeline::disturbance_scatter(&b, crate::progress::SILENT) {
        Err(crate::simulation::SimulationError::Infeasible(e)) => {
            assert_eq!(e.field(), "disturbance.horizon_s", "{e}");
        }
        other => panic!("expected an infeasibility, got {:?}", other.map(|_| ())),
    }
    // The analysis' own prediction (the paper's stiffness) is finite here (where it is not, the
    // analysis reports the same reason instead of a null).
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    let p = a.prediction.as_ref().expect("finite");
    assert!(p.white_noise.covariance_m2.iter().flatten().all(|v| v.is_finite()));
}

#[test]
fn seeds_past_the_toml_range_say_the_range() {
    // Case 19: 2^64 - 1 cannot be a TOML integer.
    let e = load("hexagon", &["disturbance.seed=18446744073709551615".into()]).expect_err("refused");
    let text = e.to_string();
    assert!(text.contains("9223372036854775807"), "{text}");
    // The largest accepted seed works.
    assert!(load("hexagon", &["disturbance.seed=9223372036854775807".into()]).is_ok());
}

#[test]
fn huge_horizons_print_short_numbers() {
    // Case 21: no 300-digit number in a message.
    let s = load("hexagon", &["disturbance.horizon_s=1e300".into()]).expect("loads");
    let b = build(&s.scenario);
    let text = match b {
        Err(e) => e.to_string(),
        Ok(b) => crate::pipeline::disturbance_scatter(&b, crate::progress::SILENT).expect_err("refused").to_string(),
    };
    assert!(text.contains("1e300") && !text.contains("0000000000"), "{text}");
}

#[test]
fn absurd_friction_and_fingertips_are_refused_by_field() {
    // Fuzzer findings: mu = 1.8e308 printed an infinite friction margin (null in the JSON), a
    // fingertip radius of 1.8e308 m an infinite distance. Both are input errors naming the field.
    for (set, field) in [
        ("grasp.mu=1.7976931348623157e308", "mu`"),
        ("grasp.mu=10.5", "mu`"),
        ("hand.fingers.0.tip_radius=1.7976931348623157e308", "hand.fingers.0.tip_radius"),
    ] {
        let scenario = if set.starts_with("hand") { "trifinger_peg" } else { "hexagon" };
        let s = load(scenario, &[set.into()]).expect("loads");
        let e = build(&s.scenario).map(|_| ()).expect_err(set);
        assert!(e.to_string().contains(field), "{set}: {e}");
    }
    // The bounds themselves are accepted.
    let s = load("hexagon", &["grasp.mu=10".into()]).expect("loads");
    assert!(build(&s.scenario).is_ok());
}

#[test]
fn absurd_physical_values_are_refused_by_field() {
    // Fuzzer finding: `analyze l_shape_y --set grasp.internal_force=1e300` printed a friction
    // margin of -inf (also l_shape_x). Every huge physical value has a plausibility bound.
    for (scenario, set, field) in [
        ("l_shape_y", "grasp.internal_force=1e300", "grasp.internal_force"),
        ("l_shape_x", "grasp.internal_force=1e300", "grasp.internal_force"),
        ("hexagon", "grasp.internal_force=2e6", "grasp.internal_force"),
        ("hexagon", "object.mass=1e300", "object.mass"),
        ("hexagon", "object.inertia=[1e300]", "object.inertia.0"),
        ("hexagon", "object.shape.circumradius=1e300", "object.shape.circumradius"),
        ("hexagon", "hand.fingers.0.links.0.length=1e300", "hand.fingers.0.links.0.length"),
        ("hexagon", "hand.fingers.0.links.0.mass=1e300", "hand.fingers.0.links.0.mass"),
        ("hexagon", "hand.line_density=1e300", "hand.line_density"),
        ("hexagon", "hand.fingers.0.links.0.effort=1e300", "hand.fingers.0.links.0.effort"),
        ("hexagon", "disturbance.variance=1e300", "disturbance.variance"),
        ("trifinger_peg", "object.density=1e300", "object.density"),
    ] {
        let s = load(scenario, &[set.into()]).expect("loads");
        let e = build(&s.scenario).map(|_| ()).expect_err(set);
        assert!(e.to_string().contains(field), "{set}: {e}");
        assert!(e.to_string().contains("plausible bound"), "{set}: {e}");
    }
    // The bounds themselves are accepted, and the analysis stays finite there.
    let s = load("l_shape_y", &["grasp.internal_force=1e6".into()]).expect("loads");
    let b = build(&s.scenario).expect("builds");
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    assert_eq!(crate::fuzzing::non_finite(&a), None);
}

#[test]
fn a_posture_that_never_reaches_its_contact_reports_no_infinite_stationarity() {
    // Fuzzer finding: this Allegro case reported `stationarity_rad = inf` (the posture iteration
    // stopped before its first step, where the distance was never measured).
    let ov = ["hand.fingers.0.tip_radius=1", "hand.fingers.3.elbow=\"positive\""];
    let s = load("allegro_sugar_box", &ov.map(String::from)).expect("loads");
    let b = build(&s.scenario).expect("builds");
    let a = analyze(&b.model, &b.pose, &b.analysis_options());
    assert!(!a.feasible);
    assert_eq!(crate::fuzzing::non_finite(&a), None, "{:?}", a.reasons.first().map(|r| &r.message));
}

#[test]
fn urdf_and_mesh_files_are_counted_before_they_are_parsed() {
    // The file's size bounds the parse's work and memory. The TriFingerPro URDF
    // (25 kB, 1.3e6 units) is built before the peg mesh (103 kB, 2.1e6 units).
    let (field, text) = build_error("trifinger_peg", &["limits.max_work=1000000"]);
    assert_eq!(field, "hand.urdf", "{text}");
    assert!(text.contains("work estimate"), "{text}");
    let (field, text) = build_error("trifinger_peg", &["limits.max_work=1500000"]);
    assert_eq!(field, "object.shape.file", "{text}");
    // 64 bytes held per byte of URDF: 1.6e6 bytes for the TriFingerPro's.
    let (field, text) = build_error("trifinger_peg", &["limits.max_memory_bytes=1000000"]);
    assert_eq!(field, "hand.urdf", "{text}");
    assert!(text.contains("memory estimate"), "{text}");
    // The same limit refuses the file whether or not it was parsed before in this process.
    let ok = load("trifinger_peg", &[]).expect("loads");
    assert!(build(&ok.scenario).is_ok());
    assert_eq!(build_error("trifinger_peg", &["limits.max_work=1500000"]).0, "object.shape.file");
}

#[test]
fn the_spatial_search_is_counted_before_it_runs() {
    // The default: 100,000 evaluations of about 0.5 ms and 5 x 5,000 refinement trials, 6.25e10
    // units, past a limit of 1e9.
    let settings = |set: &[&str]| {
        let ov: Vec<String> = ["limits.max_work=1000000000"].iter().chain(set).map(|s| s.to_string()).collect();
        super::spatial_plan_settings(&build(&load("trifinger_peg", &ov).expect("loads").scenario).expect("builds"))
    };
    let e = settings(&[]).map(|_| ()).expect_err("refused");
    assert_eq!(field_of(&e), "plan.budget_evaluations", "{e}");
    // 1,000 evaluations fit (5e8 units), but not with the refinement's 25,000 trials (1.3e10).
    let e = settings(&["plan.budget_evaluations=1000"]).map(|_| ()).expect_err("refused");
    assert_eq!(field_of(&e), "plan.budget_evaluations", "{e}");
    assert!(settings(&["plan.budget_evaluations=1000", "plan.refine_starts=0"]).is_ok());
    assert!(settings(&["plan.budget_evaluations=1000", "plan.refine_starts=1", "plan.refine_evaluations=900"]).is_ok());
}

/// The 3-D plan of `name` under `overrides`: its error's field, or `None` when it plans.
fn spatial_plan_error_field(name: &str, overrides: &[&str]) -> Option<String> {
    let ov: Vec<String> = overrides.iter().map(|s| s.to_string()).collect();
    let s = load(name, &ov).expect("loads");
    let b = build(&s.scenario).expect("builds");
    crate::pipeline::plan_spatial_scenario(&b, crate::progress::SILENT).err().map(|e| field_of(&e))
}

#[test]
fn a_vanishing_mesh_contact_spacing_is_refused_not_a_hang() {
    // Found by the 10^6-case fuzz run: the divisions of a triangle at a spacing of 5e-324 m
    // passed usize and their count wrapped under the sampler's cap; the search never ended.
    for spacing in ["5e-324", "1e-300", "1e-9"] {
        let field = spatial_plan_error_field(
            "trifinger_peg",
            &[
                "plan.orientation={kind=\"fixed\"}",
                "plan.budget_evaluations=50",
                &format!("plan.contacts.spacing={spacing}"),
            ],
        );
        assert_eq!(field.as_deref(), Some("plan.contacts"), "{spacing}");
    }
}

#[test]
fn four_finger_closure_programs_count_in_the_budget() {
    // Found by the fuzz run: the Allegro's four-finger subset is 83,000 cone programs (8 s), not
    // in the work estimate; under a limit of 1e9 units it is refused before any is solved.
    let tiny = ["plan.orientation={kind=\"fixed\"}", "plan.budget_evaluations=50", "plan.finger_subsets=4"];
    let limited: Vec<&str> = tiny.iter().copied().chain(["limits.max_work=1000000000"]).collect();
    assert_eq!(spatial_plan_error_field("allegro_sugar_box", &limited).as_deref(), Some("plan.finger_subsets"));
    // Three-finger subsets have the closed form: the same limit passes.
    let three: Vec<&str> =
        limited.iter().map(|s| if s.ends_with("=4") { "plan.finger_subsets=3" } else { s }).collect();
    assert_eq!(spatial_plan_error_field("allegro_sugar_box", &three), None);
}

#[test]
fn a_torque_series_file_is_estimated_from_its_size_before_it_is_read() {
    let dir = std::env::temp_dir().join(format!("dynshape-series-budget-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    std::fs::write(dir.join("scene.toml"), crate::scenario::builtin::get("hexagon").unwrap()).unwrap();
    // A sparse file: its size is what is estimated; it is never read.
    std::fs::File::create(dir.join("s.csv")).unwrap().set_len(1_000_000).unwrap();
    let scene = dir.join("scene.toml");
    let (field, e) = build_error(
        scene.to_str().unwrap(),
        &["disturbance.kind=\"series\"", "disturbance.series_file=\"s.csv\"", "limits.max_memory_bytes=1000000"],
    );
    std::fs::remove_dir_all(&dir).unwrap();
    assert_eq!(field, "disturbance.series_file", "{e}");
    assert!(e.contains("memory estimate") && e.contains("--max-memory"), "{e}");
}
