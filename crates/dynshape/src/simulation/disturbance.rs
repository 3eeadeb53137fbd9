//! Joint-torque disturbances `d` of eq. (3): zero-mean Gaussian, independent per joint, with a
//! given variance (N^2 m^2).
//!
//! The settings are this layer's own [`DisturbanceModel`] (a scenario's `[disturbance]` section is
//! converted to it in `scenario/`). Two kinds ([`DisturbanceKind`]), matching the two closed-form predictions of
//! [`crate::accuracy::covariance`]:
//! - white noise: a fresh draw every sample period, held over it (zero-order hold). The period is a
//!   whole number of integration steps, so every Runge-Kutta step sees one constant torque and the
//!   integrator keeps its order;
//! - held: one draw per run, held over the whole horizon.
//!
//! Run `r` draws from its own ChaCha8 stream whose key is derived from `(seed, r)` alone
//! ([`run_rng`]), so runs can be computed in any order, on any number of threads, with identical
//! results.

use nalgebra::DVector;
use rand::SeedableRng;
use rand::rngs::ChaCha8Rng;
use rand_distr::{Distribution, Normal};
use serde::{Deserialize, Serialize};

use crate::analysis::{DEFAULT_SAMPLE_PERIOD_S, PAPER_DISTURBANCE_VARIANCE_N2M2, PAPER_HORIZON_S};
use crate::error::Error;

/// The paper's number of Monte Carlo runs (Section III-C).
pub const PAPER_RUNS: usize = 50;
/// Default seed of the random draws.
pub const DEFAULT_SEED: u64 = 1;

/// How the disturbance is drawn.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum DisturbanceKind {
    /// Drawn afresh every `sample_period_s` and held over it.
    #[default]
    WhiteNoise,
    /// One draw per run, held over the whole horizon.
    Held,
}

/// The joint-torque disturbance `d` of eq. (3) and the Monte Carlo experiment around it. Errors of
/// [`DisturbanceModel::validate`] and [`draw`] name the fields of this type (`variance`, ...).
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct DisturbanceModel {
    /// White noise or one held draw.
    pub kind: DisturbanceKind,
    /// Variance per joint, N^2 m^2.
    pub variance: f64,
    /// Horizon, s.
    pub horizon_s: f64,
    /// Period over which a white-noise draw is held, s.
    pub sample_period_s: f64,
    /// Monte Carlo runs.
    pub runs: usize,
    /// Seed of the random draws.
    pub seed: u64,
}

impl Default for DisturbanceModel {
    /// The paper's experiment: white noise of variance 0.02 N^2 m^2 over 10 ms, 50 runs.
    fn default() -> Self {
        DisturbanceModel {
            kind: DisturbanceKind::default(),
            variance: PAPER_DISTURBANCE_VARIANCE_N2M2,
            horizon_s: PAPER_HORIZON_S,
            sample_period_s: DEFAULT_SAMPLE_PERIOD_S,
            runs: PAPER_RUNS,
            seed: DEFAULT_SEED,
        }
    }
}

impl DisturbanceModel {
    /// Check the physical meaning of the settings, independent of the integration step: a
    /// non-negative variance, a positive horizon and sample period, a horizon that is a whole
    /// number of sample periods, at least one run. Errors name the field of this type.
    pub fn validate(&self) -> Result<(), Error> {
        fn finite(v: f64, field: &str) -> Result<f64, Error> {
            if v.is_finite() {
                Ok(v)
            } else {
                Err(Error::invalid(field, format!("{v} is not a finite number"), "give a finite number"))
            }
        }
        let variance = finite(self.variance, "variance")?;
        if variance < 0.0 {
            return Err(Error::invalid(
                "variance",
                format!("must not be negative, got {variance} N^2 m^2"),
                "give a value >= 0 N^2 m^2",
            ));
        }
        for (v, field) in [(self.horizon_s, "horizon_s"), (self.sample_period_s, "sample_period_s")] {
            if finite(v, field)? <= 0.0 {
                return Err(Error::invalid(field, format!("must be positive, got {v} s"), "give a value > 0 s"));
            }
        }
        let steps = self.horizon_s / self.sample_period_s;
        if steps < 1.0 - 1e-9 || (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) {
            return Err(Error::invalid(
                "sample_period_s",
                format!(
                    "the horizon {} s is not a whole number of sample periods of {} s",
                    self.horizon_s, self.sample_period_s
                ),
                "choose a period that divides the horizon",
            ));
        }
        if self.runs == 0 {
            return Err(Error::invalid(
                "runs",
                "must be at least 1",
                format!("give the number of Monte Carlo runs, e.g. {PAPER_RUNS}"),
            ));
        }
        Ok(())
    }
}

