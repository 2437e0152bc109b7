//! Parts, the pose vector's layout and the named joints.

/// Number of entries of the pose vector `x`.
pub const N_DOF: usize = 25;
/// Number of body parts.
pub const N_PARTS: usize = 10;
/// Number of named joints returned by forward kinematics.
pub const N_JOINTS: usize = 15;

pub const TORSO: usize = 0;
pub const R_UPPER_ARM: usize = 1;
pub const R_LOWER_ARM: usize = 2;
pub const L_UPPER_ARM: usize = 3;
pub const L_LOWER_ARM: usize = 4;
pub const R_UPPER_LEG: usize = 5;
pub const R_LOWER_LEG: usize = 6;
pub const L_UPPER_LEG: usize = 7;
pub const L_LOWER_LEG: usize = 8;
pub const HEAD: usize = 9;

pub const PART_NAMES: [&str; N_PARTS] = [
    "torso", "r_upper_arm", "r_lower_arm", "l_upper_arm", "l_lower_arm",
    "r_upper_leg", "r_lower_leg", "l_upper_leg", "l_lower_leg", "head",
];

/// Parent of each part in the kinematic tree (Fig 3); the torso is the root.
pub const PARENT: [Option<usize>; N_PARTS] = [
    None, Some(0), Some(1), Some(0), Some(3), Some(0), Some(5), Some(0), Some(7), Some(0),
];

/// First index of each part's entries in the pose vector and how many it has.
pub const DOF_SLICE: [(usize, usize); N_PARTS] = [
    (3, 3),  // torso rotation (its translation is x[0..3])
    (6, 3),  // right upper arm (shoulder)
    (9, 1),  // right lower arm (elbow, about X)
    (10, 3), // left upper arm
    (13, 1), // left lower arm
    (14, 3), // right upper leg (hip)
    (17, 1), // right lower leg (knee, about X)
    (18, 3), // left upper leg
    (21, 1), // left lower leg
    (22, 3), // head (neck)
];

pub const DOF_NAMES: [&str; N_DOF] = [
    "torso_tx", "torso_ty", "torso_tz", "torso_rx", "torso_ry", "torso_rz",
    "r_shoulder_rx", "r_shoulder_ry", "r_shoulder_rz", "r_elbow_rx",
    "l_shoulder_rx", "l_shoulder_ry", "l_shoulder_rz", "l_elbow_rx",
    "r_hip_rx", "r_hip_ry", "r_hip_rz", "r_knee_rx",
    "l_hip_rx", "l_hip_ry", "l_hip_rz", "l_knee_rx",
    "neck_rx", "neck_ry", "neck_rz",
];

pub const JOINT_NAMES: [&str; N_JOINTS] = [
    "pelvis", "thorax", "head",
    "r_shoulder", "r_elbow", "r_wrist",
    "l_shoulder", "l_elbow", "l_wrist",
    "r_hip", "r_knee", "r_ankle",
    "l_hip", "l_knee", "l_ankle",
];

/// True for the parts that hang along local -z (the limbs); torso and head extend along +z.
#[inline]
pub const fn points_down(part: usize) -> bool {
    !matches!(part, TORSO | HEAD)
}
