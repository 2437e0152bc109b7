//! The one place that knows pyo3 and numpy: converts arrays and settings, calls the Rust
//! function that does the work with the GIL released (`py.detach`), converts the result back,
//! and maps `CoreError` to `hybridtrack.errors.InputDataError` ([`to_py`], the only mapping).
//!
//! Nothing here computes: the checks live with the code they protect (a `CoreError` comes back
//! for any bad input, never a panic), and Python validates first (`hybridtrack/_validate.py`).
//! The settings cross as two typed objects, [`PyLikelihoodConfig`] and [`PyRefineConfig`], whose
//! defaults are the Rust ones, and the constants of the body model (names, the parent table,
//! the DoF layout, the body parameter layout) are exported here for `body.py` to read.

use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{
    IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2, PyReadonlyArray3,
};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::body::dims::{BODY_LAYOUT, N_BODY_PARAMS};
use crate::body::{
    forward_kinematics, joints_from_frames, BodyDims, JointLimits, DOF_NAMES, DOF_SLICE, JOINT_NAMES, N_DOF, N_JOINTS,
    N_PARTS, PARENT, PART_NAMES,
};
use crate::error::CoreError;
use crate::hull::{Cones, SourceRays};
use crate::likelihood::{correspondences, distance_terms as core_distance_terms, points_from_rows, LikelihoodConfig, Scene};
use crate::math::Vector;
use crate::nearest::shapes::{project_points_shape, Shape};
use crate::nearest::PosedBody;
use crate::refine::{RefineConfig, RefineProblem, Solver};
use crate::segment::{refine_boundary as core_refine_boundary, refine_boundary_upsampled, BandConfig, Mog2, Mog2Config, Planes};

/// `CoreError` -> `hybridtrack.errors.InputDataError` (a `ValueError`), or a plain `ValueError`
/// if the Python package cannot be imported.
fn to_py(py: Python<'_>, e: CoreError) -> PyErr {
    let msg = e.to_string();
    match py.import("hybridtrack.errors").and_then(|m| m.getattr("InputDataError")) {
        Ok(cls) => match cls.call1((msg.clone(),)) {
            Ok(inst) => PyErr::from_value(inst),
            Err(_) => PyValueError::new_err(msg),
        },
        Err(_) => PyValueError::new_err(msg),
    }
}

/// `Result<T, CoreError>` -> `PyResult<T>`.
trait OrPy<T> {
    fn or_py(self, py: Python<'_>) -> PyResult<T>;
}

impl<T> OrPy<T> for crate::Result<T> {
    fn or_py(self, py: Python<'_>) -> PyResult<T> {
        self.map_err(|e| to_py(py, e))
    }
}

/// Copy a 2-D float64 array (any strides) into row-major rows of `cols`.
fn rows(py: Python<'_>, a: &PyReadonlyArray2<'_, f64>, what: &'static str, cols: usize) -> PyResult<(usize, Vec<f64>)> {
    let v = a.as_array();
    if v.ncols() != cols {
        return Err(to_py(py, CoreError::Shape { what, expected: format!("(n, {cols})"), got: format!("{:?}", v.shape()) }));
    }
    Ok((v.nrows(), v.iter().copied().collect()))
}

fn vec1<T: numpy::Element + Copy>(a: &PyReadonlyArray1<'_, T>) -> Vec<T> {
    a.as_array().iter().copied().collect()
}

fn body_from(py: Python<'_>, body: &PyReadonlyArray1<'_, f64>) -> PyResult<BodyDims> {
    BodyDims::from_slice(&vec1(body)).or_py(py)
}

fn limits_from(py: Python<'_>, lower: &PyReadonlyArray1<'_, f64>, upper: &PyReadonlyArray1<'_, f64>) -> PyResult<JointLimits> {
    JointLimits::new(&vec1(lower), &vec1(upper)).or_py(py)
}

/// Scene points and normals, `(S, 3)` each, checked and with unit normals.
fn scene_from(py: Python<'_>, points: &PyReadonlyArray2<'_, f64>, normals: &PyReadonlyArray2<'_, f64>) -> PyResult<Scene> {
    let (_, pts) = rows(py, points, "points", 3)?;
    let (_, nrm) = rows(py, normals, "normals", 3)?;
    Scene::from_rows(&pts, &nrm).or_py(py)
}

/// The likelihood's settings (Eqs. 29-31) as they cross from Python; any field left out takes
/// the Rust default. Checked when built.
#[pyclass(name = "LikelihoodConfig", module = "hybridtrack._core", frozen)]
#[derive(Clone)]
struct PyLikelihoodConfig(LikelihoodConfig);

#[pymethods]
impl PyLikelihoodConfig {
    #[new]
    #[pyo3(signature = (*, epsilon=None, truncation=None, sigma=None))]
    fn new(py: Python<'_>, epsilon: Option<f64>, truncation: Option<f64>, sigma: Option<f64>) -> PyResult<Self> {
        let d = LikelihoodConfig::default();
        let cfg = LikelihoodConfig {
            epsilon: epsilon.unwrap_or(d.epsilon),
            truncation: truncation.unwrap_or(d.truncation),
            sigma: sigma.unwrap_or(d.sigma),
        };
        cfg.validate().or_py(py)?;
        Ok(Self(cfg))
    }

    #[getter]
    fn epsilon(&self) -> f64 {
        self.0.epsilon
    }

    #[getter]
    fn truncation(&self) -> f64 {
        self.0.truncation
    }

