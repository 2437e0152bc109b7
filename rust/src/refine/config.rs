//! The refinement's parameters, and what it returns.

use crate::body::N_DOF;
use crate::error::{CoreError, Result};

/// How the accumulated forces and moments become a pose increment.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Solver {
    /// Each joint normalised by its own block only (the paper's independent per-part update).
    Jacobi,
    /// The coupled Gauss-Newton system over all 25 DoFs.
    GaussNewton,
}

impl Solver {
    /// `"gauss_newton"` or `"jacobi"`, the names Python uses.
    pub fn from_name(name: &str) -> Result<Self> {
        match name {
            "gauss_newton" => Ok(Solver::GaussNewton),
            "jacobi" => Ok(Solver::Jacobi),
            other => Err(CoreError::Invalid {
                what: "refine config",
                reason: format!("unknown solver {other:?}; use \"gauss_newton\" or \"jacobi\""),
            }),
        }
    }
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
    /// D (Eq. 30) of `pose`.
    pub distance: f64,
    pub iterations: usize,
    pub stop: StopReason,
}
