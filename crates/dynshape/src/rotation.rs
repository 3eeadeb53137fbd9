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
    log_so3(&(r_new * r_old.transpose()))
}

/// The rotation vector `theta n` (rad) of a rotation matrix: the inverse of [`exp_so3`] for
/// `theta` in `[0, pi]`.
///
/// Accurate for small angles, where the task errors live: `sin(theta) n` is read from the
/// skew-symmetric part `(R - R^T) / 2` and `theta = atan2(sin, cos)` with `cos = (tr R - 1) / 2`.
/// (nalgebra's `scaled_axis` takes `acos` of the cosine, which loses half the digits: at
/// `theta = 1e-6` rad it is off by 1e-4 relative.) Near `theta = pi` the skew part vanishes and
/// the axis comes from the symmetric part `(R + R^T) / 2 - cos I = (1 - cos) n n^T`.
pub fn log_so3(r: &Matrix3<f64>) -> Vector3<f64> {
    let s = 0.5 * Vector3::new(r[(2, 1)] - r[(1, 2)], r[(0, 2)] - r[(2, 0)], r[(1, 0)] - r[(0, 1)]);
    let c = (0.5 * (r.trace() - 1.0)).clamp(-1.0, 1.0);
    let sin = s.norm();
    let theta = sin.atan2(c);
    if c > 0.0 || sin > 1e-4 {
        // theta / sin(theta) -> 1 smoothly; sin = 0 with c > 0 is the identity.
        return if sin > 0.0 { s * (theta / sin) } else { Vector3::zeros() };
    }
    let b = 0.5 * (r + r.transpose()) - Matrix3::identity() * c;
    let k = (0..3).max_by(|&i, &j| b[(i, i)].total_cmp(&b[(j, j)])).unwrap_or(0);
    let col: Vector3<f64> = b.column(k).into();
    let n = col.norm();
    if n == 0.0 {
        return Vector3::zeros();
    }
    let mut axis = col / n;
    if axis.dot(&s) < 0.0 {
        axis = -axis;
    }
    axis * theta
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
    fn log_inverts_exp_from_tiny_angles_to_pi() {
        let axis = Vector3::new(0.3, -0.5, 0.8).normalize();
        for angle in [0.0, 1e-12, 1e-8, 1e-6, 1e-3, 0.5, 2.0, 3.1, std::f64::consts::PI - 1e-7, std::f64::consts::PI] {
            let w = axis * angle;
            let back = log_so3(&exp_so3(&w));
            // Relative accuracy at every angle; exactly at pi the axis's sign is undefined.
            let err = if angle == std::f64::consts::PI {
                (back - w).norm().min((back + w).norm())
            } else {
                (back - w).norm()
            };
            assert!(err <= 1e-14 * angle.max(1e-300) + 1e-300, "angle {angle}: {back} vs {w}");
        }
    }

    #[test]
    fn rpy_yaw_only_is_rot_z() {
        let r = from_rpy(&Vector3::new(0.0, 0.0, 0.7));
        assert!((r - rot_z(0.7)).norm() < 1e-15);
    }
}
