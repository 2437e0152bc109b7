//! The one place that knows pyo3 and numpy: converts arrays, releases the GIL around the heavy
//! call (`py.detach`), and maps `CoreError` to `hybridtrack.errors.InputDataError`.
//!
//! Python validates every input first (`hybridtrack/_validate.py`); the checks here are the
//! cheap second line so that nothing can panic on user data.

use numpy::ndarray::{Array1, Array2, Array3, Array4};
use numpy::{IntoPyArray, PyArray1, PyArray2, PyArray3, PyArray4, PyReadonlyArray1, PyReadonlyArray2};
use pyo3::exceptions::PyValueError;
use pyo3::prelude::*;

use crate::batch::map_indexed;
use crate::body::{
    forward_kinematics, joints_from_frames, BodyDims, JointLimits, DOF_NAMES, JOINT_NAMES, N_DOF, N_JOINTS, N_PARTS,
    PART_NAMES,
};
use crate::body::dims::N_BODY_PARAMS;
use crate::error::CoreError;
use crate::likelihood::{correspondences, distance_term, LikelihoodConfig, Scene};
use crate::nearest::PosedBody;
use crate::refine::{RefineConfig, RefineProblem, Solver};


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

/// Copy a 2-D float64 array (any strides) into row-major rows of `cols`.
fn rows(py: Python<'_>, a: &PyReadonlyArray2<'_, f64>, what: &'static str, cols: usize) -> PyResult<(usize, Vec<f64>)> {
    let v = a.as_array();
    if v.ncols() != cols {
        return Err(to_py(py, CoreError::Shape { what, expected: format!("(n, {cols})"), got: format!("{:?}", v.shape()) }));
    }
    Ok((v.nrows(), v.iter().copied().collect()))
}

fn vec1(a: &PyReadonlyArray1<'_, f64>) -> Vec<f64> {
    a.as_array().iter().copied().collect()
}

fn body_from(py: Python<'_>, body: &PyReadonlyArray1<'_, f64>) -> PyResult<BodyDims> {
    BodyDims::from_slice(&vec1(body)).map_err(|e| to_py(py, e))
}

fn check_poses(py: Python<'_>, poses: &[f64]) -> PyResult<()> {
    crate::error::check_finite("poses", poses).map_err(|e| to_py(py, e))
}

