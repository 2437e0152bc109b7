//! Point to tapered slab: a rounded, tapering block (the torso's pelvis, abdomen and chest parts
//! of the rounded body model).
//!
//! The solid is `K + B(r)`, the Minkowski sum of a core `K` and a ball of radius `r`, with the
//! core a trapezoidal prism in the part's local frame: heights `z0 <= z <= z1`, half-width
//! `|x| <= w0 + (w1 - w0) (z - z0) / (z1 - z0)`, depth `|y - cy| <= t`. Its horizontal sections
//! are rounded rectangles `2 (w + r)` wide and `2 (t + r)` deep whose width tapers linearly
//! with height, its top and bottom rounded with the same `r`.
//!
//! Outside the core, the nearest surface point lies `r` from the core's nearest point along
//! the line to the query; the core is a product of a trapezoid in (x, z) and an interval in y,
//! so its nearest point is the pair of the two nearest points. Inside the core the nearest
//! surface point is `r` beyond the core's nearest face. [`project_local_point_tapered_slab_gjk`]
//! is the independent reference (parry's GJK on the support map, points outside only).

use parry3d_f64::shape::SupportMap;

use super::support_map::project_local_point_support_map;
use super::SurfaceProjection;
use crate::math::{Point, Vector};

/// A tapered slab (see the module docs); lengths in mm, `w0, w1, t >= 0`, `z1 > z0`, `r > 0`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct TaperedSlab {
    pub z0: f64,
    pub z1: f64,
    pub w0: f64,
    pub w1: f64,
    pub cy: f64,
    pub t: f64,
    pub r: f64,
}

/// The trapezoid's corners in (x, z), counter-clockwise: bottom right, top right, top left,
/// bottom left.
#[inline]
fn corners(s: &TaperedSlab) -> [(f64, f64); 4] {
    [(s.w0, s.z0), (s.w1, s.z1), (-s.w1, s.z1), (-s.w0, s.z0)]
}

/// Nearest point of the trapezoid (in x, z) to `(x, z)`, and whether `(x, z)` lies inside;
/// inside, also the distance to its boundary and that edge's outward unit normal.
#[inline]
fn trapezoid(s: &TaperedSlab, x: f64, z: f64) -> ((f64, f64), bool, f64, (f64, f64)) {
    let c = corners(s);
    let mut inside = true;
    let mut best = (x, z);
    let mut best_d2 = f64::INFINITY;
    let mut edge_d = f64::INFINITY;
    let mut edge_n = (0.0, -1.0);
    for i in 0..4 {
        let (ax, az) = c[i];
        let (bx, bz) = c[(i + 1) % 4];
        let (dx, dz) = (bx - ax, bz - az);
        let len2 = dx * dx + dz * dz;
        // Outward normal of a counter-clockwise edge, and the signed distance to its line. The
        // top and bottom edges are horizontal by construction, so their normals stay defined
        // when they shrink to a point (a half-width of 0).
        let n = match i {
            1 => (0.0, 1.0),
            3 => (0.0, -1.0),
            _ => {
                let len = len2.sqrt();
                (dz / len, -dx / len)
            }
        };
        let signed = (x - ax) * n.0 + (z - az) * n.1;
        // (A query within rounding of an edge counts as on the trapezoid: outside, the core's
        // nearest point would be the query itself and the direction to it undefined.)
        if signed > 1e-9 * (1.0 + x.abs() + z.abs()) {
            inside = false;
        }
        if -signed < edge_d {
            edge_d = -signed;
            edge_n = n;
        }
        let u = if len2 > 0.0 { (((x - ax) * dx + (z - az) * dz) / len2).clamp(0.0, 1.0) } else { 0.0 };
        let q = (ax + u * dx, az + u * dz);
        let d2 = (x - q.0).powi(2) + (z - q.1).powi(2);
        if d2 < best_d2 {
            best_d2 = d2;
            best = q;
        }
    }
    if inside {
        ((x, z), true, edge_d, edge_n)
    } else {
        (best, false, 0.0, edge_n)
    }
}