    #[getter]
    fn sigma(&self) -> f64 {
        self.0.sigma
    }
}

fn solver_name(s: Solver) -> &'static str {
    match s {
        Solver::GaussNewton => "gauss_newton",
        Solver::Jacobi => "jacobi",
    }
}

/// The refinement's settings as they cross from Python, one typed object; any field left out
/// takes the Rust default ([`RefineConfig::default`]). Checked when built.
#[pyclass(name = "RefineConfig", module = "hybridtrack._core", frozen)]
#[derive(Clone)]
struct PyRefineConfig(RefineConfig);

#[pymethods]
impl PyRefineConfig {
    #[new]
    #[pyo3(signature = (*, max_iter=None, tol=None, min_improvement=None, step=None, max_halvings=None, damping=None,
                        plane_weight=None, solver=None, stiffness=None))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        max_iter: Option<usize>,
        tol: Option<f64>,
        min_improvement: Option<f64>,
        step: Option<f64>,
        max_halvings: Option<usize>,
        damping: Option<f64>,
        plane_weight: Option<f64>,
        solver: Option<&str>,
        stiffness: Option<f64>,
    ) -> PyResult<Self> {
        let d = RefineConfig::default();
        let solver = match solver {
            None => d.solver,
            Some(name) => Solver::from_name(name).or_py(py)?,
        };
        let cfg = RefineConfig {
            max_iter: max_iter.unwrap_or(d.max_iter),
            tol: tol.unwrap_or(d.tol),
            min_improvement: min_improvement.unwrap_or(d.min_improvement),
            step: step.unwrap_or(d.step),
            max_halvings: max_halvings.unwrap_or(d.max_halvings),
            damping: damping.unwrap_or(d.damping),
            plane_weight: plane_weight.unwrap_or(d.plane_weight),
            solver,
            stiffness: stiffness.unwrap_or(d.stiffness),
        };
        cfg.validate().or_py(py)?;
        Ok(Self(cfg))
    }

    #[getter]
    fn max_iter(&self) -> usize {
        self.0.max_iter
    }

    #[getter]
    fn tol(&self) -> f64 {
        self.0.tol
    }

    #[getter]
    fn min_improvement(&self) -> f64 {
        self.0.min_improvement
    }

    #[getter]
    fn step(&self) -> f64 {
        self.0.step
    }

    #[getter]
    fn max_halvings(&self) -> usize {
        self.0.max_halvings
    }

    #[getter]
    fn damping(&self) -> f64 {
        self.0.damping
    }

    #[getter]
    fn plane_weight(&self) -> f64 {
        self.0.plane_weight
    }

    #[getter]
    fn solver(&self) -> &'static str {
        solver_name(self.0.solver)
    }

    #[getter]
    fn stiffness(&self) -> f64 {
        self.0.stiffness
    }
}

/// Forward kinematics of `poses: (N, 25)` with `body: (38,)`.
/// Returns `(transforms: (N, 10, 4, 4), joints: (N, 15, 3))`, world millimetres.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn forward_kinematics_batch<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray4<f64>>, Bound<'py, PyArray3<f64>>)> {
    let (n, x) = rows(py, &poses, "poses", N_DOF)?;
    crate::error::check_finite("poses", &x).or_py(py)?;
    let dims = body_from(py, &body)?;
    let mut tf = Array4::<f64>::zeros((n, N_PARTS, 4, 4));
    let mut joints = Array3::<f64>::zeros((n, N_JOINTS, 3));
    for (i, pose) in x.chunks_exact(N_DOF).enumerate() {
        let frames = forward_kinematics(pose, &dims).or_py(py)?;
        for (p, f) in frames.part.iter().enumerate() {
            for r in 0..3 {
                for c in 0..3 {
                    tf[[i, p, r, c]] = f.rotation[(r, c)];
                }
                tf[[i, p, r, 3]] = f.translation[r];
            }
            tf[[i, p, 3, 3]] = 1.0;
        }
        for (j, v) in joints_from_frames(&frames, &dims).iter().enumerate() {
            for c in 0..3 {
                joints[[i, j, c]] = v[c];
            }
        }
    }
    Ok((tf.into_pyarray(py), joints.into_pyarray(py)))
}

/// Nearest model points of `points: (S, 3)` for one `pose: (25,)`.
/// Returns `(points: (S, 3), normals: (S, 3), part: (S,) int64, distance: (S,), inside: (S,) bool)`.
/// Nearest points on one primitive of the rounded model (`kind`: round_cone, tapered_slab or
/// ellipsoid; `params` in the layout of `nearest::shapes`), for `points: (S, 3)` in its frame.
/// Returns `(points: (S, 3), normals: (S, 3), distance: (S,), inside: (S,) bool)`.
#[pyfunction]
#[allow(clippy::type_complexity)]
fn project_points_primitive<'py>(
    py: Python<'py>,
    kind: &str,
    params: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<bool>>)> {
    let shape = Shape::from_params(kind, &vec1(&params)).or_py(py)?;
    let (s, pts) = rows(py, &points, "points", 3)?;
    let pts: Vec<Vector> = points_from_rows("points", &pts).or_py(py)?;
    let c = py.detach(|| project_points_shape(&shape, &pts));
    let mut q = Array2::<f64>::zeros((s, 3));
    let mut n = Array2::<f64>::zeros((s, 3));
    let mut dist = Array1::<f64>::zeros(s);
    let mut inside = Array1::<bool>::from_elem(s, false);
    for (i, b) in c.iter().enumerate() {
        for k in 0..3 {
            q[[i, k]] = b.point[k];
            n[[i, k]] = b.normal[k];
        }
        dist[i] = b.distance;
        inside[i] = b.is_inside;
    }
    Ok((q.into_pyarray(py), n.into_pyarray(py), dist.into_pyarray(py), inside.into_pyarray(py)))
}

