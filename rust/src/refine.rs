//! Local optimisation by simulated physical forces and moments (paper Section V-B, Eqs 32-41).
//!
//! One iteration, for one pose:
//! 1. correspondences: every scene point `p_i` is assigned to its nearest model point `p'_i`
//!    (on part `k(i)`, with model normal `n_p'`);
//! 2. a force per point (Eq 32), `F_i = rho(m_F |p_i p'_i|) a_i` with `m_F = cos(n_p, n_p')`
//!    and `a_i` the unit vector from `p'_i` to `p_i`; `rho(u) = u` up to the truncation of the
//!    likelihood and 0 beyond (outliers pull on nothing), so `F_i = m_F (p_i - p'_i)`;
//!    *departure from the paper*: a point whose normal faces away from the model's
//!    (`m_F <= 0`) exerts no force either, since a negative `m_F` would push the model away.
//!    The truncation applies to `m_F |p p'|` as Eq 32 says, not to D's `m_d |p p'|`: a point
//!    D already counts as an outlier can still pull when its normals are far from aligned.
//!    Measured, cutting those too gave a better median (1.0 against 1.4 mm) but fewer starts
//!    converged within 10 iterations (90 % against 97 %), since a far-off limb loses its pull;
//! 3. its moment about every joint `c_j` it acts through (Eq 33), `M_ij = L_ij x F_i` with
//!    `L_ij = p'_i - c_j` (the paper writes `F x L` with `L` pointing from the force to the
//!    centre, the same vector);
//! 4. hierarchical accumulation (Eqs 38-40): the torso's translation takes `sum F_i` and its
//!    rotation `sum M_i0` over every point; a joint `j` takes the moments of the points on its
//!    part and on all its descendants; a 1-DoF joint (elbow, knee) keeps only the component
//!    about its X axis;
//! 5. the update `dx` (Eqs 34-37) and the clamp to the joint limits (Eq 41).
//!
//! **Step sizes** (the paper's `rho`, `lambda` and per-(part, ancestor) weights of Eqs 34-40,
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

use crate::batch::map_indexed;
use crate::body::kinematics::forward_kinematics_unchecked;
use crate::body::{BodyDims, BodyFrames, JointLimits, DOF_SLICE, N_DOF, N_PARTS, PARENT, TORSO};
use crate::error::{check_finite, check_len, CoreError, Result};
use crate::likelihood::{LikelihoodConfig, Scene};
use crate::math::{euler_xyz, euler_xyz_from_matrix, na, rotation_from_vector, Matrix3, Vector};
use crate::nearest::{project_point_body, project_point_body_hinted, PosedBody};

type HMatrix = na::SMatrix<f64, N_DOF, N_DOF>;
type GVector = na::SVector<f64, N_DOF>;

/// How the accumulated forces and moments become a pose increment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// Each joint normalised by its own block only (the paper's independent per-part update).
    Jacobi,
    /// The coupled Gauss-Newton system over all 25 DoFs.
    GaussNewton,
}

/// Parameters of the refinement.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineConfig {
    /// Maximum number of iterations (trial poses), each one nearest-point pass.
    pub max_iter: usize,
    /// Balance tolerance in mm: stop when the step would move the correspondences by less.
    pub tol: f64,
    /// Stop when an accepted step lowers D by less than this fraction of D.
    pub min_improvement: f64,
    /// Initial step scale alpha (1 = the full normalised step).
    pub step: f64,
    /// How many times a step may be halved in a row before giving up.
    pub max_halvings: usize,
    /// Levenberg-Marquardt damping: H + damping * diag(H).
    pub damping: f64,
    /// Blend of the two Gauss-Newton matrices, in [0, 1]: 0 = point to point (safe, slow to
    /// slide along a surface), 1 = point to plane (fast, blind along a cylinder's axis).
    pub plane_weight: f64,
    pub solver: Solver,
    /// Tikhonov stiffness pulling every joint (not the torso) back towards the start pose, as
    /// scene points per thousand at a 100 mm lever arm (0 = off). See `prior_pull`.
    pub stiffness: f64,
}

