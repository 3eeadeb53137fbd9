//! Runs written for replay in another simulator: each run's joint-torque
//! disturbance and its trajectory as CSV, and a JSON index of the runs.
//!
//! For run `r` (0-based) [`write_runs`] writes into the output directory
//! - `run_<r>_disturbance.csv`: the disturbance in the series format of
//!   [`TorqueSeries::parse_csv`] (comment lines with the run index and the seed, the header
//!   `time_s,tau_<joint>,...`, one line per piece of the zero-order hold, torques in N m). Fed back
//!   as `disturbance.kind = "series"` it reproduces the run bit for bit (tested);
//! - `run_<r>_trajectory.csv`: comment lines as above, the header, then one line per recorded
//!   step: `time_s`, the task point (`task_x_m`, `task_y_m`[, `task_z_m`], hand frame), the object
//!   pose (centre of mass `object_x_m`, ...; planar x-y analyses: `object_phi_rad`, otherwise the
//!   rotation matrix row by row `object_r00` ... `object_r22`) and the joint angles
//!   (`q_<joint>`, rad, all fingers stacked in finger order);
//!
//! and [`INDEX_FILE`], a JSON [`RunsIndex`] that lists the runs, their files, seeds and ends, the
//! column names and the settings. Numbers are written in the shortest form that reads back to the
//! same `f64`.
//!
//! The joint angles of a row are the simulated ones of that step ([`super::dynamics::Sample`]):
//! the configuration the integrator evaluated, with each fingertip sphere's contact point fixed in
//! the fingertip (no rolling) and, for redundant fingers, the state's own angles.

use std::path::Path;

use rayon::prelude::*;
use serde::Serialize;

use super::SimulationError;
use super::disturbance::{DisturbanceModel, TorqueSeries, draw};
use super::dynamics::{RunEnd, SimulationOptions, Trajectory, simulate, start_at_rest};
use crate::error::Error;
use crate::progress::{Progress, ProgressUpdate};
use crate::space::{Dimension, Restriction};
use crate::system::{ObjectPose, SystemModel};

/// Name of the JSON index in the output directory.
pub const INDEX_FILE: &str = "runs.json";
/// Format tag of the index and the CSV comments.
pub const FORMAT: &str = "dynshape-runs/1";

/// One written run.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunFiles {
    /// Run index (0-based).
    pub run: usize,
    /// Seed of the disturbance draws (the run's stream depends on `(seed, run)` only).
    pub seed: u64,
    /// File name of the disturbance (series format), in the output directory.
    pub disturbance_csv: String,
    /// File name of the trajectory, in the output directory.
    pub trajectory_csv: String,
    /// Rows of the trajectory file.
    pub rows: usize,
    /// Whether the run reached the horizon.
    pub completed: bool,
    /// Time of the last row, s.
    pub end_time_s: f64,
    /// Why the run stopped early, if it did.
    pub stop_reason: Option<String>,
}

/// The JSON index of the written runs.
#[derive(Debug, Clone, PartialEq, Serialize)]
pub struct RunsIndex {
    /// [`FORMAT`].
    pub format: String,
    /// Planar or spatial.
    pub dimension: Dimension,
    /// Integration step, s.
    pub step_s: f64,
    /// Horizon, s.
    pub horizon_s: f64,
    /// Trajectory rows are every this many steps (the last state is always written).
    pub record_every: usize,
    /// The disturbance settings (the series' values are in the files).
    pub disturbance: DisturbanceModel,
    /// Joint names, all fingers stacked in finger order (the order of the torque columns).
    pub joint_names: Vec<String>,
    /// Columns of the disturbance files.
    pub disturbance_columns: Vec<String>,
    /// Columns of the trajectory files.
    pub trajectory_columns: Vec<String>,
    /// The runs.
    pub runs: Vec<RunFiles>,
}

/// Why runs could not be written.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum ExportError {
    /// The simulation could not be started (bad settings, infeasible grasp).
    #[error(transparent)]
    Simulation(#[from] SimulationError),
    /// A file could not be written.
    #[error("cannot write `{path}`: {message}")]
    Io {
        /// The file or directory.
        path: String,
        /// What the system said.
        message: String,
    },
}

impl From<Error> for ExportError {
    fn from(e: Error) -> Self {
        ExportError::Simulation(SimulationError::Invalid(e))
    }
}

/// The joint names of `model`, all fingers stacked: the links' names, or `finger<i>_joint<j>` for
/// an unnamed link.
pub fn joint_names(model: &SystemModel) -> Vec<String> {
    model
        .hand
        .fingers
        .iter()
        .enumerate()
        .flat_map(|(i, f)| {
            f.links
                .iter()
                .enumerate()
                .map(move |(j, l)| if l.name.is_empty() { format!("finger{i}_joint{j}") } else { l.name.clone() })
        })
        .collect()
}

