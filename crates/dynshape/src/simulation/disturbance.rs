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
//! Two deterministic kinds replay a given joint torque instead (one run each: identical runs would
//! add nothing):
//! - constant: one torque vector (N m, one entry per joint, all fingers stacked in finger order)
//!   over the whole horizon;
//! - series: a [`TorqueSeries`] read from a CSV file (see [`TorqueSeries::parse_csv`]), held
//!   between its rows (zero-order hold). Zero-order hold, not interpolation, because it is what the
//!   random kinds and the exported runs ([`crate::simulation::export`]) are, so a written run
//!   replays exactly; because each Runge-Kutta step then sees one constant torque (the integrator
//!   keeps its order); and because the linear model's exact discretisation assumes it.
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
use crate::error::{Error, num, quoted_name, quoted_number};

/// The paper's number of Monte Carlo runs (Section III-C).
pub const PAPER_RUNS: usize = 50;

/// Largest accepted disturbance variance per joint, N^2 m^2: a standard deviation of
/// 1e3 N m, far past any finger's actuator; absurd values overflow the covariances.
pub const MAX_VARIANCE_N2M2: f64 = 1e6;

/// Smallest accepted positive disturbance variance per joint, N^2 m^2: a standard
/// deviation of 1e-10 N m. Below it the predicted covariances underflow towards subnormal numbers
/// and the statistics that invert them become NaN (the fuzzer found 1e-300); 0 stays accepted (a
/// deterministic run).
pub const MIN_POSITIVE_VARIANCE_N2M2: f64 = 1e-20;

/// Largest accepted constant disturbance torque, N m, in size.
pub const MAX_TORQUE_NM: f64 = 1e6;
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
    /// A given constant joint torque ([`DisturbanceModel::torque_nm`]) over the horizon; one run.
    Constant,
    /// A given torque time series ([`DisturbanceModel::series`]), zero-order hold; one run.
    Series,
}

impl DisturbanceKind {
    /// Whether the disturbance is given rather than drawn (then one run, no seed).
    pub fn is_deterministic(self) -> bool {
        matches!(self, DisturbanceKind::Constant | DisturbanceKind::Series)
    }
}

/// A joint-torque time series: row `k` holds the torques from `times_s[k]` until the next row's
/// time (zero-order hold), the last row until the end of the horizon.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct TorqueSeries {
    /// Where it was read from (for messages and reports).
    pub source: String,
    /// Row times, s: the first is 0, strictly increasing.
    #[serde(skip)]
    pub times_s: Vec<f64>,
    /// Torques of each row, N m, one entry per joint (all fingers stacked in finger order).
    #[serde(skip)]
    pub torques_nm: Vec<Vec<f64>>,
    /// Number of rows (reported instead of the values).
    pub rows: usize,
    /// Number of joint columns.
    pub joints: usize,
}

/// The name of the time column of a torque-series CSV file.
pub const SERIES_TIME_COLUMN: &str = "time_s";