#[pyfunction]
#[allow(clippy::type_complexity)]
fn nearest_points<'py>(
    py: Python<'py>,
    pose: PyReadonlyArray1<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
) -> PyResult<(
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray2<f64>>,
    Bound<'py, PyArray1<i64>>,
    Bound<'py, PyArray1<f64>>,
    Bound<'py, PyArray1<bool>>,
)> {
    let dims = body_from(py, &body)?;
    let (s, pts) = rows(py, &points, "points", 3)?;
    let pts: Vec<Vector> = points_from_rows("points", &pts).or_py(py)?;
    let posed = PosedBody::new(forward_kinematics(&vec1(&pose), &dims).or_py(py)?, dims);
    let c = py.detach(|| correspondences(&posed, &pts));
    let mut q = Array2::<f64>::zeros((s, 3));
    let mut n = Array2::<f64>::zeros((s, 3));
    let mut part = Array1::<i64>::zeros(s);
    let mut dist = Array1::<f64>::zeros(s);
    let mut inside = Array1::<bool>::from_elem(s, false);
    for (i, b) in c.iter().enumerate() {
        for k in 0..3 {
            q[[i, k]] = b.projection.point[k];
            n[[i, k]] = b.projection.normal[k];
        }
        part[i] = b.part as i64;
        dist[i] = b.projection.distance;
        inside[i] = b.projection.is_inside;
    }
    Ok((q.into_pyarray(py), n.into_pyarray(py), part.into_pyarray(py), dist.into_pyarray(py), inside.into_pyarray(py)))
}

/// D (Eq. 30) of each of `poses: (N, 25)` against `points, normals: (S, 3)`. Returns `(N,)`.
#[pyfunction]
#[pyo3(signature = (poses, body, points, normals, likelihood, threads=0))]
fn distance_terms<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
    normals: PyReadonlyArray2<'py, f64>,
    likelihood: PyRef<'py, PyLikelihoodConfig>,
    threads: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (_, x) = rows(py, &poses, "poses", N_DOF)?;
    let dims = body_from(py, &body)?;
    let scene = scene_from(py, &points, &normals)?;
    let cfg = likelihood.0;
    let out = py.detach(|| core_distance_terms(&x, &dims, &scene, &cfg, threads)).or_py(py)?;
    Ok(Array1::from(out).into_pyarray(py))
}

/// Clamp `poses: (N, 25)` to `[lower, upper]` (Eq. 41). Returns a new `(N, 25)` array.
#[pyfunction]
fn clamp_poses<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    lower: PyReadonlyArray1<'py, f64>,
    upper: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (n, mut x) = rows(py, &poses, "poses", N_DOF)?;
    crate::error::check_finite("poses", &x).or_py(py)?;
    limits_from(py, &lower, &upper)?.clamp_rows(&mut x).or_py(py)?;
    let a = Array2::from_shape_vec((n, N_DOF), x).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Everything `refine_poses` and `refine_step` share, converted to plain Rust data.
struct RefineInputs {
    dims: BodyDims,
    scene: Scene,
    likelihood: LikelihoodConfig,
    limits: JointLimits,
    config: RefineConfig,
}

impl RefineInputs {
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        body: &PyReadonlyArray1<'_, f64>,
        points: &PyReadonlyArray2<'_, f64>,
        normals: &PyReadonlyArray2<'_, f64>,
        lower: &PyReadonlyArray1<'_, f64>,
        upper: &PyReadonlyArray1<'_, f64>,
        likelihood: &PyLikelihoodConfig,
        config: &PyRefineConfig,
    ) -> PyResult<Self> {
        Ok(Self {
            dims: body_from(py, body)?,
            scene: scene_from(py, points, normals)?,
            likelihood: likelihood.0,
            limits: limits_from(py, lower, upper)?,
            config: config.0,
        })
    }

    fn problem(&self) -> RefineProblem<'_> {
        RefineProblem { dims: &self.dims, scene: &self.scene, likelihood: &self.likelihood, limits: &self.limits, config: &self.config }
    }
}

/// Refine `poses: (N, 25)` against `points, normals: (S, 3)` (Eqs. 32-41), with `body: (38,)`,
/// limits `lower, upper: (25,)`, the `likelihood`'s epsilon and truncation and `config`.
/// Returns `(poses: (N, 25), distance: (N,), iterations: (N,) int64)`.
#[pyfunction]
#[pyo3(signature = (poses, body, points, normals, lower, upper, likelihood, config, threads=0))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn refine_poses<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
    normals: PyReadonlyArray2<'py, f64>,
    lower: PyReadonlyArray1<'py, f64>,
    upper: PyReadonlyArray1<'py, f64>,
    likelihood: PyRef<'py, PyLikelihoodConfig>,
    config: PyRef<'py, PyRefineConfig>,
    threads: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>)> {
    let (n, x) = rows(py, &poses, "poses", N_DOF)?;
    let inputs = RefineInputs::new(py, &body, &points, &normals, &lower, &upper, &likelihood, &config)?;
    let out = py.detach(|| inputs.problem().refine_batch(&x, threads)).or_py(py)?;
    let mut refined = Array2::<f64>::zeros((n, N_DOF));
    let mut dist = Array1::<f64>::zeros(n);
    let mut iters = Array1::<i64>::zeros(n);
    for (i, o) in out.iter().enumerate() {
        for k in 0..N_DOF {
            refined[[i, k]] = o.pose[k];
        }
        dist[i] = o.distance;
        iters[i] = o.iterations as i64;
    }
    Ok((refined.into_pyarray(py), dist.into_pyarray(py), iters.into_pyarray(py)))
}

