//! Planar and spatial systems in one code base.
//!
//! Kinematics and dynamics are always computed in 3-D. A [`Restriction`] selects the motions and
//! forces that the analysis keeps: all of them for a spatial system, the in-plane ones for a planar
//! system. Restricting a spatial quantity is a projection onto an orthonormal basis, so a planar
//! scene that is rotated into any plane of space gives the same numbers, which the tests check.
//!
//! Object twists are `[v; w]` (linear velocity of the centre of mass, m/s; angular velocity,
//! rad/s), wrenches `[f; n]` (force, N; moment about the centre of mass, N m), both in the hand
//! frame.

use nalgebra::{DMatrix, DVector, Matrix3, Matrix3xX, Matrix6xX, Vector3};
use serde::{Deserialize, Serialize};

/// Whether a scenario is planar (the paper's examples) or spatial (its general formulation).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize, Default)]
#[serde(rename_all = "snake_case")]
pub enum Dimension {
    /// Motion in the hand frame's x-y plane: object pose `(x, y, phi)`, 2-D contact forces.
    #[default]
    Planar,
    /// Motion in space: 6-D object pose, 3-D contact forces.
    Spatial,
}

impl Dimension {
    /// Components of a point, a contact force or a fingertip velocity: 2 or 3.
    pub fn point_dim(self) -> usize {
        match self {
            Dimension::Planar => 2,
            Dimension::Spatial => 3,
        }
    }

    /// Components of an object twist or wrench: 3 or 6.
    pub fn twist_dim(self) -> usize {
        match self {
            Dimension::Planar => 3,
            Dimension::Spatial => 6,
        }
    }
}

/// The subspace of motions and forces an analysis keeps.
#[derive(Debug, Clone, PartialEq)]
pub struct Restriction {
    /// Planar or spatial.
    pub dimension: Dimension,
    /// Orthonormal columns (3 x d) spanning the point/force subspace, in the hand frame.
    pub point_basis: Matrix3xX<f64>,
    /// Orthonormal columns (6 x m) spanning the twist/wrench subspace, in the hand frame.
    pub twist_basis: Matrix6xX<f64>,
}

impl Restriction {
    /// No restriction: every spatial motion and force.
    pub fn spatial() -> Self {
        Restriction {
            dimension: Dimension::Spatial,
            point_basis: Matrix3xX::from_column_slice(Matrix3::<f64>::identity().as_slice()),
            twist_basis: Matrix6xX::from_column_slice(nalgebra::Matrix6::<f64>::identity().as_slice()),
        }
    }

    /// The hand frame's x-y plane: points `(x, y)`, twists `(vx, vy, wz)`.
    pub fn planar() -> Self {
        Self::plane(&Matrix3::identity())
    }

    /// The plane spanned by the first two columns of the rotation `r` (its normal is the third).
    /// `plane(&I)` is [`Restriction::planar`]; other rotations carry a planar scene into space.
    pub fn plane(r: &Matrix3<f64>) -> Self {
        let e1: Vector3<f64> = r.column(0).into();
        let e2: Vector3<f64> = r.column(1).into();
        let n: Vector3<f64> = r.column(2).into();
        let point_basis = Matrix3xX::from_columns(&[e1, e2]);
        let mut twist_basis = Matrix6xX::zeros(3);
        twist_basis.fixed_view_mut::<3, 1>(0, 0).copy_from(&e1);
        twist_basis.fixed_view_mut::<3, 1>(0, 1).copy_from(&e2);
        twist_basis.fixed_view_mut::<3, 1>(3, 2).copy_from(&n);
        Restriction { dimension: Dimension::Planar, point_basis, twist_basis }
    }

    /// Components of a point/force: 2 or 3.
    pub fn point_dim(&self) -> usize {
        self.point_basis.ncols()
    }

    /// Components of a twist/wrench: 3 or 6.
    pub fn twist_dim(&self) -> usize {
        self.twist_basis.ncols()
    }

    /// The normal of the plane of motion (planar only).
    pub fn plane_normal(&self) -> Option<Vector3<f64>> {
        match self.dimension {
            Dimension::Planar => Some(self.twist_basis.fixed_view::<3, 1>(3, 2).into()),
            Dimension::Spatial => None,
        }
    }

    /// Block-diagonal point basis for `n` contacts: (3n x dn).
    pub fn contact_basis(&self, n: usize) -> DMatrix<f64> {
        let d = self.point_dim();
        let mut s = DMatrix::zeros(3 * n, d * n);
        for i in 0..n {
            s.view_mut((3 * i, d * i), (3, d)).copy_from(&self.point_basis);
        }
        s
    }

    /// Twist basis as a dynamic matrix (6 x m).
    pub fn twist_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_column_slice(6, self.twist_dim(), self.twist_basis.as_slice())
    }

    /// Point basis as a dynamic matrix (3 x d).
    pub fn point_matrix(&self) -> DMatrix<f64> {
        DMatrix::from_column_slice(3, self.point_dim(), self.point_basis.as_slice())
    }

    /// Restricted coordinates of a 3-D vector.
    pub fn restrict_point(&self, v: &Vector3<f64>) -> DVector<f64> {
        DVector::from_column_slice((self.point_basis.transpose() * v).as_slice())
    }

    /// The 3-D vector of restricted point coordinates.
    pub fn embed_point(&self, v: &DVector<f64>) -> Vector3<f64> {
        &self.point_basis * v
    }

    /// The 6-D twist of restricted twist coordinates.
    pub fn embed_twist(&self, v: &DVector<f64>) -> nalgebra::Vector6<f64> {
        &self.twist_basis * v
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::rotation::from_rpy;

    #[test]
    fn bases_are_orthonormal() {
        for r in [
            Restriction::spatial(),
            Restriction::planar(),
            Restriction::plane(&from_rpy(&Vector3::new(0.4, -0.9, 2.1))),
        ] {
            let p = r.point_matrix();
            let t = r.twist_matrix();
            assert!((p.transpose() * &p - DMatrix::identity(p.ncols(), p.ncols())).norm() < 1e-14);
            assert!((t.transpose() * &t - DMatrix::identity(t.ncols(), t.ncols())).norm() < 1e-14);
        }
    }
}
