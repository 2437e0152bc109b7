//! The stiffness pull back to the start pose (a departure from the paper).

use crate::body::{BodyFrames, DOF_SLICE, N_DOF, N_PARTS, PARENT};
use crate::math::{euler_xyz, na, Matrix3, Vector};

use super::config::RefineConfig;
use super::{GVector, HMatrix};


/// The start of a refinement and the stiffness that pulls the joints back to it.
#[derive(Clone, Copy)]
pub(super) struct Pull<'a> {
    pub(super) current: &'a [f64; N_DOF],
    pub(super) start: &'a [f64; N_DOF],
    /// kappa in the units of the summed Gauss-Newton system (mm^2 per rad^2).
    pub(super) kappa: f64,
}

/// Each joint's rotation from its current angles back to its start, as a rotation vector in
/// the parent's frame (a 1-DoF joint: the angle difference about its axis).
pub(super) fn joint_errors(current: &[f64; N_DOF], start: &[f64; N_DOF]) -> [Vector; N_PARTS] {
    let mut out = [Vector::zeros(); N_PARTS];
    for (j, e) in out.iter_mut().enumerate().skip(1) {
        let (s, count) = DOF_SLICE[j];
        if count == 1 {
            *e = Vector::new(start[s] - current[s], 0.0, 0.0);
        } else {
            let r_cur = euler_xyz(current[s], current[s + 1], current[s + 2]);
            let r0 = euler_xyz(start[s], start[s + 1], start[s + 2]);
            *e = na::Rotation3::from_matrix_unchecked(r0 * r_cur.transpose()).scaled_axis();
        }
    }
    out
}

/// The Tikhonov pull (departure from the paper, whose refinement has none): the energy
/// `1/2 kappa sum_j |log(R0_j R_j^T)|^2` over the joints (geodesic distance to the start pose,
/// the torso excluded) adds `kappa I` to each joint's block and `kappa e_j` to its force. A limb
/// that few scene points see (a forearm beside the torso has ten of two thousand) otherwise
/// swings wherever those few pull it; with the pull it keeps the sampled pose (the motion
/// prior's guess) unless the data say otherwise.
pub(super) fn prior_pull(frames: &BodyFrames, pull: &Pull<'_>, a: &mut HMatrix, g: &mut GVector) {
    let errors = joint_errors(pull.current, pull.start);
    for (j, e) in errors.iter().enumerate().skip(1) {
        let (s, count) = DOF_SLICE[j];
        if count == 1 {
            a[(s, s)] += pull.kappa;
            g[s] += pull.kappa * e.x;
        } else {
            // The solver's unknowns for a 3-DoF joint are a world-frame rotation vector.
            let parent = PARENT[j].map(|p| frames.part[p].rotation).unwrap_or_else(Matrix3::identity);
            let w = parent * e;
            for c in 0..3 {
                a[(s + c, s + c)] += pull.kappa;
                g[s + c] += pull.kappa * w[c];
            }
        }
    }
}

/// The pull's energy in the units of D: `10 stiffness sum_j |e_j|^2` (mm^2).
pub(super) fn prior_cost(cfg: &RefineConfig, current: &[f64; N_DOF], start: &[f64; N_DOF]) -> f64 {
    if cfg.stiffness <= 0.0 {
        return 0.0;
    }
    10.0 * cfg.stiffness * joint_errors(current, start).iter().map(|e| e.norm_squared()).sum::<f64>()
}
