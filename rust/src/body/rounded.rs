//! The rounded body model (issue 11): the same 10 parts, 25 DoF and 15 joints as the paper's
//! cylinders, with surfaces a real build can take, derived from the same dimensions (no new
//! numbers to estimate):
//!
//! * limbs: round cones (tapered capsules) from the joint down the bone, the far end narrower
//!   (upper arm and thigh 0.8 and 0.72 of the proximal radius, forearm to the hand's end 0.65,
//!   shank to the sole 0.6), round at both ends;
//! * the shank's part also holds the foot: a round cone from above the sole forward to the toes
//!   (`FOOT_FORWARD` foot heights ahead of the ankle);
//! * torso: a tapered slab (a rounded block whose width tapers from the chest to the waist) from
//!   just below the pelvis joint to the neck, as wide and deep as the cylinder's semi-axes;
//! * head: a round cone from the neck (narrow) to the crown (the head's radius).
//!
//! A point's projection onto a part with two primitives is the nearer of the two (the parts are
//! separate surfaces, as the body's are: `nearest::body`).

use super::dims::BodyDims;
use super::dof::*;
use crate::math::Vector;
use crate::nearest::round_cone::{project_local_point_round_cone, RoundCone};
use crate::nearest::tapered_slab::{project_local_point_tapered_slab, TaperedSlab};
use crate::nearest::SurfaceProjection;

/// Distal radius over proximal radius of each limb segment.
pub const TAPER_UPPER_ARM: f64 = 0.8;
pub const TAPER_LOWER_ARM: f64 = 0.65;
pub const TAPER_UPPER_LEG: f64 = 0.72;
pub const TAPER_LOWER_LEG: f64 = 0.6;
/// How far the toes reach ahead of the ankle, in foot heights (70 mm -> 119 mm).
pub const FOOT_FORWARD: f64 = 1.7;
/// The foot's radius over the shank's.
pub const FOOT_RADIUS: f64 = 0.55;
/// The torso's rounding radius over its depth semi-axis, and its waist width over its chest's.
pub const TORSO_ROUNDING: f64 = 0.7;
pub const TORSO_WAIST: f64 = 0.85;
/// The neck's radius over the head's, and where the neck starts (fraction of the head length).
pub const NECK_RADIUS: f64 = 0.55;
pub const NECK_START: f64 = 0.15;

/// One primitive of a rounded part, in the part's local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Primitive {
    Cone(RoundCone),
    Slab(TaperedSlab),
}

impl Primitive {
    #[inline]
    fn project(&self, p: &Vector) -> SurfaceProjection {
        match self {
            Primitive::Cone(c) => project_local_point_round_cone(c, p),
            Primitive::Slab(s) => project_local_point_tapered_slab(s, p),
        }
    }
}

/// A part's primitives (one or two) in its local frame.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RoundedPart {
    pub first: Primitive,
    pub second: Option<Primitive>,
}

fn cone(a: Vector, b: Vector, ra: f64, rb: f64) -> Primitive {
    Primitive::Cone(RoundCone::new(a, b, ra, rb))
}

/// The rounded model's primitives of `part` for the dimensions `d`.
pub fn rounded_part(d: &BodyDims, part: usize) -> RoundedPart {
    let r = d.radius[part];
    let down = |z: f64| Vector::new(0.0, 0.0, -z);
    match part {
        TORSO => {
            let rx = d.radius[TORSO];
            let ry = d.torso_radius_y;
            let round = (TORSO_ROUNDING * ry).min(0.9 * rx).min(0.45 * d.length[TORSO]).max(1e-3);
            let w1 = (rx - round).max(0.0);
            let w0 = (TORSO_WAIST * rx - round).max(0.0);
            let (z0, z1) = (0.5 * round, (d.length[TORSO] - round).max(0.5 * round + 1e-3));
            RoundedPart {
                first: Primitive::Slab(TaperedSlab { z0, z1, w0, w1, cy: 0.0, t: (ry - round).max(0.0), r: round }),
                second: None,
            }
        }
        HEAD => {
            let l = d.length[HEAD];
            let top = (l - r).max(NECK_START * l + 1e-3);
            RoundedPart { first: cone(Vector::new(0.0, 0.0, NECK_START * l), Vector::new(0.0, 0.0, top), NECK_RADIUS * r, r), second: None }
        }
        R_UPPER_ARM | L_UPPER_ARM => RoundedPart { first: cone(Vector::zeros(), down(d.length[part]), r, TAPER_UPPER_ARM * r), second: None },
        R_UPPER_LEG | L_UPPER_LEG => RoundedPart { first: cone(Vector::zeros(), down(d.length[part]), r, TAPER_UPPER_LEG * r), second: None },
        R_LOWER_ARM | L_LOWER_ARM => {
            let rb = TAPER_LOWER_ARM * r;
            let end = (d.surface_length(part) - rb).max(1e-3);
            RoundedPart { first: cone(Vector::zeros(), down(end), r, rb), second: None }
        }
        _ => {
            // A shank, and its foot.
            let rb = TAPER_LOWER_LEG * r;
            let sole = d.surface_length(part);
            let rf = (FOOT_RADIUS * r).min(0.5 * d.foot_height.max(1.0));
            let heel = Vector::new(0.0, 0.0, -(sole - rf));
            let toe = Vector::new(0.0, FOOT_FORWARD * d.foot_height, -(sole - rf));
            RoundedPart {
                first: cone(Vector::zeros(), down((sole - rb).max(1e-3)), r, rb),
                second: Some(cone(heel, toe, rf, rf)),
            }
        }
    }
}

