//! Point to ellipsoid `(x/e0)^2 + (y/e1)^2 + (z/e2)^2 = 1` about a centre (the head of the
//! rounded body model), exact inside and out (D. Eberly, "Distance from a point to an ellipse,
//! an ellipsoid, or a hyperellipsoid", 2013).
//!
//! With the semi-axes sorted `e0 >= e1 >= e2` and the query folded into the first octant
//! `(y0, y1, y2)`, the nearest point is `x_i = e_i^2 y_i / (t + e_i^2)` where `t` is the root of
//! `F(t) = sum_i (e_i y_i / (t + e_i^2))^2 - 1` on `t > -e2^2` (`t < 0` inside). `F` is convex
//! and decreasing there and `t0 = max_i (e_i y_i - e_i^2)` lies left of the root, so Newton's
//! method on `1 / sqrt(F + 1) = 1` (a concave power mean of linear functions, as in
//! [`super::ellipse`]) climbs to it monotonically. Queries on a coordinate plane reduce to the
//! ellipse of the other two axes, except for points close enough to the smallest axis's plane,
//! whose nearest point leaves it. [`project_local_point_ellipsoid_gjk`] is the independent
//! reference (parry's GJK on the ellipsoid's support map, points outside only).

use parry3d_f64::shape::SupportMap;

use super::ellipse::closest_point_on_ellipse;
use super::support_map::project_local_point_support_map;
use super::SurfaceProjection;
use crate::math::{Point, Vector};

/// An axis-aligned ellipsoid in a part's local frame: `centre` and semi-axes `radii` (mm, > 0).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Ellipsoid {
    pub centre: Vector,
    pub radii: Vector,
}

impl SupportMap for Ellipsoid {
    fn local_support_point(&self, dir: &Vector) -> Point {
        // x = c + E^2 d / |E d| for E = diag(radii).
        let ed = dir.component_mul(&self.radii);
        let n = ed.norm();
        if n > 0.0 {
            Point::from(self.centre + ed.component_mul(&self.radii) / n)
        } else {
            Point::from(self.centre + Vector::new(self.radii.x, 0.0, 0.0))
        }
    }
}

/// Nearest point on the ellipsoid with sorted semi-axes `e[0] >= e[1] >= e[2] > 0` to `y` in
/// the first octant (`y[i] >= 0`).
fn closest_first_octant(e: [f64; 3], y: [f64; 3]) -> [f64; 3] {
    if y[2] > 0.0 {
        if y[1] > 0.0 {
            if y[0] > 0.0 {
                return closest_general(e, y);
            }
            // Case: on the plane x0 = 0: the ellipse (e1, e2).
            let (q1, q2) = closest_point_on_ellipse(e[1], e[2], y[1], y[2]);
            return [0.0, q1, q2];
        }
        if y[0] > 0.0 {
            // Case: on the plane x1 = 0: the ellipse (e0, e2).
            let (q0, q2) = closest_point_on_ellipse(e[0], e[2], y[0], y[2]);
            return [q0, 0.0, q2];
        }
        // Case: on the smallest axis.
        return [0.0, 0.0, e[2]];
    }
    // Case: on the plane of the two largest axes; close to the centre the nearest point leaves
    // it towards the smallest axis.
    let (d0, d1) = (e[0] * e[0] - e[2] * e[2], e[1] * e[1] - e[2] * e[2]);
    let (n0, n1) = (e[0] * y[0], e[1] * y[1]);
    if n0 < d0 && n1 < d1 {
        let (a, b) = (n0 / d0, n1 / d1);
        let discr = 1.0 - a * a - b * b;
        if discr > 0.0 {
            return [e[0] * a, e[1] * b, e[2] * discr.sqrt()];
        }
    }
    let (q0, q1) = closest_point_on_ellipse(e[0], e[1], y[0], y[1]);
    [q0, q1, 0.0]
}

