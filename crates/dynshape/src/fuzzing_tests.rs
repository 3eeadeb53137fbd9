//! Property tests over generated cases around every built-in (a fixed proptest seed, 64 cases per
//! property: deterministic, a few seconds). Fields of known open defects ([`KNOWN_OPEN`]) are not
//! generated here; the long fuzzer counts them separately.

use proptest::prelude::*;
use proptest::test_runner::{Config, RngAlgorithm, RngSeed};

use super::*;

fn config() -> Config {
    config_of(64)
}

fn config_of(cases: u32) -> Config {
    Config {
        cases,
        rng_algorithm: RngAlgorithm::ChaCha,
        rng_seed: RngSeed::Fixed(12),
        failure_persistence: None,
        ..Config::default()
    }
}

/// A case from `seed` whose overrides avoid the known-open fields.
fn case_of(seed: u64, command: Command) -> Case {
    let targets = Targets::new();
    let mut rng = case_rng(seed, 0);
    loop {
        let case = random_case(&mut rng, &targets, command);
        if known_open(&case).is_none() {
            return case;
        }
    }
}

fn assert_good(case: &Case, v: &Verdict) {
    assert!(!v.class.is_bad(), "{}: {} ({})", case.command_line(), v.class.name(), v.detail);
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn analyze_never_panics_reports_finite_numbers_and_round_trips(seed in any::<u64>()) {
        let case = case_of(seed, Command::Analyze);
        assert_good(&case, &run_case(&case, true));
    }

}

proptest! {
    // Four commands per case: half the cases.
    #![proptest_config(config_of(32))]

    #[test]
    fn every_command_agrees_on_the_input_and_none_misbehaves(seed in any::<u64>()) {
        let base = case_of(seed, Command::Analyze);
        let mut built = Vec::new();
        for command in Command::ALL {
            let case = Case { command, ..base.clone() };
            let v = run_case(&case, false);
            assert_good(&case, &v);
            built.push((command, load_and_build(&case).is_ok()));
        }
        // The scenario builds for analyze, simulate and map alike (their tiny-work overrides do
        // not change whether the model can be built); plan's `[plan]` section only adds checks
        // (a spatial scenario has none), so what fails to build for analyze fails for plan too.
        let (analyze, plan) = (built[0].1, built[3].1);
        prop_assert!(built[..3].iter().all(|(_, b)| *b == analyze), "{}: {built:?}", base.command_line());
        prop_assert!(analyze || !plan, "{}: {built:?}", base.command_line());
    }
}

proptest! {
    #![proptest_config(config())]

    #[test]
    fn mutated_urdf_and_mesh_files_are_errors_not_panics(seed in any::<u64>()) {
        let case = random_asset_case(&mut case_rng(seed, 1));
        let v = run_asset_case(&case);
        prop_assert!(!v.class.is_bad(), "{} with {}: {}", case.path, case.mutation, v.detail);
    }
}

#[test]
fn the_non_finite_walk_finds_a_nan_and_ignores_an_absent_value() {
    #[derive(serde::Serialize)]
    struct Report {
        feasible: bool,
        condition_number: Option<f64>,
        singular_values: Vec<f64>,
    }
    let ok = Report { feasible: false, condition_number: None, singular_values: vec![1.0, 0.5] };
    assert_eq!(non_finite(&ok), None);
    let nan = Report { feasible: true, condition_number: Some(2.0), singular_values: vec![1.0, f64::NAN] };
    assert_eq!(non_finite(&nan).as_deref(), Some(".singular_values.1 = NaN"));
    let inf = Report { feasible: true, condition_number: Some(f64::INFINITY), singular_values: vec![] };
    assert_eq!(non_finite(&inf).as_deref(), Some(".condition_number = inf"));
    // A value TOML cannot hold (an absent value inside an array) is walked as JSON.
    assert_eq!(non_finite(&vec![Some(1.0), None]).as_deref(), Some(".1 = null"));
}