/// Forward kinematics of `poses: (N, 25)` with `body: (38,)`.
/// Returns `(transforms: (N, 10, 4, 4), joints: (N, 15, 3))`, world millimetres.
#[pyfunction]
fn forward_kinematics_batch<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
) -> PyResult<(Bound<'py, PyArray4<f64>>, Bound<'py, PyArray3<f64>>)> {
    let (n, x) = rows(py, &poses, "poses", N_DOF)?;
    check_poses(py, &x)?;
    let dims = body_from(py, &body)?;
    let mut tf = Array4::<f64>::zeros((n, N_PARTS, 4, 4));
    let mut joints = Array3::<f64>::zeros((n, N_JOINTS, 3));
    for i in 0..n {
        let frames = forward_kinematics(&x[i * N_DOF..(i + 1) * N_DOF], &dims).map_err(|e| to_py(py, e))?;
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
    let x = vec1(&pose);
    let dims = body_from(py, &body)?;
    let (s, pts) = rows(py, &points, "points", 3)?;
    crate::error::check_finite("points", &pts).map_err(|e| to_py(py, e))?;
    let frames = forward_kinematics(&x, &dims).map_err(|e| to_py(py, e))?;
    let posed = PosedBody::new(frames, dims);
    // Normals do not enter the nearest-point query; give the scene unit placeholders.
    let normals = vec![1.0f64, 0.0, 0.0].repeat(s);
    let result = py.detach(|| -> Result<_, CoreError> {
        if s == 0 {
            return Ok(Vec::new());
        }
        let scene = Scene::from_rows(&pts, &normals)?;
        Ok(correspondences(&posed, &scene))
    });
    let c = result.map_err(|e| to_py(py, e))?;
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

/// Scene points and normals, `(S, 3)` each, checked and with unit normals.
fn scene_from(py: Python<'_>, points: &PyReadonlyArray2<'_, f64>, normals: &PyReadonlyArray2<'_, f64>) -> PyResult<Scene> {
    let (_, pts) = rows(py, points, "points", 3)?;
    let (_, nrm) = rows(py, normals, "normals", 3)?;
    Scene::from_rows(&pts, &nrm).map_err(|e| to_py(py, e))
}

fn likelihood_config(py: Python<'_>, epsilon: f64, truncation: f64, sigma: f64) -> PyResult<LikelihoodConfig> {
    let cfg = LikelihoodConfig { epsilon, truncation, sigma };
    cfg.validate().map_err(|e| to_py(py, e))?;
    Ok(cfg)
}

/// D (Eq 30) of each of `poses: (N, 25)` against `points, normals: (S, 3)`. Returns `(N,)`.
#[pyfunction]
#[pyo3(signature = (poses, body, points, normals, epsilon, truncation, sigma, threads=0))]
#[allow(clippy::too_many_arguments)]
fn distance_terms<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
    normals: PyReadonlyArray2<'py, f64>,
    epsilon: f64,
    truncation: f64,
    sigma: f64,
    threads: usize,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let (n, x) = rows(py, &poses, "poses", N_DOF)?;
    check_poses(py, &x)?;
    let dims = body_from(py, &body)?;
    let cfg = likelihood_config(py, epsilon, truncation, sigma)?;
    let scene = scene_from(py, &points, &normals)?;
    let out = py.detach(|| {
        map_indexed(n, threads, |i| {
            let frames = crate::body::kinematics::forward_kinematics_unchecked(&x[i * N_DOF..(i + 1) * N_DOF], &dims);
            distance_term(&PosedBody::new(frames, dims.clone()), &scene, &cfg)
        })
    });
    Ok(Array1::from(out.map_err(|e| to_py(py, e))?).into_pyarray(py))
}

/// Clamp `poses: (N, 25)` to `[lower, upper]` (Eq 41). Returns a new `(N, 25)` array.
#[pyfunction]
fn clamp_poses<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    lower: PyReadonlyArray1<'py, f64>,
    upper: PyReadonlyArray1<'py, f64>,
) -> PyResult<Bound<'py, PyArray2<f64>>> {
    let (n, mut x) = rows(py, &poses, "poses", N_DOF)?;
    check_poses(py, &x)?;
    let limits = JointLimits::new(&vec1(&lower), &vec1(&upper)).map_err(|e| to_py(py, e))?;
    for row in x.chunks_exact_mut(N_DOF) {
        limits.clamp(row);
    }
    let a = Array2::from_shape_vec((n, N_DOF), x).map_err(|e| PyValueError::new_err(e.to_string()))?;
    Ok(a.into_pyarray(py))
}

/// The refinement settings as they cross from Python, in one tuple:
/// `(max_iter, tol, min_improvement, step, max_halvings, damping, plane_weight, solver, stiffness)` with
/// `solver` either `"gauss_newton"` or `"jacobi"`.
type RefineArgs = (usize, f64, f64, f64, usize, f64, f64, String, f64);

fn refine_config(py: Python<'_>, a: &RefineArgs) -> PyResult<RefineConfig> {
    let solver = match a.7.as_str() {
        "gauss_newton" => Solver::GaussNewton,
        "jacobi" => Solver::Jacobi,
        other => {
            return Err(to_py(py, CoreError::Invalid { what: "refine config", reason: format!("unknown solver {other:?}; use \"gauss_newton\" or \"jacobi\"") }))
        }
    };
    let cfg = RefineConfig { max_iter: a.0, tol: a.1, min_improvement: a.2, step: a.3, max_halvings: a.4, damping: a.5, plane_weight: a.6, solver, stiffness: a.8 };
    cfg.validate().map_err(|e| to_py(py, e))?;
    Ok(cfg)
}

/// Everything `refine_poses` and `refine_step` share, converted to plain Rust data.
struct RefineInputs {
    dims: BodyDims,
    scene: Scene,
    likelihood: LikelihoodConfig,
    limits: JointLimits,
    config: RefineConfig,
}

