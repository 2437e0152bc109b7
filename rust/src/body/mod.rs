//! The 10-part cylinder body model of the paper (Section II): parts, the 25-DoF layout, body
//! dimensions, joint limits (Eq. 41) and forward kinematics.
//!
//! Frames: world is right-handed, millimetres, z up. In the rest pose (all 25 values zero) the
//! person stands upright at the world origin facing +y, the subject's right towards +x, arms
//! hanging, legs straight. Every part has a local frame whose origin is the joint it rotates
//! about (the cylinder's base). Torso and head extend along local +z from their base, the four
//! limbs along local -z.

pub mod dims;
pub mod dof;
pub mod kinematics;
pub mod limits;
pub mod rounded;

pub use dims::{BodyDims, BodyModel};
pub use dof::*;
pub use kinematics::{forward_kinematics, joints_from_frames, BodyFrames};
pub use limits::JointLimits;
