//! Background subtraction on the processing-resolution planes: the per-pixel Gaussian mixture of
//! Zivkovic (2004) / Stauffer-Grimson, with the update, background and shadow tests of OpenCV's
//! `BackgroundSubtractorMOG2` (python/hybridtrack/silhouettes.py keeps OpenCV as the tested
//! reference: `SilhouetteConfig(backend="opencv")`; tests/test_segment.py compares the masks).
//!
//! `band.rs` decides the mask's boundary band again at full resolution (silhouettes.py's
//! `BackgroundModel._refine`, its NumPy reference). `Mog2::foreground` and
//! `refine_boundary_upsampled` make silhouettes.py's default chain (half resolution) two calls
//! with OpenCV's contour clean-up between them: the frame halved and tested in one pass, the
//! boundary refined straight from the half-resolution mask; the same bytes as OpenCV's resizes
//! and thresholds between the stages (tests/test_segment.py). `mog2.rs` holds the model; it
//! knows nothing of Python or of threads: a frame's cameras are segmented side by side by the
//! caller (the front end's scheduler), one model per camera.

pub mod band;
pub mod mog2;

pub use band::{refine_boundary, refine_boundary_upsampled, BandConfig, Planes};

pub use mog2::{Mog2, Mog2Config, BACKGROUND, FOREGROUND, SHADOW};
