//! Point to the whole body: the nearest of the ten parts' surfaces.
//!
//! Each scene point is assigned to its closest part, as the paper does (Section V-B); parts are
//! treated as separate surfaces, so a point buried where two parts overlap still finds the
//! nearer one's surface. Ties go to the lower part index.

// The per-part lanes are indexed in step with each other; index loops read best here.
#![allow(clippy::needless_range_loop)]

use super::cylinder::project_local_point_cylinder;
use super::elliptic_cylinder::project_local_point_elliptic_cylinder;
use super::SurfaceProjection;
use crate::body::rounded::{project_local_point_rounded, rounded_bound};
use crate::body::{points_down, BodyDims, BodyFrames, BodyModel, N_PARTS, TORSO};
use crate::math::{Rigid, Vector};

/// A body in one pose, ready for many point queries.
#[derive(Clone, Debug)]
pub struct PosedBody {
    pub frames: BodyFrames,
    pub dims: BodyDims,
    /// Each part's bounding cylinder in world coordinates, computed once per pose.
    bounds: BoundingCylinders,
}

/// The bounding cylinders of the parts, one lane per part (laid out so the ten bounds of a
/// query point are computed together, in SIMD where the compiler can): part k's axis runs from
/// `base_k` along the unit `axis_k` for `length_k`, and `radius_k` is its largest radius. The
/// part lies inside that flat-capped cylinder, so the distance to it (the axial excess beyond
/// the caps and the radial excess beyond the radius, combined) bounds the distance from `p` to
/// the part's surface from below. Unlike a capsule, this stays tight next to the flat ends,
/// where the limbs meet the torso and each other.
#[derive(Clone, Copy, Debug)]
struct BoundingCylinders {
    base: [[f64; N_PARTS]; 3],
    axis: [[f64; N_PARTS]; 3],
    length: [f64; N_PARTS],
    radius: [f64; N_PARTS],
}

impl BoundingCylinders {
    /// The squared lower bound on the distance from `p` to each part's surface.
    #[inline(always)]
    fn lower_bounds_squared(&self, p: &Vector) -> [f64; N_PARTS] {
        let mut out = [0.0; N_PARTS];
        for k in 0..N_PARTS {
            let dx = p.x - self.base[0][k];
            let dy = p.y - self.base[1][k];
            let dz = p.z - self.base[2][k];
            let s = dx * self.axis[0][k] + dy * self.axis[1][k] + dz * self.axis[2][k];
            let radial = (dx * dx + dy * dy + dz * dz - s * s).max(0.0).sqrt();
            let r_out = (radial - self.radius[k]).max(0.0);
            let axial = (-s).max(s - self.length[k]).max(0.0);
            out[k] = r_out * r_out + axial * axial;
        }
        out
    }

    /// Can part k's surface be at a distance `<= best` from a point whose squared bound is
    /// `b2`? (False means certainly not; a little slack so that rounding never prunes a part
    /// that ties.)
    #[inline(always)]
    fn may_be_within(&self, b2: f64, best: f64) -> bool {
        b2 <= best * best * (1.0 + 1e-9) + 1e-9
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
        let length = std::array::from_fn(|k| dims.surface_length(k));
        let mut bounds = BoundingCylinders { base: [[0.0; N_PARTS]; 3], axis: [[0.0; N_PARTS]; 3], length, radius: dims.radius };
        bounds.radius[TORSO] = dims.radius[TORSO].max(dims.torso_radius_y);
        for k in 0..N_PARTS {
            let f = &frames.part[k];
            let axis = f.rotation * Vector::new(0.0, 0.0, if points_down(k) { -1.0 } else { 1.0 });
            // The rounded model's parts reach past the joint and the far end (round caps, feet).
            let s0 = if dims.model == BodyModel::Rounded {
                let (s0, s1, r) = rounded_bound(&dims, k);
                (bounds.length[k], bounds.radius[k]) = (s1 - s0, r);
                s0
            } else {
                0.0
            };
            for c in 0..3 {
                bounds.base[c][k] = f.translation[c] + s0 * axis[c];
                bounds.axis[c][k] = axis[c];
            }
        }
        Self { frames, dims, bounds }
    }

    #[inline]
    pub fn frame(&self, part: usize) -> &Rigid {
        &self.frames.part[part]
    }

    /// Projection onto one part, in that part's local frame.
    #[inline]
    pub fn project_local_point_part(&self, part: usize, p_local: &Vector) -> SurfaceProjection {
        let d = &self.dims;
        if d.model == BodyModel::Rounded {
            return project_local_point_rounded(d, part, p_local);
        }
        if part == TORSO {
            project_local_point_elliptic_cylinder(p_local, d.length[TORSO], d.radius[TORSO], d.torso_radius_y)
        } else {
            project_local_point_cylinder(p_local, d.surface_length(part), d.radius[part], points_down(part))
        }
    }

    /// Projection onto one part, in world coordinates.
    #[cfg(test)]
    pub fn project_point_part(&self, part: usize, p_world: &Vector) -> SurfaceProjection {
        let f = self.frame(part);
        let local = self.project_local_point_part(part, &f.apply_inverse(p_world));
        SurfaceProjection {
            point: f.apply(&local.point),
            normal: f.rotation * local.normal,
            ..local
        }
    }

}

/// The nearest part starting from `first`, pruning the others by their squared bounds `d2`. The
/// candidates are compared in their local frames; only the winner is mapped to the world.
#[inline(always)]
fn nearest_from(body: &PosedBody, p_world: &Vector, d2: &[f64; N_PARTS], first: usize) -> BodyProjection {
    let local = |k: usize| body.project_local_point_part(k, &body.frame(k).apply_inverse(p_world));
    let mut best_part = first;
    let mut best = local(first);
    for part in 0..N_PARTS {
        if part == first || !body.bounds.may_be_within(d2[part], best.distance) {
            continue;
        }
        let proj = local(part);
        if proj.distance < best.distance || (proj.distance == best.distance && part < best_part) {
            best = proj;
            best_part = part;
        }
    }
    let f = body.frame(best_part);
    BodyProjection {
        part: best_part,
        projection: SurfaceProjection { point: f.apply(&best.point), normal: f.rotation * best.normal, ..best },
    }
}

/// Nearest point on the body's surface to `p_world`.
pub fn project_point_body(body: &PosedBody, p_world: &Vector) -> BodyProjection {
    // Start from the part with the lowest bound, then skip every part whose bound is beyond the
    // best distance found: the result is the same as trying all ten (exact minimum, ties to the
    // lower part index).
    let d2 = body.bounds.lower_bounds_squared(p_world);
    let mut first = 0;
    for k in 1..N_PARTS {
        if d2[k] < d2[first] {
            first = k;
        }
    }
    nearest_from(body, p_world, &d2, first)
}

/// As [`project_point_body`], trying `hint` (e.g. the part this point was assigned to in the
/// previous refinement iteration) first. The other parts are then visited in index order and
/// skipped when their lower bound exceeds the best distance, which with a good hint skips
/// nearly all of them; the result is the same as [`project_point_body`]'s for any hint
/// (exact minimum, ties to the lower part index).
pub fn project_point_body_hinted(body: &PosedBody, p_world: &Vector, hint: usize) -> BodyProjection {
    let d2 = body.bounds.lower_bounds_squared(p_world);
    nearest_from(body, p_world, &d2, if hint < N_PARTS { hint } else { 0 })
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
