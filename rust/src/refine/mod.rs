//! Local optimisation by simulated physical forces and moments (paper Section V-B, Eqs. 32-41).
//!
//! One iteration, for one pose:
//! 1. correspondences: every scene point `p_i` is assigned to its nearest model point `p'_i`
//!    (on part `k(i)`, with model normal `n_p'`);
//! 2. a force per point (Eq. 32), `F_i = rho(m_F |p_i p'_i|) a_i` with `m_F = cos(n_p, n_p')`
//!    and `a_i` the unit vector from `p'_i` to `p_i`; `rho(u) = u` up to the truncation of the
//!    likelihood and 0 beyond (outliers pull on nothing), so `F_i = m_F (p_i - p'_i)`;
//!    *departure from the paper*: a point whose normal faces away from the model's
//!    (`m_F <= 0`) exerts no force either, since a negative `m_F` would push the model away.
//!    The truncation applies to `m_F |p p'|` as Eq. 32 says, not to D's `m_d |p p'|`: a point
//!    D already counts as an outlier can still pull when its normals are far from aligned.
//!    Measured, cutting those too gave a better median (1.0 against 1.4 mm) but fewer starts
//!    converged within 10 iterations (90 % against 97 %), since a far-off limb loses its pull;
//! 3. its moment about every joint `c_j` it acts through (Eq. 33), `M_ij = L_ij x F_i` with
//!    `L_ij = p'_i - c_j` (the paper writes `F x L` with `L` pointing from the force to the
//!    centre, the same vector);
//! 4. hierarchical accumulation (Eqs. 38-40): the torso's translation takes `sum F_i` and its
//!    rotation `sum M_i0` over every point; a joint `j` takes the moments of the points on its
//!    part and on all its descendants; a 1-DoF joint (elbow, knee) keeps only the component
//!    about its X axis;
//! 5. the update `dx` (Eqs. 34-37) and the clamp to the joint limits (Eq. 41).
//!
//! **Step sizes** (the paper's `rho`, `lambda` and per-(part, ancestor) weights of Eqs. 34-40,
//! left open there). With `F_i = w_i (p_i - p'_i)`, the summed forces and moments are exactly
//! the gradient of `E = 1/2 sum_i w_i |p_i - p'_i|^2` with respect to the torso translation and
//! to an infinitesimal world-frame rotation vector `omega_j` of every joint (a point on part k
//! moves by `dt + sum_{j ancestor of k} omega_j x (p' - c_j)`, Jacobian `J_i`). A fixed
//! `lambda` would have to scale with S and with the squared lever arms (mm^2), and no single
//! value is right for a torso and a forearm. So the accumulated forces and moments `g` are
//! multiplied by the inverse of the Gauss-Newton matrix of the same fit, `delta = (H + damping
//! diag H)^-1 g`, which makes the step scale-free (the same for any S, in mm or in m):
//! * `H = sum_i w_i [(1 - beta) J_i^T J_i + beta J_i^T n_i n_i^T J_i]`, a blend of the
//!   point-to-point matrix (for one joint alone, the sum of squared perpendicular lever arms,
//!   and for the translation the summed weight, i.e. the point count for unit weights) and the
//!   point-to-plane one (`n_i` the model normal). Measured (40 starts up to 15 deg / 50 mm
//!   off, S = 2000, 3 mm noise, 10 % outliers; median mean-joint error after 10 iterations):
//!   point to point alone (`beta = 0`) crawls, 23 mm (3 mm after 30), because a cylinder slid
//!   along its surface only feels the normal part of each displacement; `beta = 0.99`
//!   (default) reaches about 1.4 mm in 6-7 iterations; pure point to plane (`beta = 1`) did
//!   as well here, but is blind along a cylinder's axis, so a little point to point is kept.
//! * [`Solver::GaussNewton`] (default) solves the coupled 25x25 system; [`Solver::Jacobi`]
//!   keeps only each joint's own block (the torso's translation and rotation as one 6x6 block),
//!   i.e. the paper's independent per-part update with normalised weights. Jacobi overshoots
//!   when a parent and a child both remove the same displacement, so the line search keeps
//!   halving: on the same scenes it left 17 mm after 10 iterations and 10 mm after 30, so it is
//!   kept as an option only.
//! * The step is then scaled by `alpha` (starting at `step`), halved when D does not decrease
//!   (the trial pose is not accepted) and doubled back towards `step` after an accepted one.
//!
//! `H` and the gradient are assembled from a few sums per part (weight; first and second
//! moments of `p'` about the part's origin; `n n^T`, `(q x n) n^T`, `(q x n)(q x n)^T`; force
//! and torque), moved to each ancestor joint in closed form, so the cost per point is a few
//! dozen multiply-adds next to the nearest-point query; the 25x25 system (Cholesky) is solved
//! once per iteration, in about 5 us.
//!
//! **From rotation vector to Euler angles.** The rotation vector `omega_j` (world frame) is
//! moved into the parent's frame, `omega_local = R_parent^T omega_j`, composed with the joint's
//! current rotation, `R' = exp([omega_local]) Rz Ry Rx`, and `R'` is converted back to the
//! `(tx, ty, tz)` nearest the current angles ([`crate::math::euler_xyz_from_matrix`]). This is
//! exact for any step size and has no singular Jacobian; near gimbal lock (`ty = +-pi/2`) the
//! extraction keeps `tx` and puts the rest in `tz`. For a 1-DoF joint, `R_parent^T a_j = X`
//! exactly, so its angle just adds `delta`.
//!
//! **Stopping**: when the forces and moments balance (the Gauss-Newton step would move the
//! inlier correspondences by less than `tol` mm, root mean square), when D improves by less
//! than `min_improvement` (relative) or cannot be improved within `max_halvings` halvings, or
//! after `max_iter` iterations (one iteration = one trial pose = one nearest-point pass). D of
//! the returned pose is never above D of the (clamped) start.

//!
//! The files, one concept each: [`config`] (the parameters and the outcome), [`sums`] (the
//! correspondences, the per-part sums, forces and moments, and their accumulation up the tree),
//! [`pull`] (the stiffness pull), [`step`] (the normalised step and its application) and
//! [`search`] (the line search, the iteration driver and the batch over particles).

mod config;
mod pull;
mod search;
mod step;
mod sums;
mod timing;

pub use config::{RefineConfig, RefineOutcome, Solver, StopReason};
pub use search::RefineProblem;
pub use timing::time_evaluate;

use crate::body::N_DOF;
use crate::math::na;

/// The Gauss-Newton matrix over the 25 generalised coordinates.
type HMatrix = na::SMatrix<f64, N_DOF, N_DOF>;
/// The accumulated forces and moments (the gradient), or a step.
type GVector = na::SVector<f64, N_DOF>;

#[cfg(test)]
mod tests;
