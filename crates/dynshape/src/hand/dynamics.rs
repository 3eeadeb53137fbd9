//! Joint-space dynamics of a finger: `M_H`, `h_H`, `g_H` of eq. (3),
//! `M_H(q) qdd + h_H(q, qd) + g_H(q) = tau`.
//!
//! Two independent algorithms, so that each checks the other: the recursive Newton-Euler
//! algorithm (RNEA; Craig, *Introduction to Robotics*, ch. 6; Featherstone, *Rigid Body Dynamics
//! Algorithms*, ch. 5) for torques, and a sum over links of `m Jv^T Jv + Jw^T I Jw` for the mass
//! matrix. Both run in the hand frame (the base is fixed, so no spatial-vector machinery is
//! needed). Joint-space arguments have dimension `finger.dof()` (rad, rad/s, rad/s^2); missing
//! entries read as zero. `gravity` is the gravitational acceleration in the hand frame (m/s^2,
//! e.g. `(0, 0, -9.81)`); zero means a horizontal plane or no gravity.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Vector3};

use crate::hand::FingerModel;
use crate::hand::kinematics::{FingerKinematics, entry, forward_kinematics};

/// A link's inertia tensor about its centre of mass, rotated into the hand frame (kg m^2).
fn inertia_in_hand(kin: &FingerKinematics, j: usize, inertia: &Matrix3<f64>) -> Matrix3<f64> {
    let r = kin.link_rotations[j];
    r * inertia * r.transpose()
}

/// Joint torques `tau = M_H qdd + h_H + g_H` (N m, dim dof) by recursive Newton-Euler.
///
/// Gravity enters as an upward acceleration `-gravity` of the base, which loads every link with
/// its weight without a separate pass.
pub fn inverse_dynamics(
    finger: &FingerModel,
    q: &[f64],
    qd: &[f64],
    qdd: &[f64],
    gravity: &Vector3<f64>,
) -> DVector<f64> {
    let n = finger.dof();
    let kin = forward_kinematics(finger, q);

    // Outward pass: link kinematics, then the net force and moment (about the centre of mass)
    // each link needs.
    let mut forces = Vec::with_capacity(n);
    let mut moments = Vec::with_capacity(n);
    let mut omega = Vector3::zeros();
    let mut alpha = Vector3::zeros();
    let mut origin_acc = -gravity;
    for (j, link) in finger.links.iter().enumerate() {
        let z = kin.joint_axes[j];
        let (qdj, qddj) = (entry(qd, j), entry(qdd, j));
        // The axis turns with the parent: d/dt z = w_parent x z.
        alpha += z * qddj + omega.cross(&z) * qdj;
        omega += z * qdj;
        let rc = kin.com_positions[j] - kin.joint_origins[j];
        let com_acc = origin_acc + alpha.cross(&rc) + omega.cross(&omega.cross(&rc));
        let inertia = inertia_in_hand(&kin, j, &link.inertia);
        forces.push(com_acc * link.mass);
        moments.push(inertia * alpha + omega.cross(&(inertia * omega)));
        let r = kin.link_vector(j);
        origin_acc += alpha.cross(&r) + omega.cross(&omega.cross(&r));
    }

    // Inward pass: the force and moment (about joint j) transmitted through joint j; its
    // component along the axis is the joint torque.
    let mut tau = DVector::zeros(n);
    let mut f_child = Vector3::zeros();
    let mut n_child = Vector3::zeros();
    for j in (0..n).rev() {
        let rc = kin.com_positions[j] - kin.joint_origins[j];
        let r = kin.link_vector(j);
        let n_joint = moments[j] + rc.cross(&forces[j]) + r.cross(&f_child) + n_child;
        f_child += forces[j];
        n_child = n_joint;
        tau[j] = kin.joint_axes[j].dot(&n_joint);
    }
    tau
}

/// Linear (3 x dof) and angular (3 x dof) Jacobians of link `j`'s centre of mass, hand frame.
fn com_jacobians(kin: &FingerKinematics, j: usize, n: usize) -> (Matrix3xX<f64>, Matrix3xX<f64>) {
    let mut jv = Matrix3xX::zeros(n);
    let mut jw = Matrix3xX::zeros(n);
    for i in 0..=j {
        let z = kin.joint_axes[i];
        jv.set_column(i, &z.cross(&(kin.com_positions[j] - kin.joint_origins[i])));
        jw.set_column(i, &z);
    }
    (jv, jw)
}

