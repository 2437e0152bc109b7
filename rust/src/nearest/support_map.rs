//! Point to any convex shape given by its support map, through parry's GJK: the independent
//! reference that the exact projections of the rounded primitives (round cone, tapered slab,
//! ellipsoid) are tested against.

use parry3d_f64::query::gjk::VoronoiSimplex;
use parry3d_f64::query::point::local_point_projection_on_support_map;
use parry3d_f64::shape::SupportMap;

use super::SurfaceProjection;
use crate::math::{Point, Vector};

/// Nearest surface point of `shape` (in its local frame) to `p_local`, for points outside the
/// solid only (`None` inside, where GJK gives no surface point).
pub fn project_local_point_support_map<S: SupportMap>(shape: &S, p_local: &Vector) -> Option<SurfaceProjection> {
    let proj = local_point_projection_on_support_map(shape, &mut VoronoiSimplex::new(), &Point::from(*p_local), true);
    if proj.is_inside {
        return None;
    }
    let q = proj.point.coords;
    let diff = p_local - q;
    let distance = diff.norm();
    (distance > 0.0).then(|| SurfaceProjection { point: q, normal: diff / distance, distance, is_inside: false })
}
