//! hybridtrack's Rust core: the body model's geometry and kinematics, nearest points, the
//! distance term D (Eqs. 30-31) and force/moment refinement (Eqs. 32-41), for many particles in
//! parallel; the visual hull's ray/cone intervals; the model's silhouette against masks (`silhouette`); and MOG2 background subtraction (`segment`).
//!
//! Everything here is plain Rust on slices and nalgebra types returning `Result<_, CoreError>`;
//! only `bindings` (behind the `python` feature) knows pyo3 and numpy.

pub mod batch;
pub mod body;
pub mod error;
pub mod hull;
pub mod likelihood;
pub mod math;
pub mod nearest;
pub mod refine;
pub mod segment;
pub mod silhouette;

#[cfg(feature = "python")]
mod bindings;

pub use error::{CoreError, Result};
