//! Joint limits and the clamp of Eq. 41: `x_lb <= x + dx <= x_ub`.

use crate::error::{check_len, CoreError, Result};

use super::dof::N_DOF;

#[derive(Clone, Debug, PartialEq)]
pub struct JointLimits {
    pub lower: [f64; N_DOF],
    pub upper: [f64; N_DOF],
}

impl JointLimits {
    /// Bounds may be infinite (an unbounded entry) but never NaN, and `lower <= upper`.
    pub fn new(lower: &[f64], upper: &[f64]) -> Result<Self> {
        check_len("joint limits (lower)", lower, N_DOF)?;
        check_len("joint limits (upper)", upper, N_DOF)?;
        for i in 0..N_DOF {
            if lower[i].is_nan() || upper[i].is_nan() || lower[i] > upper[i] {
                return Err(CoreError::Invalid {
                    what: "joint limits",
                    reason: format!("entry {i}: lower {} and upper {} are not an interval", lower[i], upper[i]),
                });
            }
        }
        let mut l = [0.0; N_DOF];
        let mut u = [0.0; N_DOF];
        l.copy_from_slice(lower);
        u.copy_from_slice(upper);
        Ok(Self { lower: l, upper: u })
    }

    // Eq. 41: x_lb <= x <= x_ub
    pub fn clamp(&self, pose: &mut [f64]) {
        for (i, v) in pose.iter_mut().enumerate().take(N_DOF) {
            *v = v.clamp(self.lower[i], self.upper[i]);
        }
    }

    /// Eq. 41 for every row of `poses: (N, 25)`, row-major.
    pub fn clamp_rows(&self, poses: &mut [f64]) -> Result<()> {
        if poses.len() % N_DOF != 0 {
            return Err(CoreError::Shape { what: "poses", expected: format!("(N, {N_DOF})"), got: format!("{} values", poses.len()) });
        }
        for row in poses.chunks_exact_mut(N_DOF) {
            self.clamp(row);
        }
        Ok(())
    }

    pub fn contains(&self, pose: &[f64]) -> bool {
        pose.iter().enumerate().all(|(i, v)| *v >= self.lower[i] && *v <= self.upper[i])
    }
}