impl SupportMap for TaperedSlab {
    fn local_support_point(&self, dir: &Vector) -> Point {
        let n = dir.norm();
        let u = if n > 0.0 { dir / n } else { Vector::x() };
        let (mut vx, mut vz) = corners(self)[0];
        for &(cx, cz) in &corners(self)[1..] {
            if cx * u.x + cz * u.z > vx * u.x + vz * u.z {
                (vx, vz) = (cx, cz);
            }
        }
        let vy = self.cy + if u.y >= 0.0 { self.t } else { -self.t };
        Point::new(vx, vy, vz) + u * self.r
    }
}

/// Project `p_local` onto the surface of `slab` (all in the part's local frame).
#[inline]
pub fn project_local_point_tapered_slab(slab: &TaperedSlab, p_local: &Vector) -> SurfaceProjection {
    let p = p_local;
    let ((kx, kz), in_plane, edge_d, (nx, nz)) = trapezoid(slab, p.x, p.z);
    let dy = p.y - slab.cy;
    if in_plane && dy.abs() <= slab.t {
        // Case: inside the core: out through its nearest face, then r further.
        let to_face = slab.t - dy.abs();
        if to_face < edge_d {
            let side = if dy >= 0.0 { 1.0 } else { -1.0 };
            let normal = Vector::new(0.0, side, 0.0);
            let point = Vector::new(p.x, slab.cy + side * (slab.t + slab.r), p.z);
            return SurfaceProjection { point, normal, distance: to_face + slab.r, is_inside: true };
        }
        let normal = Vector::new(nx, 0.0, nz);
        let point = p + normal * (edge_d + slab.r);
        return SurfaceProjection { point, normal, distance: edge_d + slab.r, is_inside: true };
    }
    // Case: outside the core: the core's nearest point is the pair of the trapezoid's and the
    // interval's, the surface r beyond it towards the query.
    let k = Vector::new(kx, slab.cy + dy.clamp(-slab.t, slab.t), kz);
    let diff = p - k;
    let dd = diff.norm();
    let normal = if dd > 0.0 { diff / dd } else { Vector::new(nx, 0.0, nz) };
    SurfaceProjection { point: k + normal * slab.r, normal, distance: (dd - slab.r).abs(), is_inside: dd < slab.r }
}