/// One refinement iteration of `pose: (25,)` at the initial step scale, without the line
/// search (for parity tests). Returns the new pose `(25,)`.
#[pyfunction]
#[allow(clippy::too_many_arguments)]
fn refine_step<'py>(
    py: Python<'py>,
    pose: PyReadonlyArray1<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
    normals: PyReadonlyArray2<'py, f64>,
    lower: PyReadonlyArray1<'py, f64>,
    upper: PyReadonlyArray1<'py, f64>,
    likelihood: PyRef<'py, PyLikelihoodConfig>,
    config: PyRef<'py, PyRefineConfig>,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = vec1(&pose);
    let inputs = RefineInputs::new(py, &body, &points, &normals, &lower, &upper, &likelihood, &config)?;
    let out = py.detach(|| inputs.problem().step_once(&x)).or_py(py)?;
    Ok(Array1::from(out.to_vec()).into_pyarray(py))
}

/// Nanoseconds per scene point of the nearest-point passes at `pose: (25,)` over `points,
/// normals: (S, 3)`, each the best of `repeats`: `(scalar twin, pass, hinted pass, refinement
/// pass)`, the last the nearest points with D and the force sums (bench/bench_nearest.py).
#[pyfunction]
#[pyo3(signature = (pose, body, points, normals, likelihood, repeats=20))]
fn time_nearest_passes(
    py: Python<'_>,
    pose: PyReadonlyArray1<'_, f64>,
    body: PyReadonlyArray1<'_, f64>,
    points: PyReadonlyArray2<'_, f64>,
    normals: PyReadonlyArray2<'_, f64>,
    likelihood: PyRef<'_, PyLikelihoodConfig>,
    repeats: usize,
) -> PyResult<(f64, f64, f64, f64)> {
    let dims = body_from(py, &body)?;
    let scene = scene_from(py, &points, &normals)?;
    let posed = PosedBody::new(forward_kinematics(&vec1(&pose), &dims).or_py(py)?, dims);
    let cfg = likelihood.0;
    Ok(py.detach(|| {
        let t = crate::nearest::scalar::time_passes(&posed, &scene.points, repeats);
        (t.scalar, t.pass, t.hinted, crate::refine::time_evaluate(&posed, &scene, &cfg, repeats))
    }))
}

/// The default body's flat parameter array, `(38,)` (layout: `BODY_LAYOUT`).
#[pyfunction]
fn default_body<'py>(py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
    Array1::from(BodyDims::default().to_vec()).into_pyarray(py)
}

/// The boundary of `mask: (h, w)` uint8 0/255 decided again at full resolution
/// (rust/src/segment/band.rs) from `image: (h, w, c)` uint8 and the background's
/// `mean: (h, w, c)`, `variance: (h, w)` float32, all C-contiguous, or with `variance=None`,
/// `mean: (h, w, c + 1)`, each pixel's variance after its mean (one gather per band pixel).
/// Returns the mask `(h, w)`. With `upsample`, `mask` is `(h/2, w/2)` 0/255 and is first repeated over 2 x 2 blocks (for
/// such a mask, `cv2.resize` to `(w, h)` with `INTER_LINEAR` thresholded at 127: the same bytes).
#[pyfunction]
#[pyo3(signature = (mask, image, mean, variance, band_px, var_threshold, shadows, shadow_threshold, mixed_pixels, var_min, upsample=false))]
#[allow(clippy::too_many_arguments)]
fn refine_boundary<'py>(
    py: Python<'py>,
    mask: PyReadonlyArray2<'py, u8>,
    image: PyReadonlyArray3<'py, u8>,
    mean: PyReadonlyArray3<'py, f32>,
    variance: Option<PyReadonlyArray2<'py, f32>>,
    band_px: usize,
    var_threshold: f32,
    shadows: bool,
    shadow_threshold: f32,
    mixed_pixels: bool,
    var_min: f32,
    upsample: bool,
) -> PyResult<Bound<'py, PyArray2<u8>>> {
    let shape = image.as_array().shape().to_vec();
    let strided = |_| to_py(py, CoreError::Shape { what: "boundary refinement inputs", expected: "C-contiguous arrays".into(), got: "a strided view".into() });
    let (m, im, mu) = (mask.as_slice().map_err(strided)?, image.as_slice().map_err(strided)?, mean.as_slice().map_err(strided)?);
    let (h, w, c) = (shape[0], shape[1], shape[2]);
    let planes = match &variance {
        Some(v) => Planes::separate(h, w, c, im, mu, v.as_slice().map_err(strided)?),
        None => Planes::packed(h, w, c, im, mu),
    };
    let config = BandConfig { band_px, var_threshold, shadows, shadow_threshold, mixed_pixels, var_min };
    let out = py
        .detach(|| if upsample { refine_boundary_upsampled(m, &planes, &config) } else { core_refine_boundary(m, &planes, &config) })
        .or_py(py)?;
    let a = Array2::from_shape_vec((shape[0], shape[1]), out).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Visual hull: the first interval of each ray `origin: (3,)` + t `directions: (P, 3)` (world mm)
