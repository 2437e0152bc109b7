//! Correspondences and the per-part sums, forces (Eq. 32) and moments (Eq. 33), accumulated up
//! the body tree into the gradient and the Gauss-Newton matrix (Eqs. 38-40).

use crate::body::{BodyFrames, DOF_SLICE, N_PARTS, PARENT};
use crate::likelihood::{LikelihoodConfig, Scene};
use crate::math::{Matrix3, Vector};
use crate::nearest::{project_point_body, project_point_body_hinted, PosedBody};

use super::{GVector, HMatrix};


/// Per-part sums over the inlier points assigned to the part, with `q = p' - c_k` (the model
/// point relative to the part's origin), `r = p - p'`, `n` the model normal at `p'` and
/// `u = q x n`.
#[derive(Clone, Copy, Debug)]
pub(super) struct PartStats {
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
    pub(super) const ZERO: PartStats = PartStats {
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
pub(super) const NO_HINT: u8 = u8::MAX;

/// Correspondences of every scene point at `body`, D (Eq. 30) and the per-part force sums.
/// `hints` holds each point's previous part, [`NO_HINT`] at first (speed only: the result does
/// not depend on it).
pub(super) fn evaluate(body: &PosedBody, scene: &Scene, lk: &LikelihoodConfig, hints: &mut [u8], stats: &mut [PartStats; N_PARTS]) -> f64 {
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
        add_upper(&mut st.s2, m_f, &q);
        let n_m = proj.normal;
        let u = q.cross(&n_m);
        add_upper(&mut st.nn, m_f, &n_m);
        st.un += (m_f * u) * n_m.transpose();
        add_upper(&mut st.uu, m_f, &u);
        st.f += force;
        // Eq. 33 (about the part's own origin; moved to other joints in `accumulate`).
        st.tq += q.cross(&force);
    }
    // The symmetric sums were accumulated in their upper triangles only.
    for st in stats.iter_mut() {
        for m in [&mut st.s2, &mut st.nn, &mut st.uu] {
            mirror_upper(m);
        }
    }
    // Eq. 30
    sum / scene.len() as f64
}

/// `m += (w a) a^T` in the upper triangle only (the sum is symmetric; see [`mirror_upper`]).
#[inline(always)]
fn add_upper(m: &mut Matrix3, w: f64, a: &Vector) {
    let wa = w * a;
    for r in 0..3 {
        for c in r..3 {
            m[(r, c)] += wa[r] * a[c];
        }
    }
}

/// Copy the upper triangle of `m` into its lower one.
#[inline]
fn mirror_upper(m: &mut Matrix3) {
    for r in 1..3 {
        for c in 0..r {
            m[(r, c)] = m[(c, r)];
        }
    }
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

/// Eqs. 38-40: the gradient `g` (summed forces, and moments about each joint of the points on
/// it and its descendants) and the Gauss-Newton matrix `H` in the generalised coordinates
/// (torso translation, one rotation vector per 3-DoF joint, one angle per 1-DoF joint).
pub(super) fn accumulate(frames: &BodyFrames, stats: &[PartStats; N_PARTS], plane_weight: f64) -> (HMatrix, GVector, f64) {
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
            // Eq. 39, Eq. 40: moment about joint j1, sum (q + o1) x F, projected on its DoF axes.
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
