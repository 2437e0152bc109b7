//! The normalised step (Eqs. 34-37) and its application to the pose, clamped (Eq. 41).

use crate::body::{BodyFrames, JointLimits, DOF_SLICE, N_DOF, N_PARTS, PARENT, TORSO};
use crate::math::{euler_xyz, euler_xyz_from_matrix, na, rotation_from_vector, Vector};

use super::config::{RefineConfig, Solver};
use super::pull::{prior_pull, Pull};
use super::sums::{accumulate, PartStats};
use super::GVector;


/// Which block of the Jacobi solver a generalised coordinate belongs to (the torso's
/// translation and rotation form one).
fn block_of(col: usize) -> usize {
    (0..N_PARTS).find(|&j| col >= DOF_SLICE[j].0 && col < DOF_SLICE[j].0 + DOF_SLICE[j].1).unwrap_or(TORSO)
}

/// The normalised step `delta` (Eqs. 34-37 with `rho`, `lambda` as described in the module
/// docs) and the RMS displacement of the correspondences it predicts, in mm.
pub(super) fn solve(frames: &BodyFrames, stats: &[PartStats; N_PARTS], cfg: &RefineConfig, pull: Option<Pull<'_>>) -> Option<(GVector, f64)> {
    let (h, mut g, w_total) = accumulate(frames, stats, cfg.plane_weight);
    // No inlier exerts a force (w_total is 0, or NaN from a degenerate pose).
    if w_total.partial_cmp(&0.0) != Some(std::cmp::Ordering::Greater) {
        return None;
    }
    let mut a = h;
    if let Some(pull) = pull {
        prior_pull(frames, &pull, &mut a, &mut g);
    }
    if cfg.solver == Solver::Jacobi {
        for r in 0..N_DOF {
            for c in 0..N_DOF {
                if block_of(r) != block_of(c) {
                    a[(r, c)] = 0.0;
                }
            }
        }
    }
    for i in 0..N_DOF {
        // Relative to each diagonal entry, so that the step does not depend on the length unit
        // (translations and rotations scale differently); a DoF no point acts on has a zero
        // row and column and zero gradient: give it a unit diagonal, and so a zero step.
        // (With the stiffness on, such a DoF keeps the pull's kappa: its step returns it home.)
        let d = h[(i, i)];
        if d > 0.0 {
            a[(i, i)] += (cfg.damping + 1e-9) * d;
        } else if a[(i, i)] <= 0.0 {
            a[(i, i)] = 1.0;
        }
    }
    // Eq. 34, Eq. 35, Eq. 36, Eq. 37: the update, its step sizes the Gauss-Newton normalisation.
    let delta = na::Cholesky::new(a)?.solve(&g);
    if !delta.iter().all(|v| v.is_finite()) {
        return None;
    }
    let rms = (delta.dot(&(h * delta)).max(0.0) / w_total).sqrt();
    Some((delta, rms))
}


/// `x + alpha delta` in pose coordinates, clamped (Eq. 41).
pub(super) fn apply_step(pose: &[f64; N_DOF], frames: &BodyFrames, delta: &GVector, alpha: f64, limits: &JointLimits) -> [f64; N_DOF] {
    let mut out = *pose;
    for r in 0..3 {
        out[r] += alpha * delta[r];
    }
    for j in 0..N_PARTS {
        let (start, count) = DOF_SLICE[j];
        if count == 1 {
            out[start] += alpha * delta[start];
            continue;
        }
        let omega = alpha * Vector::new(delta[start], delta[start + 1], delta[start + 2]);
        let local = match PARENT[j] {
            Some(parent) => frames.part[parent].rotation.tr_mul(&omega),
            None => omega,
        };
        let current = [pose[start], pose[start + 1], pose[start + 2]];
        let r = rotation_from_vector(&local) * euler_xyz(current[0], current[1], current[2]);
        out[start..start + 3].copy_from_slice(&euler_xyz_from_matrix(&r, current));
    }
    // Eq. 41: x_lb <= x + dx <= x_ub
    limits.clamp(&mut out);
    out
}