impl Default for RefineConfig {
    fn default() -> Self {
        Self { max_iter: 10, tol: 0.3, min_improvement: 1e-4, step: 1.0, max_halvings: 4, damping: 0.01, plane_weight: 0.99, solver: Solver::GaussNewton, stiffness: 0.0 }
    }
}

impl RefineConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| Err(CoreError::Invalid { what: "refine config", reason });
        if self.max_iter > 100_000 {
            return bad(format!("max_iter must be at most 100000, got {}", self.max_iter));
        }
        if !(self.tol.is_finite() && self.tol >= 0.0) {
            return bad(format!("tol must be a distance >= 0 in mm, got {}", self.tol));
        }
        if !(self.min_improvement.is_finite() && self.min_improvement >= 0.0) {
            return bad(format!("min_improvement must be >= 0, got {}", self.min_improvement));
        }
        if !(self.step.is_finite() && self.step > 0.0 && self.step <= 4.0) {
            return bad(format!("step must lie in (0, 4], got {}", self.step));
        }
        if self.max_halvings > 60 {
            return bad(format!("max_halvings must be at most 60, got {}", self.max_halvings));
        }
        if !(self.plane_weight.is_finite() && (0.0..=1.0).contains(&self.plane_weight)) {
            return bad(format!("plane_weight must lie in [0, 1], got {}", self.plane_weight));
        }
        if !(self.stiffness.is_finite() && self.stiffness >= 0.0) {
            return bad(format!("stiffness must be >= 0, got {}", self.stiffness));
        }
        if !(self.damping.is_finite() && self.damping >= 0.0) {
            return bad(format!("damping must be >= 0, got {}", self.damping));
        }
        Ok(())
    }
}

/// Why the refinement of one pose stopped.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum StopReason {
    /// The forces and moments balance (the step is below `tol`), or no point exerts a force.
    Balanced,
    /// D stopped improving.
    NotImproving,
    /// `max_iter` iterations were used.
    MaxIter,
}

/// The result of refining one pose.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RefineOutcome {
    pub pose: [f64; N_DOF],
    /// D (Eq 30) of `pose`.
    pub distance: f64,
    pub iterations: usize,
    pub stop: StopReason,
}

/// Per-part sums over the inlier points assigned to the part, with `q = p' - c_k` (the model
/// point relative to the part's origin), `r = p - p'`, `n` the model normal at `p'` and
/// `u = q x n`.
#[derive(Clone, Copy, Debug)]
struct PartStats {
    /// sum w
    w: f64,
    /// sum w q
    s1: Vector,
    /// sum w q q^T
    s2: Matrix3,
    /// sum w n n^T
    nn: Matrix3,
    /// sum w u n^T
    un: Matrix3,
    /// sum w u u^T
    uu: Matrix3,
    /// sum F = sum w r
    f: Vector,
    /// sum q x F
    tq: Vector,
}

impl PartStats {
    const ZERO: PartStats = PartStats {
        w: 0.0,
        s1: Vector::new(0.0, 0.0, 0.0),
        s2: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        nn: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        un: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        uu: Matrix3::new(0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0, 0.0),
        f: Vector::new(0.0, 0.0, 0.0),
        tq: Vector::new(0.0, 0.0, 0.0),
    };
}

/// The hint of a point not yet assigned to any part.
const NO_HINT: u8 = u8::MAX;

