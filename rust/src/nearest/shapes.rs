//! The rounded model's primitives behind one parameter layout, for parity tests against their
//! NumPy twins (`hybridtrack/_reference_shapes.py`) and for callers that pick a primitive at run
//! time: [`Shape::from_params`] checks a kind name and its flat parameters,
//! [`Shape::project_local_point`] dispatches to the primitive's own projection.
//!
//! Layouts (mm): `round_cone` = a (3), b (3), ra, rb; `tapered_slab` = z0, z1, w0, w1, cy, t, r;
//! `ellipsoid` = centre (3), radii (3).

use super::ellipsoid::{project_local_point_ellipsoid, Ellipsoid};
use super::round_cone::{project_local_point_round_cone, RoundCone};
use super::tapered_slab::{project_local_point_tapered_slab, TaperedSlab};
use super::SurfaceProjection;
use crate::error::{check_finite, check_len, CoreError, Result};
use crate::math::Vector;

/// One primitive of the rounded body model.
#[derive(Clone, Copy, Debug, PartialEq)]
pub enum Shape {
    RoundCone(RoundCone),
    TaperedSlab(TaperedSlab),
    Ellipsoid(Ellipsoid),
}

fn invalid(reason: String) -> CoreError {
    CoreError::Invalid { what: "shape parameters", reason }
}

impl Shape {
    /// The primitive `kind` with the flat parameters `p` (layouts in the module docs), rejecting
    /// unknown kinds, wrong lengths, non-finite values and sizes out of range.
    pub fn from_params(kind: &str, p: &[f64]) -> Result<Self> {
        check_finite("shape parameters", p)?;
        match kind {
            "round_cone" => {
                check_len("round_cone parameters", p, 8)?;
                if !(p[6] > 0.0 && p[7] > 0.0) {
                    return Err(invalid(format!("round_cone radii must be positive, got {} and {}", p[6], p[7])));
                }
                Ok(Self::RoundCone(RoundCone::new(Vector::new(p[0], p[1], p[2]), Vector::new(p[3], p[4], p[5]), p[6], p[7])))
            }
            "tapered_slab" => {
                check_len("tapered_slab parameters", p, 7)?;
                let s = TaperedSlab { z0: p[0], z1: p[1], w0: p[2], w1: p[3], cy: p[4], t: p[5], r: p[6] };
                if !(s.z1 > s.z0 && s.w0 >= 0.0 && s.w1 >= 0.0 && s.t >= 0.0 && s.r > 0.0) {
                    return Err(invalid(format!("tapered_slab needs z1 > z0, widths and depth >= 0, r > 0; got {p:?}")));
                }
                Ok(Self::TaperedSlab(s))
            }
            "ellipsoid" => {
                check_len("ellipsoid parameters", p, 6)?;
                if !(p[3] > 0.0 && p[4] > 0.0 && p[5] > 0.0) {
                    return Err(invalid(format!("ellipsoid semi-axes must be positive, got {:?}", &p[3..])));
                }
                Ok(Self::Ellipsoid(Ellipsoid { centre: Vector::new(p[0], p[1], p[2]), radii: Vector::new(p[3], p[4], p[5]) }))
            }
            other => Err(invalid(format!("unknown shape {other:?} (expected round_cone, tapered_slab or ellipsoid)"))),
        }
    }

    /// Project `p_local` onto this primitive's surface.
    #[inline]
    pub fn project_local_point(&self, p_local: &Vector) -> SurfaceProjection {
        match self {
            Self::RoundCone(c) => project_local_point_round_cone(c, p_local),
            Self::TaperedSlab(s) => project_local_point_tapered_slab(s, p_local),
            Self::Ellipsoid(e) => project_local_point_ellipsoid(e, p_local),
        }
    }
}

/// Project each of `points` onto `shape`.
pub fn project_points_shape(shape: &Shape, points: &[Vector]) -> Vec<SurfaceProjection> {
    points.iter().map(|p| shape.project_local_point(p)).collect()
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn parameters_are_checked() {
        assert!(Shape::from_params("round_cone", &[0.0, 0.0, 0.0, 0.0, 0.0, 100.0, 30.0, 20.0]).is_ok());
        assert!(Shape::from_params("round_cone", &[0.0; 7]).is_err());
        assert!(Shape::from_params("round_cone", &[0.0, 0.0, 0.0, 0.0, 0.0, 100.0, -1.0, 20.0]).is_err());
        assert!(Shape::from_params("tapered_slab", &[0.0, 100.0, 50.0, 60.0, 0.0, 20.0, 30.0]).is_ok());
        assert!(Shape::from_params("tapered_slab", &[100.0, 0.0, 50.0, 60.0, 0.0, 20.0, 30.0]).is_err());
        assert!(Shape::from_params("ellipsoid", &[0.0, 0.0, 0.0, 1.0, 2.0, f64::NAN]).is_err());
        assert!(Shape::from_params("cube", &[1.0]).is_err());
        let e = Shape::from_params("ellipsoid", &[0.0, 0.0, 0.0, 50.0, 60.0, 70.0]).unwrap();
        let out = project_points_shape(&e, &[Vector::new(0.0, 0.0, 100.0)]);
        assert!((out[0].distance - 30.0).abs() < 1e-12);
    }
}
