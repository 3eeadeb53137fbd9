//! The `[uncertainty]` section checked: standard deviations that are finite, non-negative and
//! plausible, each error naming `uncertainty.<field>`.

use super::checks::{MAX_FRICTION_COEFFICIENT, MAX_MASS_KG};
use crate::error::Error;
use crate::robustness::{MAX_DRAWS, Uncertainty};
use crate::scenario::schema::{ComUncertaintySpec, UncertaintySpec};

/// Largest accepted standard deviation of a length of `[uncertainty]` (centre of mass, contact
/// position), m: a plausibility bound (a hand scene is a metre across).
pub const MAX_UNCERTAINTY_LENGTH_M: f64 = 1.0;
/// Largest accepted relative standard deviation of `[uncertainty]` (inertia, link masses): 100 %.
pub const MAX_UNCERTAINTY_RELATIVE: f64 = 1.0;

/// A standard deviation of `[uncertainty]`: finite, >= 0 and at most `max`; errors name
/// `uncertainty.{field}`.
fn standard_deviation(v: f64, field: &str, unit: &str, max: f64) -> Result<f64, Error> {
    let path = format!("uncertainty.{field}");
    let unit_text = if unit.is_empty() { String::new() } else { format!(" {unit}") };
    if !v.is_finite() || v < 0.0 {
        return Err(Error::invalid(
            &path,
            format!("a standard deviation must be a finite number >= 0, got {v}{unit_text}"),
            format!(
                "give the standard deviation in{}, or 0 for none",
                if unit.is_empty() { " absolute units".to_string() } else { unit_text.clone() }
            ),
        ));
    }
    if v > max {
        return Err(Error::invalid(
            &path,
            format!(
                "{}{unit_text} is past the plausible bound {}{unit_text}",
                crate::error::num(v),
                crate::error::num(max)
            ),
            format!("give a standard deviation <= {}{unit_text}", crate::error::num(max)),
        ));
    }
    Ok(v)
}

/// The validated standard deviations of an `[uncertainty]` section in a scenario of `dim`;
/// errors name the field (`uncertainty.mu`) and the fix.
pub fn uncertainty_of(spec: &UncertaintySpec, dim: crate::space::Dimension) -> Result<Uncertainty, Error> {
    let n = dim.point_dim();
    let com = match &spec.object_com_m {
        ComUncertaintySpec::Isotropic(v) => vec![*v; n],
        ComUncertaintySpec::PerAxis(v) if v.len() == n => v.clone(),
        ComUncertaintySpec::PerAxis(v) => {
            return Err(Error::invalid(
                "uncertainty.object_com_m",
                format!("{} standard deviations for the {n} axes of the shape frame", v.len()),
                format!("give one number for every axis, or {n} (one per shape-frame axis), in m"),
            ));
        }
    };
    let mut object_com_m = [0.0; 3];
    for (k, v) in com.iter().enumerate() {
        object_com_m[k] = standard_deviation(*v, "object_com_m", "m", MAX_UNCERTAINTY_LENGTH_M)?;
    }
    if spec.draws == 0 || spec.draws > MAX_DRAWS {
        return Err(Error::invalid(
            "uncertainty.draws",
            format!("{} draws: the number lies in [1, {MAX_DRAWS}]", spec.draws),
            format!("give at least 1 draw (default {})", crate::robustness::DEFAULT_DRAWS),
        ));
    }
    Ok(Uncertainty {
        object_mass_kg: standard_deviation(spec.object_mass_kg, "object_mass_kg", "kg", MAX_MASS_KG)?,
        object_com_m,
        object_inertia_rel: standard_deviation(
            spec.object_inertia_rel,
            "object_inertia_rel",
            "",
            MAX_UNCERTAINTY_RELATIVE,
        )?,
        mu: standard_deviation(spec.mu, "mu", "", MAX_FRICTION_COEFFICIENT)?,
        contact_position_m: standard_deviation(
            spec.contact_position_m,
            "contact_position_m",
            "m",
            MAX_UNCERTAINTY_LENGTH_M,
        )?,
        joint_offset_rad: standard_deviation(spec.joint_offset_rad, "joint_offset_rad", "rad", std::f64::consts::PI)?,
        link_mass_rel: standard_deviation(spec.link_mass_rel, "link_mass_rel", "", MAX_UNCERTAINTY_RELATIVE)?,
    })
}