/// Relative tolerance when checking that one duration is a whole multiple of another.
const MULTIPLE_TOLERANCE: f64 = 1e-9;

/// A piecewise-constant joint-torque disturbance on the integration grid: draw `k` acts over the
/// steps `[k * period_steps, (k + 1) * period_steps)`; after the last draw the disturbance is zero.
#[derive(Debug, Clone, PartialEq)]
pub struct DisturbanceSignal {
    /// Integration steps per draw (at least 1).
    pub period_steps: usize,
    /// The draws, N m, each with one entry per joint (all fingers stacked).
    pub draws: Vec<DVector<f64>>,
}

impl DisturbanceSignal {
    /// No disturbance.
    pub fn none() -> Self {
        DisturbanceSignal { period_steps: 1, draws: Vec::new() }
    }

    /// The torque `d` (N m) held over `steps` integration steps.
    pub fn constant(d: DVector<f64>, steps: usize) -> Self {
        DisturbanceSignal { period_steps: steps.max(1), draws: vec![d] }
    }

    /// The disturbance during integration step `n` (N m), `None` when it is zero.
    pub fn at_step(&self, n: usize) -> Option<&DVector<f64>> {
        self.draws.get(n / self.period_steps.max(1))
    }
}

/// How many times `step_s` fits into `duration_s`, which must be a whole (positive) multiple of it.
/// `field` names the duration in the error.
pub fn whole_steps(duration_s: f64, step_s: f64, field: &str) -> Result<usize, Error> {
    if !(step_s.is_finite() && step_s > 0.0) {
        return Err(Error::invalid(
            "step_s",
            format!("must be a positive number of seconds, got {step_s}"),
            "e.g. 1e-5",
        ));
    }
    if !(duration_s.is_finite() && duration_s > 0.0) {
        return Err(Error::invalid(
            field,
            format!("must be a positive number of seconds, got {duration_s}"),
            "e.g. 0.01",
        ));
    }
    let ratio = duration_s / step_s;
    let n = ratio.round();
    if n < 1.0 || (ratio - n).abs() > MULTIPLE_TOLERANCE * n || n > u32::MAX as f64 {
        return Err(Error::invalid(
            field,
            format!("{duration_s} s is not a whole multiple of the integration step {step_s} s"),
            "choose the step so that it divides the duration exactly",
        ));
    }
    Ok(n as usize)
}

/// SplitMix64: a fast bijective mixer; spreads a (seed, run) pair over the whole 64-bit range so
/// that neighbouring runs get unrelated keys.
fn splitmix64(mut z: u64) -> u64 {
    z = z.wrapping_add(0x9E37_79B9_7F4A_7C15);
    z = (z ^ (z >> 30)).wrapping_mul(0xBF58_476D_1CE4_E5B9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94D0_49BB_1331_11EB);
    z ^ (z >> 31)
}

/// The random stream of run `run` under `seed`: a ChaCha8 generator whose 256-bit key is four
/// SplitMix64 words of `(seed, run)`. Depends on nothing else (not on thread or run order).
pub fn run_rng(seed: u64, run: usize) -> ChaCha8Rng {
    let base = splitmix64(seed) ^ splitmix64((run as u64).wrapping_mul(0xD6E8_FEB8_6659_FD93));
    let mut key = [0u8; 32];
    for (k, chunk) in key.chunks_exact_mut(8).enumerate() {
        chunk.copy_from_slice(&splitmix64(base.wrapping_add(k as u64)).to_le_bytes());
    }
    ChaCha8Rng::from_seed(key)
}

/// The disturbance of Monte Carlo run `run` (0-based) for `model`, on the integration grid of
/// `step_s` (s), for `n_joints` joints. Draws are taken joint by joint, period by period.
///
/// # Errors
/// A non-positive or non-finite variance; a horizon or (white noise) sample period that is not a
/// whole multiple of the step; a horizon that is not a whole number of sample periods.
pub fn draw(spec: &DisturbanceModel, n_joints: usize, step_s: f64, run: usize) -> Result<DisturbanceSignal, Error> {
    if !(spec.variance.is_finite() && spec.variance >= 0.0) {
        return Err(Error::invalid(
            "variance",
            format!("must be a non-negative number of N^2 m^2, got {}", spec.variance),
            format!("e.g. {PAPER_DISTURBANCE_VARIANCE_N2M2} (the paper)"),
        ));
    }
    let horizon_steps = whole_steps(spec.horizon_s, step_s, "horizon_s")?;
    let (period_steps, count) = match spec.kind {
        DisturbanceKind::Held => (horizon_steps, 1),
        DisturbanceKind::WhiteNoise => {
            let p = whole_steps(spec.sample_period_s, step_s, "sample_period_s")?;
            if horizon_steps % p != 0 {
                return Err(Error::invalid(
                    "horizon_s",
                    format!(
                        "{} s is not a whole number of sample periods of {} s",
                        spec.horizon_s, spec.sample_period_s
                    ),
                    "choose a horizon that is a multiple of the sample period",
                ));
            }
            (p, horizon_steps / p)
        }
    };
    let normal = Normal::new(0.0, spec.variance.sqrt()).map_err(|e| {
        Error::invalid(
            "variance",
            format!("cannot form the normal distribution: {e}"),
            format!("e.g. {PAPER_DISTURBANCE_VARIANCE_N2M2}"),
        )
    })?;
    let mut rng = run_rng(spec.seed, run);
    let draws = (0..count).map(|_| DVector::from_fn(n_joints, |_, _| normal.sample(&mut rng))).collect();
    Ok(DisturbanceSignal { period_steps, draws })
}

