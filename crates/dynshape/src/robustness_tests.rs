use super::*;
use crate::pipeline::command::{Hooks, Input, Source, load};
use crate::pipeline::robustness::{Robustness, run_scenario};
use crate::scenario::BuiltScenario;

fn built(name: &str, overrides: &[&str]) -> BuiltScenario {
    let input =
        Input { source: Source::Named(name.into()), overrides: overrides.iter().map(|s| s.to_string()).collect() };
    load(&input, &[]).unwrap().1
}

fn robustness(built: &BuiltScenario) -> Robustness {
    let u = &built.resolved.uncertainty;
    run_scenario(built, u.draws, u.seed, Hooks::SILENT).unwrap().unwrap()
}

#[test]
fn quantiles_interpolate_between_order_statistics() {
    let v = [1.0, 2.0, 3.0, 4.0];
    assert_eq!(quantile(&v, 0.5), Some(2.5));
    assert!((quantile(&v, 0.05).unwrap() - 1.15).abs() < 1e-15);
    assert_eq!(quantile(&v, 0.0), Some(1.0));
    assert_eq!(quantile(&v, 1.0), Some(4.0));
    assert_eq!(quantile(&[7.0], 0.3), Some(7.0));
    assert_eq!(quantile(&[], 0.3), None);
    let s = spread([3.0, f64::NAN, 1.0, 2.0]);
    assert_eq!((s.count, s.mean, s.min, s.max), (3, Some(2.0), Some(1.0), Some(3.0)));
    assert_eq!(s.quantiles.len(), QUANTILES.len());
}

#[test]
fn with_no_uncertainty_every_draw_is_the_nominal_analysis_exactly() {
    for (name, extra) in [("peg", "task.clearance_m=0.0005"), ("trifinger_peg", "task.clearance_m=0.0002")] {
        // The section with only zero deviations (the built-in's own ones set to zero).
        let zero = [
            "uncertainty.object_mass_kg=0.0",
            "uncertainty.object_com_m=0.0",
            "uncertainty.object_inertia_rel=0.0",
            "uncertainty.mu=0.0",
            "uncertainty.contact_position_m=0.0",
            "uncertainty.joint_offset_rad=0.0",
            "uncertainty.link_mass_rel=0.0",
            "uncertainty.draws=3",
            extra,
        ];
        let b = built(name, &zero);
        assert!(b.uncertainty.is_zero());
        let r = robustness(&b);
        assert!(r.nominal.feasible && r.nominal.success_probability.is_some(), "{name}");
        assert_eq!(r.per_draw.len(), 3);
        for d in &r.per_draw {
            assert_eq!(d.feasible, r.nominal.feasible);
            // Bit for bit: the perturbed model is the nominal one.
            assert_eq!(d.condition_number.map(f64::to_bits), r.nominal.condition_number.map(f64::to_bits), "{name}");
            assert_eq!(d.precision_angle_deg.map(f64::to_bits), r.nominal.precision_angle_deg.map(f64::to_bits));
            assert_eq!(d.success_probability.map(f64::to_bits), r.nominal.success_probability.map(f64::to_bits));
            assert_eq!(d.perturbation, r.nominal.perturbation);
        }
        assert_eq!(r.distributions.feasible_fraction, 1.0);
        let q = &r.distributions.condition_number.quantiles;
        assert!(q.iter().all(|c| Some(*c) == r.nominal.condition_number), "{q:?}");
    }
}

/// Every kind of uncertainty at once, on the planar peg.
const ALL_KINDS: [&str; 8] = [
    "uncertainty.object_mass_kg=0.002",
    "uncertainty.object_com_m=[0.001, 0.0005]",
    "uncertainty.object_inertia_rel=0.05",
    "uncertainty.mu=0.05",
    "uncertainty.contact_position_m=0.0005",
    "uncertainty.joint_offset_rad=0.005",
    "uncertainty.link_mass_rel=0.05",
    "uncertainty.draws=12",
];

#[test]
fn draws_are_the_same_on_one_and_two_threads_and_for_the_same_seed() {
    for name in ["peg", "trifinger_peg"] {
        let mut o = ALL_KINDS.to_vec();
        if name == "trifinger_peg" {
            o[1] = "uncertainty.object_com_m=0.0005";
            o[7] = "uncertainty.draws=6";
        }
        let b = built(name, &o);
        let on = |threads: usize| {
            let pool = rayon::ThreadPoolBuilder::new().num_threads(threads).build().unwrap();
            pool.install(|| robustness(&b)).per_draw
        };
        let one = on(1);
        let two = on(2);
        assert_eq!(one, two, "{name}");
        let rerun = robustness(&b);
        assert_eq!(one, rerun.per_draw, "{name}: a rerun");
        // Something was perturbed, and another seed draws other models.
        assert!(one.iter().any(|d| d.condition_number != rerun.nominal.condition_number));
        let other = run_scenario(&b, b.resolved.uncertainty.draws, 2, Hooks::SILENT).unwrap().unwrap();
        assert_ne!(one, other.per_draw);
        // A draw does not depend on how many are drawn.
        let fewer = run_scenario(&b, 2, b.resolved.uncertainty.seed, Hooks::SILENT).unwrap().unwrap();
        assert_eq!(fewer.per_draw[..], one[..2]);
    }
}