/// As [`project_local_point_tapered_slab`] through parry's GJK (points outside only; `None`
/// inside). The reference of the tests.
pub fn project_local_point_tapered_slab_gjk(slab: &TaperedSlab, p_local: &Vector) -> Option<SurfaceProjection> {
    project_local_point_support_map(slab, p_local)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn slab_strategy() -> impl Strategy<Value = TaperedSlab> {
        (-100.0..100.0f64, 20.0..400.0f64, 0.0..150.0f64, 0.0..150.0f64, -30.0..30.0f64, 0.0..60.0f64, 10.0..80.0f64)
            .prop_map(|(z0, h, w0, w1, cy, t, r)| TaperedSlab { z0, z1: z0 + h, w0, w1, cy, t, r })
    }

    /// The solid's signed distance by brute force: the distance to the core by dense sampling
    /// of the core's boundary, minus r (exact outside the core, a bound inside).
    fn core_distance(s: &TaperedSlab, p: &Vector) -> f64 {
        let n = 100;
        let mut best = f64::INFINITY;
        for i in 0..=n {
            let z = s.z0 + (s.z1 - s.z0) * i as f64 / n as f64;
            let w = s.w0 + (s.w1 - s.w0) * i as f64 / n as f64;
            for j in 0..=n {
                let x = -w + 2.0 * w * j as f64 / n as f64;
                let y = s.cy + (p.y - s.cy).clamp(-s.t, s.t);
                best = best.min((p - Vector::new(x, y, z)).norm());
            }
        }
        best
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn outside_equals_gjk_and_brute_force(slab in slab_strategy(), q in prop::collection::vec(-400.0..400.0f64, 3)) {
            let p = Vector::new(q[0], q[1], q[2]);
            let got = project_local_point_tapered_slab(&slab, &p);
            prop_assert!(((got.point - p).norm() - got.distance).abs() < 1e-9);
            prop_assert!((got.normal.norm() - 1.0).abs() < 1e-12);
            if !got.is_inside {
                // The grid's spacing bounds its error: at most 4 mm.
                let brute = core_distance(&slab, &p) - slab.r;
                prop_assert!(got.distance <= brute + 1e-9 && brute - got.distance < 4.0, "{got:?} vs brute {brute}");
                if got.distance > 1.0 {
                    let r = project_local_point_tapered_slab_gjk(&slab, &p).unwrap();
                    prop_assert!((r.distance - got.distance).abs() < 1e-5 * (1.0 + got.distance), "{got:?} vs gjk {r:?}");
                    prop_assert!((r.point - got.point).norm() < 1e-2 + 2e-4 * got.distance, "{got:?} vs gjk {r:?}");
                }
            }
        }

        #[test]
        fn the_point_is_on_the_surface_and_the_normal_outward(slab in slab_strategy(), q in prop::collection::vec(-300.0..300.0f64, 3), on_core: bool) {
            // Half the queries on the core's boundary corner or centre line (degenerate directions).
            let p = if on_core { Vector::new(q[0].signum() * slab.w0, slab.cy, slab.z0) } else { Vector::new(q[0], q[1], q[2]) };
            let got = project_local_point_tapered_slab(&slab, &p);
            // The returned point is r from the core (on the surface); a step along the normal
            // leaves the solid by that step; the query's own projection of the surface point is itself.
            let back = project_local_point_tapered_slab(&slab, &got.point);
            prop_assert!(back.distance < 1e-7, "{got:?} -> {back:?}");
            let out = project_local_point_tapered_slab(&slab, &(got.point + got.normal * 2.0));
            prop_assert!(!out.is_inside && (out.distance - 2.0).abs() < 1e-7, "{got:?} -> {out:?}");
            if got.is_inside {
                // Inside: the surface point reached is no farther than the y faces' or the
                // trapezoid's edges', and the step in along -normal stays inside.
                let inward = project_local_point_tapered_slab(&slab, &(got.point - got.normal * got.distance.min(1.0)));
                prop_assert!(inward.is_inside || inward.distance < 1e-7);
                let y_face = slab.t + slab.r - (p.y - slab.cy).abs();
                prop_assert!(got.distance <= y_face + 1e-9);
            }
        }
    }

    #[test]
    fn cases() {
        let slab = TaperedSlab { z0: 0.0, z1: 300.0, w0: 100.0, w1: 150.0, cy: 0.0, t: 40.0, r: 60.0 };
        // Case: in front of the middle: the flat front face at y = t + r.
        let p = project_local_point_tapered_slab(&slab, &Vector::new(0.0, 300.0, 150.0));
        assert!((p.point - Vector::new(0.0, 100.0, 150.0)).norm() < 1e-9 && (p.normal - Vector::y()).norm() < 1e-12);
        // Case: beside it at mid-height: the side widens upwards, so its normal tilts down.
        let p = project_local_point_tapered_slab(&slab, &Vector::new(500.0, 0.0, 150.0));
        assert!(p.normal.x > 0.98 && p.normal.z < 0.0 && !p.is_inside);
        // Case: at the centre: the nearest surface is the front or back face, t + r away.
        let p = project_local_point_tapered_slab(&slab, &Vector::new(0.0, 0.0, 150.0));
        assert!(p.is_inside && (p.distance - 100.0).abs() < 1e-9);
        // Case: inside near the bottom: out through the rounded bottom.
        let p = project_local_point_tapered_slab(&slab, &Vector::new(0.0, 0.0, 10.0));
        assert!(p.is_inside && (p.distance - 70.0).abs() < 1e-9 && (p.normal + Vector::z()).norm() < 1e-12);
        // Case: below a bottom corner: the rounded edge, a sphere around the corner.
        let p = project_local_point_tapered_slab(&slab, &Vector::new(200.0, 100.0, -100.0));
        let corner = Vector::new(100.0, 40.0, 0.0);
        assert!(((Vector::new(200.0, 100.0, -100.0) - corner).norm() - 60.0 - p.distance).abs() < 1e-9);
    }
}