/// Correspondences of every scene point at `body`, D (Eq 30) and the per-part force sums.
/// `hints` holds each point's previous part, [`NO_HINT`] at first (speed only: the result does
/// not depend on it).
fn evaluate(body: &PosedBody, scene: &Scene, lk: &LikelihoodConfig, hints: &mut [u8], stats: &mut [PartStats; N_PARTS]) -> f64 {
    *stats = [PartStats::ZERO; N_PARTS];
    let mut sum = 0.0;
    for ((p, n), hint) in scene.points.iter().zip(&scene.normals).zip(hints.iter_mut()) {
        // No hint yet (the first pass): start from the part with the lowest bound instead.
        let c = if (*hint as usize) < N_PARTS { project_point_body_hinted(body, p, *hint as usize) } else { project_point_body(body, p) };
        *hint = c.part as u8;
        let proj = &c.projection;
        // Eq. 31
        sum += lk.point_distance(proj.distance, n, &proj.normal);
        // Eq. 32: F = rho(m_F |p p'|) a, m_F = cos(n_p, n_p'); rho(u) = u below the truncation, else 0.
        let m_f = n.dot(&proj.normal);
        if m_f <= 0.0 || m_f * proj.distance > lk.truncation {
            continue;
        }
        let force = m_f * (p - proj.point);
        let q = proj.point - body.frame(c.part).translation;
        let st = &mut stats[c.part];
        st.w += m_f;
        st.s1 += m_f * q;
        st.s2 += (m_f * q) * q.transpose();
        let n_m = proj.normal;
        let u = q.cross(&n_m);
        st.nn += (m_f * n_m) * n_m.transpose();
        st.un += (m_f * u) * n_m.transpose();
        st.uu += (m_f * u) * u.transpose();
        st.f += force;
        // Eq. 33 (about the part's own origin; moved to other joints in `accumulate`).
        st.tq += q.cross(&force);
    }
    // Eq. 30
    sum / scene.len() as f64
}

#[inline]
fn skew(v: &Vector) -> Matrix3 {
    Matrix3::new(0.0, -v.z, v.y, v.z, 0.0, -v.x, -v.y, v.x, 0.0)
}

/// The columns a part's DoFs move: the world axes for a 3-DoF joint, its X axis for a 1-DoF one.
#[inline]
fn dof_axes(frames: &BodyFrames, part: usize) -> (usize, usize, Matrix3) {
    let (start, count) = DOF_SLICE[part];
    if count == 3 {
        (start, 3, Matrix3::identity())
    } else {
        let a = frames.part[part].rotation.column(0).into_owned();
        (start, 1, Matrix3::from_columns(&[a, Vector::zeros(), Vector::zeros()]))
    }
}

/// Eqs 38-40: the gradient `g` (summed forces, and moments about each joint of the points on
/// it and its descendants) and the Gauss-Newton matrix `H` in the generalised coordinates
/// (torso translation, one rotation vector per 3-DoF joint, one angle per 1-DoF joint).
fn accumulate(frames: &BodyFrames, stats: &[PartStats; N_PARTS], plane_weight: f64) -> (HMatrix, GVector, f64) {
    let (wp, wq) = (1.0 - plane_weight, plane_weight);
    let mut h = HMatrix::zeros();
    let mut g = GVector::zeros();
    let mut w_total = 0.0;
    let axes: [(usize, usize, Matrix3); N_PARTS] = std::array::from_fn(|j| dof_axes(frames, j));
    for (k, st) in stats.iter().enumerate() {
        if st.w <= 0.0 {
            continue;
        }
        w_total += st.w;
        let c_k = frames.part[k].translation;
        // The joints part k hangs from, itself first, up to the torso.
        let mut chain = [0usize; 4];
        let mut len = 0;
        let mut j = Some(k);
        while let Some(q) = j {
            chain[len] = q;
            len += 1;
            j = PARENT[q];
        }
        let chain = &chain[..len];
        // Eq. 38: the torso translation takes every force.
        for r in 0..3 {
            g[r] += st.f[r];
            for c in 0..3 {
                h[(r, c)] += wp * if r == c { st.w } else { 0.0 } + wq * st.nn[(r, c)];
            }
        }
        let trace_s2 = st.s2.trace();
        for &j1 in chain {
            let (start1, n1, a1) = axes[j1];
            // Lever arms about joint j1 are q + o1.
            let o1 = c_k - frames.part[j1].translation;
            // Eqs. 39-40: moment about joint j1, sum (q + o1) x F, projected on its DoF axes.
            let m = st.tq + o1.cross(&st.f);
            let gm = a1.transpose() * m;
            for r in 0..n1 {
                g[start1 + r] += gm[r];
            }
            // Translation-rotation coupling: point-to-point sum w (-[q + o1]_x), point-to-plane
            // sum w n ((q + o1) x n)^T.
            let b = (wp * -skew(&(st.s1 + st.w * o1)) + wq * (st.un.transpose() + st.nn * skew(&o1).transpose())) * a1;
            for r in 0..3 {
                for c in 0..n1 {
                    h[(r, start1 + c)] += b[(r, c)];
                    h[(start1 + c, r)] += b[(r, c)];
                }
            }
            for &j2 in chain {
                let (start2, n2, a2) = axes[j2];
                let o2 = c_k - frames.part[j2].translation;
                // Point to point: sum w ((L1 . L2) I - L2 L1^T) with L = q + o.
                let dot = trace_s2 + st.s1.dot(&(o1 + o2)) + st.w * o1.dot(&o2);
                let outer = st.s2 + o2 * st.s1.transpose() + st.s1 * o1.transpose() + st.w * (o2 * o1.transpose());
                // Point to plane: sum w (L1 x n)(L2 x n)^T.
                let (k1, k2) = (skew(&o1), skew(&o2));
                let plane = st.uu + st.un * k2.transpose() + k1 * st.un.transpose() + k1 * st.nn * k2.transpose();
                let m12 = a1.transpose() * (wp * (Matrix3::identity() * dot - outer) + wq * plane) * a2;
                for r in 0..n1 {
                    for c in 0..n2 {
                        h[(start1 + r, start2 + c)] += m12[(r, c)];
                    }
                }
            }
        }
    }
    (h, g, w_total)
}

