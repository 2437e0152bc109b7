//! Point to the whole body: the nearest of the ten parts' surfaces.
//!
//! Each scene point is assigned to its closest part, as the paper does (Section V-B); parts are
//! treated as separate surfaces, so a point buried where two parts overlap still finds the
//! nearer one's surface. Ties go to the lower part index.

use super::cylinder::project_local_point_cylinder;
use super::elliptic_cylinder::project_local_point_elliptic_cylinder;
use super::SurfaceProjection;
use crate::body::{points_down, BodyDims, BodyFrames, N_PARTS, TORSO};
use crate::math::{Rigid, Vector};

/// A body in one pose, ready for many point queries.
#[derive(Clone, Debug)]
pub struct PosedBody {
    pub frames: BodyFrames,
    pub dims: BodyDims,
    /// Each part's bounding capsule in world coordinates, computed once per pose.
    capsules: [Capsule; N_PARTS],
}

/// The capsule around a part: its axis segment `base + s axis`, `0 <= s <= length`, and its
/// largest radius. The part lies inside it, so `|p - segment| - radius` bounds the distance
/// from `p` to the part's surface from below.
#[derive(Clone, Copy, Debug)]
struct Capsule {
    base: Vector,
    axis: Vector,
    length: f64,
    radius: f64,
}

impl Capsule {
    /// Squared distance from `p` to the axis segment.
    #[inline(always)]
    fn segment_distance_squared(&self, p: &Vector) -> f64 {
        let d = p - self.base;
        let s = d.dot(&self.axis);
        let sc = s.clamp(0.0, self.length);
        // |d - sc axis|^2 = |d|^2 - 2 sc s + sc^2
        (d.norm_squared() - 2.0 * sc * s + sc * sc).max(0.0)
    }

    /// Can the part's surface be at a distance `<= best` from `p`? (False means certainly not.)
    #[inline(always)]
    fn may_be_within(&self, p: &Vector, best: f64) -> bool {
        let reach = best + self.radius;
        // A little slack so that rounding never prunes a part that ties.
        self.segment_distance_squared(p) <= reach * reach * (1.0 + 1e-12) + 1e-12
    }
}

/// The projection of a world point onto the body, in world coordinates.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BodyProjection {
    pub part: usize,
    pub projection: SurfaceProjection,
}

impl PosedBody {
    pub fn new(frames: BodyFrames, dims: BodyDims) -> Self {
        let capsules = std::array::from_fn(|k| {
            let f = &frames.part[k];
            let down = points_down(k);
            let z = if down { -1.0 } else { 1.0 };
            let radius = if k == TORSO { dims.radius[TORSO].max(dims.torso_radius_y) } else { dims.radius[k] };
            Capsule { base: f.translation, axis: f.rotation * Vector::new(0.0, 0.0, z), length: dims.length[k], radius }
        });
        Self { frames, dims, capsules }
    }

    #[inline]
    pub fn frame(&self, part: usize) -> &Rigid {
        &self.frames.part[part]
    }

    /// Projection onto one part, in that part's local frame.
    #[inline]
    pub fn project_local_point_part(&self, part: usize, p_local: &Vector) -> SurfaceProjection {
        let d = &self.dims;
        if part == TORSO {
            project_local_point_elliptic_cylinder(p_local, d.length[TORSO], d.radius[TORSO], d.torso_radius_y)
        } else {
            project_local_point_cylinder(p_local, d.length[part], d.radius[part], points_down(part))
        }
    }

    /// Projection onto one part, in world coordinates.
    pub fn project_point_part(&self, part: usize, p_world: &Vector) -> SurfaceProjection {
        let f = self.frame(part);
        let local = self.project_local_point_part(part, &f.apply_inverse(p_world));
        SurfaceProjection {
            point: f.apply(&local.point),
            normal: f.rotation * local.normal,
            ..local
        }
    }

    /// A lower bound on the distance from `p_world` to `part`'s surface: the distance to the
    /// part's axis segment less its largest radius (the part lies inside that capsule).
    #[inline]
    fn distance_lower_bound(&self, part: usize, p_world: &Vector) -> f64 {
        let c = &self.capsules[part];
        (c.segment_distance_squared(p_world).sqrt() - c.radius).max(0.0)
    }
}