impl TorqueSeries {
    /// Parse a torque series from CSV text read from `source` (a file name, used in messages).
    ///
    /// Format: lines starting with `#` and blank lines are ignored; the first other line is the
    /// header, `time_s` and then one name per joint (any names, all joints stacked in finger
    /// order); each further line has the same number of comma-separated numbers: the time (s) and
    /// the joint torques (N m) that hold from it until the next line's time. Times start at 0 and
    /// strictly increase. Errors (an [`Error::InvalidField`] on `series_file`) name the file, the
    /// line (1-based) and the column.
    pub fn parse_csv(text: &str, source: &str) -> Result<TorqueSeries, Error> {
        // Cells and column names are quoted only when short and plain (`quoted_number`,
        // `quoted_name`): a message never prints a line of an unknown file.
        let fail = |line: usize, column: Option<(usize, &str)>, reason: String, fix: &str| {
            let at = match column {
                Some((c, name)) => match quoted_name(name) {
                    Some(name) => format!("`{source}` line {line}, column {} ({name})", c + 1),
                    None => format!("`{source}` line {line}, column {}", c + 1),
                },
                None => format!("`{source}` line {line}"),
            };
            Error::invalid("series_file", format!("{at}: {reason}"), fix)
        };
        let mut lines = text
            .lines()
            .enumerate()
            .map(|(k, l)| (k + 1, l.trim()))
            .filter(|(_, l)| !l.is_empty() && !l.starts_with('#'));
        let Some((header_line, header)) = lines.next() else {
            return Err(Error::invalid(
                "series_file",
                format!("`{source}` has no header line"),
                format!("start the file with a header `{SERIES_TIME_COLUMN},<joint 0>,<joint 1>,...`"),
            ));
        };
        let names: Vec<&str> = header.split(',').map(str::trim).collect();
        if names[0] != SERIES_TIME_COLUMN {
            return Err(fail(
                header_line,
                Some((0, names[0])),
                format!("the first column must be `{SERIES_TIME_COLUMN}`"),
                "give the header `time_s,<joint 0>,<joint 1>,...` (a header is required)",
            ));
        }
        if names.len() < 2 {
            return Err(fail(header_line, None, "no joint columns".into(), "add one column per joint after time_s"));
        }
        if let Some(c) = names.iter().position(|n| n.is_empty()) {
            return Err(fail(header_line, Some((c, "")), "empty column name".into(), "name every column"));
        }
        let joints = names.len() - 1;
        let mut times_s = Vec::new();
        let mut torques_nm = Vec::new();
        for (line, l) in lines {
            let cells: Vec<&str> = l.split(',').map(str::trim).collect();
            if cells.len() != names.len() {
                return Err(fail(
                    line,
                    None,
                    format!("{} values, but the header has {} columns", cells.len(), names.len()),
                    "give one value per column on every line",
                ));
            }
            let mut row = Vec::with_capacity(joints);
            for (c, cell) in cells.iter().enumerate() {
                let v: f64 = cell.parse().map_err(|_| {
                    fail(
                        line,
                        Some((c, names[c])),
                        format!("{} is not a number", quoted_number(cell)),
                        "give a decimal number",
                    )
                })?;
                if !v.is_finite() {
                    return Err(fail(line, Some((c, names[c])), format!("{v} is not finite"), "give a finite number"));
                }
                if c == 0 {
                    match times_s.last() {
                        None if v != 0.0 => {
                            return Err(fail(
                                line,
                                Some((0, names[0])),
                                format!("the first time is {v} s, not 0"),
                                "start the series at time 0 s",
                            ));
                        }
                        Some(&prev) if v <= prev => {
                            return Err(fail(
                                line,
                                Some((0, names[0])),
                                format!("time {v} s does not come after the previous line's {prev} s"),
                                "give strictly increasing times",
                            ));
                        }
                        _ => times_s.push(v),
                    }
                } else if v.abs() > MAX_TORQUE_NM {
                    return Err(fail(
                        line,
                        Some((c, names[c])),
                        format!(
                            "the torque {} N m is past {} N m in size (a plausibility bound)",
                            num(v),
                            num(MAX_TORQUE_NM)
                        ),
                        "give torques in N m, at most 1e6 in size",
                    ));
                } else {
                    row.push(v);
                }
            }
            torques_nm.push(row);
        }
        if times_s.is_empty() {
            return Err(fail(
                header_line,
                None,
                "no data lines after the header".into(),
                "give at least the line at time 0",
            ));
        }
        Ok(TorqueSeries { source: source.to_owned(), rows: times_s.len(), joints, times_s, torques_nm })
    }

    /// The series as CSV text in the format of [`TorqueSeries::parse_csv`], with `comment` lines
    /// (each prefixed by `# `) before the header and `names` as the joint columns. Numbers are
    /// written in the shortest form that reads back to the same `f64`, so the round trip is exact.
    pub fn to_csv(&self, names: &[String], comment: &[String]) -> String {
        let mut out = String::new();
        for c in comment {
            out.push_str(&format!("# {c}\n"));
        }
        out.push_str(SERIES_TIME_COLUMN);
        for n in names {
            out.push(',');
            out.push_str(n);
        }
        out.push('\n');
        for (t, row) in self.times_s.iter().zip(&self.torques_nm) {
            out.push_str(&format!("{t:?}"));
            for v in row {
                out.push_str(&format!(",{v:?}"));
            }
            out.push('\n');
        }
        out
    }