/// Joint-space inertia matrix `M_H` (dof x dof, kg m^2) of eq. (3), symmetric positive definite
/// for links with positive mass and inertia.
///
/// Built as `sum_j m_j Jv_j^T Jv_j + Jw_j^T I_j Jw_j` from the centre-of-mass Jacobians, not from
/// RNEA, so the two can be checked against each other.
pub fn mass_matrix(finger: &FingerModel, q: &[f64]) -> DMatrix<f64> {
    let n = finger.dof();
    let kin = forward_kinematics(finger, q);
    let mut m = DMatrix::zeros(n, n);
    for (j, link) in finger.links.iter().enumerate() {
        let (jv, jw) = com_jacobians(&kin, j, n);
        let inertia = inertia_in_hand(&kin, j, &link.inertia);
        m += jv.transpose() * &jv * link.mass + jw.transpose() * inertia * &jw;
    }
    // Round-off leaves the two triangles a few ulps apart; downstream factorisations expect
    // exact symmetry.
    0.5 * (&m + m.transpose())
}

/// Coriolis and centrifugal torques `h_H(q, qd)` (N m, dim dof) of eq. (3): RNEA with zero
/// acceleration and no gravity.
pub fn bias_torques(finger: &FingerModel, q: &[f64], qd: &[f64]) -> DVector<f64> {
    inverse_dynamics(finger, q, qd, &[], &Vector3::zeros())
}

/// Gravity torques `g_H(q)` (N m, dim dof) of eq. (3), the gradient of
/// [`potential_energy`]: RNEA at rest.
pub fn gravity_torques(finger: &FingerModel, q: &[f64], gravity: &Vector3<f64>) -> DVector<f64> {
    inverse_dynamics(finger, q, &[], &[], gravity)
}

