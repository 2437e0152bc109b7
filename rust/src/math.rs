//! Scalar, vector and rotation types shared by the whole crate.
//!
//! The crate uses nalgebra's types as re-exported by parry3d-f64, so that a `Vector`
//! here is the very type parry's queries take.
//!
//! **Rotation convention** (the one used everywhere in hybridtrack): a joint's three angles
//! `(theta_x, theta_y, theta_z)`, in radians, give
//!
//! `R = Rz(theta_z) * Ry(theta_y) * Rx(theta_x)`,
//!
//! i.e. extrinsic rotations about the parent frame's X, then Y, then Z axes (equivalently
//! intrinsic Z, Y', X''); scipy calls this `Rotation.from_euler("xyz", ...)`. A 1-DoF joint
//! (elbow, knee) uses `Rx(theta_x)` alone.

pub use parry3d_f64::na;

pub type Real = f64;
pub type Vector = na::Vector3<Real>;
pub type Point = na::Point3<Real>;
pub type Matrix3 = na::Matrix3<Real>;

/// A rigid transform `X_parent = R * X_local + t`, kept as a rotation matrix and a translation
/// (cheaper to compose and apply than a quaternion isometry in the hot loop).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Rigid {
    pub rotation: Matrix3,
    pub translation: Vector,
}

impl Rigid {
    pub fn identity() -> Self {
        Self { rotation: Matrix3::identity(), translation: Vector::zeros() }
    }

    /// Apply to a point given in the local frame.
    #[inline]
    pub fn apply(&self, p_local: &Vector) -> Vector {
        self.rotation * p_local + self.translation
    }

    /// Map a world point into the local frame (`R^T (p - t)`).
    #[inline]
    pub fn apply_inverse(&self, p_world: &Vector) -> Vector {
        self.rotation.tr_mul(&(p_world - self.translation))
    }

    /// `self * other`: first `other`, then `self`.
    #[inline]
    pub fn compose(&self, other: &Rigid) -> Rigid {
        Rigid {
            rotation: self.rotation * other.rotation,
            translation: self.rotation * other.translation + self.translation,
        }
    }
}

#[inline]
pub fn rot_x(a: Real) -> Matrix3 {
    let (s, c) = a.sin_cos();
    Matrix3::new(1.0, 0.0, 0.0, 0.0, c, -s, 0.0, s, c)
}

#[inline]
pub fn rot_y(a: Real) -> Matrix3 {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, 0.0, s, 0.0, 1.0, 0.0, -s, 0.0, c)
}

#[inline]
pub fn rot_z(a: Real) -> Matrix3 {
    let (s, c) = a.sin_cos();
    Matrix3::new(c, -s, 0.0, s, c, 0.0, 0.0, 0.0, 1.0)
}

/// `R = Rz(tz) Ry(ty) Rx(tx)`: the project's one rotation convention (see the module docs).
#[inline]
pub fn euler_xyz(tx: Real, ty: Real, tz: Real) -> Matrix3 {
    rot_z(tz) * rot_y(ty) * rot_x(tx)
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn euler_is_rz_ry_rx() {
        let r = euler_xyz(0.3, -0.2, 1.1);
        let expected = rot_z(1.1) * rot_y(-0.2) * rot_x(0.3);
        assert!((r - expected).norm() < 1e-15);
        assert!((r.transpose() * r - Matrix3::identity()).norm() < 1e-12);
        assert!((r.determinant() - 1.0).abs() < 1e-12);
    }

    #[test]
    fn rigid_inverse_round_trip() {
        let t = Rigid { rotation: euler_xyz(0.1, 0.2, 0.3), translation: Vector::new(1.0, 2.0, 3.0) };
        let p = Vector::new(-4.0, 5.0, 0.5);
        assert!((t.apply_inverse(&t.apply(&p)) - p).norm() < 1e-12);
    }
}