/// Nearest point on the body's surface to `p_world`.
pub fn project_point_body(body: &PosedBody, p_world: &Vector) -> BodyProjection {
    // Visit the parts nearest first by a cheap lower bound, and skip a part whose bound is
    // already beyond the best distance found: the result is the same as trying all ten.
    let mut order: [(f64, usize); N_PARTS] = std::array::from_fn(|k| (body.distance_lower_bound(k, p_world), k));
    order.sort_unstable_by(|x, y| x.0.total_cmp(&y.0).then(x.1.cmp(&y.1)));
    let mut best: Option<BodyProjection> = None;
    for &(bound, part) in &order {
        if let Some(b) = &best {
            if bound > b.projection.distance {
                break;
            }
        }
        let proj = body.project_point_part(part, p_world);
        let better = match &best {
            None => true,
            Some(b) => proj.distance < b.projection.distance || (proj.distance == b.projection.distance && part < b.part),
        };
        if better {
            best = Some(BodyProjection { part, projection: proj });
        }
    }
    best.expect("the body has parts")
}

/// As [`project_point_body`], trying `hint` (e.g. the part this point was assigned to in the
/// previous refinement iteration) first. The other parts are then visited in index order and
/// skipped when their lower bound exceeds the best distance, which with a good hint skips
/// nearly all of them; the result is the same as [`project_point_body`]'s for any hint
/// (exact minimum, ties to the lower part index).
pub fn project_point_body_hinted(body: &PosedBody, p_world: &Vector, hint: usize) -> BodyProjection {
    let hint = if hint < N_PARTS { hint } else { 0 };
    let mut best = BodyProjection { part: hint, projection: body.project_point_part(hint, p_world) };
    for part in 0..N_PARTS {
        if part == hint {
            continue;
        }
        if !body.capsules[part].may_be_within(p_world, best.projection.distance) {
            continue;
        }
        let proj = body.project_point_part(part, p_world);
        if proj.distance < best.projection.distance || (proj.distance == best.projection.distance && part < best.part) {
            best = BodyProjection { part, projection: proj };
        }
    }
    best
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{forward_kinematics, N_DOF};
    use proptest::prelude::*;

    fn posed(pose: &[f64]) -> PosedBody {
        let dims = BodyDims::default();
        PosedBody::new(forward_kinematics(pose, &dims).unwrap(), dims)
    }

    fn brute_force(body: &PosedBody, p: &Vector) -> (usize, f64) {
        (0..N_PARTS)
            .map(|k| (k, body.project_point_part(k, p).distance))
            .fold((0, f64::INFINITY), |acc, x| if x.1 < acc.1 { x } else { acc })
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(64))]
        #[test]
        fn pruned_search_equals_trying_every_part(
            rot in prop::collection::vec(-1.5..1.5f64, N_DOF - 3),
            q in prop::collection::vec(-1200.0..1200.0f64, 3),
        ) {
            let pose: Vec<f64> = [0.0, 0.0, 900.0].into_iter().chain(rot).collect();
            let body = posed(&pose);
            let p = Vector::new(q[0], q[1], q[2] + 900.0);
            let got = project_point_body(&body, &p);
            let (_, d) = brute_force(&body, &p);
            prop_assert!((got.projection.distance - d).abs() < 1e-9);
            // The returned point is at the returned distance.
            prop_assert!(((got.projection.point - p).norm() - got.projection.distance).abs() < 1e-9);
        }

        #[test]
        fn hinted_search_equals_the_plain_one(
            rot in prop::collection::vec(-1.5..1.5f64, N_DOF - 3),
            q in prop::collection::vec(-1200.0..1200.0f64, 3),
            hint in 0usize..N_PARTS,
        ) {
            let pose: Vec<f64> = [0.0, 0.0, 900.0].into_iter().chain(rot).collect();
            let body = posed(&pose);
            let p = Vector::new(q[0], q[1], q[2] + 900.0);
            prop_assert_eq!(project_point_body_hinted(&body, &p, hint), project_point_body(&body, &p));
        }

        #[test]
        fn distance_is_invariant_under_a_rigid_motion(
            rot in prop::collection::vec(-1.2..1.2f64, N_DOF - 3),
            q in prop::collection::vec(-800.0..800.0f64, 3),
            shift in prop::collection::vec(-500.0..500.0f64, 3),
            heading in -3.0..3.0f64,
        ) {
            let mut pose: Vec<f64> = [0.0, 0.0, 0.0].into_iter().chain(rot).collect();
            pose[3] = 0.0; pose[4] = 0.0; pose[5] = 0.0;
            let p = Vector::new(q[0], q[1], q[2] + 400.0);
            let d0 = project_point_body(&posed(&pose), &p).projection.distance;
            // Turn the body about world z and shift it; move the point with it.
            let mut moved = pose.clone();
            moved[0] = shift[0]; moved[1] = shift[1]; moved[2] = shift[2]; moved[5] = heading;
            let r = crate::math::rot_z(heading);
            let p2 = r * p + Vector::new(shift[0], shift[1], shift[2]);
            let d1 = project_point_body(&posed(&moved), &p2).projection.distance;
            prop_assert!((d0 - d1).abs() < 1e-8);
        }
    }
}
