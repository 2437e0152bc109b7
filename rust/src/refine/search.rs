//! The iteration driver: the line search on D plus the pull's energy, the stopping rules, and
//! the batch of particles in parallel.

use crate::batch::map_indexed;
use crate::body::kinematics::forward_kinematics_unchecked;
use crate::body::{BodyDims, JointLimits, N_DOF, N_PARTS};
use crate::error::{check_finite, check_len, CoreError, Result};
use crate::likelihood::{LikelihoodConfig, Scene};
use crate::nearest::PosedBody;

use super::config::{RefineConfig, RefineOutcome, StopReason};
use super::pull::{prior_cost, Pull};
use super::step::{apply_step, solve};
use super::sums::{evaluate, PartStats, NO_HINT};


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

    pub(super) fn posed(&self, pose: &[f64; N_DOF]) -> PosedBody {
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