/// The general case, every `y[i] > 0`: Newton from the left on `psi(t) = 1 / sqrt(F(t) + 1)`.
fn closest_general(e: [f64; 3], y: [f64; 3]) -> [f64; 3] {
    let e2 = [e[0] * e[0], e[1] * e[1], e[2] * e[2]];
    let mut t = (0..3).map(|i| e[i] * y[i] - e2[i]).fold(f64::NEG_INFINITY, f64::max);
    for _ in 0..64 {
        let inv = [1.0 / (t + e2[0]), 1.0 / (t + e2[1]), 1.0 / (t + e2[2])];
        let r = [e[0] * y[0] * inv[0], e[1] * y[1] * inv[1], e[2] * y[2] * inv[2]];
        let phi2 = r[0] * r[0] + r[1] * r[1] + r[2] * r[2];
        if phi2 <= 1.0 {
            break;
        }
        let phi = phi2.sqrt();
        let step = (phi - 1.0) * phi2 / (r[0] * r[0] * inv[0] + r[1] * r[1] * inv[1] + r[2] * r[2] * inv[2]);
        t += step;
        if step <= 1e-15 * (t.abs() + e2[2]) {
            break;
        }
    }
    [e2[0] * y[0] / (t + e2[0]), e2[1] * y[1] / (t + e2[1]), e2[2] * y[2] / (t + e2[2])]
}

/// Project `p_local` onto the surface of `ellipsoid` (all in the part's local frame).
pub fn project_local_point_ellipsoid(ellipsoid: &Ellipsoid, p_local: &Vector) -> SurfaceProjection {
    let v = p_local - ellipsoid.centre;
    let radii = [ellipsoid.radii.x, ellipsoid.radii.y, ellipsoid.radii.z];
    // Sort the axes by decreasing semi-axis (a stable order, so ties keep x, y, z).
    let mut order = [0usize, 1, 2];
    order.sort_by(|&i, &j| radii[j].total_cmp(&radii[i]));
    let e = [radii[order[0]], radii[order[1]], radii[order[2]]];
    // A coordinate within 1e-12 of an axis length of the centre's plane counts as on it: the root
    // finder's starting point t0 = e y - e^2 would round to the pole -e^2 (a division by zero).
    let fold = |k: usize| {
        let y = v[order[k]].abs();
        if y < 1e-12 * e[0] { 0.0 } else { y }
    };
    let y = [fold(0), fold(1), fold(2)];
    let q = closest_first_octant(e, y);
    let mut point = Vector::zeros();
    for k in 0..3 {
        point[order[k]] = q[k].copysign(v[order[k]]);
    }
    // The outward normal: the gradient of (x/e)^2 at the surface point.
    let g = Vector::new(point.x / (radii[0] * radii[0]), point.y / (radii[1] * radii[1]), point.z / (radii[2] * radii[2]));
    let normal = g / g.norm();
    let inside = (v.x / radii[0]).powi(2) + (v.y / radii[1]).powi(2) + (v.z / radii[2]).powi(2) < 1.0;
    let point = point + ellipsoid.centre;
    SurfaceProjection { point, normal, distance: (p_local - point).norm(), is_inside: inside }
}

