//! Nearest points on the body model's surface.
//!
//! Naming follows parry: `project_local_point_*` works in a part's own frame,
//! `project_point_body` in world coordinates over the whole body. One file per primitive.

pub mod body;
pub mod cylinder;
pub mod ellipse;
pub mod ellipsoid;
pub mod elliptic_cylinder;
pub mod round_cone;
pub mod scalar;
pub mod shapes;
pub mod support_map;
pub mod tapered_slab;

use crate::math::Vector;

/// The projection of a query point onto one surface.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct SurfaceProjection {
    /// Nearest point on the surface.
    pub point: Vector,
    /// Unit outward normal of the surface at `point`. Where the surface has an edge (a cap's
    /// rim) and the query lies outside, this is the direction from `point` to the query, the
    /// gradient of the distance field there.
    pub normal: Vector,
    /// Unsigned distance from the query to `point`.
    pub distance: f64,
    /// Whether the query lies inside the solid.
    pub is_inside: bool,
}

pub use body::{project_point_body, project_point_body_hinted, BodyProjection, PosedBody};
