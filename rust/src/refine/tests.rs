//! Tests of the refinement: convergence, fixed points, thread identity, bad input.

use super::*;
use crate::body::{forward_kinematics, joints_from_frames, BodyDims, JointLimits, N_DOF, N_JOINTS, N_PARTS, TORSO};
use crate::likelihood::{LikelihoodConfig, Scene};
use crate::math::Vector;
use crate::likelihood::distance_term;
use proptest::prelude::*;

/// Deterministic pseudo-random numbers in [0, 1) (a 64-bit LCG), to keep tests seeded.
struct Lcg(u64);
impl Lcg {
    fn next(&mut self) -> f64 {
        self.0 = self.0.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
        (self.0 >> 11) as f64 / (1u64 << 53) as f64
    }
    fn normal(&mut self) -> f64 {
        let (u, v) = (self.next().max(1e-300), self.next());
        (-2.0 * u.ln()).sqrt() * (std::f64::consts::TAU * v).cos()
    }
}

/// A standing pose with bent elbows and knees, 1 m up.
fn truth() -> [f64; N_DOF] {
    let mut x = [0.0; N_DOF];
    x[2] = 1000.0;
    x[5] = 0.4;
    x[6] = 0.5; // right shoulder forward
    x[7] = -0.4; // and out
    x[9] = 0.8; // right elbow
    x[10] = 0.2;
    x[11] = 0.5;
    x[13] = 0.6;
    x[14] = 0.3;
    x[17] = -0.5; // right knee
    x[18] = -0.1;
    x[21] = -0.2;
    x[22] = 0.1;
    x
}

/// Points and normals sampled on the model's lateral surfaces at `pose`, with Gaussian
/// noise of `noise` mm and a fraction `outliers` of points spread over a 2 m box.
fn sample_scene(pose: &[f64; N_DOF], s: usize, noise: f64, outliers: f64, rng: &mut Lcg) -> Scene {
    let dims = BodyDims::default();
    let frames = forward_kinematics(pose, &dims).unwrap();
    // Lateral surface and both caps of every part, sampled by area.
    let semi = |k: usize| if k == TORSO { (dims.radius[0], dims.torso_radius_y) } else { (dims.radius[k], dims.radius[k]) };
    let area: Vec<f64> = (0..N_PARTS)
        .map(|k| {
            let (a, b) = semi(k);
            std::f64::consts::PI * ((a + b) * dims.surface_length(k) + 2.0 * a * b)
        })
        .collect();
    let total: f64 = area.iter().sum();
    let mut pts = Vec::new();
    let mut nrm = Vec::new();
    for _ in 0..s {
        if rng.next() < outliers {
            let p = Vector::new(rng.next() * 2000.0 - 1000.0, rng.next() * 2000.0 - 1000.0, rng.next() * 2000.0);
            let n = Vector::new(rng.normal(), rng.normal(), rng.normal()).normalize();
            pts.extend_from_slice(p.as_slice());
            nrm.extend_from_slice(n.as_slice());
            continue;
        }
        let mut u = rng.next() * total;
        let mut k = 0;
        while k + 1 < N_PARTS && u > area[k] {
            u -= area[k];
            k += 1;
        }
        let (a, b) = semi(k);
        let sign = if crate::body::points_down(k) { -1.0 } else { 1.0 };
        let t = rng.next() * std::f64::consts::TAU;
        let lateral = (a + b) * dims.surface_length(k);
        let (local, n_local) = if rng.next() * (lateral + 2.0 * a * b) < lateral {
            let h = rng.next() * dims.surface_length(k);
            (Vector::new(a * t.cos(), b * t.sin(), sign * h), Vector::new(t.cos() / a, t.sin() / b, 0.0).normalize())
        } else {
            // A cap: uniform over the disc (or ellipse).
            let rho = rng.next().sqrt();
            let far = rng.next() < 0.5;
            let z = if far { sign * dims.surface_length(k) } else { 0.0 };
            let nz = if far { sign } else { -sign };
            (Vector::new(a * rho * t.cos(), b * rho * t.sin(), z), Vector::new(0.0, 0.0, nz))
        };
        let f = &frames.part[k];
        let p = f.apply(&local) + noise * Vector::new(rng.normal(), rng.normal(), rng.normal());
        let n = f.rotation * n_local;
        pts.extend_from_slice(p.as_slice());
        nrm.extend_from_slice(n.as_slice());
    }
    Scene::from_rows(&pts, &nrm).unwrap()
}