/// inside at least `need` of V target cones. Cone j: camera `rotations[j]: (3, 3)`,
/// `translations[j]: (3,)` (X_cam = R X_world + T), polygon vertices `vertices[offsets[j]:offsets[j+1]]`
/// of `vertices: (M, 2)` (undistorted normalised), successors `next: (M,)` int64 (indices into
/// `vertices`, within the view's range), `complement: (V,)` bool. Returns `(t0: (P,), t1: (P,))`,
/// NaN where no interval survives.
#[pyfunction]
#[pyo3(signature = (origin, directions, rotations, translations, vertices, next, offsets, complement, need, threads=1))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn hull_intervals<'py>(
    py: Python<'py>,
    origin: PyReadonlyArray1<'py, f64>,
    directions: PyReadonlyArray2<'py, f64>,
    rotations: PyReadonlyArray3<'py, f64>,
    translations: PyReadonlyArray2<'py, f64>,
    vertices: PyReadonlyArray2<'py, f64>,
    next: PyReadonlyArray1<'py, i64>,
    offsets: PyReadonlyArray1<'py, i64>,
    complement: PyReadonlyArray1<'py, bool>,
    need: usize,
    threads: usize,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let o = points_from_rows("hull origin", &vec1(&origin)).or_py(py)?;
    let [o] = o[..] else {
        return Err(to_py(py, CoreError::Shape { what: "hull origin", expected: "(3,)".into(), got: format!("{:?}", origin.as_array().shape()) }));
    };
    let (_, d) = rows(py, &directions, "hull directions", 3)?;
    let dirs = points_from_rows("hull directions", &d).or_py(py)?;
    let cones = stacked_cones(py, &rotations, &translations, &vertices, &next, &offsets, &complement)?;
    let out = py.detach(|| cones.first_intervals(&o, &dirs, need, threads)).or_py(py)?;
    let t0: Vec<f64> = out.iter().map(|x| x.map_or(f64::NAN, |i| i.t0)).collect();
    let t1: Vec<f64> = out.iter().map(|x| x.map_or(f64::NAN, |i| i.t1)).collect();
    Ok((Array1::from(t0).into_pyarray(py), Array1::from(t1).into_pyarray(py)))
}

/// The V target cones of `hull_intervals` and `hull_intervals_many` from their stacked arrays
/// (`rotations: (V, 3, 3)`, `translations: (V, 3)`, `vertices: (M, 2)`, `next: (M,)`,
/// `offsets: (V + 1,)`, `complement: (V,)`), checked.
fn stacked_cones(
    py: Python<'_>,
    rotations: &PyReadonlyArray3<'_, f64>,
    translations: &PyReadonlyArray2<'_, f64>,
    vertices: &PyReadonlyArray2<'_, f64>,
    next: &PyReadonlyArray1<'_, i64>,
    offsets: &PyReadonlyArray1<'_, i64>,
    complement: &PyReadonlyArray1<'_, bool>,
) -> PyResult<Cones> {
    let r = rotations.as_array();
    if r.shape()[1..] != [3, 3] {
        return Err(to_py(py, CoreError::Shape { what: "hull rotations", expected: "(V, 3, 3)".into(), got: format!("{:?}", r.shape()) }));
    }
    let r: Vec<f64> = r.iter().copied().collect();
    let (_, t) = rows(py, translations, "hull translations", 3)?;
    let (_, w) = rows(py, vertices, "hull vertices", 2)?;
    Cones::from_stacked(&r, &t, &w, &vec1(next), &vec1(offsets), &vec1(complement)).or_py(py)
}

/// Visual hull, every source view at once: `hull_intervals` of source `s`'s rays
/// `origins[s]: (3,)` + t `directions[ray_offsets[s]:ray_offsets[s+1]]` against the cones
/// `targets[target_offsets[s]:target_offsets[s+1]]` (indices into the V stacked views, as
/// `hull_intervals` takes them), the (source, target) pairs on `threads` workers. Returns
/// `(t0: (P,), t1: (P,))`, each source's the bits `hull_intervals` gives it.
#[pyfunction]
#[pyo3(signature = (origins, directions, ray_offsets, targets, target_offsets, rotations, translations, vertices, next, offsets, complement, need, threads=1))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn hull_intervals_many<'py>(
    py: Python<'py>,
    origins: PyReadonlyArray2<'py, f64>,
    directions: PyReadonlyArray2<'py, f64>,
    ray_offsets: PyReadonlyArray1<'py, i64>,
    targets: PyReadonlyArray1<'py, i64>,
    target_offsets: PyReadonlyArray1<'py, i64>,
    rotations: PyReadonlyArray3<'py, f64>,
    translations: PyReadonlyArray2<'py, f64>,
    vertices: PyReadonlyArray2<'py, f64>,
    next: PyReadonlyArray1<'py, i64>,
    offsets: PyReadonlyArray1<'py, i64>,
    complement: PyReadonlyArray1<'py, bool>,
    need: usize,
    threads: usize,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    let (_, o) = rows(py, &origins, "hull origins", 3)?;
    let origins = points_from_rows("hull origins", &o).or_py(py)?;
    let (_, d) = rows(py, &directions, "hull directions", 3)?;
    let dirs = points_from_rows("hull directions", &d).or_py(py)?;
    let cones = stacked_cones(py, &rotations, &translations, &vertices, &next, &offsets, &complement)?;
    let n_views = complement.as_array().len() as i64;
    let (ro, tg, to) = (vec1(&ray_offsets), vec1(&targets), vec1(&target_offsets));
    let s = origins.len();
    let rising = |x: &[i64], end: usize| x.len() == s + 1 && x[0] == 0 && x[s] == end as i64 && x.windows(2).all(|w| w[1] >= w[0]);
    if !rising(&ro, dirs.len()) || !rising(&to, tg.len()) {
        return Err(to_py(py, CoreError::Invalid {
            what: "hull sources",
            reason: format!("ray_offsets and target_offsets must be ({},) rising from 0 to {} and {}", s + 1, dirs.len(), tg.len()),
        }));
    }
    if let Some(j) = tg.iter().find(|&&j| j < 0 || j >= n_views) {
        return Err(to_py(py, CoreError::Invalid { what: "hull targets", reason: format!("target {j} is not a view index (< {n_views})") }));
    }
    let tg: Vec<usize> = tg.iter().map(|&j| j as usize).collect();
    let sources: Vec<SourceRays<'_>> = (0..s)
        .map(|k| SourceRays {
            origin: origins[k],
            dirs: &dirs[ro[k] as usize..ro[k + 1] as usize],
            targets: &tg[to[k] as usize..to[k + 1] as usize],
        })
        .collect();
    let out = py.detach(|| cones.first_intervals_many(&sources, need, threads)).or_py(py)?;
    let t0: Vec<f64> = out.iter().flatten().map(|x| x.map_or(f64::NAN, |i| i.t0)).collect();
    let t1: Vec<f64> = out.iter().flatten().map(|x| x.map_or(f64::NAN, |i| i.t1)).collect();
    Ok((Array1::from(t0).into_pyarray(py), Array1::from(t1).into_pyarray(py)))
}