    /// The series of a piecewise-constant signal on the grid of `step_s`: one row at the start of
    /// each draw (time `k * period_steps * step_s`).
    pub fn of_signal(signal: &DisturbanceSignal, step_s: f64, source: &str) -> TorqueSeries {
        let p = signal.period_steps.max(1) as f64;
        let times_s: Vec<f64> = (0..signal.draws.len()).map(|k| k as f64 * p * step_s).collect();
        let torques_nm: Vec<Vec<f64>> = signal.draws.iter().map(|d| d.iter().copied().collect()).collect();
        let joints = torques_nm.first().map_or(0, Vec::len);
        TorqueSeries { source: source.to_owned(), rows: times_s.len(), joints, times_s, torques_nm }
    }

    /// The torque that acts during the integration step starting at `n * step_s`: the last row
    /// whose time is at or before the step's start. A row time between grid points takes effect
    /// from the next step (times within `1e-6` step of a grid point count as on it, so rows
    /// written on the grid read back onto the same steps).
    fn row_at_step(&self, n: usize, step_s: f64) -> usize {
        let t = (n as f64 + 1e-6) * step_s;
        self.times_s.partition_point(|&tk| tk <= t).saturating_sub(1)
    }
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
    /// [`DisturbanceKind::Constant`]: the torque, N m, one entry per joint (all fingers stacked
    /// in finger order).
    #[serde(skip_serializing_if = "Vec::is_empty")]
    pub torque_nm: Vec<f64>,
    /// [`DisturbanceKind::Series`]: the torque series.
    #[serde(skip_serializing_if = "Option::is_none")]
    pub series: Option<TorqueSeries>,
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
            torque_nm: Vec::new(),
            series: None,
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
        if variance > MAX_VARIANCE_N2M2 {
            return Err(Error::invalid(
                "variance",
                format!("{variance:e} N^2 m^2 is past the plausible bound {MAX_VARIANCE_N2M2:e} N^2 m^2"),
                format!("give a value <= {MAX_VARIANCE_N2M2:e} N^2 m^2"),
            ));
        }
        if variance > 0.0 && variance < MIN_POSITIVE_VARIANCE_N2M2 {
            return Err(Error::invalid(
                "variance",
                format!("{variance:e} N^2 m^2 is below the resolvable {MIN_POSITIVE_VARIANCE_N2M2:e} N^2 m^2"),
                format!("give 0 (no noise) or a value >= {MIN_POSITIVE_VARIANCE_N2M2:e} N^2 m^2"),
            ));
        }
        if variance < 0.0 {
            return Err(Error::invalid(
                "variance",
                format!("must not be negative, got {variance} N^2 m^2"),
                "give a value >= 0 N^2 m^2",
            ));
        }
        for (v, field) in [(self.horizon_s, "horizon_s"), (self.sample_period_s, "sample_period_s")] {
            if finite(v, field)? <= 0.0 {
                return Err(Error::invalid(field, format!("must be positive, got {} s", num(v)), "give a value > 0 s"));
            }
        }
        let steps = self.horizon_s / self.sample_period_s;
        if steps < 1.0 - 1e-9 || (steps - steps.round()).abs() > 1e-6 * steps.max(1.0) {
            return Err(Error::invalid(
                "sample_period_s",
                format!(
                    "the horizon {} s is not a whole number of sample periods of {} s",
                    num(self.horizon_s),
                    num(self.sample_period_s)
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
        match self.kind {
            DisturbanceKind::Constant => {
                if self.torque_nm.is_empty() {
                    return Err(Error::invalid(
                        "torque",
                        "kind = \"constant\" needs the torque vector",
                        "give one torque per joint in N m, all fingers stacked in finger order",
                    ));
                }
                if let Some(k) = self.torque_nm.iter().position(|v| !v.is_finite() || v.abs() > MAX_TORQUE_NM) {
                    return Err(Error::invalid(
                        "torque",
                        format!(
                            "entry {k} is {:e}, not a finite number of at most {MAX_TORQUE_NM:e} N m in size (a plausibility bound)",
                            self.torque_nm[k]
                        ),
                        format!("give finite torques in N m, at most {MAX_TORQUE_NM:e} in size"),
                    ));
                }
            }
            DisturbanceKind::Series if self.series.is_none() => {
                return Err(Error::invalid(
                    "series_file",
                    "kind = \"series\" needs the CSV file of the torque series",
                    "give series_file, a CSV with the header time_s,<joint 0>,...",
                ));
            }
            _ => {}
        }
        if !self.kind.is_deterministic() && (!self.torque_nm.is_empty() || self.series.is_some()) {
            return Err(Error::invalid(
                if self.series.is_some() { "series_file" } else { "torque" },
                format!("only used by kind = \"constant\" or \"series\", not by {:?}", self.kind),
                "set kind = \"constant\" (torque) or \"series\" (series_file), or remove the field",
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
    if n > u32::MAX as f64 {
        return Err(Error::invalid(
            field,
            format!("{} s is {} integration steps of {} s, past {}", num(duration_s), num(n), num(step_s), u32::MAX),
            "give a shorter duration or a longer step (simulation.step_s)",
        ));
    }
    if n < 1.0 || (ratio - n).abs() > MULTIPLE_TOLERANCE * n {
        return Err(Error::invalid(
            field,
            format!("{} s is not a whole multiple of the integration step {} s", num(duration_s), num(step_s)),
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
    match spec.kind {
        DisturbanceKind::Constant => {
            let horizon_steps = whole_steps(spec.horizon_s, step_s, "horizon_s")?;
            if spec.torque_nm.len() != n_joints || spec.torque_nm.iter().any(|v| !v.is_finite()) {
                return Err(Error::invalid(
                    "torque",
                    format!("{} finite entries needed (one per joint), got {:?}", n_joints, spec.torque_nm),
                    "give one torque per joint in N m, all fingers stacked in finger order",
                ));
            }
            Ok(DisturbanceSignal::constant(DVector::from_column_slice(&spec.torque_nm), horizon_steps))
        }
        DisturbanceKind::Series => {
            let horizon_steps = whole_steps(spec.horizon_s, step_s, "horizon_s")?;
            let Some(series) = &spec.series else {
                return Err(Error::invalid("series_file", "no torque series given", "give series_file"));
            };
            if series.joints != n_joints {
                return Err(Error::invalid(
                    "series_file",
                    format!("`{}` has {} joint columns, the hand has {n_joints} joints", series.source, series.joints),
                    "give one column per joint after time_s, all fingers stacked in finger order",
                ));
            }
            let draws = (0..horizon_steps)
                .map(|n| DVector::from_column_slice(&series.torques_nm[series.row_at_step(n, step_s)]))
                .collect();
            Ok(DisturbanceSignal { period_steps: 1, draws })
        }
        DisturbanceKind::WhiteNoise | DisturbanceKind::Held => draw_random(spec, n_joints, step_s, run),
    }
}

/// [`draw`] for the random kinds.
fn draw_random(spec: &DisturbanceModel, n_joints: usize, step_s: f64, run: usize) -> Result<DisturbanceSignal, Error> {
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
        DisturbanceKind::WhiteNoise | DisturbanceKind::Constant | DisturbanceKind::Series => {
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
    fn csv_series_round_trips_and_holds_between_rows() {
        let text = "# a comment\ntime_s, a, b\n0, 1.5, -2\n0.00025, 0.1, 0.2\n\n0.0005,3e-3,4\n";
        let s = TorqueSeries::parse_csv(text, "d.csv").unwrap();
        assert_eq!((s.rows, s.joints), (3, 2));
        let names = vec!["a".to_string(), "b".to_string()];
        let again = TorqueSeries::parse_csv(&s.to_csv(&names, &["x".into()]), "d.csv").unwrap();
        assert_eq!(again, s);
        let spec = DisturbanceModel {
            kind: DisturbanceKind::Series,
            horizon_s: 1e-3,
            series: Some(s),
            ..DisturbanceModel::default()
        };
        spec.validate().unwrap();
        let d = draw(&spec, 2, 1e-4, 0).unwrap();
        assert_eq!(d.draws.len(), 10);
        // Zero-order hold: rows 0, 1, 2 act from steps 0, 3 (0.25 ms lies between 0.2 and 0.3 ms,
        // so the row takes effect at the next step), 5.
        let first: Vec<f64> = (0..10).map(|n| d.at_step(n).unwrap()[0]).collect();
        assert_eq!(first, vec![1.5, 1.5, 1.5, 0.1, 0.1, 3e-3, 3e-3, 3e-3, 3e-3, 3e-3]);
        assert!(draw(&spec, 3, 1e-4, 0).is_err(), "joint count is checked");
        // A signal written as a series reads back to the same torques on every step.
        let white = draw(
            &DisturbanceModel { horizon_s: 1e-3, sample_period_s: 2e-4, ..DisturbanceModel::default() },
            2,
            1e-4,
            3,
        )
        .unwrap();
        let csv = TorqueSeries::of_signal(&white, 1e-4, "w.csv").to_csv(&names, &[]);
        let replay = DisturbanceModel {
            kind: DisturbanceKind::Series,
            horizon_s: 1e-3,
            series: Some(TorqueSeries::parse_csv(&csv, "w.csv").unwrap()),
            ..DisturbanceModel::default()
        };
        let back = draw(&replay, 2, 1e-4, 0).unwrap();
        for n in 0..10 {
            assert_eq!(back.at_step(n), white.at_step(n), "step {n}");
        }
    }

    #[test]
    fn csv_errors_name_the_file_line_and_column() {
        let reason_of = |text: &str| match TorqueSeries::parse_csv(text, "dist.csv") {
            Err(Error::InvalidField { field, reason, .. }) => {
                assert_eq!(field, "series_file");
                reason
            }
            other => panic!("expected an error, got {other:?}"),
        };
        let r = reason_of("time_s,a,b\n0,1,2\n0.1,1,x\n");
        assert!(r.contains("dist.csv") && r.contains("line 3") && r.contains("column 3") && r.contains("`b`"), "{r}");
        let r = reason_of("t,a\n0,1\n");
        assert!(r.contains("line 1") && r.contains("column 1"), "{r}");
        let r = reason_of("time_s,a\n0,1\n0,2\n");
        assert!(r.contains("line 3") && r.contains("after the previous"), "{r}");
        let r = reason_of("time_s,a\n0.1,1\n");
        assert!(r.contains("line 2") && r.contains("not 0"), "{r}");
        let r = reason_of("time_s,a\n0,1,2\n");
        assert!(r.contains("line 2"), "{r}");
        let r = reason_of("time_s,a\n0,NaN\n");
        assert!(r.contains("column 2"), "{r}");
        assert!(reason_of("").contains("no header"));
        assert!(reason_of("time_s,a\n").contains("no data"));
    }

    #[test]
    fn constant_torque_is_checked_and_held() {
        let spec = |t: Vec<f64>| DisturbanceModel {
            kind: DisturbanceKind::Constant,
            torque_nm: t,
            ..DisturbanceModel::default()
        };
        assert!(spec(vec![]).validate().is_err());
        assert!(spec(vec![0.1, f64::NAN]).validate().is_err());
        let ok = spec(vec![0.1, -0.2]);
        ok.validate().unwrap();
        let d = draw(&ok, 2, 1e-5, 0).unwrap();
        assert_eq!(d.draws.len(), 1);
        assert_eq!(d.period_steps, 1000);
        assert!(d.at_step(999).is_some() && d.at_step(1000).is_none());
        assert!(draw(&ok, 3, 1e-5, 0).is_err());
        // Fields of the deterministic kinds are refused with a random kind.
        assert!(DisturbanceModel { torque_nm: vec![0.1], ..DisturbanceModel::default() }.validate().is_err());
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