#[allow(clippy::too_many_arguments)]
fn refine_inputs(
    py: Python<'_>,
    body: &PyReadonlyArray1<'_, f64>,
    points: &PyReadonlyArray2<'_, f64>,
    normals: &PyReadonlyArray2<'_, f64>,
    lower: &PyReadonlyArray1<'_, f64>,
    upper: &PyReadonlyArray1<'_, f64>,
    epsilon: f64,
    truncation: f64,
    config: &RefineArgs,
) -> PyResult<RefineInputs> {
    let dims = body_from(py, body)?;
    let likelihood = likelihood_config(py, epsilon, truncation, 1.0)?;
    let scene = scene_from(py, points, normals)?;
    let limits = JointLimits::new(&vec1(lower), &vec1(upper)).map_err(|e| to_py(py, e))?;
    let config = refine_config(py, config)?;
    Ok(RefineInputs { dims, scene, likelihood, limits, config })
}

impl RefineInputs {
    fn problem(&self) -> RefineProblem<'_> {
        RefineProblem { dims: &self.dims, scene: &self.scene, likelihood: &self.likelihood, limits: &self.limits, config: &self.config }
    }
}

/// Refine `poses: (N, 25)` against `points, normals: (S, 3)` (Eqs 32-41), with `body: (38,)`,
/// limits `lower, upper: (25,)`, the likelihood's `epsilon, truncation` and `config` (see
/// `RefineArgs`). Returns `(poses: (N, 25), distance: (N,), iterations: (N,) int64)`.
#[pyfunction]
#[pyo3(signature = (poses, body, points, normals, lower, upper, epsilon, truncation, config, threads=0))]
#[allow(clippy::too_many_arguments, clippy::type_complexity)]
fn refine_poses<'py>(
    py: Python<'py>,
    poses: PyReadonlyArray2<'py, f64>,
    body: PyReadonlyArray1<'py, f64>,
    points: PyReadonlyArray2<'py, f64>,
    normals: PyReadonlyArray2<'py, f64>,
    lower: PyReadonlyArray1<'py, f64>,
    upper: PyReadonlyArray1<'py, f64>,
    epsilon: f64,
    truncation: f64,
    config: RefineArgs,
    threads: usize,
) -> PyResult<(Bound<'py, PyArray2<f64>>, Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<i64>>)> {
    let (n, x) = rows(py, &poses, "poses", N_DOF)?;
    check_poses(py, &x)?;
    let inputs = refine_inputs(py, &body, &points, &normals, &lower, &upper, epsilon, truncation, &config)?;
    let out = py.detach(|| inputs.problem().refine_batch(&x, threads)).map_err(|e| to_py(py, e))?;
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
    epsilon: f64,
    truncation: f64,
    config: RefineArgs,
) -> PyResult<Bound<'py, PyArray1<f64>>> {
    let x = vec1(&pose);
    let inputs = refine_inputs(py, &body, &points, &normals, &lower, &upper, epsilon, truncation, &config)?;
    let out = py.detach(|| inputs.problem().step_once(&x)).map_err(|e| to_py(py, e))?;
    Ok(Array1::from(out.to_vec()).into_pyarray(py))
}

/// The default body's flat parameter array, `(38,)`.
#[pyfunction]
fn default_body<'py>(py: Python<'py>) -> Bound<'py, PyArray1<f64>> {
    Array1::from(BodyDims::default().to_vec()).into_pyarray(py)
}

