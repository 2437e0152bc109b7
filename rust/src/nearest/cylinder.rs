//! Point to limb cylinder (flat caps), through parry's `Cylinder`.
//!
//! A limb's cylinder has its base at the local origin and runs along local -z (arms, legs) or
//! +z (head) for `length`. parry's cylinder is centred at the origin along +y, so the local point
//! is first mapped into parry's frame by a fixed proper rotation and shift.

use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Cylinder;

use super::SurfaceProjection;
use crate::math::{Point, Vector};

/// Project `p_local` onto the surface of a cylinder of `radius` whose axis runs from the origin
/// to `(0, 0, -length)` (`down = true`) or `(0, 0, +length)`.
pub fn project_local_point_cylinder(p_local: &Vector, length: f64, radius: f64, down: bool) -> SurfaceProjection {
    let half = 0.5 * length;
    // Axial coordinate h in [0, length] from the base, and the map to parry's frame:
    // down: (x, y, z) -> (x, -z - L/2, y); up: (x, y, z) -> (x, z - L/2, -y). Both have det +1.
    let (h, pq) = if down {
        (-p_local.z, Point::new(p_local.x, -p_local.z - half, p_local.y))
    } else {
        (p_local.z, Point::new(p_local.x, p_local.z - half, -p_local.y))
    };
    let proj = Cylinder::new(half, radius).project_local_point(&pq, false);
    let q = proj.point;
    let to_local = |v: &Vector| if down { Vector::new(v.x, v.z, -v.y - half) } else { Vector::new(v.x, -v.z, v.y + half) };
    let point = to_local(&q.coords);
    let distance = (pq - q).norm();
    let axial = |up: bool| -> Vector {
        // Outward normal of a cap: the base cap faces back along the axis, the far cap along it.
        let along = if down { -1.0 } else { 1.0 };
        Vector::new(0.0, 0.0, if up { along } else { -along })
    };
    let radial = |x: f64, y: f64| -> Option<Vector> {
        let r = (x * x + y * y).sqrt();
        (r > 0.0).then(|| Vector::new(x / r, y / r, 0.0))
    };
    let normal = if !proj.is_inside && distance > 1e-9 * (1.0 + radius) {
        // Outside: the gradient of the distance field, which on a face is the face normal.
        (p_local - point) / distance
    } else {
        // On or inside the surface: the normal of the face the point was projected to.
        let r_p = (p_local.x * p_local.x + p_local.y * p_local.y).sqrt();
        let to_lateral = (radius - r_p).abs();
        let to_base = h.abs();
        let to_far = (length - h).abs();
        if to_lateral <= to_base.min(to_far) {
            radial(p_local.x, p_local.y).unwrap_or(Vector::new(1.0, 0.0, 0.0))
        } else {
            axial(to_far < to_base)
        }
    };
    SurfaceProjection { point, normal, distance, is_inside: proj.is_inside }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn lateral_cap_and_inside_cases() {
        // Case: beside the lateral face.
        let p = project_local_point_cylinder(&Vector::new(100.0, 0.0, -50.0), 200.0, 40.0, true);
        assert!((p.point - Vector::new(40.0, 0.0, -50.0)).norm() < 1e-9);
        assert!((p.normal - Vector::x()).norm() < 1e-9);
        assert!((p.distance - 60.0).abs() < 1e-9 && !p.is_inside);
        // Case: beyond the far cap of a hanging limb.
        let p = project_local_point_cylinder(&Vector::new(10.0, 5.0, -230.0), 200.0, 40.0, true);
        assert!((p.point - Vector::new(10.0, 5.0, -200.0)).norm() < 1e-9);
        assert!((p.normal + Vector::z()).norm() < 1e-9);
        // Case: inside, nearest to the lateral face.
        let p = project_local_point_cylinder(&Vector::new(0.0, 35.0, 80.0), 200.0, 40.0, false);
        assert!(p.is_inside && (p.distance - 5.0).abs() < 1e-9);
        assert!((p.normal - Vector::y()).norm() < 1e-9);
        // Case: inside, nearest to the base cap of an upward part.
        let p = project_local_point_cylinder(&Vector::new(0.0, 0.0, 3.0), 200.0, 40.0, false);
        assert!((p.distance - 3.0).abs() < 1e-9 && (p.normal + Vector::z()).norm() < 1e-9);
    }
}
