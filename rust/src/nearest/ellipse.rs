//! Nearest point on an ellipse `(x/a)^2 + (y/b)^2 = 1` (D. Eberly, "Distance from a point to an
//! ellipse, an ellipsoid, or a hyperellipsoid", 2013).
//!
//! The nearest point of a query `(x0, y0)` in the first quadrant is
//! `(a^2 x0 / (t + a^2), b^2 y0 / (t + b^2))` where `t` is the root of
//! `F(t) = (a x0 / (t + a^2))^2 + (b y0 / (t + b^2))^2 - 1` on `t > -b^2` (with `a >= b`).
//! `F` is convex and decreasing there; `t0 = max(a x0 - a^2, b y0 - b^2)` lies left of the
//! root (one term alone is >= 1), and Newton's method on `1 / sqrt(F + 1) = 1` (concave,
//! nearly linear) climbs from there to the root monotonically in a few steps.

/// Nearest point on the ellipse with semi-axes `a` (along x) and `b` (along y) to `(x, y)`.
pub fn closest_point_on_ellipse(a: f64, b: f64, x: f64, y: f64) -> (f64, f64) {
    if a >= b {
        let (qx, qy) = closest_first_quadrant(a, b, x.abs(), y.abs());
        (qx.copysign(x), qy.copysign(y))
    } else {
        let (qy, qx) = closest_first_quadrant(b, a, y.abs(), x.abs());
        (qx.copysign(x), qy.copysign(y))
    }
}

/// `a >= b > 0`, `x0, y0 >= 0`.
fn closest_first_quadrant(a: f64, b: f64, x0: f64, y0: f64) -> (f64, f64) {
    let a2 = a * a;
    let b2 = b * b;
    // A `y0` below the rounding of `b^2` (e.g. 1e-193) makes the start `t0 = b y0 - b^2` round
    // to `-b^2`, where `F` has its pole: Newton would return NaN. Such a point is on the major
    // axis to machine precision, and the axis case below is its limit.
    let t_start = (a * x0 - a2).max(b * y0 - b2);
    if y0 > 0.0 && t_start + b2 > 0.0 {
        if x0 > 0.0 {
            let mut t = t_start;
            for _ in 0..64 {
                // Two divisions per step instead of five: they dominate the cost.
                let ia = 1.0 / (t + a2);
                let ib = 1.0 / (t + b2);
                let ra = a * x0 * ia;
                let rb = b * y0 * ib;
                let phi2 = ra * ra + rb * rb;
                if phi2 <= 1.0 {
                    break;
                }
                // Newton on psi(t) = 1 / sqrt(F(t) + 1) = 1, not on F: psi is a power mean
                // (p = -2) of the linear (t + a^2) / (a x0), (t + b^2) / (b y0), hence concave
                // and nearly linear (exactly so for a circle), so Newton from the left still
                // climbs monotonically to the root but in a few steps instead of dozens.
                let phi = phi2.sqrt();
                let step = (phi - 1.0) * phi2 / (ra * ra * ia + rb * rb * ib);
                t += step;
                if step <= 1e-15 * (t.abs() + b2) {
                    break;
                }
            }
            (a2 * x0 / (t + a2), b2 * y0 / (t + b2))
        } else {
            // Case: on the minor axis.
            (0.0, b)
        }
    } else {
        // Case: on the major axis; inside the evolute the nearest point leaves the axis.
        let denom = a2 - b2;
        if a * x0 < denom {
            let xq = a2 * x0 / denom;
            let r = xq / a;
            (xq, b * (1.0 - r * r).max(0.0).sqrt())
        } else {
            (a, 0.0)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute(a: f64, b: f64, x: f64, y: f64) -> f64 {
        let n = 200_000;
        (0..n)
            .map(|k| {
                let t = k as f64 / n as f64 * std::f64::consts::TAU;
                ((a * t.cos() - x).powi(2) + (b * t.sin() - y).powi(2)).sqrt()
            })
            .fold(f64::INFINITY, f64::min)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn on_the_ellipse_and_no_farther_than_any_sample(a in 20.0..300.0f64, b in 20.0..300.0f64,
                                                         x in -600.0..600.0f64, y in -600.0..600.0f64) {
            let (qx, qy) = closest_point_on_ellipse(a, b, x, y);
            prop_assert!(((qx / a).powi(2) + (qy / b).powi(2) - 1.0).abs() < 1e-9);
            let d = ((qx - x).powi(2) + (qy - y).powi(2)).sqrt();
            prop_assert!(d <= brute(a, b, x, y) + 1e-6);
        }
    }

    #[test]
    fn a_point_a_rounding_error_off_the_major_axis_is_the_axis_case() {
        // Inside the evolute, y0 = 1e-193: the nearest point leaves the axis (finite, on the
        // ellipse), exactly as for y0 = 0.
        for (a, b) in [(150.0, 100.0), (125.0, 90.0)] {
            let (qx, qy) = closest_point_on_ellipse(a, b, 10.0, 1e-193);
            assert_eq!((qx, qy), closest_point_on_ellipse(a, b, 10.0, 0.0));
            assert!(((qx / a).powi(2) + (qy / b).powi(2) - 1.0).abs() < 1e-12);
            let (_, qy) = closest_point_on_ellipse(a, b, 10.0, -1e-193);
            assert!(qy < 0.0);
        }
    }

    #[test]
    fn axis_cases() {
        assert_eq!(closest_point_on_ellipse(150.0, 100.0, 0.0, 0.0), (0.0, 100.0));
        assert_eq!(closest_point_on_ellipse(150.0, 100.0, 400.0, 0.0), (150.0, 0.0));
        let (qx, qy) = closest_point_on_ellipse(150.0, 100.0, 10.0, 0.0);
        assert!(qx > 10.0 && qy > 0.0);
    }
}