fn joints(pose: &[f64; N_DOF]) -> [Vector; N_JOINTS] {
    let dims = BodyDims::default();
    joints_from_frames(&forward_kinematics(pose, &dims).unwrap(), &dims)
}

fn mean_joint_error(a: &[f64; N_DOF], b: &[f64; N_DOF]) -> f64 {
    let (ja, jb) = (joints(a), joints(b));
    ja.iter().zip(&jb).map(|(p, q)| (p - q).norm()).sum::<f64>() / N_JOINTS as f64
}

fn perturb(x: &[f64; N_DOF], deg: f64, mm: f64, rng: &mut Lcg) -> [f64; N_DOF] {
    let mut y = *x;
    for (i, v) in y.iter_mut().enumerate() {
        let s = if i < 3 { mm } else { deg.to_radians() };
        *v += s * (2.0 * rng.next() - 1.0);
    }
    y
}

fn problem_parts() -> (BodyDims, LikelihoodConfig, JointLimits) {
    // Limits wide enough for the test poses.
    let mut lower = [-std::f64::consts::PI; N_DOF];
    let mut upper = [std::f64::consts::PI; N_DOF];
    for i in 0..3 {
        lower[i] = f64::NEG_INFINITY;
        upper[i] = f64::INFINITY;
    }
    upper[17] = 0.0;
    upper[21] = 0.0;
    lower[9] = 0.0;
    lower[13] = 0.0;
    (BodyDims::default(), LikelihoodConfig::default(), JointLimits::new(&lower, &upper).unwrap())
}

#[test]
fn converges_from_a_perturbed_start() {
    let (dims, lk, limits) = problem_parts();
    let mut rng = Lcg(7);
    let x0 = truth();
    let scene = sample_scene(&x0, 2000, 3.0, 0.1, &mut rng);
    let cfg = RefineConfig { max_iter: 20, ..Default::default() };
    let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
    let mut errors: Vec<f64> = (0..10)
        .map(|_| mean_joint_error(&prob.refine(&perturb(&x0, 15.0, 50.0, &mut rng)).unwrap().pose, &x0))
        .collect();
    errors.sort_by(f64::total_cmp);
    // Most starts converge to the noise floor; a few fall into another local minimum.
    assert!(errors[7] < 3.0, "sorted mean joint errors {errors:?}");
}

#[test]
fn jacobi_also_descends() {
    let (dims, lk, limits) = problem_parts();
    let mut rng = Lcg(11);
    let x0 = truth();
    let scene = sample_scene(&x0, 1000, 2.0, 0.1, &mut rng);
    let cfg = RefineConfig { max_iter: 40, solver: Solver::Jacobi, ..Default::default() };
    let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
    let start = perturb(&x0, 10.0, 30.0, &mut rng);
    let e0 = mean_joint_error(&start, &x0);
    let out = prob.refine(&start).unwrap();
    assert!(mean_joint_error(&out.pose, &x0) < 0.5 * e0);
}

#[test]
fn an_arm_90_degrees_off_is_not_recovered() {
    // The right arm hangs forward-out in the truth; start it swung 90 degrees further
    // forward. Refinement stops in a local minimum (D no longer improves) far from the truth:
    // the arm's points are beyond the truncation of the swung model arm.
    let (dims, lk, limits) = problem_parts();
    let mut rng = Lcg(7);
    let x0 = truth();
    let scene = sample_scene(&x0, 2000, 3.0, 0.1, &mut rng);
    let cfg = RefineConfig { max_iter: 30, ..Default::default() };
    let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
    let mut start = x0;
    start[6] += std::f64::consts::FRAC_PI_2;
    let out = prob.refine(&start).unwrap();
    let j = joints(&out.pose);
    let jt = joints(&x0);
    assert!((j[5] - jt[5]).norm() > 200.0, "the right wrist was recovered: {} mm", (j[5] - jt[5]).norm());
    assert!(out.stop != StopReason::MaxIter, "{out:?}");
    // The rest of the body still converged.
    assert!((j[11] - jt[11]).norm() < 10.0 && (j[8] - jt[8]).norm() < 10.0);
}