/// Visual hull's isolation rule: `(S,)` bool, true where at least `need` of `points: (S, 3)`
/// (the point itself included) lie closer than `radius` (mm) to it; the GIL is released.
#[pyfunction]
fn hull_dense<'py>(py: Python<'py>, points: PyReadonlyArray2<'py, f64>, radius: f64, need: usize) -> PyResult<Bound<'py, PyArray1<bool>>> {
    let (_, p) = rows(py, &points, "hull points", 3)?;
    let pts = points_from_rows("hull points", &p).or_py(py)?;
    let out = py.detach(|| crate::hull::dense_points(&pts, radius, need)).or_py(py)?;
    Ok(Array1::from(out).into_pyarray(py))
}

/// `(n, 2)` f64 rows as `[x, y]` pairs, or a shape error naming `what`.
fn pairs(py: Python<'_>, a: &PyReadonlyArray2<'_, f64>, what: &'static str) -> PyResult<Vec<[f64; 2]>> {
    let (_, v) = rows(py, a, what, 2)?;
    Ok(v.chunks_exact(2).map(|c| [c[0], c[1]]).collect())
}

/// `(P, 2)` f64 array of `[x, y]` pairs.
fn pairs_array<'py>(py: Python<'py>, v: &[[f64; 2]]) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let a = Array2::from_shape_vec((v.len(), 2), v.as_flattened().to_vec()).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// Non-negative loop lengths as `usize`, or an error naming `what`.
fn loop_lengths(py: Python<'_>, a: &PyReadonlyArray1<'_, i64>, what: &'static str) -> PyResult<Vec<usize>> {
    vec1(a).into_iter().map(|l| usize::try_from(l).map_err(|_| to_py(py, CoreError::Invalid { what, reason: format!("negative loop length {l}") }))).collect()
}

/// Visual hull, one view's contour sampling (hull.py's `_prepare`): contours `points: (L, 2)`
/// pixels, loop `lengths: (C,)`, outward `signs: (C,)`; `n` samples, tangent `step`, boundary
/// `offset` px, image `width`, `height`. Returns `(samples, outward, before, after)`, each `(P, 2)`.
#[pyfunction]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn hull_contour_samples<'py>(
    py: Python<'py>,
    points: PyReadonlyArray2<'py, f64>,
    lengths: PyReadonlyArray1<'py, i64>,
    signs: PyReadonlyArray1<'py, f64>,
    n: usize,
    step: usize,
    offset: f64,
    width: usize,
    height: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>, Bound<'py, PyArray2<f64>>)> {
    let p = pairs(py, &points, "hull contour points")?;
    let l = loop_lengths(py, &lengths, "hull contours")?;
    let s = vec1(&signs);
    let out = crate::hull::contour_samples(&p, &l, &s, n, step, offset, width, height).or_py(py)?;
    Ok((pairs_array(py, &out.samples)?, pairs_array(py, &out.outward)?, pairs_array(py, &out.before)?, pairs_array(py, &out.after)?))
}

/// Visual hull: polygons `vertices: (M, 2)` pixels (loops of `lengths: (C,)`, outward `signs: (C,)`)
/// with each vertex moved `offset` px along its normal; `(M, 2)`.
#[pyfunction]
fn hull_offset_polygons<'py>(
    py: Python<'py>,
    vertices: PyReadonlyArray2<'py, f64>,
    lengths: PyReadonlyArray1<'py, i64>,
    signs: PyReadonlyArray1<'py, f64>,
    offset: f64,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let v = pairs(py, &vertices, "hull polygon vertices")?;
    let l = loop_lengths(py, &lengths, "hull polygons")?;
    let out = crate::hull::offset_polygons(&v, &l, &vec1(&signs), offset).or_py(py)?;
    pairs_array(py, &out)
}

/// One camera's MOG2 background model (rust/src/segment/mog2.rs) for `(h, w, c)` uint8 images,
/// `c` 1 or 3: `learn(image, learning_rate=-1)` updates it (negative = automatic rate),
/// `classify(image)` tests without learning; both return the mask `(h, w)` uint8 (0 background,
/// 127 shadow, 255 foreground). The GIL is released while they run.
#[pyclass(name = "Mog2", module = "hybridtrack._core")]
struct PyMog2 {
    inner: Mog2,
}

