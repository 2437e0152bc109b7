//! Point to round cone: a tapered capsule, the convex hull of two spheres of different radii
//! (limbs, neck, hands and feet of the rounded body model).
//!
//! In the half-plane through the axis and the query, the surface is two circle arcs joined by
//! the segment tangent to both; the tangent's unit normal `n = (sin t, cos t)` (axial, radial)
//! has `sin t = (r_a - r_b) / l`. The coordinate of the query along the tangent's direction
//! `d = (cos t, -sin t)` picks the piece: below 0 the sphere at `a`, above `l cos t` the sphere
//! at `b`, else the tangent (the distance field of I. Quilez's round cone, exact inside and
//! out, iquilezles.org/articles/distfunctions). When one sphere holds the other
//! (`l <= |r_a - r_b|`) the solid is that sphere. [`project_local_point_round_cone_gjk`] goes
//! through parry's GJK on the cone's support map instead, the independent check of the tests
//! (points outside only: GJK reports an intersection for points inside).

use parry3d_f64::shape::SupportMap;

use super::support_map::project_local_point_support_map;
use super::SurfaceProjection;
use crate::math::{Point, Vector};

/// A round cone in a part's local frame: sphere centres `a`, `b` (mm) and radii `ra`, `rb`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundCone {
    pub a: Vector,
    pub b: Vector,
    pub ra: f64,
    pub rb: f64,
}

impl RoundCone {
    pub fn new(a: Vector, b: Vector, ra: f64, rb: f64) -> Self {
        Self { a, b, ra, rb }
    }

    /// The largest distance of the surface from the segment `a b` (its bounding radius).
    #[inline]
    pub fn max_radius(&self) -> f64 {
        self.ra.max(self.rb)
    }
}

impl SupportMap for RoundCone {
    fn local_support_point(&self, dir: &Vector) -> Point {
        let n = dir.norm();
        let u = if n > 0.0 { dir / n } else { Vector::x() };
        let pa = self.a + u * self.ra;
        let pb = self.b + u * self.rb;
        Point::from(if pa.dot(&u) >= pb.dot(&u) { pa } else { pb })
    }
}

/// A unit vector orthogonal to unit `u`.
#[inline]
fn any_orthogonal(u: &Vector) -> Vector {
    let t = if u.x.abs() < 0.9 { Vector::x() } else { Vector::y() };
    let v = t - u * u.dot(&t);
    v / v.norm()
}

/// The projection onto a sphere's surface (centre `c`, radius `r`); `fallback` is the normal
/// used when the query is at the centre.
#[inline]
fn onto_sphere(p: &Vector, c: &Vector, r: f64, fallback: &Vector) -> SurfaceProjection {
    let v = p - c;
    let n = v.norm();
    let normal = if n > 1e-12 * (1.0 + r) { v / n } else { *fallback };
    SurfaceProjection { point: c + normal * r, normal, distance: (n - r).abs(), is_inside: n < r }
}

/// Project `p_local` onto the surface of `cone` (all in the part's local frame).
#[inline]
pub fn project_local_point_round_cone(cone: &RoundCone, p_local: &Vector) -> SurfaceProjection {
    let ab = cone.b - cone.a;
    let l = ab.norm();
    let dr = cone.ra - cone.rb;
    // Case: one sphere holds the other (or the two coincide): the solid is the larger sphere.
    if l <= dr.abs() {
        let (c, r) = if cone.ra >= cone.rb { (cone.a, cone.ra) } else { (cone.b, cone.rb) };
        let fallback = if l > 0.0 { ab / l } else { Vector::z() };
        return onto_sphere(p_local, &c, r, &fallback);
    }
    let u = ab / l;
    let ap = p_local - cone.a;
    let h = ap.dot(&u);
    let q = ap - u * h;
    let rho = q.norm();
    let e = if rho > 1e-12 * (1.0 + l) { q / rho } else { any_orthogonal(&u) };
    let sin_t = dr / l;
    let cos_t = (1.0 - sin_t * sin_t).sqrt();
    // Coordinate along the tangent line's direction d = (cos t, -sin t), from a's tangent point.
    let s = h * cos_t - rho * sin_t;
    if s < 0.0 {
        // Case: the sphere at a.
        onto_sphere(p_local, &cone.a, cone.ra, &(-u))
    } else if s > l * cos_t {
        // Case: the sphere at b.
        onto_sphere(p_local, &cone.b, cone.rb, &u)
    } else {
        // Case: the lateral (conical) face; signed distance to the tangent line c.n - ra.
        let normal = u * sin_t + e * cos_t;
        let signed = h * sin_t + rho * cos_t - cone.ra;
        SurfaceProjection { point: p_local - normal * signed, normal, distance: signed.abs(), is_inside: signed < 0.0 }
    }
}

