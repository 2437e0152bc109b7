//! Body dimensions: part lengths, radii and where the limbs and head attach to the torso.

use crate::error::{check_finite, check_len, CoreError, Result};
use crate::math::Vector;

use super::dof::*;

/// Attachment points on the torso, in the torso frame (origin at the pelvis, the torso base).
pub const N_ATTACH: usize = 5;
pub const ATTACH_R_SHOULDER: usize = 0;
pub const ATTACH_L_SHOULDER: usize = 1;
pub const ATTACH_R_HIP: usize = 2;
pub const ATTACH_L_HIP: usize = 3;
pub const ATTACH_NECK: usize = 4;

/// Length of the flat parameter array: lengths (10), radii (10), torso semi-axis along y (1),
/// attachment points (5 x 3), hand length and foot height (2), the surface model (1: 0 the
/// paper's cylinders, 1 the rounded model of `body::rounded`).
pub const N_BODY_PARAMS: usize = N_PARTS + N_PARTS + 1 + 3 * N_ATTACH + 3;

/// The flat parameter array's fields in order: `(name, first index, count)`, the names those of
/// Python's `BodyDimensions` (which reads this table).
pub const BODY_LAYOUT: [(&str, usize, usize); 11] = [
    ("lengths", 0, N_PARTS),
    ("radii", N_PARTS, N_PARTS),
    ("torso_radius_y", 2 * N_PARTS, 1),
    ("r_shoulder", 2 * N_PARTS + 1 + 3 * ATTACH_R_SHOULDER, 3),
    ("l_shoulder", 2 * N_PARTS + 1 + 3 * ATTACH_L_SHOULDER, 3),
    ("r_hip", 2 * N_PARTS + 1 + 3 * ATTACH_R_HIP, 3),
    ("l_hip", 2 * N_PARTS + 1 + 3 * ATTACH_L_HIP, 3),
    ("neck", 2 * N_PARTS + 1 + 3 * ATTACH_NECK, 3),
    ("hand_length", 2 * N_PARTS + 1 + 3 * N_ATTACH, 1),
    ("foot_height", 2 * N_PARTS + 2 + 3 * N_ATTACH, 1),
    ("model", 2 * N_PARTS + 3 + 3 * N_ATTACH, 1),
];

/// Which surfaces the parts have: the paper's flat-ended cylinders (an elliptic one for the
/// torso), or the rounded model (`body::rounded`: round cones, a tapered slab, a foot).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Default)]
pub enum BodyModel {
    #[default]
    Cylinders,
    Rounded,
}

/// Body dimensions in millimetres.
///
/// `radius[TORSO]` is the torso's semi-axis along its local x (half the width, left to right)
/// and `torso_radius_y` its semi-axis along y (half the depth, back to front).
#[derive(Clone, Debug, PartialEq)]
pub struct BodyDims {
    pub length: [f64; N_PARTS],
    pub radius: [f64; N_PARTS],
    pub torso_radius_y: f64,
    pub attach: [Vector; N_ATTACH],
    /// How far the lower arms' surfaces run on past the wrists (the hand, in line with the
    /// forearm), mm. The wrist joint stays at the end of `length`.
    pub hand_length: f64,
    /// How far the lower legs' surfaces run on past the ankles (the heel, down to the sole), mm.
    pub foot_height: f64,
    /// The parts' surfaces.
    pub model: BodyModel,
}

impl BodyDims {
    /// Parse the flat layout described at [`N_BODY_PARAMS`], rejecting non-finite or
    /// non-positive sizes.
    pub fn from_slice(p: &[f64]) -> Result<Self> {
        check_len("body parameters", p, N_BODY_PARAMS)?;
        check_finite("body parameters", p)?;
        let mut length = [0.0; N_PARTS];
        let mut radius = [0.0; N_PARTS];
        length.copy_from_slice(&p[0..N_PARTS]);
        radius.copy_from_slice(&p[N_PARTS..2 * N_PARTS]);
        let torso_radius_y = p[2 * N_PARTS];
        for (i, v) in length.iter().chain(radius.iter()).chain(std::iter::once(&torso_radius_y)).enumerate() {
            if *v <= 0.0 {
                return Err(CoreError::Invalid {
                    what: "body parameters",
                    reason: format!("lengths and radii must be positive; entry {i} is {v}"),
                });
            }
        }
        let base = 2 * N_PARTS + 1;
        let attach = std::array::from_fn(|k| Vector::new(p[base + 3 * k], p[base + 3 * k + 1], p[base + 3 * k + 2]));
        let (hand_length, foot_height) = (p[base + 3 * N_ATTACH], p[base + 3 * N_ATTACH + 1]);
        if hand_length < 0.0 || foot_height < 0.0 {
            return Err(CoreError::Invalid {
                what: "body parameters",
                reason: format!("hand length and foot height must be >= 0, got {hand_length} and {foot_height}"),
            });
        }
        let m = p[base + 3 * N_ATTACH + 2];
        let model = if m == 0.0 {
            BodyModel::Cylinders
        } else if m == 1.0 {
            BodyModel::Rounded
        } else {
            return Err(CoreError::Invalid {
                what: "body parameters",
                reason: format!("the body model must be 0 (cylinders) or 1 (rounded), got {m}"),
            });
        };
        Ok(Self { length, radius, torso_radius_y, attach, hand_length, foot_height, model })
    }

