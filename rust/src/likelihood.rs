//! The distance term D (Eqs. 30-31), of all the scene points for one pose or many. The
//! likelihood of Eq. 29, `exp(-D / sigma^2)`, is taken from it in Python (`geometry.log_likelihood`).

use crate::batch::map_indexed;
use crate::body::kinematics::forward_kinematics_unchecked;
use crate::body::{BodyDims, N_DOF};
use crate::error::{check_finite, CoreError, Result};
use crate::math::Vector;
use crate::nearest::{project_point_body, BodyProjection, PosedBody};

/// Parameters of the distance term and likelihood.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct LikelihoodConfig {
    /// epsilon of the normal modulation m_d = 1 - epsilon cos(n_p, n_p'), 0 <= epsilon < 1.
    pub epsilon: f64,
    /// Truncation of the robust function: rho(u^2) = min(u^2, truncation^2), in mm.
    pub truncation: f64,
    /// sigma of Eq. 29, in mm: p(I | x) is proportional to exp(-D / sigma^2).
    pub sigma: f64,
}

impl Default for LikelihoodConfig {
    fn default() -> Self {
        Self { epsilon: 0.5, truncation: 50.0, sigma: 10.0 }
    }
}

impl LikelihoodConfig {
    pub fn validate(&self) -> Result<()> {
        let bad = |reason: String| Err(CoreError::Invalid { what: "likelihood config", reason });
        if !(self.epsilon.is_finite() && (0.0..1.0).contains(&self.epsilon)) {
            return bad(format!("epsilon must lie in [0, 1), got {}", self.epsilon));
        }
        if !(self.truncation.is_finite() && self.truncation > 0.0) {
            return bad(format!("truncation must be a positive distance in mm, got {}", self.truncation));
        }
        if !(self.sigma.is_finite() && self.sigma > 0.0) {
            return bad(format!("sigma must be positive, got {}", self.sigma));
        }
        Ok(())
    }

    /// Eq. 31: d = rho((m_d |p p'|)^2), m_d = 1 - epsilon cos(n_p, n_p'), rho truncated quadratic.
    #[inline]
    pub fn point_distance(&self, distance: f64, n_scene: &Vector, n_model: &Vector) -> f64 {
        let m_d = 1.0 - self.epsilon * n_scene.dot(n_model);
        let u = m_d * distance;
        (u * u).min(self.truncation * self.truncation)
    }
}

/// Scene points with unit normals, checked once.
#[derive(Clone, Debug)]
pub struct Scene {
    pub points: Vec<Vector>,
    pub normals: Vec<Vector>,
}

impl Scene {
    /// From row-major `(S, 3)` slices. Points and normals must be finite; normals are
    /// normalised and must not be zero.
    pub fn from_rows(points: &[f64], normals: &[f64]) -> Result<Self> {
        if points.len() % 3 != 0 || normals.len() != points.len() {
            return Err(CoreError::Shape {
                what: "scene points and normals",
                expected: "two (S, 3) arrays of the same S".into(),
                got: format!("{} and {} values", points.len(), normals.len()),
            });
        }
        if points.is_empty() {
            return Err(CoreError::Invalid { what: "scene points", reason: "there are no points (S = 0)".into() });
        }
        let pts = points_from_rows("scene points", points)?;
        check_finite("scene normals", normals)?;
        let mut nrm = Vec::with_capacity(normals.len() / 3);
        for (i, c) in normals.chunks_exact(3).enumerate() {
            let n = Vector::new(c[0], c[1], c[2]);
            let len = n.norm();
            if len.partial_cmp(&1e-12) != Some(std::cmp::Ordering::Greater) {
                return Err(CoreError::Invalid { what: "scene normals", reason: format!("normal {i} has zero length") });
            }
            nrm.push(n / len);
        }
        Ok(Self { points: pts, normals: nrm })
    }

    pub fn len(&self) -> usize {
        self.points.len()
    }

    pub fn is_empty(&self) -> bool {
        self.points.is_empty()
    }
}

/// Points from row-major `(S, 3)` values (any S, also 0), which must be finite.
pub fn points_from_rows(what: &'static str, rows: &[f64]) -> Result<Vec<Vector>> {
    if rows.len() % 3 != 0 {
        return Err(CoreError::Shape { what, expected: "(S, 3) values".into(), got: format!("{} values", rows.len()) });
    }
    check_finite(what, rows)?;
    Ok(rows.chunks_exact(3).map(|c| Vector::new(c[0], c[1], c[2])).collect())
}

/// The nearest model point of each of `points` (no normals needed).
pub fn correspondences(body: &PosedBody, points: &[Vector]) -> Vec<BodyProjection> {
    points.iter().map(|p| project_point_body(body, p)).collect()
}

/// Eq. 30: D = (1/S) sum_i d(p_i, p'_i), summed in point order.
pub fn distance_term(body: &PosedBody, scene: &Scene, cfg: &LikelihoodConfig) -> f64 {
    let mut sum = 0.0;
    for (p, n) in scene.points.iter().zip(&scene.normals) {
        let c = project_point_body(body, p);
        // Eq. 31
        sum += cfg.point_distance(c.projection.distance, n, &c.projection.normal);
    }
    // Eq. 30
    sum / scene.len() as f64
}

/// D (Eq. 30) of each of `poses: (N, 25)` (row-major), in parallel over the poses on `threads`
/// workers (0 = one per core), identical for any thread count.
pub fn distance_terms(poses: &[f64], dims: &BodyDims, scene: &Scene, cfg: &LikelihoodConfig, threads: usize) -> Result<Vec<f64>> {
    cfg.validate()?;
    if poses.len() % N_DOF != 0 {
        return Err(CoreError::Shape { what: "poses", expected: format!("(N, {N_DOF})"), got: format!("{} values", poses.len()) });
    }
    check_finite("poses", poses)?;
    map_indexed(poses.len() / N_DOF, threads, |i| {
        let frames = forward_kinematics_unchecked(&poses[i * N_DOF..(i + 1) * N_DOF], dims);
        distance_term(&PosedBody::new(frames, dims.clone()), scene, cfg)
    })
}