/// As [`project_local_point_round_cone`] through parry's GJK (points outside the solid only;
/// `None` inside). The reference of the tests.
pub fn project_local_point_round_cone_gjk(cone: &RoundCone, p_local: &Vector) -> Option<SurfaceProjection> {
    project_local_point_support_map(cone, p_local)
}

#[cfg(test)]
mod tests {
    use super::*;
    use parry3d_f64::query::PointQuery;
    use parry3d_f64::shape::Capsule;
    use proptest::prelude::*;

    /// The distance from `p` to the cone's surface by brute force: every sphere swept from
    /// (a, ra) to (b, rb) gives a bound outside; inside, the nearest of many surface samples.
    fn swept_distance(cone: &RoundCone, p: &Vector) -> f64 {
        let n = 1500;
        (0..=n)
            .map(|k| {
                let s = k as f64 / n as f64;
                let c = cone.a + (cone.b - cone.a) * s;
                (p - c).norm() - (cone.ra + (cone.rb - cone.ra) * s)
            })
            .fold(f64::INFINITY, f64::min)
    }

    fn cone_strategy() -> impl Strategy<Value = RoundCone> {
        (prop::collection::vec(-200.0..200.0f64, 6), 5.0..90.0f64, 5.0..90.0f64)
            .prop_map(|(v, ra, rb)| RoundCone::new(Vector::new(v[0], v[1], v[2]), Vector::new(v[3], v[4], v[5]), ra, rb))
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(96))]
        #[test]
        fn outside_equals_gjk_and_the_swept_spheres(cone in cone_strategy(), q in prop::collection::vec(-400.0..400.0f64, 3)) {
            let p = Vector::new(q[0], q[1], q[2]);
            let got = project_local_point_round_cone(&cone, &p);
            let swept = swept_distance(&cone, &p);
            if !got.is_inside {
                // Outside, the distance field of a union of spheres is exact.
                prop_assert!((got.distance - swept).abs() < 1e-2 + 1e-6 * got.distance, "{got:?} vs swept {swept}");
                if got.distance > 1.0 {
                    let r = project_local_point_round_cone_gjk(&cone, &p).unwrap();
                    // GJK on a curved support map converges to a relative 1e-8 or so in the
                    // distance; its point is a little looser.
                    prop_assert!((r.distance - got.distance).abs() < 1e-5 * (1.0 + got.distance), "{got:?} vs gjk {r:?}");
                    prop_assert!((r.point - got.point).norm() < 1e-2 + 2e-4 * got.distance, "{got:?} vs gjk {r:?}");
                    prop_assert!((r.normal - got.normal).norm() < 2e-4);
                }
            } else {
                prop_assert!(swept < 1e-9);
            }
        }

        #[test]
        fn the_point_is_on_the_surface_and_the_normal_outward(cone in cone_strategy(), q in prop::collection::vec(-300.0..300.0f64, 3)) {
            let p = Vector::new(q[0], q[1], q[2]);
            let got = project_local_point_round_cone(&cone, &p);
            // On the surface: the swept-sphere field vanishes there, and is positive just outside.
            prop_assert!(swept_distance(&cone, &got.point).abs() < 1e-2);
            prop_assert!(swept_distance(&cone, &(got.point + got.normal * 2.0)) > 1.9);
            prop_assert!(((got.point - p).norm() - got.distance).abs() < 1e-9);
            prop_assert!((got.normal.norm() - 1.0).abs() < 1e-12);
            // Inside, no sampled surface point is nearer than the returned one.
            if got.is_inside {
                // (Sphere samples the coarse check lets through lie at most ~0.05 mm inside.)
                let samples = surface_samples(&cone, 32);
                let nearest = samples.iter().map(|s| (s - p).norm()).fold(f64::INFINITY, f64::min);
                prop_assert!(got.distance <= nearest + 0.1, "{} > {}", got.distance, nearest);
                prop_assert!(nearest - got.distance < 15.0, "the samples are {nearest} away, the projection {}", got.distance);
            }
        }

        #[test]
        fn equal_radii_equal_parrys_capsule(a in prop::collection::vec(-200.0..200.0f64, 3), b in prop::collection::vec(-200.0..200.0f64, 3),
                                            r in 5.0..80.0f64, q in prop::collection::vec(-400.0..400.0f64, 3)) {
            let (a, b) = (Vector::new(a[0], a[1], a[2]), Vector::new(b[0], b[1], b[2]));
            prop_assume!((b - a).norm() > 1.0);
            let p = Vector::new(q[0], q[1], q[2]);
            let got = project_local_point_round_cone(&RoundCone::new(a, b, r, r), &p);
            let capsule = Capsule::new(Point::from(a), Point::from(b), r);
            let reference = capsule.project_local_point(&Point::from(p), false);
            prop_assert_eq!(got.is_inside, reference.is_inside);
            prop_assert!((got.point - reference.point.coords).norm() < 1e-9);
        }
    }

    /// Points on the surface: on both spheres where the other part does not cover them, and on
    /// the lateral face's tangent lines.
    fn surface_samples(cone: &RoundCone, n: usize) -> Vec<Vector> {
        let coarse = |x: &Vector| {
            (0..=200)
                .map(|k| {
                    let s = k as f64 / 200.0;
                    (x - (cone.a + (cone.b - cone.a) * s)).norm() - (cone.ra + (cone.rb - cone.ra) * s)
                })
                .fold(f64::INFINITY, f64::min)
        };
        let ab = cone.b - cone.a;
        let l = ab.norm();
        let u = if l > 0.0 { ab / l } else { Vector::z() };
        let e1 = any_orthogonal(&u);
        let e2 = u.cross(&e1);
        let mut out = Vec::new();
        for j in 0..n {
            let az = std::f64::consts::TAU * j as f64 / n as f64;
            let e = e1 * az.cos() + e2 * az.sin();
            for i in 0..=n {
                let polar = std::f64::consts::PI * i as f64 / n as f64;
                let dir = u * polar.cos() + e * polar.sin();
                for (c, r) in [(cone.a, cone.ra), (cone.b, cone.rb)] {
                    let x = c + dir * r;
                    if coarse(&x) > -1e-6 {
                        out.push(x);
                    }
                }
            }
            if l > (cone.ra - cone.rb).abs() {
                let sin_t = (cone.ra - cone.rb) / l;
                let normal = u * sin_t + e * (1.0 - sin_t * sin_t).sqrt();
                let (pa, pb) = (cone.a + normal * cone.ra, cone.b + normal * cone.rb);
                out.extend((0..=n).map(|k| pa + (pb - pa) * (k as f64 / n as f64)));
            }
        }
        out
    }

    #[test]
    fn cases() {
        let cone = RoundCone::new(Vector::zeros(), Vector::new(0.0, 0.0, -300.0), 50.0, 30.0);
        // Case: beside the lateral face, halfway down: the taper (thinner downwards) tilts the normal down.
        let p = project_local_point_round_cone(&cone, &Vector::new(200.0, 0.0, -150.0));
        assert!(!p.is_inside && p.normal.x > 0.99 && p.normal.z < 0.0);
        // Case: beyond the thin end, on the axis.
        let p = project_local_point_round_cone(&cone, &Vector::new(0.0, 0.0, -400.0));
        assert!((p.point - Vector::new(0.0, 0.0, -330.0)).norm() < 1e-9 && (p.normal + Vector::z()).norm() < 1e-12);
        // Case: inside, on the axis near the thick end: the nearest surface is its sphere.
        let p = project_local_point_round_cone(&cone, &Vector::new(0.0, 0.0, 10.0));
        assert!(p.is_inside && (p.distance - 40.0).abs() < 1e-9);
        // Case: the thin sphere inside the thick one: a sphere.
        let ball = RoundCone::new(Vector::zeros(), Vector::new(0.0, 0.0, 10.0), 50.0, 20.0);
        let p = project_local_point_round_cone(&ball, &Vector::new(0.0, 100.0, 0.0));
        assert!((p.distance - 50.0).abs() < 1e-9);
        // Case: on the axis between the centres (the radial direction is undefined): any side.
        let p = project_local_point_round_cone(&cone, &Vector::new(0.0, 0.0, -150.0));
        assert!(p.is_inside && (p.normal.z.abs() - 20.0 / 300.0).abs() < 1e-9 && p.distance > 0.0);
    }
}
