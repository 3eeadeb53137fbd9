//! The paper's Section III-C experiment on the built-in hexagon: 50 runs of the nonlinear
//! simulation over 10 ms under joint-torque disturbances of variance 0.02 N^2 m^2, for white noise
//! held over 1e-4 s and 1e-3 s and for one draw held over the horizon, against the linear
//! predictions.
//!
//!     cargo run --release -p dynshape --example monte_carlo_hexagon

use std::time::Instant;

use dynshape::scenario;
use dynshape::simulation::dynamics::SimulationOptions;
use dynshape::simulation::monte_carlo::monte_carlo;
use dynshape::simulation::{DisturbanceKind, DisturbanceModel};

fn main() -> Result<(), Box<dyn std::error::Error>> {
    let loaded = scenario::load("hexagon", &[])?;
    let built = scenario::build(&loaded.scenario)?;
    let options = SimulationOptions::default();
    println!("step {} s, c = {:?}", options.step_s, {
        let d = dynshape::analysis::analysis_data(&built.model, &built.pose, &built.analysis_options())?;
        d.controllability.condition_number
    });
    for (kind, period) in
        [(DisturbanceKind::WhiteNoise, 1e-4), (DisturbanceKind::WhiteNoise, 1e-3), (DisturbanceKind::Held, 1e-4)]
    {
        let spec = DisturbanceModel { kind, sample_period_s: period, ..DisturbanceModel::default() };
        let t0 = Instant::now();
        let mc = monte_carlo(&built.model, &built.pose, &spec, &options, &|_| {})?;
        let secs = t0.elapsed().as_secs_f64();
        println!("\n{kind:?}, sample period {period} s: {} runs in {secs:.2} s", mc.completed_runs);
        println!("  failed runs {}, runs with friction events {}", mc.failed_runs.len(), mc.friction_events.len());
        if let Some(first) = mc.friction_events.first() {
            let e = &first.events[0];
            println!(
                "  e.g. run {}: {:?} of contact {} at {:.4} s (f_n {:.2} N, margin {:.3} N); {} onsets in that run",
                first.run,
                e.kind,
                e.contact,
                e.time_s,
                e.normal_force_n,
                e.margin_n,
                first.events.len()
            );
        }
        if let Some(s) = &mc.sampled {
            println!(
                "  sampled std {:?} mm, major axis to max singular vector {:.1} deg, spread {:?}, mean {:?} mm",
                s.principal_std_m.iter().map(|v| v * 1e3).collect::<Vec<_>>(),
                s.major_axis_to_max_singular_vector_deg,
                s.spread_ratio,
                s.mean_m.iter().map(|v| v * 1e3).collect::<Vec<_>>()
            );
        }
        for p in &mc.predictions {
            println!(
                "  {:?}: predicted std {:?} mm, angle {:.1} deg, spread {:?}; along its axes sampled/predicted std {:?}, within 95 % {:?}; LR {:?} (crit {:.2}), agrees {}",
                p.stiffness_model,
                p.predicted.principal_std_m.iter().map(|v| v * 1e3).collect::<Vec<_>>(),
                p.predicted.major_axis_to_max_singular_vector_deg,
                p.predicted.spread_ratio,
                p.axes.iter().map(|a| a.sampled_std_m / a.predicted_std_m).collect::<Vec<_>>(),
                p.axes.iter().map(|a| a.within).collect::<Vec<_>>(),
                p.likelihood_ratio,
                p.likelihood_ratio_critical,
                p.agrees
            );
        }
    }
    Ok(())
}