/// Which block of the Jacobi solver a generalised coordinate belongs to (the torso's
/// translation and rotation form one).
fn block_of(col: usize) -> usize {
    (0..N_PARTS).find(|&j| col >= DOF_SLICE[j].0 && col < DOF_SLICE[j].0 + DOF_SLICE[j].1).unwrap_or(TORSO)
}

/// The normalised step `delta` (Eqs 34-37 with `rho`, `lambda` as described in the module
/// docs) and the RMS displacement of the correspondences it predicts, in mm.
fn solve(frames: &BodyFrames, stats: &[PartStats; N_PARTS], cfg: &RefineConfig, pull: Option<Pull<'_>>) -> Option<(GVector, f64)> {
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
    let delta = na::Cholesky::new(a)?.solve(&g);
    if !delta.iter().all(|v| v.is_finite()) {
        return None;
    }
    let rms = (delta.dot(&(h * delta)).max(0.0) / w_total).sqrt();
    Some((delta, rms))
}

/// The start of a refinement and the stiffness that pulls the joints back to it.
#[derive(Clone, Copy)]
struct Pull<'a> {
    current: &'a [f64; N_DOF],
    start: &'a [f64; N_DOF],
    /// kappa in the units of the summed Gauss-Newton system (mm^2 per rad^2).
    kappa: f64,
}

