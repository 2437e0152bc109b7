//! Scalar, vector and rotation types shared by the whole crate.
//!
//! The crate uses nalgebra's types by nalgebra's own name, at the very version parry3d-f64 uses
//! (Cargo.toml pins both; a test in `nearest::cylinder` hands these types to parry's queries),
//! so that a `Vector` here is the type parry's queries take.
//!
//! **Rotation convention** (the one used everywhere in hybridtrack): a joint's three angles
//! `(theta_x, theta_y, theta_z)`, in radians, give
//!
//! `R = Rz(theta_z) * Ry(theta_y) * Rx(theta_x)`,
//!
//! i.e. extrinsic rotations about the parent frame's X, then Y, then Z axes (equivalently
//! intrinsic Z, Y', X''); scipy calls this `Rotation.from_euler("xyz", ...)`. A 1-DoF joint
//! (elbow, knee) uses `Rx(theta_x)` alone.

pub use nalgebra as na;

pub type Real = f64;
pub type Vector = na::Vector3<Real>;
pub type Point = na::Point3<Real>;
pub type Matrix3 = na::Matrix3<Real>;
pub type Vector2 = na::Vector2<Real>;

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

/// Angles `(theta_x, theta_y, theta_z)` with `R = Rz Ry Rx`, chosen among the two solutions
/// (and their 2 pi shifts) as the one nearest to `near`, so that a small change of `R` gives a
/// small change of the angles.
///
/// Near gimbal lock (`|cos theta_y| < 1e-9`) only `theta_x -+ theta_z` is defined; `theta_x`
/// then keeps its value from `near` and `theta_z` takes the rest.
pub fn euler_xyz_from_matrix(r: &Matrix3, near: [Real; 3]) -> [Real; 3] {
    use std::f64::consts::PI;
    let wrap_near = |a: Real, target: Real| a + (2.0 * PI) * ((target - a) / (2.0 * PI)).round();
    let cos_y = (r[(0, 0)] * r[(0, 0)] + r[(1, 0)] * r[(1, 0)]).sqrt();
    let ty = (-r[(2, 0)]).atan2(cos_y);
    if cos_y > 1e-9 {
        let tx = r[(2, 1)].atan2(r[(2, 2)]);
        let tz = r[(1, 0)].atan2(r[(0, 0)]);
        let cand = |a: Real, b: Real, c: Real| {
            let s = [wrap_near(a, near[0]), wrap_near(b, near[1]), wrap_near(c, near[2])];
            let e = (s[0] - near[0]).powi(2) + (s[1] - near[1]).powi(2) + (s[2] - near[2]).powi(2);
            (s, e)
        };
        let (s1, e1) = cand(tx, ty, tz);
        let (s2, e2) = cand(tx + PI, PI - ty, tz + PI);
        if e2 < e1 { s2 } else { s1 }
    } else if r[(2, 0)] < 0.0 {
        // Case: theta_y = +pi/2, R01 = sin(tx - tz), R11 = cos(tx - tz).
        let tx = near[0];
        let diff = r[(0, 1)].atan2(r[(1, 1)]);
        [tx, wrap_near(ty, near[1]), wrap_near(tx - diff, near[2])]
    } else {
        // Case: theta_y = -pi/2, R01 = -sin(tx + tz), R11 = cos(tx + tz).
        let tx = near[0];
        let sum = (-r[(0, 1)]).atan2(r[(1, 1)]);
        [tx, wrap_near(ty, near[1]), wrap_near(sum - tx, near[2])]
    }
}

/// The rotation by `|w|` radians about `w / |w|` (Rodrigues), the identity for `w = 0`.
#[inline]
pub fn rotation_from_vector(w: &Vector) -> Matrix3 {
    na::Rotation3::new(*w).into_inner()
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

    #[test]
    fn euler_round_trip_picks_the_nearest_solution() {
        for &(a, b, c) in &[(0.3, -0.2, 1.1), (2.9, 1.2, -3.0), (-1.0, 0.0, 0.5), (0.2, std::f64::consts::FRAC_PI_2 - 3e-8, 0.4)] {
            let r = euler_xyz(a, b, c);
            let e = euler_xyz_from_matrix(&r, [a + 0.01, b - 0.01, c + 0.01]);
            assert!((euler_xyz(e[0], e[1], e[2]) - r).norm() < 1e-7);
            assert!((e[0] - a).abs() < 1e-6 && (e[1] - b).abs() < 1e-6 && (e[2] - c).abs() < 1e-6, "{e:?}");
        }
        // Near pi the angles continue past it instead of jumping by 2 pi.
        let e = euler_xyz_from_matrix(&euler_xyz(3.2, 0.1, -3.3), [3.15, 0.1, -3.25]);
        assert!((e[0] - 3.2).abs() < 1e-9 && (e[2] + 3.3).abs() < 1e-9);
    }
}
