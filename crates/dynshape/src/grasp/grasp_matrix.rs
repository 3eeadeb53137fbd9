//! The grasp (wrench) matrix `W` of eq. (1) and (4), and its pseudo-inverse `W+` of eq. (5).

use nalgebra::{DMatrix, Vector3};

use crate::linalg;
use crate::rotation::skew;
use crate::space::Restriction;

/// The spatial grasp matrix (6 x 3n): block `i` is `[I; [rho_i]x]`, with `rho_i` (m) the contact
/// point minus the object's centre of mass, hand frame. `W f` is the wrench `[force; moment about
/// the centre of mass]` that the contact forces `f` (exerted by the fingers on the object) apply,
/// and `W^T [v; w]` the velocities of the contact points (eq. (1)).
pub fn spatial_grasp_matrix(rho: &[Vector3<f64>]) -> DMatrix<f64> {
    let mut w = DMatrix::zeros(6, 3 * rho.len());
    for (i, r) in rho.iter().enumerate() {
        w.view_mut((0, 3 * i), (3, 3)).fill_with_identity();
        w.view_mut((3, 3 * i), (3, 3)).copy_from(&skew(r));
    }
    w
}

/// The grasp matrix restricted to the analysis subspace (m x d n): `T^T W S`, with `T` the twist
/// basis and `S` the block-diagonal point basis. In the x-y plane its block `i` is the paper's
/// `[1 0; 0 1; -rho_iy rho_ix]`.
pub fn grasp_matrix(rho: &[Vector3<f64>], restriction: &Restriction) -> DMatrix<f64> {
    restriction.twist_matrix().transpose() * spatial_grasp_matrix(rho) * restriction.contact_basis(rho.len())
}

/// Relative tolerance of the rank test of `W`: singular values above `1e-10 * sigma_max` count.
pub const GRASP_RANK_TOL: f64 = 1e-10;

/// The right pseudo-inverse `W+ = W^T (W W^T)^-1` of eq. (5), computed as `V S^-1 U^T` from the
/// SVD of `W` (the same matrix when `W` has full row rank, without squaring its condition number
/// in `W W^T`), or `None` when `W` lacks full row rank by the rule of [`grasp_rank`] (or has a
/// non-finite entry).
pub fn grasp_pseudo_inverse(w: &DMatrix<f64>) -> Option<DMatrix<f64>> {
    let svd = linalg::svd(w).ok()?;
    (svd.rank(GRASP_RANK_TOL) == w.nrows()).then(|| svd.pseudo_inverse(GRASP_RANK_TOL))
}

/// Numerical rank of `W`: singular values above [`GRASP_RANK_TOL`]` * sigma_max`
/// ([`linalg::rank`]); 0 when `W` has a non-finite entry.
pub fn grasp_rank(w: &DMatrix<f64>) -> usize {
    linalg::rank(w, GRASP_RANK_TOL).unwrap_or(0)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    #[test]
    fn planar_block_is_the_papers() {
        let rho = [Vector3::new(0.03, -0.01, 0.0), Vector3::new(-0.02, 0.025, 0.0)];
        let w = grasp_matrix(&rho, &Restriction::planar());
        assert_eq!(w.shape(), (3, 4));
        for (i, r) in rho.iter().enumerate() {
            let expected = DMatrix::from_row_slice(3, 2, &[1.0, 0.0, 0.0, 1.0, -r.y, r.x]);
            assert!((w.view((0, 2 * i), (3, 2)) - expected).norm() < 1e-15);
        }
    }

    #[test]
    fn pseudo_inverse_is_a_right_inverse() {
        let rho =
            [Vector3::new(0.03, -0.01, 0.005), Vector3::new(-0.02, 0.025, -0.01), Vector3::new(0.001, 0.02, 0.03)];
        let w = grasp_matrix(&rho, &Restriction::spatial());
        let wp = grasp_pseudo_inverse(&w).unwrap();
        assert!((&w * &wp - DMatrix::identity(6, 6)).norm() < 1e-12);
        // The closed form of eq. (5).
        let closed = w.transpose() * (&w * w.transpose()).try_inverse().unwrap();
        assert!((&wp - closed).norm() < 1e-12 * wp.norm());
    }

    #[test]
    fn two_contacts_in_space_are_rank_five() {
        let rho = [Vector3::new(0.03, -0.01, 0.005), Vector3::new(-0.02, 0.025, -0.01)];
        let w = grasp_matrix(&rho, &Restriction::spatial());
        assert_eq!(grasp_rank(&w), 5);
        assert!(grasp_pseudo_inverse(&w).is_none());
    }

    #[test]
    fn tilted_plane_matches_planar() {
        let rho = [Vector3::new(0.03, -0.01, 0.0), Vector3::new(-0.02, 0.025, 0.0)];
        let r = from_rpy(&Vector3::new(0.7, -0.3, 1.9));
        let rho_rot: Vec<_> = rho.iter().map(|p| r * p).collect();
        let w0 = grasp_matrix(&rho, &Restriction::planar());
        let w1 = grasp_matrix(&rho_rot, &Restriction::plane(&r));
        assert!((w0 - w1).norm() < 1e-14);
    }
}
