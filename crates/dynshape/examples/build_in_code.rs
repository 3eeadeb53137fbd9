//! A manipulation system built in code, without a scenario file, and analysed: the paper's
//! Section III-C example (Fig. 2, Table I), a planar hand of two 2-link fingers holding a hexagon
//! of 66 g in a horizontal plane, with the geometry of the built-in `hexagon` scenario.
//!
//!     cargo run --release -p dynshape --example build_in_code
//!
//! It prints, for the paper's two grasps (contacts at heights yc1, yc2 above the centre of mass
//! on the two vertical sides), the joint angles, the singular values and left singular vectors of
//! the output controllability matrix N of eq. (12), and the condition number c of eq. (13). The
//! test `tests/build_in_code.rs` checks that this model equals the one built from
//! `scenarios/hexagon.toml` and gives the same c.

use std::f64::consts::{FRAC_PI_2, PI};

use dynshape::analysis::{AnalysisOptions, analyze};
use dynshape::hand::{ElbowBranch, FingerModel, HandModel, LinkModel};
use dynshape::object::{ObjectModel, Polygon, regular_polygon};
use dynshape::rotation::rot_z;
use dynshape::space::Restriction;
use dynshape::system::{ContactModel, ObjectPose, SystemModel, TaskFrame};
use nalgebra::Vector3;

/// Circumradius of the hexagon, m (fitted to the paper's two condition numbers; see
/// docs/hexagon-geometry.md).
pub const CIRCUMRADIUS_M: f64 = 0.04896;
/// Distance of each finger's base from the hand frame's origin, m.
pub const BASE_HALF_SPACING_M: f64 = 0.0152;
/// Height of the object's centre of mass above the bases, m.
pub const OBJECT_HEIGHT_M: f64 = 0.05968;
/// The paper's two grasps `(yc1, yc2)`, m: Fig. 3 (c = 2.0) and Fig. 4 (c = 1.3).
pub const PAPER_GRASPS: [(f64, f64); 2] = [(0.018, 0.023), (0.015, -0.010)];

/// A finger of Table I: links of 6.5 cm and 3.5 cm, uniform rods of 10 g/cm (1 kg/m), joints about
/// the hand's z axis; at zero joint angles the links point along the hand's +y.
fn table_one_finger(name: &str, base_x_m: f64, elbow: ElbowBranch) -> FingerModel {
    let link = |length| LinkModel::uniform_rod(length, 1.0, Vector3::z(), (-PI, PI));
    FingerModel::new(name, Vector3::new(base_x_m, 0.0, 0.0), rot_z(FRAC_PI_2), vec![link(0.065), link(0.035)], elbow)
}

/// The hexagon grasp with the left contact at height `yc1` and the right one at `yc2` above the
/// centre of mass (m), and the object's pose in the hand frame.
pub fn hexagon_in_code(yc1_m: f64, yc2_m: f64) -> Result<(SystemModel, ObjectPose), dynshape::Error> {
    // Both elbows outside, the fingers bending inwards (Fig. 2): the left finger's second joint
    // angle is negative, the right one's positive.
    let hand = HandModel {
        fingers: vec![
            table_one_finger("left", -BASE_HALF_SPACING_M, ElbowBranch::Negative),
            table_one_finger("right", BASE_HALF_SPACING_M, ElbowBranch::Positive),
        ],
    };
    // A regular hexagon with a vertex on top; mass 66 g (Table I), uniform plate inertia.
    let outline = regular_polygon(6, CIRCUMRADIUS_M, FRAC_PI_2);
    let polygon = Polygon::new(outline, "object.shape")?;
    let com = polygon.centroid();
    let object = ObjectModel::planar(polygon, 0.066, None, None, "object")?;
    // Points in the object frame have their origin at the centre of mass (the shape's centroid).
    let in_object_frame = |x: f64, y: f64| Vector3::new(x - com.x, y - com.y, 0.0);
    let side_x = CIRCUMRADIUS_M * (PI / 6.0).cos();
    let contact = |x: f64, y: f64, field: &str| -> Result<ContactModel, dynshape::Error> {
        Ok(ContactModel { surface: object.surface_point_near(&in_object_frame(x, y), 1e-6, field)?, mu: 0.5 })
    };
    let contacts = vec![contact(-side_x, yc1_m, "contacts.0")?, contact(side_x, yc2_m, "contacts.1")?];
    let model = SystemModel {
        hand,
        contacts,
        object,
        // The task point is the top vertex; precision is needed along the task frame's x axis.
        task: TaskFrame::with_axis(in_object_frame(0.0, CIRCUMRADIUS_M), rot_z(0.0), 0),
        restriction: Restriction::planar(),
        // A horizontal plane: no gravity in it.
        gravity: Vector3::zeros(),
        internal_force_n: 10.0,
    };
    let pose = ObjectPose { position: Vector3::new(0.0, OBJECT_HEIGHT_M, 0.0), rotation: rot_z(0.0) };
    Ok((model, pose))
}

/// The analysis settings of the paper's example: N of eq. (12) in SI units, the paper's stiffness
/// `G = d g_sys / d x_O` (zero here), and disturbances of variance 0.02 N^2 m^2 over 10 ms, drawn
/// every 10 microseconds.
pub fn paper_options() -> AnalysisOptions {
    AnalysisOptions { variance: 0.02, horizon_s: 0.01, sample_period_s: 1e-5, ..AnalysisOptions::default() }
}

fn fmt(v: &[f64]) -> String {
    let parts: Vec<String> = v.iter().map(|x| format!("{x:+.5}")).collect();
    format!("[{}]", parts.join(", "))
}

fn main() -> Result<(), Box<dyn std::error::Error>> {
    for (yc1, yc2) in PAPER_GRASPS {
        let (model, pose) = hexagon_in_code(yc1, yc2)?;
        let a = analyze(&model, &pose, &paper_options());
        println!("contacts at yc1 = {:.1} cm, yc2 = {:.1} cm:", yc1 * 100.0, yc2 * 100.0);
        if !a.feasible {
            for r in &a.reasons {
                println!("  infeasible: {} (field {}; {})", r.message, r.field, r.fix);
            }
            continue;
        }
        if let Some(q) = &a.joint_angles {
            for (f, q) in model.hand.fingers.iter().zip(q) {
                println!("  {} finger joint angles: {} rad", f.name, fmt(q));
            }
        }
        // With G = 0, N's non-zero block is P B_x: task-point acceleration per joint torque,
        // (m/s^2) / (N m) = 1 / (kg m).
        println!("  singular values of N: {} 1/(kg m)", fmt(&a.singular_values));
        println!("  max singular vector:  {} (hand frame, unit)", fmt(&a.max_singular_vector));
        println!("  min singular vector:  {} (hand frame, unit)", fmt(&a.min_singular_vector));
        match a.condition_number {
            Some(c) => println!("  condition number c = {c:.4}"),
            None => println!("  N is rank deficient: no condition number"),
        }
        if let Some(deg) = a.min_vector_to_precision_axis_deg {
            println!("  min singular vector to the precision axis: {deg:.2} deg");
        }
    }
    Ok(())
}