/// A C-contiguous `(h, w, c)` uint8 image as a byte slice, or a shape error.
fn image_bytes<'a>(py: Python<'_>, image: &'a PyReadonlyArray3<'_, u8>) -> PyResult<&'a [u8]> {
    image.as_slice().map_err(|_| {
        to_py(py, CoreError::Shape { what: "MOG2 image", expected: "a C-contiguous uint8 (h, w, c) array".into(), got: format!("{:?}", image.as_array().shape()) })
    })
}

#[pymethods]
impl PyMog2 {
    #[new]
    #[pyo3(signature = (height, width, channels, n_mixtures=5, history=500, var_threshold=16.0, shadows=true, shadow_threshold=0.5))]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        height: usize,
        width: usize,
        channels: usize,
        n_mixtures: usize,
        history: usize,
        var_threshold: f32,
        shadows: bool,
        shadow_threshold: f32,
    ) -> PyResult<Self> {
        let config = Mog2Config { n_mixtures, history, var_threshold, shadows, shadow_threshold, ..Mog2Config::default() };
        Ok(Self { inner: Mog2::new(config, height, width, channels).or_py(py)? })
    }

    #[pyo3(signature = (image, learning_rate=-1.0))]
    fn learn<'py>(&mut self, py: Python<'py>, image: PyReadonlyArray3<'py, u8>, learning_rate: f64) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let bytes = image_bytes(py, &image)?;
        let inner = &mut self.inner;
        let mask = py.detach(|| inner.learn(bytes, learning_rate)).or_py(py)?;
        self.mask_array(py, mask)
    }

    fn classify<'py>(&self, py: Python<'py>, image: PyReadonlyArray3<'py, u8>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let bytes = image_bytes(py, &image)?;
        let inner = &self.inner;
        let mask = py.detach(|| inner.classify(bytes)).or_py(py)?;
        self.mask_array(py, mask)
    }

    /// 255 where `classify` says foreground, else 0; with `halve`, `image` is `(2 h, 2 w, c)`
    /// and is averaged over 2 x 2 blocks first (`cv2.resize(..., INTER_AREA)` to half, the same bytes).
    #[pyo3(signature = (image, halve=false))]
    fn foreground<'py>(&self, py: Python<'py>, image: PyReadonlyArray3<'py, u8>, halve: bool) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let bytes = image_bytes(py, &image)?;
        let inner = &self.inner;
        let mask = py.detach(|| inner.foreground(bytes, halve)).or_py(py)?;
        self.mask_array(py, mask)
    }

    /// `(height, width, channels)`.
    #[getter]
    fn shape(&self) -> (usize, usize, usize) {
        self.inner.shape()
    }

    /// Frames learned so far.
    #[getter]
    fn frames(&self) -> usize {
        self.inner.frames()
    }
}

impl PyMog2 {
    fn mask_array<'py>(&self, py: Python<'py>, mask: Vec<u8>) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let (h, w, _) = self.inner.shape();
        let a = Array2::from_shape_vec((h, w), mask).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }
}

/// The masks of one frame, one per camera, to score the model's silhouette against
/// (`crate::silhouette`): `k: (V, 3, 3)`, `dist: (V, 5)`, `rotations: (V, 3, 3)`,
/// `translations: (V, 3)` mm (X_cam = R X_world + T), `scales: (V,)` (mask pixels per image
/// pixel), `masks`: V arrays `(h, w)` uint8, non-zero = in (any size each).
#[pyclass(name = "MaskScorer", module = "hybridtrack._core", frozen)]
struct PyMaskScorer(crate::silhouette::MaskScorer);

fn matrix3_rows(a: &numpy::ndarray::ArrayView3<'_, f64>, v: usize) -> crate::math::Matrix3 {
    crate::math::Matrix3::from_fn(|r, c| a[[v, r, c]])
}

#[pymethods]
impl PyMaskScorer {
    #[new]
    #[allow(clippy::too_many_arguments)]
    fn new(
        py: Python<'_>,
        k: PyReadonlyArray3<'_, f64>,
        dist: PyReadonlyArray2<'_, f64>,
        rotations: PyReadonlyArray3<'_, f64>,
        translations: PyReadonlyArray2<'_, f64>,
        scales: PyReadonlyArray1<'_, f64>,
        masks: Vec<PyReadonlyArray2<'_, u8>>,
    ) -> PyResult<Self> {
        use crate::silhouette::MaskCamera;
        let (kk, rr) = (k.as_array(), rotations.as_array());
        let v = masks.len();
        let shape_err = |what: &'static str, expected: String, got: &[usize]| to_py(py, CoreError::Shape { what, expected, got: format!("{got:?}") });
        if kk.shape() != [v, 3, 3] {
            return Err(shape_err("mask scorer K", format!("({v}, 3, 3)"), kk.shape()));
        }
        if rr.shape() != [v, 3, 3] {
            return Err(shape_err("mask scorer rotations", format!("({v}, 3, 3)"), rr.shape()));
        }
        let (_, d) = rows(py, &dist, "mask scorer dist", 5)?;
        let (_, t) = rows(py, &translations, "mask scorer translations", 3)?;
        let s = vec1(&scales);
        if d.len() != 5 * v || t.len() != 3 * v || s.len() != v {
            return Err(to_py(py, CoreError::Shape { what: "mask scorer cameras", expected: format!("{v} cameras (one per mask)"), got: format!("{} dist, {} translations, {} scales", d.len() / 5, t.len() / 3, s.len()) }));
        }
        let cameras: Vec<MaskCamera> = (0..v)
            .map(|i| MaskCamera {
                k: matrix3_rows(&kk, i),
                dist: [d[5 * i], d[5 * i + 1], d[5 * i + 2], d[5 * i + 3], d[5 * i + 4]],
                rotation: matrix3_rows(&rr, i),
                translation: Vector::new(t[3 * i], t[3 * i + 1], t[3 * i + 2]),
                scale: s[i],
            })
            .collect();
        let pixels: Vec<(usize, usize, Vec<u8>)> = masks
            .iter()
            .map(|m| {
                let a = m.as_array();
                (a.ncols(), a.nrows(), a.iter().copied().collect())
            })
            .collect();
        let refs: Vec<(usize, usize, &[u8])> = pixels.iter().map(|(w, h, p)| (*w, *h, p.as_slice())).collect();
        let scorer = py.detach(|| crate::silhouette::MaskScorer::new(cameras, &refs)).or_py(py)?;
        Ok(Self(scorer))
    }

