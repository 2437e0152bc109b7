//! Point to limb cylinder (flat caps).
//!
//! A limb's cylinder has its base at the local origin and runs along local -z (arms, legs) or
//! +z (head) for `length`. [`project_local_point_cylinder`] is the closed form used in the hot
//! loop; [`project_local_point_cylinder_parry`] goes through parry's `Cylinder` (centred at the
//! origin along +y, so the local point is first mapped into parry's frame by a fixed proper
//! rotation and shift) and is kept as the independent check the tests compare against.

use parry3d_f64::query::PointQuery;
use parry3d_f64::shape::Cylinder;

use super::SurfaceProjection;
use crate::math::{Point, Vector};

/// Project `p_local` onto the surface of a cylinder of `radius` whose axis runs from the origin
/// to `(0, 0, -length)` (`down = true`) or `(0, 0, +length)`.
#[inline]
pub fn project_local_point_cylinder(p_local: &Vector, length: f64, radius: f64, down: bool) -> SurfaceProjection {
    let sign = if down { -1.0 } else { 1.0 };
    // Axial coordinate from the base and distance from the axis.
    let h = sign * p_local.z;
    let r_p = (p_local.x * p_local.x + p_local.y * p_local.y).sqrt();
    let radial = if r_p > 0.0 { Vector::new(p_local.x / r_p, p_local.y / r_p, 0.0) } else { Vector::new(1.0, 0.0, 0.0) };
    let within_height = (0.0..=length).contains(&h);
    if within_height && r_p <= radius {
        // Case: inside (or on) the solid; the nearest of the lateral face and the two caps.
        let to_lateral = radius - r_p;
        let to_base = h;
        let to_far = length - h;
        let (point, normal, distance) = if to_lateral <= to_base.min(to_far) {
            (Vector::new(radial.x * radius, radial.y * radius, p_local.z), radial, to_lateral)
        } else if to_far < to_base {
            (Vector::new(p_local.x, p_local.y, sign * length), Vector::new(0.0, 0.0, sign), to_far)
        } else {
            (Vector::new(p_local.x, p_local.y, 0.0), Vector::new(0.0, 0.0, -sign), to_base)
        };
        return SurfaceProjection { point, normal, distance, is_inside: true };
    }
    if within_height {
        // Case: beside the lateral face (the most common one): the distance is the radial
        // excess and the normal the radial direction, no second square root.
        let point = Vector::new(radial.x * radius, radial.y * radius, p_local.z);
        return SurfaceProjection { point, normal: radial, distance: r_p - radius, is_inside: false };
    }
    // Case: beyond a cap; clamp the height to the cylinder and the radius to the lateral face.
    let hc = h.clamp(0.0, length);
    let point = if r_p <= radius {
        Vector::new(p_local.x, p_local.y, sign * hc)
    } else {
        Vector::new(radial.x * radius, radial.y * radius, sign * hc)
    };
    let diff = p_local - point;
    let distance = diff.norm();
    let normal = if distance > 1e-9 * (1.0 + radius) {
        // The gradient of the distance field, which on a face is the face normal.
        diff / distance
    } else if !within_height {
        Vector::new(0.0, 0.0, if h > length { sign } else { -sign })
    } else {
        radial
    };
    SurfaceProjection { point, normal, distance, is_inside: false }
}

/// As [`project_local_point_cylinder`], through parry's `Cylinder` (the reference in tests).
pub fn project_local_point_cylinder_parry(p_local: &Vector, length: f64, radius: f64, down: bool) -> SurfaceProjection {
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
    use proptest::prelude::*;

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(512))]
        #[test]
        fn closed_form_equals_parry(x in -150.0..150.0f64, y in -150.0..150.0f64, z in -400.0..400.0f64,
                                    length in 50.0..300.0f64, radius in 10.0..80.0f64, down: bool) {
            let p = Vector::new(x, y, z);
            let a = project_local_point_cylinder(&p, length, radius, down);
            let b = project_local_point_cylinder_parry(&p, length, radius, down);
            prop_assert!((a.distance - b.distance).abs() < 1e-9);
            prop_assert_eq!(a.is_inside, b.is_inside);
            // Away from ties between two faces, the same point and normal.
            let h = if down { -z } else { z };
            let r = (x * x + y * y).sqrt();
            let gaps = [(radius - r).abs(), h.abs(), (length - h).abs()];
            let tie = a.is_inside && {
                let mut g = gaps;
                g.sort_by(f64::total_cmp);
                g[1] - g[0] < 1e-6
            };
            if !tie {
                prop_assert!((a.point - b.point).norm() < 1e-9, "{:?} vs {:?}", a, b);
                prop_assert!((a.normal - b.normal).norm() < 1e-9, "{:?} vs {:?}", a, b);
            }
        }
    }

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