#[test]
fn a_built_in_as_it_is_analyses_cleanly_under_every_command() {
    for name in builtin::names() {
        for command in Command::ALL {
            let case = Case { builtin: name, edit: None, overrides: Vec::new(), command };
            let v = run_case(&case, command == Command::Analyze);
            assert!(!v.class.is_bad(), "{}: {} ({})", case.command_line(), v.class.name(), v.detail);
            if command == Command::Analyze {
                assert_eq!(v.class, Class::Ok, "{name}: {}", v.detail);
            }
            // The tiny plan overrides fit the planner of the built-in's dimension: a planning
            // built-in plans (else every plan case of a 3-D built-in would be an input error).
            if command == Command::Plan && builtin::get(name).is_some_and(|t| t.contains("\n[plan]")) {
                assert_eq!(v.class, Class::Ok, "{}: {}", case.command_line(), v.detail);
            }
        }
    }
}

#[test]
fn a_panic_in_the_chain_is_caught_and_classified() {
    let v = guarded(|| panic!("injected"));
    assert_eq!((v.class, v.detail.as_str()), (Class::Panic, "injected"));
}

#[test]
fn cases_are_a_function_of_the_seed_and_index_and_reproduce_as_command_lines() {
    let targets = Targets::new();
    let a = random_case(&mut case_rng(7, 3), &targets, Command::Simulate);
    let b = random_case(&mut case_rng(7, 3), &targets, Command::Simulate);
    assert_eq!(a, b);
    let c = random_case(&mut case_rng(7, 4), &targets, Command::Simulate);
    assert_ne!(a, c, "another index, another case");
    let line = Case {
        builtin: "hexagon",
        edit: Some(TextEdit::DeleteLine(4)),
        overrides: vec!["grasp.contacts.0.point.1=nan".into(), "name=a b".into()],
        command: Command::Simulate,
    }
    .command_line();
    assert_eq!(
        line,
        "dynshape scenarios --show hexagon | sed '5d' > case.toml && dynshape simulate case.toml \
         --set limits.max_work=1000000000 --set disturbance.runs=2 --set disturbance.horizon_s=2e-4 --set grasp.contacts.0.point.1=nan --set 'name=a b'"
    );
}

#[test]
fn the_text_edits_delete_and_repeat_one_line() {
    let text = "a = 1\nb = 2\nc = 3\n";
    assert_eq!(TextEdit::DeleteLine(1).apply(text), "a = 1\nc = 3\n");
    assert_eq!(TextEdit::DuplicateLine(0).apply(text), "a = 1\na = 1\nb = 2\nc = 3\n");
    assert_eq!(TextEdit::DeleteLine(9).apply(text), text, "past the end: unchanged");
}

#[test]
fn a_replaced_disturbance_table_ends_as_the_budget_error_not_a_hang() {
    // The whole-table replacement drops the tiny run's values: 50 runs of the default 10 ms
    // horizon (5e9 work units) are past the fuzz cases' limit (FUZZ_LIMITS) and refused before
    // any run, instead of running for minutes.
    let case = Case {
        builtin: "hexagon",
        edit: None,
        overrides: vec!["disturbance={ kind = \"white_noise\", runs = 50 }".into()],
        command: Command::Simulate,
    };
    let v = run_case(&case, false);
    assert_eq!(v.class, Class::InputError, "{}", v.detail);
    assert!(v.detail.contains("work estimate") && v.detail.contains("disturbance"), "{}", v.detail);
}

#[test]
fn a_vanishing_disturbance_variance_is_refused_not_a_nan_statistic() {
    // Found by the 10^6-case run (case 420403, seed 1): variance 1e-300 made the predicted
    // covariance subnormal and `predictions.0.mean_statistic` NaN.
    let case = |variance: &str| Case {
        builtin: "l_shape_x",
        edit: None,
        overrides: vec![format!("disturbance.variance={variance}")],
        command: Command::Simulate,
    };
    let v = run_case(&case("1e-300"), false);
    assert_eq!(v.class, Class::InputError, "{}", v.detail);
    assert!(v.detail.contains("variance"), "{}", v.detail);
    for ok in ["1e-20", "0.0"] {
        let v = run_case(&case(ok), false);
        assert!(matches!(v.class, Class::Ok | Class::Infeasible), "{ok}: {:?} {}", v.class, v.detail);
    }
}
