//! The plain scalar twin of the nearest-point pass ([`super::body`]): every point against every
//! part (to the part's frame, project, keep the nearest, ties to the lower part), no bounds, no
//! hints, no culling. It is the floor the production pass is measured against ([`time_passes`],
//! printed by `bench/bench_nearest.py`) and its parity reference (the tests below: the very
//! same projections, bit for bit).

use std::time::Instant;

use super::body::{project_point_body, project_point_body_hinted, BodyProjection, PosedBody};
use super::SurfaceProjection;
use crate::body::N_PARTS;
use crate::math::Vector;

/// The nearest surface point of `p_world`, the plain loop over the ten parts.
#[inline]
pub fn project_point_body_scalar(body: &PosedBody, p_world: &Vector) -> BodyProjection {
    let mut best_part = 0;
    let mut best = body.project_local_point_part(0, &body.frame(0).apply_inverse(p_world));
    for part in 1..N_PARTS {
        let proj = body.project_local_point_part(part, &body.frame(part).apply_inverse(p_world));
        if proj.distance < best.distance {
            best = proj;
            best_part = part;
        }
    }
    let f = body.frame(best_part);
    BodyProjection { part: best_part, projection: SurfaceProjection { point: f.apply(&best.point), normal: f.rotation * best.normal, ..best } }
}

/// Nanoseconds per point of the nearest-point passes over `points`, each the best of `repeats`
/// passes, the passes alternating so that all see the same machine.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct PassTimes {
    /// The scalar twin: every part for every point.
    pub scalar: f64,
    /// The production pass without hints (the refinement's first pass of a pose).
    pub pass: f64,
    /// The production pass with each point's part from a pass at the same pose as its hint
    /// (the refinement's later passes, whose poses move little).
    pub hinted: f64,
}

/// Times the three passes (see [`PassTimes`]); `sink` keeps the optimiser from dropping them.
pub fn time_passes(body: &PosedBody, points: &[Vector], repeats: usize) -> PassTimes {
    let n = points.len().max(1) as f64;
    let hints: Vec<usize> = points.iter().map(|p| project_point_body(body, p).part).collect();
    let mut out = PassTimes { scalar: f64::INFINITY, pass: f64::INFINITY, hinted: f64::INFINITY };
    let mut sink = 0.0;
    let mut time = |best: &mut f64, f: &dyn Fn(usize) -> BodyProjection| {
        let t = Instant::now();
        for i in 0..points.len() {
            sink += std::hint::black_box(f(std::hint::black_box(i))).projection.distance;
        }
        *best = best.min(t.elapsed().as_secs_f64() * 1e9 / n);
    };
    for _ in 0..repeats.max(1) {
        time(&mut out.scalar, &|i| project_point_body_scalar(body, &points[i]));
        time(&mut out.pass, &|i| project_point_body(body, &points[i]));
        time(&mut out.hinted, &|i| project_point_body_hinted(body, &points[i], hints[i]));
    }
    std::hint::black_box(sink);
    out
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{forward_kinematics, BodyDims, N_DOF};
    use proptest::prelude::*;

    fn posed(pose: &[f64]) -> PosedBody {
        let dims = BodyDims::default();
        PosedBody::new(forward_kinematics(pose, &dims).unwrap(), dims)
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(48))]
        /// The production pass (pruned, hinted or not) returns the twin's projection bit for bit.
        #[test]
        fn the_pass_and_its_scalar_twin_agree(
            rot in prop::collection::vec(-1.5..1.5f64, N_DOF - 3),
            q in prop::collection::vec(-1000.0..1000.0f64, 30),
            hint in 0usize..N_PARTS,
        ) {
            let pose: Vec<f64> = [0.0, 0.0, 900.0].into_iter().chain(rot).collect();
            let body = posed(&pose);
            for c in q.chunks_exact(3) {
                let p = Vector::new(c[0], c[1], c[2] + 900.0);
                let twin = project_point_body_scalar(&body, &p);
                prop_assert_eq!(project_point_body(&body, &p), twin);
                prop_assert_eq!(project_point_body_hinted(&body, &p, hint), twin);
            }
        }
    }

    #[test]
    fn timing_reports_every_pass() {
        let body = posed(&[0.0, 0.0, 900.0, 0.0, 0.0, 0.3, 0.5, -0.4, 0.0, 0.8, 0.2, 0.5, 0.0, 0.6, 0.3, 0.0, 0.0, -0.5, -0.1, 0.0, 0.0, -0.2, 0.1, 0.0, 0.0]);
        let points: Vec<Vector> = (0..50).map(|i| Vector::new(3.0 * i as f64 - 75.0, 20.0, 40.0 * i as f64)).collect();
        let t = time_passes(&body, &points, 2);
        assert!(t.scalar > 0.0 && t.pass > 0.0 && t.hinted > 0.0 && t.scalar.is_finite(), "{t:?}");
    }
}