/// Whether positions are written with two components (a planar analysis of the hand's x-y plane)
/// rather than three.
fn two_components(r: &Restriction) -> bool {
    r.dimension == Dimension::Planar && r.point_basis == Restriction::planar().point_basis
}

/// The trajectory columns for `model`.
pub fn trajectory_columns(model: &SystemModel) -> Vec<String> {
    let axes: &[&str] = if two_components(&model.restriction) { &["x", "y"] } else { &["x", "y", "z"] };
    let mut c = vec!["time_s".to_string()];
    c.extend(axes.iter().map(|a| format!("task_{a}_m")));
    c.extend(axes.iter().map(|a| format!("object_{a}_m")));
    if two_components(&model.restriction) {
        c.push("object_phi_rad".into());
    } else {
        c.extend((0..3).flat_map(|i| (0..3).map(move |j| format!("object_r{i}{j}"))));
    }
    c.extend(joint_names(model).iter().map(|n| format!("q_{n}")));
    c
}

/// The trajectory of one run as CSV text (see the module documentation); the joint angles (rad)
/// are each sample's simulated ones ([`super::dynamics::Sample::joint_angles_rad`]).
pub fn trajectory_csv(model: &SystemModel, trajectory: &Trajectory, comment: &[String]) -> String {
    let two = two_components(&model.restriction);
    let mut out = String::new();
    for c in comment {
        out.push_str(&format!("# {c}\n"));
    }
    out.push_str(&trajectory_columns(model).join(","));
    out.push('\n');
    let k = if two { 2 } else { 3 };
    for s in &trajectory.samples {
        let r = &s.object_rotation;
        let mut row: Vec<f64> = vec![s.time_s];
        row.extend(&s.task_point_m[..k]);
        row.extend(&s.object_position_m[..k]);
        if two {
            row.push(r[3].atan2(r[0]));
        } else {
            row.extend(r.iter());
        }
        for q in &s.joint_angles_rad {
            row.extend(q.iter());
        }
        let cells: Vec<String> = row.iter().map(|v| format!("{v:?}")).collect();
        out.push_str(&cells.join(","));
        out.push('\n');
    }
    out
}

fn write(dir: &Path, name: &str, text: &str) -> Result<(), ExportError> {
    let path = dir.join(name);
    crate::output::write(&path, text)
        .map_err(|e| ExportError::Io { path: path.display().to_string(), message: e.to_string() })
}