#[test]
fn a_small_mass_perturbation_changes_c_by_the_first_order_amount() {
    // The hexagon: c depends on the object's mass through M_O in B_x (eq. (7)).
    let nominal = built("hexagon", &[]);
    let m = nominal.model.object.mass;
    // The mass alone, as the draws change it (`object.mass` in the file would scale the uniform
    // hexagon's inertia with it).
    let c_at = |mass: f64| {
        let mut model = nominal.model.clone();
        model.object.mass = mass;
        crate::analysis::analyze(&model, &nominal.pose, &nominal.analysis_options()).condition_number.unwrap()
    };
    let h = 1e-4 * m;
    let dc_dm = (c_at(m + h) - c_at(m - h)) / (2.0 * h);
    assert!(dc_dm.abs() * m > 1e-3, "c must depend on the mass: dc/dm = {dc_dm}");
    let sd = format!("uncertainty.object_mass_kg={:e}", 1e-5 * m);
    let b = built("hexagon", &[&sd, "uncertainty.draws=8"]);
    let r = robustness(&b);
    let c0 = r.nominal.condition_number.unwrap();
    for d in &r.per_draw {
        let dm = d.perturbation.object_mass_kg - m;
        assert!(dm != 0.0);
        let first_order = dc_dm * dm;
        let change = d.condition_number.unwrap() - c0;
        assert!(
            (change - first_order).abs() <= 1e-3 * first_order.abs() + 1e-12,
            "draw {}: c changed by {change:e}, the first-order amount is {first_order:e}",
            d.draw
        );
    }
}

#[test]
fn a_friction_deviation_past_the_coefficient_is_truncated_at_zero() {
    // mu = 0.5 with a standard deviation of 1: a third of the plain normal draws would be negative.
    let b = built("peg", &["uncertainty.mu=1.0", "uncertainty.draws=40"]);
    let r = robustness(&b);
    let mus: Vec<f64> = r.per_draw.iter().flat_map(|d| d.perturbation.mu.clone()).collect();
    assert_eq!(mus.len(), 80);
    assert!(mus.iter().all(|m| *m >= 0.0), "{mus:?}");
    assert!(mus.iter().any(|m| *m < 0.25), "the truncation's region is drawn: {mus:?}");
    // Every draw is reported, the frictionless ones too; nothing is NaN.
    crate::report::check_finite("robustness", &r).unwrap();
    assert_eq!(r.distributions.draws, 40);
}

#[test]
fn large_contact_deviations_leave_some_perturbed_grasps_infeasible() {
    let b = built("peg", &["uncertainty.contact_position_m=0.02", "uncertainty.draws=40"]);
    let r = robustness(&b);
    assert!(r.nominal.feasible);
    let d = &r.distributions;
    assert!(d.feasible_fraction < 1.0, "{d:?}");
    assert_eq!(d.feasible, r.per_draw.iter().filter(|x| x.feasible).count());
    assert!(!d.infeasible_reasons.is_empty());
    assert!(r.per_draw.iter().any(|x| x.perturbation.contact_shift_m.iter().any(|s| *s > 0.01)));
    // The robust statistic counts the infeasible draws as c = 0.
    let all_feasible = robust_condition_number(&r.per_draw, 0.0);
    assert_eq!(all_feasible, 0.0);
}

#[test]
fn bad_standard_deviations_are_refused_naming_the_field() {
    let refused = |o: &str| {
        let input = Input { source: Source::Named("peg".into()), overrides: vec![o.to_string()] };
        load(&input, &[]).err().map(|e| e.to_string()).unwrap_or_default()
    };
    for (o, field) in [
        ("uncertainty.mu=-0.1", "uncertainty.mu"),
        ("uncertainty.object_mass_kg=nan", "uncertainty.object_mass_kg"),
        ("uncertainty.contact_position_m=5.0", "uncertainty.contact_position_m"),
        ("uncertainty.object_com_m=[0.001, 0.001, 0.001]", "uncertainty.object_com_m"),
        ("uncertainty.link_mass_rel=2.0", "uncertainty.link_mass_rel"),
        ("uncertainty.joint_offset_rad=inf", "uncertainty.joint_offset_rad"),
        ("uncertainty.draws=0", "uncertainty.draws"),
    ] {
        let e = refused(o);
        assert!(e.contains(&format!("`{field}`")), "{o}: {e}");
    }
    assert!(refused("uncertainty.object_com_m=[0.001, 0.002]").is_empty());
}
