//! Point to the torso: an elliptic cylinder with flat caps, exact (parry has no such shape).
//!
//! Local frame: base at the origin, axis along +z up to `length`, semi-axes `a` along x and
//! `b` along y.

use super::ellipse::closest_point_on_ellipse;
use super::SurfaceProjection;
use crate::math::Vector;

#[inline]
fn lateral_normal(a: f64, b: f64, qx: f64, qy: f64) -> Vector {
    // The gradient of (x/a)^2 + (y/b)^2 at the surface point.
    let g = Vector::new(qx / (a * a), qy / (b * b), 0.0);
    let n = g.norm();
    if n > 0.0 { g / n } else { Vector::x() }
}

pub fn project_local_point_elliptic_cylinder(p: &Vector, length: f64, a: f64, b: f64) -> SurfaceProjection {
    let inside_ellipse = (p.x / a).powi(2) + (p.y / b).powi(2) <= 1.0;
    let within_height = p.z >= 0.0 && p.z <= length;
    if inside_ellipse && within_height {
        // Case: inside the solid; nearest of the lateral face and the two caps.
        let (qx, qy) = closest_point_on_ellipse(a, b, p.x, p.y);
        let d_lateral = ((qx - p.x).powi(2) + (qy - p.y).powi(2)).sqrt();
        let d_base = p.z;
        let d_top = length - p.z;
        if d_lateral <= d_base.min(d_top) {
            SurfaceProjection { point: Vector::new(qx, qy, p.z), normal: lateral_normal(a, b, qx, qy), distance: d_lateral, is_inside: true }
        } else if d_base <= d_top {
            SurfaceProjection { point: Vector::new(p.x, p.y, 0.0), normal: -Vector::z(), distance: d_base, is_inside: true }
        } else {
            SurfaceProjection { point: Vector::new(p.x, p.y, length), normal: Vector::z(), distance: d_top, is_inside: true }
        }
    } else if inside_ellipse {
        // Case: above or below a cap.
        let z = p.z.clamp(0.0, length);
        let normal = if p.z > length { Vector::z() } else { -Vector::z() };
        SurfaceProjection { point: Vector::new(p.x, p.y, z), normal, distance: (p.z - z).abs(), is_inside: false }
    } else {
        // Case: outside the lateral face (beside it, or beyond a cap's rim).
        let (qx, qy) = closest_point_on_ellipse(a, b, p.x, p.y);
        let point = Vector::new(qx, qy, p.z.clamp(0.0, length));
        let diff = p - point;
        let distance = diff.norm();
        let normal = if distance > 1e-9 * (1.0 + a) { diff / distance } else { lateral_normal(a, b, qx, qy) };
        SurfaceProjection { point, normal, distance, is_inside: false }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn cases() {
        let p = project_local_point_elliptic_cylinder(&Vector::new(300.0, 0.0, 100.0), 500.0, 150.0, 100.0);
        assert!((p.point - Vector::new(150.0, 0.0, 100.0)).norm() < 1e-9);
        assert!((p.normal - Vector::x()).norm() < 1e-9);
        let p = project_local_point_elliptic_cylinder(&Vector::new(0.0, 0.0, 700.0), 500.0, 150.0, 100.0);
        assert!((p.distance - 200.0).abs() < 1e-9 && (p.normal - Vector::z()).norm() < 1e-12);
        let p = project_local_point_elliptic_cylinder(&Vector::new(0.0, 95.0, 250.0), 500.0, 150.0, 100.0);
        assert!(p.is_inside && (p.distance - 5.0).abs() < 1e-9);
        assert!((p.normal - Vector::y()).norm() < 1e-9);
    }
}