    pub fn to_vec(&self) -> Vec<f64> {
        let mut v = Vec::with_capacity(N_BODY_PARAMS);
        v.extend_from_slice(&self.length);
        v.extend_from_slice(&self.radius);
        v.push(self.torso_radius_y);
        for a in &self.attach {
            v.extend_from_slice(a.as_slice());
        }
        v.push(self.hand_length);
        v.push(self.foot_height);
        v.push(match self.model {
            BodyModel::Cylinders => 0.0,
            BodyModel::Rounded => 1.0,
        });
        v
    }

    /// Length of a part's cylinder surface: its bone, plus the hand or the heel for the
    /// distal parts. Departure from the paper's model, whose limbs stop at wrist and ankle: there
    /// the real body goes on, and its points would otherwise drag the limb's end cap onto them
    /// (the whole body sank 30 mm onto the feet in our tests).
    #[inline]
    pub fn surface_length(&self, part: usize) -> f64 {
        match part {
            R_LOWER_ARM | L_LOWER_ARM => self.length[part] + self.hand_length,
            R_LOWER_LEG | L_LOWER_LEG => self.length[part] + self.foot_height,
            _ => self.length[part],
        }
    }

    /// Where `part` is attached, in its parent's frame.
    #[inline]
    pub fn offset_in_parent(&self, part: usize) -> Vector {
        match part {
            R_UPPER_ARM => self.attach[ATTACH_R_SHOULDER],
            L_UPPER_ARM => self.attach[ATTACH_L_SHOULDER],
            R_UPPER_LEG => self.attach[ATTACH_R_HIP],
            L_UPPER_LEG => self.attach[ATTACH_L_HIP],
            HEAD => self.attach[ATTACH_NECK],
            // A lower limb hangs from the far end of its parent.
            _ => match PARENT[part] {
                Some(parent) => self.axis_end(parent),
                None => Vector::zeros(),
            },
        }
    }

    /// The far end of a part's axis, in the part's own frame.
    #[inline]
    pub fn axis_end(&self, part: usize) -> Vector {
        let l = self.length[part];
        if points_down(part) { Vector::new(0.0, 0.0, -l) } else { Vector::new(0.0, 0.0, l) }
    }
}

impl Default for BodyDims {
    /// An adult of about 1.75 m; Python's `BodyDimensions()` defaults are these numbers
    /// (`_core.default_body()`).
    fn default() -> Self {
        let length = [520.0, 290.0, 260.0, 290.0, 260.0, 430.0, 420.0, 430.0, 420.0, 260.0];
        let radius = [150.0, 45.0, 38.0, 45.0, 38.0, 70.0, 52.0, 70.0, 52.0, 80.0];
        Self {
            length,
            radius,
            torso_radius_y: 100.0,
            attach: [
                Vector::new(195.0, 0.0, 470.0),
                Vector::new(-195.0, 0.0, 470.0),
                Vector::new(95.0, 0.0, -20.0),
                Vector::new(-95.0, 0.0, -20.0),
                Vector::new(0.0, 0.0, 520.0),
            ],
            hand_length: 80.0,
            foot_height: 70.0,
            model: BodyModel::Cylinders,
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_layout_table_tiles_the_array_in_order() {
        let mut next = 0;
        for (_, start, count) in BODY_LAYOUT {
            assert_eq!(start, next);
            next += count;
        }
        assert_eq!(next, N_BODY_PARAMS);
        let d = BodyDims::default();
        let v = d.to_vec();
        let field = |name: &str| BODY_LAYOUT.iter().find(|f| f.0 == name).map(|f| &v[f.1..f.1 + f.2]).unwrap();
        assert_eq!(field("radii"), &d.radius);
        assert_eq!(field("l_hip"), d.attach[ATTACH_L_HIP].as_slice());
        assert_eq!(field("foot_height"), &[d.foot_height]);
        assert_eq!(BodyDims::from_slice(&v).unwrap(), d);
    }
}
