//! The example `build_in_code` builds the hexagon of the built-in scenario in code: the same model
//! and the same analysis as `scenarios/hexagon.toml`, for the paper's two grasps.

#[path = "../examples/build_in_code.rs"]
#[allow(dead_code)]
mod example;

use dynshape::analysis::{Analysis, analyze};
use dynshape::scenario;

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / a.abs().max(b.abs())
}

fn assert_close(what: &str, a: &[f64], b: &[f64], tol: f64) {
    assert_eq!(a.len(), b.len(), "{what}: {a:?} vs {b:?}");
    for (x, y) in a.iter().zip(b) {
        assert!((x - y).abs() <= tol * x.abs().max(y.abs()).max(1.0), "{what}: {a:?} vs {b:?}");
    }
}

fn same_analysis(code: &Analysis, file: &Analysis) {
    assert!(code.feasible && file.feasible, "{:?} / {:?}", code.reasons, file.reasons);
    let (c, cf) = (code.condition_number.unwrap(), file.condition_number.unwrap());
    assert!(rel(c, cf) <= 1e-12, "c {c} vs {cf}");
    assert_close("singular values", &code.singular_values, &file.singular_values, 1e-12);
    assert_close("max singular vector", &code.max_singular_vector, &file.max_singular_vector, 1e-12);
    assert_close("min singular vector", &code.min_singular_vector, &file.min_singular_vector, 1e-12);
    for (q, qf) in code.joint_angles.as_ref().unwrap().iter().zip(file.joint_angles.as_ref().unwrap()) {
        assert_close("joint angles", q, qf, 1e-12);
    }
}

#[test]
fn the_hexagon_built_in_code_equals_the_built_in_scenario() {
    let overrides =
        [vec![], vec!["grasp.contacts.0.point.1=0.015".to_string(), "grasp.contacts.1.point.1=-0.01".to_string()]];
    for ((yc1, yc2), o) in example::PAPER_GRASPS.into_iter().zip(overrides) {
        let (model, pose) = example::hexagon_in_code(yc1, yc2).unwrap();
        let loaded = scenario::load("hexagon", &o).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        // The same constructors on the same numbers: the same model, field by field.
        assert_eq!(model.hand, built.model.hand);
        assert_eq!(model.object, built.model.object);
        assert_eq!(model, built.model, "grasp ({yc1}, {yc2})");
        assert_eq!(pose, built.pose);
        assert_eq!(example::paper_options(), built.analysis_options());
        let code = analyze(&model, &pose, &example::paper_options());
        let file = analyze(&built.model, &built.pose, &built.analysis_options());
        same_analysis(&code, &file);
    }
}

#[test]
fn the_example_reproduces_the_papers_two_condition_numbers() {
    // The paper reports c = 2.0 (Fig. 3) and c = 1.3 (Fig. 4) to one decimal.
    for ((yc1, yc2), paper) in example::PAPER_GRASPS.into_iter().zip([2.0, 1.3]) {
        let (model, pose) = example::hexagon_in_code(yc1, yc2).unwrap();
        let c = analyze(&model, &pose, &example::paper_options()).condition_number.unwrap();
        assert!((c - paper).abs() < 0.05, "({yc1}, {yc2}): c = {c}, paper {paper}");
    }
}

#[test]
fn a_contact_off_the_surface_is_an_error_naming_the_contact() {
    // 3 cm above the centre of mass is above the vertical sides (which end at a / 2 = 2.45 cm):
    // off the surface at x = -a cos 30 deg.
    let e = example::hexagon_in_code(0.03, 0.0).unwrap_err();
    assert!(e.to_string().contains("contacts.0"), "{e}");
}