/// Projection of `p_local` onto the rounded surface of `part` (the nearer primitive's).
#[inline]
pub fn project_local_point_rounded(d: &BodyDims, part: usize, p_local: &Vector) -> SurfaceProjection {
    let shape = rounded_part(d, part);
    let a = shape.first.project(p_local);
    match shape.second {
        Some(s) => {
            let b = s.project(p_local);
            if b.distance < a.distance { b } else { a }
        }
        None => a,
    }
}

/// A flat-capped cylinder along the part's axis that holds the rounded part: `(s0, s1, radius)`,
/// the axial range measured along the part's axis direction (down for the limbs, up for torso
/// and head) from the joint, and the largest distance from the axis.
pub fn rounded_bound(d: &BodyDims, part: usize) -> (f64, f64, f64) {
    let sign = if points_down(part) { -1.0 } else { 1.0 };
    let shape = rounded_part(d, part);
    let (mut s0, mut s1, mut rad) = (f64::INFINITY, f64::NEG_INFINITY, 0.0f64);
    let mut take = |p: &Primitive| match p {
        Primitive::Cone(c) => {
            for (v, r) in [(c.a, c.ra), (c.b, c.rb)] {
                let s = sign * v.z;
                s0 = s0.min(s - r);
                s1 = s1.max(s + r);
                rad = rad.max((v.x * v.x + v.y * v.y).sqrt() + r);
            }
        }
        Primitive::Slab(t) => {
            for z in [t.z0, t.z1] {
                s0 = s0.min(sign * z - t.r);
                s1 = s1.max(sign * z + t.r);
            }
            let w = t.w0.max(t.w1);
            rad = rad.max((w * w + (t.cy.abs() + t.t).powi(2)).sqrt() + t.r);
        }
    };
    take(&shape.first);
    if let Some(s) = &shape.second {
        take(s);
    }
    (s0, s1, rad)
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn brute_min(d: &BodyDims, part: usize, p: &Vector) -> f64 {
        // The distance to the union of the primitives' surfaces, from each primitive alone.
        let s = rounded_part(d, part);
        let a = s.first.project(p).distance;
        s.second.map_or(a, |b| a.min(b.project(p).distance))
    }

    #[test]
    fn the_rounded_parts_keep_the_cylinders_extents() {
        let d = BodyDims::default();
        // The sole and the crown where the cylinders have them; the toes ahead of the ankle.
        let sole = rounded_bound(&d, R_LOWER_LEG);
        assert!((sole.1 - d.surface_length(R_LOWER_LEG)).abs() < 1e-9);
        let head = rounded_bound(&d, HEAD);
        assert!((head.1 - d.length[HEAD]).abs() < 1e-9);
        let torso = rounded_bound(&d, TORSO);
        assert!((torso.1 - d.length[TORSO]).abs() < 1e-9 && torso.0 < 0.0);
        let hand = rounded_bound(&d, R_LOWER_ARM);
        assert!((hand.1 - d.surface_length(R_LOWER_ARM)).abs() < 1e-9);
        let toe = project_local_point_rounded(&d, R_LOWER_LEG, &Vector::new(0.0, 400.0, -d.surface_length(R_LOWER_LEG) + 20.0));
        assert!(toe.point.y > FOOT_FORWARD * d.foot_height);
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(128))]
        #[test]
        fn the_bound_holds_every_surface_point_and_the_projection_is_consistent(
            part in 0usize..N_PARTS,
            q in prop::collection::vec(-700.0..700.0f64, 3),
        ) {
            let d = BodyDims::default();
            let p = Vector::new(q[0], q[1], q[2]);
            let proj = project_local_point_rounded(&d, part, &p);
            // The reported distance is the point's, the normal a unit vector, and the minimum over the primitives.
            prop_assert!(((proj.point - p).norm() - proj.distance).abs() < 1e-7);
            prop_assert!((proj.normal.norm() - 1.0).abs() < 1e-9);
            prop_assert!((proj.distance - brute_min(&d, part, &p)).abs() < 1e-12);
            // The surface point lies within the part's bounding cylinder.
            let (s0, s1, rad) = rounded_bound(&d, part);
            let s = if points_down(part) { -proj.point.z } else { proj.point.z };
            prop_assert!(s >= s0 - 1e-6 && s <= s1 + 1e-6);
            prop_assert!((proj.point.x.powi(2) + proj.point.y.powi(2)).sqrt() <= rad + 1e-6);
        }
    }
}