/// Gravitational potential energy of the links (J), `-sum_j m_j gravity . p_com,j`, zero at the
/// hand frame's origin.
pub fn potential_energy(finger: &FingerModel, q: &[f64], gravity: &Vector3<f64>) -> f64 {
    let kin = forward_kinematics(finger, q);
    finger.links.iter().zip(&kin.com_positions).map(|(link, p)| -link.mass * gravity.dot(p)).sum()
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::hand::kinematics::kinetic_energy;
    use crate::rotation::from_rpy;
    use crate::testing::{random_configuration, random_planar_finger, random_spatial_finger, random_urdf_finger};
    use rand::{RngExt, SeedableRng, rngs::ChaCha8Rng};

    const H: f64 = 1e-6;

    fn fingers(seed: u64) -> Vec<(FingerModel, ChaCha8Rng)> {
        let mut planar_rng = ChaCha8Rng::seed_from_u64(100 + seed);
        let mut spatial_rng = ChaCha8Rng::seed_from_u64(10_000 + 100 + seed);
        let mut urdf_rng = ChaCha8Rng::seed_from_u64(20_000 + 100 + seed);
        let planar = random_planar_finger(&mut planar_rng);
        let spatial = random_spatial_finger(&mut spatial_rng);
        let urdf = random_urdf_finger(&mut urdf_rng);
        vec![(planar, planar_rng), (spatial, spatial_rng), (urdf, urdf_rng)]
    }

    fn random_vec(rng: &mut ChaCha8Rng, n: usize, a: f64) -> Vec<f64> {
        (0..n).map(|_| rng.random_range(-a..a)).collect()
    }

    fn random_gravity(rng: &mut ChaCha8Rng) -> Vector3<f64> {
        from_rpy(&Vector3::new(rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0), rng.random_range(-3.0..3.0)))
            * Vector3::new(0.0, 0.0, -9.81)
    }

    fn unit(n: usize, i: usize) -> Vec<f64> {
        let mut e = vec![0.0; n];
        e[i] = 1.0;
        e
    }

    fn shifted(q: &[f64], dir: &[f64], h: f64) -> Vec<f64> {
        q.iter().zip(dir).map(|(a, b)| a + h * b).collect()
    }

    fn assert_close(a: &DVector<f64>, b: &DVector<f64>, rel: f64, what: &str) {
        let err = (a - b).norm();
        let scale = a.norm().max(b.norm()).max(1e-12);
        assert!(err <= rel * scale, "{what}: |a-b| = {err:e}, scale {scale:e}\n{a}\n{b}");
    }

    #[test]
    fn kinetic_energy_equals_half_qd_m_qd() {
        for seed in 0..8 {
            for (finger, mut rng) in fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let qd = random_vec(&mut rng, finger.dof(), 3.0);
                let m = mass_matrix(&finger, &q);
                let v = DVector::from_column_slice(&qd);
                let ke_m = 0.5 * v.dot(&(&m * &v));
                let ke = kinetic_energy(&finger, &q, &qd);
                assert!((ke - ke_m).abs() <= 1e-12 * ke, "seed {seed}: {ke} vs {ke_m}");
            }
        }
    }

    #[test]
    fn mass_matrix_is_symmetric_positive_definite() {
        for seed in 0..8 {
            for (finger, mut rng) in fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let m = mass_matrix(&finger, &q);
                assert_eq!(m, m.transpose());
                assert!(m.clone().cholesky().is_some(), "seed {seed}: {m}");
                assert!(m.symmetric_eigenvalues().min() > 0.0);
            }
        }
    }

    #[test]
    fn mass_matrix_columns_equal_rnea_of_unit_accelerations() {
        for seed in 0..5 {
            for (finger, mut rng) in fingers(seed) {
                let q = random_configuration(&mut rng, &finger);
                let m = mass_matrix(&finger, &q);
                for i in 0..finger.dof() {
                    let e = unit(finger.dof(), i);
                    let col = inverse_dynamics(&finger, &q, &[], &e, &Vector3::zeros());
                    assert_close(&col, &m.column(i).into_owned(), 1e-12, "M column");
                }
            }
        }
    }

    #[test]
    fn planar_mass_matrix_matches_textbook_two_link_formula() {
        for seed in 0..6 {
            let mut rng = ChaCha8Rng::seed_from_u64(200 + seed);
            let mut finger = random_planar_finger(&mut rng);
            finger.base_rotation = Matrix3::identity();
            let q = random_configuration(&mut rng, &finger);
            let (a, b) = (&finger.links[0], &finger.links[1]);
            let l1 = a.length;
            // Only the in-plane centre-of-mass offset and I_zz matter for rotations about z; a
            // centre of mass off the x axis turns `lc2 cos q2` into `c2x cos q2 - c2y sin q2`.
            let lc1_sq = a.com.x.powi(2) + a.com.y.powi(2);
            let lc2_sq = b.com.x.powi(2) + b.com.y.powi(2);
            let cross = l1 * (b.com.x * q[1].cos() - b.com.y * q[1].sin());
            let (i1, i2) = (a.inertia[(2, 2)], b.inertia[(2, 2)]);
            let m11 = a.mass * lc1_sq + i1 + b.mass * (l1 * l1 + lc2_sq + 2.0 * cross) + i2;
            let m12 = b.mass * (lc2_sq + cross) + i2;
            let m22 = b.mass * lc2_sq + i2;
            let expected = DMatrix::from_row_slice(2, 2, &[m11, m12, m12, m22]);
            let m = mass_matrix(&finger, &q);
            assert!((&m - &expected).norm() <= 1e-13 * expected.norm(), "{m}\n{expected}");
        }
    }

    #[test]
    fn bias_torques_equal_christoffel_symbols_of_mass_matrix() {
        for seed in 0..8 {
            for (finger, mut rng) in fingers(seed) {
                let n = finger.dof();
                let q = random_configuration(&mut rng, &finger);
                let qd = random_vec(&mut rng, n, 3.0);
                // dm[k] = dM/dq_k by central differences.
                let dm: Vec<DMatrix<f64>> = (0..n)
                    .map(|k| {
                        let e = unit(n, k);
                        (mass_matrix(&finger, &shifted(&q, &e, H)) - mass_matrix(&finger, &shifted(&q, &e, -H)))
                            / (2.0 * H)
                    })
                    .collect();
                let mut expected = DVector::zeros(n);
                for i in 0..n {
                    for j in 0..n {
                        for k in 0..n {
                            expected[i] += (dm[k][(i, j)] - 0.5 * dm[i][(j, k)]) * qd[j] * qd[k];
                        }
                    }
                }
                let h = bias_torques(&finger, &q, &qd);
                assert_close(&h, &expected, 1e-7, "h_H vs Christoffel");
            }
        }
    }

    #[test]
    fn gravity_torques_are_gradient_of_potential_energy() {
        for seed in 0..8 {
            for (finger, mut rng) in fingers(seed) {
                let n = finger.dof();
                let q = random_configuration(&mut rng, &finger);
                let g = random_gravity(&mut rng);
                let fd = DVector::from_iterator(
                    n,
                    (0..n).map(|k| {
                        let e = unit(n, k);
                        (potential_energy(&finger, &shifted(&q, &e, H), &g)
                            - potential_energy(&finger, &shifted(&q, &e, -H), &g))
                            / (2.0 * H)
                    }),
                );
                assert_close(&gravity_torques(&finger, &q, &g), &fd, 1e-7, "g_H");
            }
        }
    }

    #[test]
    fn inverse_dynamics_is_m_qdd_plus_h_plus_g() {
        for seed in 0..8 {
            for (finger, mut rng) in fingers(seed) {
                let n = finger.dof();
                let q = random_configuration(&mut rng, &finger);
                let qd = random_vec(&mut rng, n, 3.0);
                let qdd = random_vec(&mut rng, n, 20.0);
                let g = random_gravity(&mut rng);
                let tau = inverse_dynamics(&finger, &q, &qd, &qdd, &g);
                let expected = mass_matrix(&finger, &q) * DVector::from_column_slice(&qdd)
                    + bias_torques(&finger, &q, &qd)
                    + gravity_torques(&finger, &q, &g);
                assert_close(&tau, &expected, 1e-12, "RNEA decomposition");
            }
        }
    }

    #[test]
    fn power_balance_along_a_trajectory() {
        // d/dt KE = qd^T (tau - g_H): the work of the non-gravity torques, with KE from link
        // velocities and its time derivative from central differences along
        // q(t) = q + qd t + qdd t^2 / 2.
        for seed in 0..8 {
            for (finger, mut rng) in fingers(seed) {
                let n = finger.dof();
                let q = random_configuration(&mut rng, &finger);
                let qd = random_vec(&mut rng, n, 3.0);
                let qdd = random_vec(&mut rng, n, 20.0);
                let g = random_gravity(&mut rng);
                let ke_at = |t: f64| {
                    let qt: Vec<f64> = (0..n).map(|i| q[i] + qd[i] * t + 0.5 * qdd[i] * t * t).collect();
                    let qdt: Vec<f64> = (0..n).map(|i| qd[i] + qdd[i] * t).collect();
                    kinetic_energy(&finger, &qt, &qdt)
                };
                let dke = (ke_at(H) - ke_at(-H)) / (2.0 * H);
                let tau = inverse_dynamics(&finger, &q, &qd, &qdd, &g);
                let power = DVector::from_column_slice(&qd).dot(&(tau - gravity_torques(&finger, &q, &g)));
                assert!((dke - power).abs() <= 1e-7 * power.abs().max(1e-9), "seed {seed}: {dke} vs {power}");
            }
        }
    }

    #[test]
    fn rnea_of_uniform_rod_at_rest_is_static_moment() {
        // One horizontal rod pinned at one end: g_H = m g l / 2.
        let link = crate::hand::LinkModel::uniform_rod(0.065, 1.0, Vector3::z(), (-3.0, 3.0));
        let finger = FingerModel::new(
            "rod",
            Vector3::zeros(),
            Matrix3::identity(),
            vec![link],
            crate::hand::ElbowBranch::Positive,
        );
        let g = Vector3::new(0.0, -9.81, 0.0);
        let tau = gravity_torques(&finger, &[0.0], &g);
        let expected = 0.065 * 9.81 * 0.065 / 2.0;
        assert!((tau[0] - expected).abs() < 1e-15);
    }
}