#[pymodule]
fn _core(m: &Bound<'_, PyModule>) -> PyResult<()> {
    m.add("DOF_NAMES", DOF_NAMES.to_vec())?;
    m.add("JOINT_NAMES", JOINT_NAMES.to_vec())?;
    m.add("PART_NAMES", PART_NAMES.to_vec())?;
    m.add("N_BODY_PARAMS", N_BODY_PARAMS)?;
    m.add("__version__", env!("CARGO_PKG_VERSION"))?;
    m.add_function(wrap_pyfunction!(forward_kinematics_batch, m)?)?;
    m.add_function(wrap_pyfunction!(nearest_points, m)?)?;
    m.add_function(wrap_pyfunction!(distance_terms, m)?)?;
    m.add_function(wrap_pyfunction!(clamp_poses, m)?)?;
    m.add_function(wrap_pyfunction!(default_body, m)?)?;
    m.add_function(wrap_pyfunction!(refine_poses, m)?)?;
    m.add_function(wrap_pyfunction!(refine_step, m)?)?;
    m.add_function(wrap_pyfunction!(hull_intervals, m)?)?;
    Ok(())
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
    rotations: numpy::PyReadonlyArray3<'py, f64>,
    translations: PyReadonlyArray2<'py, f64>,
    vertices: PyReadonlyArray2<'py, f64>,
    next: PyReadonlyArray1<'py, i64>,
    offsets: PyReadonlyArray1<'py, i64>,
    complement: PyReadonlyArray1<'py, bool>,
    need: usize,
    threads: usize,
) -> PyResult<(Bound<'py, PyArray1<f64>>, Bound<'py, PyArray1<f64>>)> {
    use crate::hull::{first_intervals, ConeView};
    let shape = |what: &'static str, expected: String, got: &[usize]| to_py(py, CoreError::Shape { what, expected, got: format!("{got:?}") });
    let o = vec1(&origin);
    if o.len() != 3 {
        return Err(shape("hull origin", "(3,)".into(), &[o.len()]));
    }
    let (p, d) = rows(py, &directions, "hull directions", 3)?;
    let (v, t) = rows(py, &translations, "hull translations", 3)?;
    let r = rotations.as_array();
    if r.shape() != [v, 3, 3] {
        return Err(shape("hull rotations", format!("({v}, 3, 3)"), r.shape()));
    }
    let r: Vec<f64> = r.iter().copied().collect();
    let (m, w) = rows(py, &vertices, "hull vertices", 2)?;
    let nx: Vec<i64> = next.as_array().iter().copied().collect();
    let off: Vec<i64> = offsets.as_array().iter().copied().collect();
    let comp: Vec<bool> = complement.as_array().iter().copied().collect();
    if nx.len() != m {
        return Err(shape("hull next", format!("({m},)"), &[nx.len()]));
    }
    if off.len() != v + 1 {
        return Err(shape("hull offsets", format!("({},)", v + 1), &[off.len()]));
    }
    if comp.len() != v {
        return Err(shape("hull complement", format!("({v},)"), &[comp.len()]));
    }
    let bad = |reason: String| to_py(py, CoreError::Invalid { what: "hull polygons", reason });
    if off[0] != 0 || off[v] != m as i64 || off.windows(2).any(|s| s[1] < s[0]) {
        return Err(bad(format!("offsets must rise from 0 to {m}, got {off:?}")));
    }
    let mut local = vec![0usize; m];
    for j in 0..v {
        let (a, b) = (off[j], off[j + 1]);
        for k in a as usize..b as usize {
            if nx[k] < a || nx[k] >= b {
                return Err(bad(format!("view {j}: next[{k}] = {} lies outside its vertices {a}..{b}", nx[k])));
            }
            local[k] = (nx[k] - a) as usize;
        }
    }
    let dirs: Vec<[f64; 3]> = d.chunks_exact(3).map(|c| [c[0], c[1], c[2]]).collect();
    let verts: Vec<[f64; 2]> = w.chunks_exact(2).map(|c| [c[0], c[1]]).collect();
    let views: Vec<ConeView<'_>> = (0..v)
        .map(|j| {
            let (a, b) = (off[j] as usize, off[j + 1] as usize);
            let rj = &r[9 * j..9 * j + 9];
            ConeView {
                rotation: [[rj[0], rj[1], rj[2]], [rj[3], rj[4], rj[5]], [rj[6], rj[7], rj[8]]],
                translation: [t[3 * j], t[3 * j + 1], t[3 * j + 2]],
                vertices: &verts[a..b],
                next: &local[a..b],
                complement: comp[j],
            }
        })
        .collect();
    let out = py.detach(|| first_intervals([o[0], o[1], o[2]], &dirs, &views, need, threads)).map_err(|e| to_py(py, e))?;
    let t0: Vec<f64> = out.iter().map(|x| x.map_or(f64::NAN, |i| i.t0)).collect();
    let t1: Vec<f64> = out.iter().map(|x| x.map_or(f64::NAN, |i| i.t1)).collect();
    debug_assert_eq!(t0.len(), p);
    Ok((Array1::from(t0).into_pyarray(py), Array1::from(t1).into_pyarray(py)))
}