/// Simulate the runs of `spec` (one for a deterministic disturbance, `spec.runs` otherwise) for the
/// grasp of `model` at `pose` with the step of `options`, recording every `record_every` steps
/// (at least 1), and write them into `dir` (created if needed) as described in the module
/// documentation. The runs are the same as those of [`super::monte_carlo::monte_carlo`] with the
/// same settings. `progress` is called as runs finish (stage `"write runs"`).
///
/// # Errors
/// Bad settings or an infeasible start ([`ExportError::Simulation`]), a file that cannot be
/// written ([`ExportError::Io`]).
pub fn write_runs(
    model: &SystemModel,
    pose: &ObjectPose,
    spec: &DisturbanceModel,
    options: &SimulationOptions,
    record_every: usize,
    dir: &Path,
    progress: Progress<'_>,
) -> Result<RunsIndex, ExportError> {
    spec.validate()?;
    let nq = model.hand.dof();
    let h = options.step_s;
    draw(spec, nq, h, 0)?;
    let start = start_at_rest(model, pose).map_err(SimulationError::from)?;
    std::fs::create_dir_all(dir)
        .map_err(|e| ExportError::Io { path: dir.display().to_string(), message: e.to_string() })?;
    let record_every = record_every.max(1);
    let run_options = SimulationOptions { record_every, ..*options };
    let runs = if spec.kind.is_deterministic() { 1 } else { spec.runs };
    let names = joint_names(model);
    let tau_names: Vec<String> = names.iter().map(|n| format!("tau_{n}")).collect();
    let done = std::sync::atomic::AtomicUsize::new(0);
    let files: Vec<Result<RunFiles, ExportError>> = (0..runs)
        .into_par_iter()
        .map(|r| {
            let signal = draw(spec, nq, h, r)?;
            let tr = simulate(model, &start, &signal, spec.horizon_s, &run_options)?;
            let comment = vec![
                format!("{FORMAT}: run {r}, seed {}, disturbance {:?}, step {h} s, horizon {} s", spec.seed, spec.kind, spec.horizon_s),
                "zero-order hold: each line's joint torques (N m) act from its time until the next line's time, the last line's until the horizon".into(),
            ];
            let series = TorqueSeries::of_signal(&signal, h, "");
            let disturbance_csv = format!("run_{r:04}_disturbance.csv");
            let trajectory_file = format!("run_{r:04}_trajectory.csv");
            write(dir, &disturbance_csv, &series.to_csv(&tau_names, &comment))?;
            let mut tcomment = comment.clone();
            tcomment[1] = "hand frame; m, rad; the simulated joint angles".into();
            write(dir, &trajectory_file, &trajectory_csv(model, &tr, &tcomment))?;
            let n = done.fetch_add(1, std::sync::atomic::Ordering::Relaxed) + 1;
            progress(ProgressUpdate { stage: "write runs", done: n as u64, total: runs as u64 });
            let (completed, stop_reason) = match &tr.end {
                RunEnd::Completed { .. } => (true, None),
                RunEnd::Stopped { reason, .. } => (false, Some(reason.to_string())),
            };
            Ok(RunFiles {
                run: r,
                seed: spec.seed,
                disturbance_csv,
                trajectory_csv: trajectory_file,
                rows: tr.samples.len(),
                completed,
                end_time_s: tr.last().map_or(0.0, |s| s.time_s),
                stop_reason,
            })
        })
        .collect();
    let index = RunsIndex {
        format: FORMAT.into(),
        dimension: model.restriction.dimension,
        step_s: h,
        horizon_s: spec.horizon_s,
        record_every,
        disturbance: spec.clone(),
        joint_names: names,
        disturbance_columns: std::iter::once("time_s".to_string()).chain(tau_names).collect(),
        trajectory_columns: trajectory_columns(model),
        runs: files.into_iter().collect::<Result<Vec<_>, _>>()?,
    };
    let json = serde_json::to_string_pretty(&index)
        .map_err(|e| ExportError::Io { path: INDEX_FILE.into(), message: e.to_string() })?;
    write(dir, INDEX_FILE, &json)?;
    Ok(index)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::scenario;
    use crate::simulation::disturbance::{DisturbanceKind, DisturbanceSignal};
    use crate::simulation::dynamics::Start;
    use nalgebra::DVector;

    fn hexagon() -> (SystemModel, ObjectPose) {
        let loaded = scenario::load("hexagon", &[]).unwrap();
        let built = scenario::build(&loaded.scenario).unwrap();
        (built.model, built.pose)
    }

    fn temp_dir(tag: &str) -> std::path::PathBuf {
        let dir = std::env::temp_dir().join(format!("dynshape-export-{tag}-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        dir
    }

    /// The CSV text without its comment lines.
    fn body(text: &str) -> String {
        text.lines().filter(|l| !l.starts_with('#')).collect::<Vec<_>>().join("\n")
    }

    #[test]
    fn a_written_disturbance_replays_the_same_trajectory_bit_for_bit() {
        let (model, pose) = hexagon();
        let options = SimulationOptions::new(1e-4, 0);
        let spec = DisturbanceModel { runs: 2, horizon_s: 0.002, sample_period_s: 2e-4, seed: 5, ..Default::default() };
        let dir = temp_dir("replay");
        let index = write_runs(&model, &pose, &spec, &options, 1, &dir, &|_| {}).unwrap();
        assert_eq!(index.runs.len(), 2);
        assert!(index.runs.iter().all(|r| r.completed && r.rows == 21));
        let json: serde_json::Value =
            serde_json::from_str(&std::fs::read_to_string(dir.join(INDEX_FILE)).unwrap()).unwrap();
        assert_eq!(json["runs"][1]["trajectory_csv"], "run_0001_trajectory.csv");
        assert_eq!(json["trajectory_columns"][0], "time_s");
        let written = std::fs::read_to_string(dir.join("run_0001_disturbance.csv")).unwrap();
        assert!(written.starts_with("# dynshape-runs/1: run 1, seed 5"), "{written}");
        let trajectory = std::fs::read_to_string(dir.join("run_0001_trajectory.csv")).unwrap();
        let header = body(&trajectory).lines().next().unwrap().to_string();
        assert_eq!(header.split(',').count(), 1 + 2 + 2 + 1 + model.hand.dof());

        // Fed back as a series disturbance: the same trajectory, to the last bit.
        let series = TorqueSeries::parse_csv(&written, "run_0001_disturbance.csv").unwrap();
        assert_eq!(series.rows, 10);
        let replay = DisturbanceModel { kind: DisturbanceKind::Series, series: Some(series), ..spec.clone() };
        let dir2 = temp_dir("replayed");
        let again = write_runs(&model, &pose, &replay, &options, 1, &dir2, &|_| {}).unwrap();
        assert_eq!(again.runs.len(), 1);
        let replayed = std::fs::read_to_string(dir2.join("run_0000_trajectory.csv")).unwrap();
        assert_eq!(body(&replayed), body(&trajectory));
        // And the trajectory moved: the disturbance is not a no-op.
        let text = body(&trajectory);
        let rows: Vec<&str> = text.lines().skip(1).collect();
        assert_ne!(rows.first().unwrap().split(',').nth(1), rows.last().unwrap().split(',').nth(1));
        // The joint angles of the first row are those at rest.
        let start = start_at_rest(&model, &pose).unwrap();
        let first: Vec<f64> = rows[0].split(',').skip(6).map(|c| c.parse().unwrap()).collect();
        let rest: Vec<f64> = start.seeds.concat();
        assert!(first.iter().zip(&rest).all(|(a, b)| (a - b).abs() < 1e-9), "{first:?} vs {rest:?}");
        let _ = std::fs::remove_dir_all(&dir);
        let _ = std::fs::remove_dir_all(&dir2);
    }

    /// The trajectory of `model` at `pose` under the constant torque `push` (N m), written as CSV:
    /// its rows (numbers), checked to hold each sample's simulated joint angles, and the run.
    fn written_rows(model: &SystemModel, pose: &ObjectPose, push: DVector<f64>) -> (Vec<Vec<f64>>, Start, Trajectory) {
        let start = start_at_rest(model, pose).unwrap();
        let tr =
            simulate(model, &start, &DisturbanceSignal::constant(push, 50), 0.005, &SimulationOptions::new(1e-4, 10))
                .unwrap();
        assert!(tr.completed(), "{:?}", tr.end);
        let text = trajectory_csv(model, &tr, &[]);
        let rows: Vec<Vec<f64>> =
            body(&text).lines().skip(1).map(|l| l.split(',').map(|c| c.parse().unwrap()).collect()).collect();
        assert_eq!(rows.len(), tr.samples.len());
        for (row, s) in rows.iter().zip(&tr.samples) {
            assert_eq!(&row[6..], s.joint_angles_rad.concat().as_slice(), "t = {}", s.time_s);
        }
        // The fingers moved (the columns are not the rest angles).
        let moved = rows.last().unwrap()[6..].iter().zip(start.seeds.concat()).any(|(a, b)| (a - b).abs() > 1e-4);
        assert!(moved);
        (rows, start, tr)
    }

    #[test]
    fn redundant_fingers_write_the_simulated_joint_angles() {
        let (model, pose) = hexagon();
        let mut r = crate::testing::rng(5);
        let model = crate::testing::with_redundant_fingers(&mut r, &model, &pose);
        let push = DVector::from_fn(model.hand.dof(), |i, _| [0.075, -0.045, 0.06][i % 3]);
        written_rows(&model, &pose, push);
    }

    #[test]
    fn fingertip_spheres_write_the_simulated_joint_angles() {
        // With a fingertip sphere the contact point stays fixed in the fingertip (no rolling).
        // Independently of the simulation's bookkeeping: the written angles put that fingertip
        // point on the object's contact at each row's written pose.
        let (mut model, pose) = hexagon();
        for (f, c) in model.hand.fingers.iter_mut().zip(&model.contacts) {
            f.tip_radius = 0.005;
            f.base_position += 0.005 * (pose.rotation * c.surface.normal);
        }
        let (rows, start, _) = written_rows(&model, &pose, DVector::from_column_slice(&[0.05, -0.03, 0.04, 0.02]));
        for row in &rows {
            let at = ObjectPose {
                position: nalgebra::Vector3::new(row[3], row[4], 0.0),
                rotation: crate::rotation::rot_z(row[5]),
            };
            let mut q = &row[6..];
            for (i, finger) in model.hand.fingers.iter().enumerate() {
                let (qi, rest) = q.split_at(finger.dof());
                q = rest;
                let tip =
                    crate::system::configuration::contact_finger(finger, &start.configuration.tip_contact_offsets[i]);
                let reached = crate::hand::kinematics::forward_kinematics(&tip, qi).tip;
                let contact = at.transform_point(&model.contacts[i].surface.point);
                assert!(
                    (reached - contact).norm() < 1e-9,
                    "t = {}: finger {i} off by {:e} m",
                    row[0],
                    (reached - contact).norm()
                );
            }
        }
    }

    #[test]
    fn unwritable_directory_is_an_error() {
        let (model, pose) = hexagon();
        let options = SimulationOptions::new(1e-4, 0);
        let spec = DisturbanceModel { runs: 1, horizon_s: 0.001, sample_period_s: 1e-4, ..Default::default() };
        let dir = temp_dir("file");
        std::fs::write(&dir, "not a directory").unwrap();
        let r = write_runs(&model, &pose, &spec, &options, 1, &dir.join("sub"), &|_| {});
        assert!(matches!(r, Err(ExportError::Io { .. })), "{r:?}");
        let _ = std::fs::remove_file(&dir);
        let bad = DisturbanceModel { runs: 0, ..spec };
        assert!(matches!(
            write_runs(&model, &pose, &bad, &options, 1, &temp_dir("bad"), &|_| {}),
            Err(ExportError::Simulation(_))
        ));
    }
}