/// Each joint's rotation from its current angles back to its start, as a rotation vector in
/// the parent's frame (a 1-DoF joint: the angle difference about its axis).
fn joint_errors(current: &[f64; N_DOF], start: &[f64; N_DOF]) -> [Vector; N_PARTS] {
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
fn prior_pull(frames: &BodyFrames, pull: &Pull<'_>, a: &mut HMatrix, g: &mut GVector) {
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
fn prior_cost(cfg: &RefineConfig, current: &[f64; N_DOF], start: &[f64; N_DOF]) -> f64 {
    if cfg.stiffness <= 0.0 {
        return 0.0;
    }
    10.0 * cfg.stiffness * joint_errors(current, start).iter().map(|e| e.norm_squared()).sum::<f64>()
}

/// `x + alpha delta` in pose coordinates, clamped (Eq 41).
fn apply_step(pose: &[f64; N_DOF], frames: &BodyFrames, delta: &GVector, alpha: f64, limits: &JointLimits) -> [f64; N_DOF] {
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

/// Everything one refinement needs besides the pose.
#[derive(Clone, Debug)]
pub struct RefineProblem<'a> {
    pub dims: &'a BodyDims,
    pub scene: &'a Scene,
    pub likelihood: &'a LikelihoodConfig,
    pub limits: &'a JointLimits,
    pub config: &'a RefineConfig,
}

impl RefineProblem<'_> {
    pub fn validate(&self) -> Result<()> {
        self.likelihood.validate()?;
        self.config.validate()?;
        if self.scene.is_empty() {
            return Err(CoreError::Invalid { what: "scene points", reason: "there are no points (S = 0)".into() });
        }
        Ok(())
    }

    fn posed(&self, pose: &[f64; N_DOF]) -> PosedBody {
        PosedBody::new(forward_kinematics_unchecked(pose, self.dims), self.dims.clone())
    }

    fn start(&self, pose: &[f64]) -> Result<[f64; N_DOF]> {
        check_len("pose", pose, N_DOF)?;
        check_finite("pose", pose)?;
        let mut x = [0.0; N_DOF];
        x.copy_from_slice(pose);
        self.limits.clamp(&mut x);
        Ok(x)
    }

    /// One iteration at the initial step scale, without the line search: the (clamped) start
    /// pose moved by `step * delta` and clamped. For parity tests against the NumPy reference.
    pub fn step_once(&self, pose: &[f64]) -> Result<[f64; N_DOF]> {
        self.validate()?;
        let x = self.start(pose)?;
        let body = self.posed(&x);
        let mut hints = vec![NO_HINT; self.scene.len()];
        let mut stats = [PartStats::ZERO; N_PARTS];
        evaluate(&body, self.scene, self.likelihood, &mut hints, &mut stats);
        Ok(match solve(&body.frames, &stats, self.config, None) {
            Some((delta, _)) => apply_step(&x, &body.frames, &delta, self.config.step, self.limits),
            None => x,
        })
    }

    /// Refine one pose `x: (25,)`.
    pub fn refine(&self, pose: &[f64]) -> Result<RefineOutcome> {
        self.validate()?;
        Ok(self.refine_unchecked(self.start(pose)?))
    }

    fn refine_unchecked(&self, mut x: [f64; N_DOF]) -> RefineOutcome {
        let cfg = self.config;
        let start = x;
        // kappa in summed units: stiffness points per thousand at a 100 mm lever arm.
        let kappa = cfg.stiffness * 1e4 * self.scene.len() as f64 / 1000.0;
        let mut hints = vec![NO_HINT; self.scene.len()];
        let mut stats = [PartStats::ZERO; N_PARTS];
        let mut trial_stats = [PartStats::ZERO; N_PARTS];
        let mut body = self.posed(&x);
        let mut d = evaluate(&body, self.scene, self.likelihood, &mut hints, &mut stats);
        // The objective the line search minimises: D plus the pull's energy (zero at the start,
        // so D of the result is never above D of the start).
        let mut objective = d;
        let mut alpha = cfg.step;
        let mut iterations = 0;
        let stop = 'outer: loop {
            if iterations >= cfg.max_iter {
                break StopReason::MaxIter;
            }
            let pull = (kappa > 0.0).then_some(Pull { current: &x, start: &start, kappa });
            let Some((delta, rms)) = solve(&body.frames, &stats, cfg, pull) else { break StopReason::Balanced };
            if rms < cfg.tol || objective <= 0.0 {
                break StopReason::Balanced;
            }
            let mut halvings = 0;
            loop {
                let trial = apply_step(&x, &body.frames, &delta, alpha, self.limits);
                iterations += 1;
                let trial_body = self.posed(&trial);
                let d_trial = evaluate(&trial_body, self.scene, self.likelihood, &mut hints, &mut trial_stats);
                let objective_trial = d_trial + prior_cost(cfg, &trial, &start);
                if objective_trial < objective {
                    let improvement = objective - objective_trial;
                    x = trial;
                    body = trial_body;
                    std::mem::swap(&mut stats, &mut trial_stats);
                    let old = objective;
                    d = d_trial;
                    objective = objective_trial;
                    alpha = (2.0 * alpha).min(cfg.step);
                    if improvement < cfg.min_improvement * old {
                        break 'outer StopReason::NotImproving;
                    }
                    break;
                }
                // The objective rose (or stayed): shrink the step and try again from the same pose.
                alpha *= 0.5;
                halvings += 1;
                if halvings > cfg.max_halvings || rms * alpha < 0.01 * cfg.tol {
                    break 'outer StopReason::NotImproving;
                }
                if iterations >= cfg.max_iter {
                    break 'outer StopReason::MaxIter;
                }
            }
        };
        RefineOutcome { pose: x, distance: d, iterations, stop }
    }

    /// Refine `poses: (N, 25)` row-major, in parallel over particles on `threads` workers (0 =
    /// one per core). Identical results for any thread count.
    pub fn refine_batch(&self, poses: &[f64], threads: usize) -> Result<Vec<RefineOutcome>> {
        self.validate()?;
        if poses.len() % N_DOF != 0 {
            return Err(CoreError::Shape { what: "poses", expected: format!("(N, {N_DOF})"), got: format!("{} values", poses.len()) });
        }
        check_finite("poses", poses)?;
        let starts: Vec<[f64; N_DOF]> = poses.chunks_exact(N_DOF).map(|p| self.start(p)).collect::<Result<_>>()?;
        map_indexed(starts.len(), threads, |i| self.refine_unchecked(starts[i]))
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::body::{forward_kinematics, joints_from_frames, N_JOINTS};
    use crate::likelihood::distance_term;
    use proptest::prelude::*;

    /// Deterministic pseudo-random numbers in [0, 1) (a 64-bit LCG), to keep tests seeded.
    struct Lcg(u64);
    impl Lcg {
        fn next(&mut self) -> f64 {
            self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            (self.0 >> 11) as f64 / (1u64 << 53) as f64
        }
        fn normal(&mut self) -> f64 {
            let (u, v) = (self.next().max(1e-300), self.next());
            (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
        }
    }

    /// A standing pose with bent elbows and knees, 1 m up.
    fn truth() -> [f64; N_DOF] {
        let mut x = [0.0; N_DOF];
        x[2] = 1000.0;
        x[5] = 0.4;
        x[6] = 0.5; // right shoulder forward
        x[7] = -0.4; // and out
        x[9] = 0.8; // right elbow
        x[10] = 0.2;
        x[11] = 0.5;
        x[13] = 0.6;
        x[14] = 0.3;
        x[17] = -0.5; // right knee
        x[18] = -0.1;
        x[21] = -0.2;
        x[22] = 0.1;
        x
    }

    /// Points and normals sampled on the model's lateral surfaces at `pose`, with Gaussian
    /// noise of `noise` mm and a fraction `outliers` of points spread over a 2 m box.
    fn sample_scene(pose: &[f64; N_DOF], s: usize, noise: f64, outliers: f64, rng: &mut Lcg) -> Scene {
        let dims = BodyDims::default();
        let frames = forward_kinematics(pose, &dims).unwrap();
        // Lateral surface and both caps of every part, sampled by area.
        let semi = |k: usize| if k == TORSO { (dims.radius[0], dims.torso_radius_y) } else { (dims.radius[k], dims.radius[k]) };
        let area: Vec<f64> = (0..N_PARTS)
            .map(|k| {
                let (a, b) = semi(k);
                std::f64::consts::PI * ((a + b) * dims.surface_length(k) + 2.0 * a * b)
            })
            .collect();
        let total: f64 = area.iter().sum();
        let mut pts = Vec::new();
        let mut nrm = Vec::new();
        for _ in 0..s {
            if rng.next() < outliers {
                let p = Vector::new(rng.next() * 2000.0 - 1000.0, rng.next() * 2000.0 - 1000.0, rng.next() * 2000.0);
                let n = Vector::new(rng.normal(), rng.normal(), rng.normal()).normalize();
                pts.extend_from_slice(p.as_slice());
                nrm.extend_from_slice(n.as_slice());
                continue;
            }
            let mut u = rng.next() * total;
            let mut k = 0;
            while k + 1 < N_PARTS && u > area[k] {
                u -= area[k];
                k += 1;
            }
            let (a, b) = semi(k);
            let sign = if crate::body::points_down(k) { -1.0 } else { 1.0 };
            let t = rng.next() * std::f64::consts::TAU;
            let lateral = (a + b) * dims.surface_length(k);
            let (local, n_local) = if rng.next() * (lateral + 2.0 * a * b) < lateral {
                let h = rng.next() * dims.surface_length(k);
                (Vector::new(a * t.cos(), b * t.sin(), sign * h), Vector::new(t.cos() / a, t.sin() / b, 0.0).normalize())
            } else {
                // A cap: uniform over the disc (or ellipse).
                let rho = rng.next().sqrt();
                let far = rng.next() < 0.5;
                let z = if far { sign * dims.surface_length(k) } else { 0.0 };
                let nz = if far { sign } else { -sign };
                (Vector::new(a * rho * t.cos(), b * rho * t.sin(), z), Vector::new(0.0, 0.0, nz))
            };
            let f = &frames.part[k];
            let p = f.apply(&local) + noise * Vector::new(rng.normal(), rng.normal(), rng.normal());
            let n = f.rotation * n_local;
            pts.extend_from_slice(p.as_slice());
            nrm.extend_from_slice(n.as_slice());
        }
        Scene::from_rows(&pts, &nrm).unwrap()
    }

    fn joints(pose: &[f64; N_DOF]) -> [Vector; N_JOINTS] {
        let dims = BodyDims::default();
        joints_from_frames(&forward_kinematics(pose, &dims).unwrap(), &dims)
    }

    fn mean_joint_error(a: &[f64; N_DOF], b: &[f64; N_DOF]) -> f64 {
        let (ja, jb) = (joints(a), joints(b));
        ja.iter().zip(&jb).map(|(p, q)| (p - q).norm()).sum::<f64>() / N_JOINTS as f64
    }

    fn perturb(x: &[f64; N_DOF], deg: f64, mm: f64, rng: &mut Lcg) -> [f64; N_DOF] {
        let mut y = *x;
        for (i, v) in y.iter_mut().enumerate() {
            let s = if i < 3 { mm } else { deg.to_radians() };
            *v += s * (2.0 * rng.next() - 1.0);
        }
        y
    }

    fn problem_parts() -> (BodyDims, LikelihoodConfig, JointLimits) {
        // Limits wide enough for the test poses.
        let mut lower = [-std::f64::consts::PI; N_DOF];
        let mut upper = [std::f64::consts::PI; N_DOF];
        for i in 0..3 {
            lower[i] = f64::NEG_INFINITY;
            upper[i] = f64::INFINITY;
        }
        upper[17] = 0.0;
        upper[21] = 0.0;
        lower[9] = 0.0;
        lower[13] = 0.0;
        (BodyDims::default(), LikelihoodConfig::default(), JointLimits::new(&lower, &upper).unwrap())
    }

    #[test]
    fn converges_from_a_perturbed_start() {
        let (dims, lk, limits) = problem_parts();
        let mut rng = Lcg(7);
        let x0 = truth();
        let scene = sample_scene(&x0, 2000, 3.0, 0.1, &mut rng);
        let cfg = RefineConfig { max_iter: 20, ..Default::default() };
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        let mut errors: Vec<f64> = (0..10)
            .map(|_| mean_joint_error(&prob.refine(&perturb(&x0, 15.0, 50.0, &mut rng)).unwrap().pose, &x0))
            .collect();
        errors.sort_by(f64::total_cmp);
        // Most starts converge to the noise floor; a few fall into another local minimum.
        assert!(errors[7] < 3.0, "sorted mean joint errors {errors:?}");
    }

    #[test]
    fn jacobi_also_descends() {
        let (dims, lk, limits) = problem_parts();
        let mut rng = Lcg(11);
        let x0 = truth();
        let scene = sample_scene(&x0, 1000, 2.0, 0.1, &mut rng);
        let cfg = RefineConfig { max_iter: 40, solver: Solver::Jacobi, ..Default::default() };
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        let start = perturb(&x0, 10.0, 30.0, &mut rng);
        let e0 = mean_joint_error(&start, &x0);
        let out = prob.refine(&start).unwrap();
        assert!(mean_joint_error(&out.pose, &x0) < 0.5 * e0);
    }

    #[test]
    fn an_arm_90_degrees_off_is_not_recovered() {
        // The right arm hangs forward-out in the truth; start it swung 90 degrees further
        // forward. Refinement stops in a local minimum (D no longer improves) far from the truth:
        // the arm's points are beyond the truncation of the swung model arm.
        let (dims, lk, limits) = problem_parts();
        let mut rng = Lcg(7);
        let x0 = truth();
        let scene = sample_scene(&x0, 2000, 3.0, 0.1, &mut rng);
        let cfg = RefineConfig { max_iter: 30, ..Default::default() };
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        let mut start = x0;
        start[6] += std::f64::consts::FRAC_PI_2;
        let out = prob.refine(&start).unwrap();
        let j = joints(&out.pose);
        let jt = joints(&x0);
        assert!((j[5] - jt[5]).norm() > 200.0, "the right wrist was recovered: {} mm", (j[5] - jt[5]).norm());
        assert!(out.stop != StopReason::MaxIter, "{out:?}");
        // The rest of the body still converged.
        assert!((j[11] - jt[11]).norm() < 10.0 && (j[8] - jt[8]).norm() < 10.0);
    }

    #[test]
    fn the_truth_is_a_fixed_point() {
        let (dims, lk, limits) = problem_parts();
        let mut rng = Lcg(5);
        let x0 = truth();
        let scene = sample_scene(&x0, 500, 0.0, 0.0, &mut rng);
        let cfg = RefineConfig::default();
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        let out = prob.refine(&x0).unwrap();
        assert!(out.stop == StopReason::Balanced && out.iterations == 0, "{out:?}");
        assert!(out.distance < 1e-12);
    }

    #[test]
    fn one_and_two_threads_agree() {
        let (dims, lk, limits) = problem_parts();
        let mut rng = Lcg(9);
        let x0 = truth();
        let scene = sample_scene(&x0, 400, 3.0, 0.1, &mut rng);
        let cfg = RefineConfig::default();
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        let poses: Vec<f64> = (0..6).flat_map(|_| perturb(&x0, 15.0, 50.0, &mut rng)).collect();
        let a = prob.refine_batch(&poses, 1).unwrap();
        let b = prob.refine_batch(&poses, 2).unwrap();
        assert_eq!(a, b);
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        let (dims, lk, limits) = problem_parts();
        let mut rng = Lcg(1);
        let scene = sample_scene(&truth(), 50, 0.0, 0.0, &mut rng);
        let cfg = RefineConfig::default();
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        assert!(prob.refine(&[0.0; 24]).is_err());
        let mut nan = truth();
        nan[4] = f64::NAN;
        assert!(prob.refine(&nan).is_err());
        assert!(prob.refine_batch(&[0.0; 26], 1).is_err());
        let bad = RefineConfig { step: -1.0, ..Default::default() };
        assert!(RefineProblem { config: &bad, ..prob.clone() }.refine(&truth()).is_err());
    }

    proptest! {
        #![proptest_config(ProptestConfig::with_cases(12))]
        #[test]
        fn never_worse_and_within_limits(seed in 0u64..1_000_000, deg in 0.0..25.0f64, mm in 0.0..80.0f64) {
            let dims = BodyDims::default();
            let lk = LikelihoodConfig::default();
            let limits = JointLimits::new(
                &[-1e9, -1e9, -1e9, -0.5, -0.5, -3.0, -1.0, -2.0, -1.0, 0.0, -1.0, -0.5, -1.0, 0.0, -0.5, -0.6, -0.8, -2.0, -0.5, -0.5, -0.8, -2.0, -0.8, -0.6, -1.0],
                &[1e9, 1e9, 1e9, 0.5, 0.5, 3.0, 2.0, 0.5, 1.0, 2.5, 2.0, 2.0, 1.0, 2.5, 2.0, 0.5, 0.8, 0.0, 2.0, 0.6, 0.8, 0.0, 0.8, 0.6, 1.0],
            ).unwrap();
            let mut rng = Lcg(seed);
            let x0 = truth();
            let scene = sample_scene(&x0, 300, 3.0, 0.1, &mut rng);
            let cfg = RefineConfig::default();
            let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
            let start = perturb(&x0, deg, mm, &mut rng);
            let out = prob.refine(&start).unwrap();
            let mut clamped = start;
            limits.clamp(&mut clamped);
            let d0 = distance_term(&prob.posed(&clamped), &scene, &lk);
            prop_assert!(out.distance <= d0);
            prop_assert!(limits.contains(&out.pose));
            prop_assert!(out.iterations <= cfg.max_iter);
            // The reported D is the pose's D.
            prop_assert!((distance_term(&prob.posed(&out.pose), &scene, &lk) - out.distance).abs() < 1e-9);
        }
    }
}