/// As [`project_local_point_ellipsoid`] through parry's GJK (points outside only; `None`
/// inside). The reference of the tests.
pub fn project_local_point_ellipsoid_gjk(ellipsoid: &Ellipsoid, p_local: &Vector) -> Option<SurfaceProjection> {
    project_local_point_support_map(ellipsoid, p_local)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn on_surface(el: &Ellipsoid, x: &Vector) -> f64 {
        let v = (x - el.centre).component_div(&el.radii);
        v.norm() - 1.0
    }

    /// The nearest of a dense grid of surface points (latitude and longitude).
    fn brute(el: &Ellipsoid, p: &Vector) -> f64 {
        let n = 120;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            let th = std::f64::consts::PI * i as f64 / n as f64;
            for j in 0..2 * n {
                let ph = std::f64::consts::PI * j as f64 / n as f64;
                let x = el.centre + Vector::new(th.sin() * ph.cos(), th.sin() * ph.sin(), th.cos()).component_mul(&el.radii);
                best = best.min((x - p).norm());
            }
        }
        best
    }

    fn ellipsoid_strategy() -> impl Strategy<Value = Ellipsoid> {
        (prop::collection::vec(-50.0..50.0f64, 3), prop::collection::vec(20.0..150.0f64, 3))
            .prop_map(|(c, r)| Ellipsoid { centre: Vector::new(c[0], c[1], c[2]), radii: Vector::new(r[0], r[1], r[2]) })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn on_the_surface_and_no_farther_than_any_sample(el in ellipsoid_strategy(), q in prop::collection::vec(-300.0..300.0f64, 3)) {
            let p = Vector::new(q[0], q[1], q[2]);
            let got = project_local_point_ellipsoid(&el, &p);
            prop_assert!(on_surface(&el, &got.point).abs() < 1e-9, "{got:?}");
            prop_assert!((got.normal.norm() - 1.0).abs() < 1e-12);
            // The query lies on the normal line through the nearest point.
            let along = (p - got.point).dot(&got.normal);
            prop_assert!(((p - got.point) - got.normal * along).norm() < 1e-6 * (1.0 + got.distance));
            prop_assert_eq!(along < 0.0, got.is_inside && got.distance > 0.0);
            let b = brute(&el, &p);
            prop_assert!(got.distance <= b + 1e-9 && b - got.distance < 4.0, "{} vs brute {}", got.distance, b);
        }

        #[test]
        fn outside_equals_gjk(el in ellipsoid_strategy(), q in prop::collection::vec(-400.0..400.0f64, 3)) {
            let p = Vector::new(q[0], q[1], q[2]);
            let got = project_local_point_ellipsoid(&el, &p);
            prop_assume!(!got.is_inside && got.distance > 1.0);
            let r = project_local_point_ellipsoid_gjk(&el, &p).unwrap();
            prop_assert!((r.distance - got.distance).abs() < 1e-5 * (1.0 + got.distance), "{got:?} vs gjk {r:?}");
            prop_assert!((r.normal - got.normal).norm() < 2e-4, "{got:?} vs gjk {r:?}");
        }

        #[test]
        fn queries_a_hair_off_the_centre_planes(el in ellipsoid_strategy(), q in prop::collection::vec(-200.0..200.0f64, 3), tiny in 0usize..3) {
            // One coordinate a subnormal or a rounding error away from the centre: no NaN.
            let mut p = el.centre + Vector::new(q[0], q[1], q[2]);
            p[tiny] = el.centre[tiny] + [f64::MIN_POSITIVE, 1e-300, 1e-14][tiny];
            let got = project_local_point_ellipsoid(&el, &p);
            prop_assert!(got.distance.is_finite() && got.point.iter().all(|v| v.is_finite()));
            prop_assert!(on_surface(&el, &got.point).abs() < 1e-9);
        }

        #[test]
        fn points_on_the_coordinate_planes(el in ellipsoid_strategy(), q in prop::collection::vec(-200.0..200.0f64, 2), plane in 0usize..3) {
            // The folded cases: one coordinate exactly on the centre's plane.
            let mut p = el.centre;
            let others: Vec<usize> = (0..3).filter(|&k| k != plane).collect();
            p[others[0]] += q[0];
            p[others[1]] += q[1];
            let got = project_local_point_ellipsoid(&el, &p);
            prop_assert!(on_surface(&el, &got.point).abs() < 1e-9);
            let b = brute(&el, &p);
            prop_assert!(got.distance <= b + 1e-9 && b - got.distance < 4.0, "{} vs brute {}", got.distance, b);
        }
    }

    #[test]
    fn cases() {
        let el = Ellipsoid { centre: Vector::new(0.0, 0.0, 100.0), radii: Vector::new(80.0, 100.0, 120.0) };
        // Case: above the top, on the axis.
        let p = project_local_point_ellipsoid(&el, &Vector::new(0.0, 0.0, 300.0));
        assert!((p.point - Vector::new(0.0, 0.0, 220.0)).norm() < 1e-9 && (p.normal - Vector::z()).norm() < 1e-12);
        // Case: at the centre: the nearest surface is at the end of the shortest axis.
        let p = project_local_point_ellipsoid(&el, &Vector::new(0.0, 0.0, 100.0));
        assert!(p.is_inside && (p.distance - 80.0).abs() < 1e-9 && p.normal.x.abs() > 1.0 - 1e-12);
        // Case: a sphere: radial.
        let ball = Ellipsoid { centre: Vector::zeros(), radii: Vector::new(50.0, 50.0, 50.0) };
        let p = project_local_point_ellipsoid(&ball, &Vector::new(30.0, 40.0, 120.0));
        assert!((p.distance - (130.0 - 50.0)).abs() < 1e-9);
    }
}
