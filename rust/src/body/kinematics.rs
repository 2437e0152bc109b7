//! Forward kinematics: pose vector -> each part's rigid transform -> the 15 named joints.

use crate::error::{check_finite, check_len, Result};
use crate::math::{euler_xyz, rot_x, Rigid, Vector};

use super::dims::BodyDims;
use super::dof::*;

/// Each part's local-to-world transform for one pose.
#[derive(Clone, Debug)]
pub struct BodyFrames {
    pub part: [Rigid; N_PARTS],
}

/// The rotation a part's own entries of the pose vector give, relative to its parent.
#[inline]
fn joint_rotation(pose: &[f64], part: usize) -> crate::math::Matrix3 {
    let (start, count) = DOF_SLICE[part];
    if count == 3 {
        euler_xyz(pose[start], pose[start + 1], pose[start + 2])
    } else {
        rot_x(pose[start])
    }
}

/// Forward kinematics of one pose `x: (25,)`.
///
/// `T_torso = Trans(x[0..3]) * R(x[3..6])`; a child's frame is its parent's, moved to the
/// attachment point and turned by the child's joint rotation:
/// `T_child = T_parent * Trans(offset) * R(theta_child)`. Parts are stored parent-first (every
/// parent index is lower than its children's), so one pass suffices.
pub fn forward_kinematics(pose: &[f64], dims: &BodyDims) -> Result<BodyFrames> {
    check_len("pose", pose, N_DOF)?;
    check_finite("pose", pose)?;
    Ok(forward_kinematics_unchecked(pose, dims))
}

/// As [`forward_kinematics`], for a pose already known to have 25 finite entries.
pub fn forward_kinematics_unchecked(pose: &[f64], dims: &BodyDims) -> BodyFrames {
    let mut part = [Rigid::identity(); N_PARTS];
    part[TORSO] = Rigid {
        rotation: joint_rotation(pose, TORSO),
        translation: Vector::new(pose[0], pose[1], pose[2]),
    };
    for p in 1..N_PARTS {
        let parent = PARENT[p].expect("every part but the torso has a parent");
        let local = Rigid { rotation: joint_rotation(pose, p), translation: dims.offset_in_parent(p) };
        part[p] = part[parent].compose(&local);
    }
    BodyFrames { part }
}

/// The 15 named joints (order of [`JOINT_NAMES`]) in world millimetres.
pub fn joints_from_frames(frames: &BodyFrames, dims: &BodyDims) -> [Vector; N_JOINTS] {
    let f = &frames.part;
    let origin = |p: usize| f[p].translation;
    let end = |p: usize| f[p].apply(&dims.axis_end(p));
    [
        origin(TORSO),    // pelvis: torso base centre
        end(TORSO),       // thorax: torso top centre
        end(HEAD),        // head: top of the head
        origin(R_UPPER_ARM),
        origin(R_LOWER_ARM),
        end(R_LOWER_ARM), // wrist
        origin(L_UPPER_ARM),
        origin(L_LOWER_ARM),
        end(L_LOWER_ARM),
        origin(R_UPPER_LEG),
        origin(R_LOWER_LEG),
        end(R_LOWER_LEG), // ankle
        origin(L_UPPER_LEG),
        origin(L_LOWER_LEG),
        end(L_LOWER_LEG),
    ]
}

#[cfg(test)]
mod tests {
    use super::*;
    use proptest::prelude::*;

    fn pose_strategy() -> impl Strategy<Value = Vec<f64>> {
        (prop::collection::vec(-1000.0..1000.0f64, 3), prop::collection::vec(-3.2..3.2f64, N_DOF - 3))
            .prop_map(|(t, r)| t.into_iter().chain(r).collect())
    }

    #[test]
    fn rest_pose_is_upright_facing_plus_y() {
        let dims = BodyDims::default();
        let frames = forward_kinematics(&[0.0; N_DOF], &dims).unwrap();
        let j = joints_from_frames(&frames, &dims);
        assert!(j[1].z > j[0].z, "thorax above pelvis");
        assert!(j[2].z > j[1].z, "head above thorax");
        assert!(j[3].x > 0.0 && j[6].x < 0.0, "right shoulder at +x");
        assert!(j[11].z < j[10].z && j[10].z < j[9].z, "right leg hangs down");
        assert!((j[5].z - (j[3].z - 290.0 - 260.0)).abs() < 1e-9);
    }

    proptest! {
        #[test]
        fn parts_keep_their_lengths_and_stay_joined(pose in pose_strategy()) {
            let dims = BodyDims::default();
            let frames = forward_kinematics(&pose, &dims).unwrap();
            for (p, parent) in PARENT.iter().enumerate().skip(1) {
                let parent = parent.unwrap();
                // The child's base is where the parent says it is attached.
                let expected = frames.part[parent].apply(&dims.offset_in_parent(p));
                prop_assert!((frames.part[p].translation - expected).norm() < 1e-9);
            }
            let j = joints_from_frames(&frames, &dims);
            prop_assert!(((j[5] - j[4]).norm() - dims.length[R_LOWER_ARM]).abs() < 1e-9);
            prop_assert!(((j[4] - j[3]).norm() - dims.length[R_UPPER_ARM]).abs() < 1e-9);
            prop_assert!(((j[14] - j[13]).norm() - dims.length[L_LOWER_LEG]).abs() < 1e-9);
            prop_assert!(((j[1] - j[0]).norm() - dims.length[TORSO]).abs() < 1e-9);
        }
    }
}