    /// IoU `(P, V)` of the model's silhouette at `poses: (P, 25)` with `body: (39,)` against each
    /// view's mask; NaN where both are empty. Poses on `threads` workers (0 = one per core), the
    /// GIL released, the same numbers for any count. `base: (25,)`: a pose whose parts most of
    /// `poses` share (a search's current pose): its parts are drawn once (the same numbers).
    #[pyo3(signature = (poses, body, threads=1, base=None))]
    fn iou<'py>(
        &self,
        py: Python<'py>,
        poses: PyReadonlyArray2<'py, f64>,
        body: PyReadonlyArray1<'py, f64>,
        threads: usize,
        base: Option<PyReadonlyArray1<'py, f64>>,
    ) -> PyResult<Bound<'py, PyArray2<f64>>> {
        let (p, x) = rows(py, &poses, "poses", N_DOF)?;
        let dims = body_from(py, &body)?;
        let base = base.map(|b| vec1(&b));
        let out = py.detach(|| self.0.iou(&x, &dims, threads, base.as_deref())).or_py(py)?;
        let a = Array2::from_shape_vec((p, self.0.n_views()), out).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// The silhouette of `pose: (25,)` in view `view`: `(h, w)` uint8, 0 or 255.
    fn silhouette<'py>(&self, py: Python<'py>, pose: PyReadonlyArray1<'py, f64>, body: PyReadonlyArray1<'py, f64>, view: usize) -> PyResult<Bound<'py, PyArray2<u8>>> {
        let dims = body_from(py, &body)?;
        let x = vec1(&pose);
        let img = py.detach(|| self.0.silhouette(&x, &dims, view)).or_py(py)?;
        let (h, w) = self.0.shapes()[view.min(self.0.n_views() - 1)];
        let a = Array2::from_shape_vec((h, w), img).map_err(|e| PyValueError::new_err(e.to_string()))?;
        Ok(a.into_pyarray(py))
    }

    /// `(height, width)` of each view's mask.
    #[getter]
    fn shapes(&self) -> Vec<(usize, usize)> {
        self.0.shapes()
    }

    /// Mask pixels of each view.
    #[getter]
    fn areas(&self) -> Vec<u64> {
        self.0.areas()
    }
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DOF_NAMES", DOF_NAMES.to_vec())?;
    m.add("JOINT_NAMES", JOINT_NAMES.to_vec())?;
    m.add("PART_NAMES", PART_NAMES.to_vec())?;
    // The parent of each part, -1 for the root (the torso).
    m.add("PART_PARENT", PARENT.iter().map(|p| p.map_or(-1, |q| q as i64)).collect::<Vec<i64>>())?;
    // Each part's entries of the pose vector: (first index, count).
    m.add("PART_DOF_SLICE", DOF_SLICE.to_vec())?;
    m.add("N_BODY_PARAMS", N_BODY_PARAMS)?;
    // The body parameter array's fields: (name, first index, count).
    m.add("BODY_LAYOUT", BODY_LAYOUT.to_vec())?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_class::<PyLikelihoodConfig>()?;
    m.add_class::<PyRefineConfig>()?;
    m.add_class::<PyMog2>()?;
    m.add_class::<PyMaskScorer>()?;
    m.add_function(wrap_pyfunction!(forward_kinematics_batch, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_points, m)?)?;
    m.add_function(wrap_pyfunction!(distance_terms, m)?)?;
    m.add_function(wrap_pyfunction!(clamp_poses, m)?)?;
    m.add_function(wrap_pyfunction!(default_body, m)?)?;
    m.add_function(wrap_pyfunction!(refine_poses, m)?)?;
    m.add_function(wrap_pyfunction!(refine_step, m)?)?;
    m.add_function(wrap_pyfunction!(time_nearest_passes, m)?)?;
    m.add_function(wrap_pyfunction!(hull_intervals, m)?)?;
    m.add_function(wrap_pyfunction!(hull_intervals_many, m)?)?;
    m.add_function(wrap_pyfunction!(hull_dense, m)?)?;
    m.add_function(wrap_pyfunction!(hull_contour_samples, m)?)?;
    m.add_function(wrap_pyfunction!(hull_offset_polygons, m)?)?;
    m.add_function(wrap_pyfunction!(refine_boundary, m)?)?;
    m.add_function(wrap_pyfunction!(project_points_primitive, m)?)?;
    Ok(())
}
