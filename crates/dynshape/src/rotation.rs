//! Small rotation helpers on nalgebra types: the cross-product matrix, the exponential map and
//! roll-pitch-yaw angles.

use nalgebra::{Matrix3, Rotation3, Unit, Vector3};

/// The cross-product matrix `[v]x`, so that `skew(v) * w == v.cross(&w)`.
pub fn skew(v: &Vector3<f64>) -> Matrix3<f64> {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// Rotation by the rotation vector `w` (axis times angle, rad): `exp([w]x)`.
pub fn exp_so3(w: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::new(*w).into_inner()
}

/// Rotation about a unit axis by `angle` rad.
pub fn axis_angle(axis: &Vector3<f64>, angle: f64) -> Matrix3<f64> {
    Rotation3::from_axis_angle(&Unit::new_normalize(*axis), angle).into_inner()
}

/// Rotation from roll-pitch-yaw angles (rad): `Rz(yaw) * Ry(pitch) * Rx(roll)`.
pub fn from_rpy(rpy: &Vector3<f64>) -> Matrix3<f64> {
    Rotation3::from_euler_angles(rpy.x, rpy.y, rpy.z).into_inner()
}

/// Rotation about the z axis by `angle` rad.
pub fn rot_z(angle: f64) -> Matrix3<f64> {
    axis_angle(&Vector3::z(), angle)
}

/// The rotation vector of `r_delta = r_new * r_old^T`, i.e. the small rotation (rad) that carries
/// `r_old` into `r_new`, expressed in the outer (hand) frame.
pub fn rotation_difference(r_new: &Matrix3<f64>, r_old: &Matrix3<f64>) -> Vector3<f64> {
    Rotation3::from_matrix_unchecked(r_new * r_old.transpose()).scaled_axis()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn skew_is_cross_product() {
        let a = Vector3::new(0.3, -1.2, 2.0);
        let b = Vector3::new(-0.7, 0.4, 1.1);
        assert!((skew(&a) * b - a.cross(&b)).norm() < 1e-15);
    }

    #[test]
    fn rotation_difference_inverts_exp() {
        let w = Vector3::new(0.01, -0.02, 0.015);
        let r0 = from_rpy(&Vector3::new(0.3, -0.5, 1.2));
        let r1 = exp_so3(&w) * r0;
        assert!((rotation_difference(&r1, &r0) - w).norm() < 1e-14);
    }

    #[test]
    fn rpy_yaw_only_is_rot_z() {
        let r = from_rpy(&Vector3::new(0.0, 0.0, 0.7));
        assert!((r - rot_z(0.7)).norm() < 1e-15);
    }
}