#[test]
fn the_truth_is_a_fixed_point() {
    let (dims, lk, limits) = problem_parts();
    let mut rng = Lcg(5);
    let x0 = truth();
    let scene = sample_scene(&x0, 500, 0.0, 0.0, &mut rng);
    let cfg = RefineConfig::default();
    let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
    let out = prob.refine(&x0).unwrap();
    assert!(out.stop == StopReason::Balanced && out.iterations == 0, "{out:?}");
    assert!(out.distance < 1e-12);
}

#[test]
fn one_and_two_threads_agree() {
    let (dims, lk, limits) = problem_parts();
    let mut rng = Lcg(9);
    let x0 = truth();
    let scene = sample_scene(&x0, 400, 3.0, 0.1, &mut rng);
    let cfg = RefineConfig::default();
    let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
    let poses: Vec<f64> = (0..6).flat_map(|_| perturb(&x0, 15.0, 50.0, &mut rng)).collect();
    let a = prob.refine_batch(&poses, 1).unwrap();
    let b = prob.refine_batch(&poses, 2).unwrap();
    assert_eq!(a, b);
}

#[test]
fn bad_input_is_an_error_not_a_panic() {
    let (dims, lk, limits) = problem_parts();
    let mut rng = Lcg(1);
    let scene = sample_scene(&truth(), 50, 0.0, 0.0, &mut rng);
    let cfg = RefineConfig::default();
    let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
    assert!(prob.refine(&[0.0; 24]).is_err());
    let mut nan = truth();
    nan[4] = f64::NAN;
    assert!(prob.refine(&nan).is_err());
    assert!(prob.refine_batch(&[0.0; 26], 1).is_err());
    let bad = RefineConfig { step: -1.0, ..Default::default() };
    assert!(RefineProblem { config: &bad, ..prob.clone() }.refine(&truth()).is_err());
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(12))]
    #[test]
    fn never_worse_and_within_limits(seed in 0u64..1_000_000, deg in 0.0..25.0f64, mm in 0.0..80.0f64) {
        let dims = BodyDims::default();
        let lk = LikelihoodConfig::default();
        let limits = JointLimits::new(
            &[-1e9, -1e9, -1e9, -0.5, -0.5, -3.0, -1.0, -2.0, -1.0, 0.0, -1.0, -0.5, -1.0, 0.0, -0.5, -0.6, -0.8, -2.0, -0.5, -0.5, -0.8, -2.0, -0.8, -0.6, -1.0],
            &[1e9, 1e9, 1e9, 0.5, 0.5, 3.0, 2.0, 0.5, 1.0, 2.5, 2.0, 2.0, 1.0, 2.5, 2.0, 0.5, 0.8, 0.0, 2.0, 0.6, 0.8, 0.0, 0.8, 0.6, 1.0],
        ).unwrap();
        let mut rng = Lcg(seed);
        let x0 = truth();
        let scene = sample_scene(&x0, 300, 3.0, 0.1, &mut rng);
        let cfg = RefineConfig::default();
        let prob = RefineProblem { dims: &dims, scene: &scene, likelihood: &lk, limits: &limits, config: &cfg };
        let start = perturb(&x0, deg, mm, &mut rng);
        let out = prob.refine(&start).unwrap();
        let mut clamped = start;
        limits.clamp(&mut clamped);
        let d0 = distance_term(&prob.posed(&clamped), &scene, &lk);
        prop_assert!(out.distance <= d0);
        prop_assert!(limits.contains(&out.pose));
        prop_assert!(out.iterations <= cfg.max_iter);
        // The reported D is the pose's D.
        prop_assert!((distance_term(&prob.posed(&out.pose), &scene, &lk) - out.distance).abs() < 1e-9);
    }
}
