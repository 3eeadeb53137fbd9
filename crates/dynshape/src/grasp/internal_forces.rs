//! Internal forces: contact forces in the null space of the grasp matrix (`W E = 0`, eq. (5)).

use nalgebra::{DMatrix, DVector, Vector3};
use serde::Serialize;

use crate::grasp::grasp_matrix::GRASP_RANK_TOL;
use crate::linalg;
use crate::space::Restriction;

/// How the columns of `E` are chosen, and so what the internal-force magnitudes `f_I` mean.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum InternalForceBasis {
    /// One column per contact pair `(i, j)`: finger `i` pushes towards contact `j` and finger `j`
    /// towards contact `i`, each with a unit force. `f_I` is then the squeeze of each pair in
    /// newtons, as the paper's `f_I = 10 N` for two fingers (the "virtual linkage" of Williams and
    /// Khatib). Used whenever the pairs are exactly a basis of the null space of `W`.
    PairwiseSqueeze,
    /// Orthonormal columns spanning the null space of `W`, used when the pairs are not a basis
    /// (e.g. five or more contacts in space). `f_I` is then dimensionless coordinates times newtons.
    Orthonormal,
}

/// An internal-force basis `E` (d n x n_I, restricted contact coordinates) with `W E = 0`.
#[derive(Debug, Clone, PartialEq)]
pub struct InternalForces {
    /// The basis, columns in restricted contact-force coordinates.
    pub basis: DMatrix<f64>,
    /// Which convention the columns follow.
    pub kind: InternalForceBasis,
    /// Contact pairs `(i, j)` of the columns for [`InternalForceBasis::PairwiseSqueeze`].
    pub pairs: Vec<(usize, usize)>,
}

impl InternalForces {
    /// Number of internal-force components `n_I = d n - m`.
    pub fn dim(&self) -> usize {
        self.basis.ncols()
    }

    /// The nominal internal force for a squeeze of `squeeze_n` newtons between every contact
    /// pair: `f_I = squeeze_n * 1` for the pairwise basis, its projection otherwise.
    pub fn nominal(&self, contacts: &[Vector3<f64>], restriction: &Restriction, squeeze_n: f64) -> DVector<f64> {
        match self.kind {
            InternalForceBasis::PairwiseSqueeze => DVector::from_element(self.dim(), squeeze_n),
            InternalForceBasis::Orthonormal => {
                let s = pairwise_squeeze(contacts, restriction).0;
                let all = s * DVector::from_element(contacts.len() * (contacts.len() - 1) / 2, squeeze_n);
                self.basis.transpose() * all
            }
        }
    }
}

/// The pairwise-squeeze columns for every contact pair, and the pairs.
fn pairwise_squeeze(contacts: &[Vector3<f64>], restriction: &Restriction) -> (DMatrix<f64>, Vec<(usize, usize)>) {
    let n = contacts.len();
    let d = restriction.point_dim();
    let pairs: Vec<(usize, usize)> = (0..n).flat_map(|i| ((i + 1)..n).map(move |j| (i, j))).collect();
    let mut s = DMatrix::zeros(d * n, pairs.len());
    for (k, &(i, j)) in pairs.iter().enumerate() {
        let u = restriction.point_basis.transpose() * (contacts[j] - contacts[i]);
        let norm = u.norm();
        if norm > 0.0 {
            let u = u / norm;
            s.view_mut((d * i, k), (d, 1)).copy_from(&u);
            s.view_mut((d * j, k), (d, 1)).copy_from(&(-u));
        }
    }
    (s, pairs)
}

/// An orthonormal basis of the null space of `w` (columns): the orthonormal complement of its
/// right singular vectors ([`linalg::null_space`], rank by the rule of
/// [`GRASP_RANK_TOL`](crate::grasp::grasp_matrix::GRASP_RANK_TOL)); empty for a non-finite `w`.
pub fn null_space(w: &DMatrix<f64>) -> DMatrix<f64> {
    linalg::null_space(w, GRASP_RANK_TOL).unwrap_or_else(|_| DMatrix::zeros(w.ncols(), 0))
}

/// The internal-force basis of a grasp with contacts at `contacts` (hand frame, m) and restricted
/// grasp matrix `w` (of full row rank): pairwise squeezes when they form a basis of `null(W)`, an
/// orthonormal basis otherwise.
pub fn internal_force_basis(w: &DMatrix<f64>, contacts: &[Vector3<f64>], restriction: &Restriction) -> InternalForces {
    let null_dim = w.ncols().saturating_sub(w.nrows());
    let (s, pairs) = pairwise_squeeze(contacts, restriction);
    if s.ncols() == null_dim && null_dim > 0 && linalg::inverse_condition(&s).is_ok_and(|r| r > 1e-8) {
        return InternalForces { basis: s, kind: InternalForceBasis::PairwiseSqueeze, pairs };
    }
    InternalForces { basis: null_space(w), kind: InternalForceBasis::Orthonormal, pairs: Vec::new() }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::grasp::grasp_matrix::grasp_matrix;

    fn check(points: &[Vector3<f64>], r: &Restriction, kind: InternalForceBasis, dim: usize) {
        let w = grasp_matrix(points, r);
        let e = internal_force_basis(&w, points, r);
        assert_eq!(e.kind, kind);
        assert_eq!(e.dim(), dim);
        assert!((&w * &e.basis).norm() < 1e-13, "W E != 0");
        assert_eq!(linalg::rank(&e.basis, 1e-9).unwrap(), dim);
        if kind == InternalForceBasis::Orthonormal {
            let eye = DMatrix::<f64>::identity(dim, dim);
            assert!((e.basis.transpose() * &e.basis - eye).amax() < 1e-14, "E^T E != I");
        }
    }

    #[test]
    fn two_planar_contacts_squeeze() {
        let p = [Vector3::new(-0.04, 0.01, 0.0), Vector3::new(0.04, -0.02, 0.0)];
        check(&p, &Restriction::planar(), InternalForceBasis::PairwiseSqueeze, 1);
    }

    #[test]
    fn three_and_four_spatial_contacts_squeeze() {
        let p3 =
            [Vector3::new(0.03, 0.0, 0.0), Vector3::new(-0.015, 0.026, 0.001), Vector3::new(-0.015, -0.026, -0.002)];
        check(&p3, &Restriction::spatial(), InternalForceBasis::PairwiseSqueeze, 3);
        let p4 = [
            Vector3::new(0.03, 0.0, 0.0),
            Vector3::new(-0.015, 0.026, 0.001),
            Vector3::new(-0.015, -0.026, -0.002),
            Vector3::new(0.0, 0.004, 0.03),
        ];
        check(&p4, &Restriction::spatial(), InternalForceBasis::PairwiseSqueeze, 6);
    }

    #[test]
    fn five_spatial_contacts_fall_back_to_orthonormal() {
        let p = [
            Vector3::new(0.03, 0.0, 0.0),
            Vector3::new(-0.015, 0.026, 0.001),
            Vector3::new(-0.015, -0.026, -0.002),
            Vector3::new(0.0, 0.004, 0.03),
            Vector3::new(0.001, -0.002, -0.03),
        ];
        check(&p, &Restriction::spatial(), InternalForceBasis::Orthonormal, 9);
    }
}