#[cfg(test)]
mod tests {
    use super::*;

    fn spec(kind: DisturbanceKind) -> DisturbanceModel {
        DisturbanceModel { kind, ..DisturbanceModel::default() }
    }

    #[test]
    fn validation_names_the_fields_of_the_model() {
        let field_of = |m: DisturbanceModel| match m.validate() {
            Err(Error::InvalidField { field, .. }) => field,
            other => panic!("expected an invalid field, got {other:?}"),
        };
        assert!(DisturbanceModel::default().validate().is_ok());
        let d = DisturbanceModel::default;
        assert_eq!(field_of(DisturbanceModel { variance: -1.0, ..d() }), "variance");
        assert_eq!(field_of(DisturbanceModel { variance: f64::NAN, ..d() }), "variance");
        assert_eq!(field_of(DisturbanceModel { horizon_s: 0.0, ..d() }), "horizon_s");
        assert_eq!(field_of(DisturbanceModel { sample_period_s: -1e-5, ..d() }), "sample_period_s");
        assert_eq!(field_of(DisturbanceModel { sample_period_s: 3e-3, ..d() }), "sample_period_s");
        assert_eq!(field_of(DisturbanceModel { runs: 0, ..d() }), "runs");
        // A zero variance is a valid (silent) disturbance.
        assert!(DisturbanceModel { variance: 0.0, ..d() }.validate().is_ok());
    }

    #[test]
    fn sample_period_must_be_a_multiple_of_the_step() {
        let mut s = spec(DisturbanceKind::WhiteNoise);
        s.sample_period_s = 1.5e-5;
        assert!(draw(&s, 4, 1e-5, 0).is_err());
        s.sample_period_s = 3e-5; // 10 ms is not a whole number of 30 us periods
        assert!(draw(&s, 4, 1e-5, 0).is_err());
        s.sample_period_s = 2e-5;
        let d = draw(&s, 4, 1e-5, 0).unwrap();
        assert_eq!(d.period_steps, 2);
        assert_eq!(d.draws.len(), 500);
        assert!(d.at_step(999).is_some() && d.at_step(1000).is_none());
        assert!(whole_steps(0.01, 0.0, "x").is_err() && whole_steps(f64::NAN, 1e-5, "x").is_err());
    }

    #[test]
    fn streams_depend_only_on_seed_and_run() {
        let s = spec(DisturbanceKind::Held);
        let a = draw(&s, 4, 1e-4, 7).unwrap();
        assert_eq!(a, draw(&s, 4, 1e-4, 7).unwrap());
        assert_ne!(a, draw(&s, 4, 1e-4, 8).unwrap());
        assert_eq!(a.draws.len(), 1);
        assert_eq!(a.period_steps, 100);
    }

    #[test]
    fn draws_have_the_requested_variance() {
        let mut s = spec(DisturbanceKind::WhiteNoise);
        s.horizon_s = 1.0;
        s.sample_period_s = 1e-3;
        let d = draw(&s, 4, 1e-3, 0).unwrap();
        let xs: Vec<f64> = d.draws.iter().flat_map(|v| v.iter().copied()).collect();
        let n = xs.len() as f64;
        let mean = xs.iter().sum::<f64>() / n;
        let var = xs.iter().map(|x| (x - mean) * (x - mean)).sum::<f64>() / (n - 1.0);
        // 4000 draws: the variance estimate has a relative standard error of sqrt(2/4000) ~ 2.2 %.
        assert!((var / s.variance - 1.0).abs() < 0.1, "variance {var}");
        assert!(mean.abs() < 4.0 * (s.variance / n).sqrt(), "mean {mean}");
    }
}
