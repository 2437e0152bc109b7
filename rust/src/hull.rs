//! The visual hull's hot loop: where viewing rays of one view are inside the silhouette cones of
//! the others (python/hybridtrack/hull.py, paper Section III, refs [29] Franco & Boyer and [30]
//! Niskanen et al.).
//!
//! A ray `X(t) = C + t d` of the source view crosses the boundary of target view `j`'s cone where
//! it meets the plane through camera `j` and one of the silhouette polygon's edges `(a, b)`
//! (vertices in undistorted normalised homogeneous coordinates `(x, y, 1)`): with `n = a x b` and
//! `o, v` the ray's origin and direction in camera `j`'s frame, `t = -(n . o) / (n . v)`. The ray
//! crosses the edge's plane inside the edge exactly when the ray's epipolar line `l = o x v`
//! separates `a` and `b` (`l . a >= 0` differs from `l . b >= 0`). Inside/outside alternates at
//! the crossings (even-odd rule), from whether the epipole `o` is inside the polygons; a
//! complement polygon (the image frame of a clipped view) bounds what counts as *outside*, so its
//! state starts negated. A sweep over the ray's crossings sorted by `t` counts in how many cones
//! the ray is; the result is the first interval in at least `need` of them.
//!
//! The crossings are exactly those of the brute-force test of every (ray, edge) pair, but each
//! edge is only tested against the rays whose angle about the epipole lies in the edge's arc
//! (`EdgeArc`, widened by a margin far above rounding; _reference.py's `hull_crossings_all` uses the same
//! angles, without the exact test). Target views may run on several threads; their crossings are
//! merged in view order and sorted per ray by (t, view), so results are identical for any thread
//! count.

use std::f64::consts::PI;

use crate::batch::map_indexed;
use crate::error::{check_finite, CoreError, Result};
use crate::math::{Matrix3, Vector, Vector2};

/// Crossings farther than this (mm) are dropped (as in hull.py: 10 km is nowhere in a room).
const T_MAX: f64 = 1e7;

/// One target view's cone: its camera (`X_cam = rotation X_world + translation`, mm) and its
/// silhouette polygons.
#[derive(Clone, Copy, Debug)]
pub struct ConeView<'a> {
    /// R_cam.
    pub rotation: Matrix3,
    /// T (mm).
    pub translation: Vector,
    /// Polygon vertices `(x, y)` in undistorted normalised image coordinates, all loops stacked.
    pub vertices: &'a [Vector2],
    /// `next[k]`: index (into `vertices`) of vertex `k`'s successor in its loop; edge `k` is
    /// `(vertices[k], vertices[next[k]])`.
    pub next: &'a [usize],
    /// The polygons bound the region that counts as *outside* the cone (the image frame).
    pub complement: bool,
}

/// The first surviving interval of a ray, `t0 <= t1` in mm along the ray, or `None`.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct RayInterval {
    pub t0: f64,
    pub t1: f64,
}

/// A target view prepared once for all rays: everything in camera `j`'s frame.
struct PreparedCone {
    rotation: Matrix3,
    /// The ray origin in camera j's frame, o = R C + T.
    origin: Vector,
    /// The vertices' x and y, apart (the side test streams over them).
    xs: Vec<f64>,
    ys: Vec<f64>,
    next: Vec<usize>,
    /// Edge plane normals n = a x b.
    normals: Vec<Vector>,
    /// n . o per edge.
    n_dot_o: Vec<f64>,
    start_inside: bool,
    /// A basis of the plane orthogonal to o, for the angles of the culling test.
    e1: Vector,
    e2: Vector,
    /// False when o = 0 (the ray starts at camera j's centre): no culling.
    cull: bool,
    /// Per edge, the arc of ray angles it may separate (see `EdgeArc`).
    arcs: Vec<EdgeArc>,
}

/// The arc of ray angles `theta (mod pi)` for which edge `k` may cross the ray's epipolar line.
///
/// The side of vertex `w` of the line `l = o x v` is the sign of `l . w = v . g`, `g = w x o`
/// (orthogonal to `o`). With `theta` and `phi` the angles of `v` and `g` in the plane orthogonal
/// to `o`, that is the sign of `cos(theta - phi)`, which flips at `theta = phi + pi/2 (mod pi)`:
/// edge `(a, b)` separates the rays whose `theta (mod pi)` lies in the arc from `phi_a + pi/2`
/// spanning `wrap(phi_b - phi_a)` (the angular sweep of _reference.py's `hull_crossings_all`). Here it only
/// *culls*: the rays in the arc (widened by `ARC_MARGIN`) get the exact side test, so the
/// crossings are the brute-force ones.
#[derive(Clone, Copy, Debug)]
struct EdgeArc {
    /// Start of the arc (rad, in [0, pi)) and its length; `always`: test every ray.
    start: f64,
    len: f64,
    always: bool,
}

/// Widening of the culling arcs (rad), far above the angles' rounding (see `ANGLE_RELATIVE_MIN`).
const ARC_MARGIN: f64 = 1e-6;
/// Vectors within this relative size of o's direction (`|g| < 1e-3 |w| |o|`, `|v_perp| < 1e-3 |v|`)
/// have ill-conditioned angles: their edges (or rays) get the exact test with every ray (edge).
const ANGLE_RELATIVE_MIN: f64 = 1e-3;

/// An angle to [0, pi).
#[inline]
fn mod_pi(a: f64) -> f64 {
    let r = a.rem_euclid(PI);
    if r >= PI { r - PI } else { r }
}

/// Wrap an angle difference to (-pi, pi].
#[inline]
fn wrap_pi(a: f64) -> f64 {
    PI - (PI - a).rem_euclid(2.0 * PI)
}

/// Whether the normalised image point `p` is inside the polygons (even-odd rule, a horizontal ray
/// towards +x; the same test as _reference.py's `hull_inside_even_odd`).
fn inside_even_odd(p: Vector2, vertices: &[Vector2], next: &[usize]) -> bool {
    let mut count = 0usize;
    for (k, a) in vertices.iter().enumerate() {
        let b = vertices[next[k]];
        if (a.y > p.y) != (b.y > p.y) {
            let x_cross = a.x + (p.y - a.y) * (b.x - a.x) / (b.y - a.y);
            if x_cross > p.x {
                count += 1;
            }
        }
    }
    count % 2 == 1
}

fn validate(origin: &Vector, dirs: &[Vector], views: &[ConeView<'_>]) -> Result<()> {
    check_finite("hull ray origin", origin.as_slice())?;
    if let Some(p) = dirs.iter().position(|d| !d.iter().all(|v| v.is_finite())) {
        return Err(CoreError::Invalid { what: "hull ray directions", reason: format!("direction {p} is not finite") });
    }
    for (j, v) in views.iter().enumerate() {
        check_finite("hull view rotation", v.rotation.as_slice())?;
        check_finite("hull view translation", v.translation.as_slice())?;
        if let Some(k) = v.vertices.iter().position(|w| !(w.x.is_finite() && w.y.is_finite())) {
            return Err(CoreError::Invalid { what: "hull view polygon vertices", reason: format!("view {j}: vertex {k} is not finite") });
        }
        if v.next.len() != v.vertices.len() {
            return Err(CoreError::Shape {
                what: "hull view polygon successors",
                expected: format!("{} indices (one per vertex) in view {j}", v.vertices.len()),
                got: format!("{}", v.next.len()),
            });
        }
        if let Some(k) = v.next.iter().position(|&n| n >= v.vertices.len()) {
            return Err(CoreError::Invalid {
                what: "hull view polygon successors",
                reason: format!("view {j}: next[{k}] = {} is not a vertex index (< {})", v.next[k], v.vertices.len()),
            });
        }
    }
    Ok(())
}

fn prepare(origin: &Vector, v: &ConeView<'_>) -> PreparedCone {
    let o = v.rotation * origin + v.translation;
    let normals: Vec<Vector> = (0..v.vertices.len())
        .map(|k| {
            let (a, b) = (v.vertices[k], v.vertices[v.next[k]]);
            Vector::new(a.x, a.y, 1.0).cross(&Vector::new(b.x, b.y, 1.0))
        })
        .collect();
    let n_dot_o = normals.iter().map(|n| n.dot(&o)).collect();
    let inside = o.z > 0.0 && inside_even_odd(Vector2::new(o.x / o.z, o.y / o.z), v.vertices, v.next);
    // A complement polygon: the state is "outside the image", which is also where the ray starts
    // when it starts behind the camera (not seen either).
    let start_inside = if v.complement { !inside } else { inside };
    // The culling runs (see `Chunk`).
    let on = o.norm();
    let cull = on > 0.0;
    let (e1, e2) = if cull {
        let c = o / on;
        let helper = if c.x.abs() < 0.9 { Vector::x() } else { Vector::y() };
        let e1 = c.cross(&helper);
        let e1 = e1 / e1.norm();
        (e1, c.cross(&e1))
    } else {
        (Vector::x(), Vector::y())
    };
    let m = v.vertices.len();
    let mut phi = vec![0.0; m];
    let mut ill = vec![!cull; m];
    if cull {
        for (k, w) in v.vertices.iter().enumerate() {
            let w3 = Vector::new(w.x, w.y, 1.0);
            let g = w3.cross(&o);
            phi[k] = g.dot(&e2).atan2(g.dot(&e1));
            ill[k] = g.norm() < ANGLE_RELATIVE_MIN * w3.norm() * on; // inputs are finite
        }
    }
    let arcs = (0..m)
        .map(|k| {
            let b = v.next[k];
            let delta = wrap_pi(phi[b] - phi[k]);
            let len = delta.abs();
            let always = ill[k] || ill[b] || len + 4.0 * ARC_MARGIN >= PI;
            EdgeArc { start: mod_pi(phi[k] + 0.5 * PI + delta.min(0.0)), len, always }
        })
        .collect();
    PreparedCone {
        rotation: v.rotation,
        origin: o,
        xs: v.vertices.iter().map(|w| w.x).collect(),
        ys: v.vertices.iter().map(|w| w.y).collect(),
        next: v.next.to_vec(),
        normals,
        n_dot_o,
        start_inside,
        e1,
        e2,
        cull,
        arcs,
    }
}

/// The crossings `(ray p, t)` of every ray `dirs[p]` (world axes) with cone `j`'s boundary, in
/// no particular order: every edge whose ends lie on different sides of the ray's epipolar line, found
/// by testing each edge against the rays whose angle lies in its arc (see `EdgeArc`).
fn gather_crossings(c: &PreparedCone, dirs: &[Vector]) -> Vec<(u32, f64)> {
    let mut found = Vec::new();
    let vs: Vec<Vector> = dirs.iter().map(|d| c.rotation * d).collect();
    // The rays' epipolar lines in view j (undistorted normalised homogeneous coordinates).
    let ls: Vec<Vector> = vs.iter().map(|v| c.origin.cross(v)).collect();
    let mut sorted: Vec<(f64, usize)> = Vec::with_capacity(dirs.len());
    let mut ill_rays = Vec::new();
    for (p, v) in vs.iter().enumerate() {
        let (a1, a2) = (v.dot(&c.e1), v.dot(&c.e2));
        if c.cull && a1.hypot(a2) >= ANGLE_RELATIVE_MIN * v.norm() {
            sorted.push((mod_pi(a2.atan2(a1)), p));
        } else {
            ill_rays.push(p);
        }
    }
    sorted.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
    let thetas: Vec<f64> = sorted.iter().map(|x| x.0).collect();
    let mut test = |p: usize, k: usize| {
        let (l, n) = (&ls[p], c.next[k]);
        if (l.x * c.xs[k] + l.y * c.ys[k] + l.z >= 0.0) != (l.x * c.xs[n] + l.y * c.ys[n] + l.z >= 0.0) {
            let v = &vs[p];
            // t = -(n . o) / (n . v): where the ray meets the plane through camera j and edge k.
            let t = -c.n_dot_o[k] / c.normals[k].dot(v);
            let z = c.origin.z + t * v.z; // depth in camera j
            if t.is_finite() && t > 0.0 && t < T_MAX && z > 0.0 {
                found.push((p as u32, t));
            }
        }
    };
    for (k, arc) in c.arcs.iter().enumerate() {
        for &p in &ill_rays {
            test(p, k);
        }
        if arc.always || !c.cull {
            for &(_, p) in &sorted {
                test(p, k);
            }
            continue;
        }
        // The rays with theta in [lo, hi] (mod pi), lo in [0, pi), hi < lo + pi.
        let mut lo = arc.start - ARC_MARGIN;
        let mut hi = arc.start + arc.len + ARC_MARGIN;
        if lo < 0.0 {
            lo += PI;
            hi += PI;
        }
        let i0 = thetas.partition_point(|&x| x < lo);
        let i1 = thetas.partition_point(|&x| x <= hi);
        for &(_, p) in &sorted[i0..i1] {
            test(p, k);
        }
        if hi >= PI {
            let i2 = thetas.partition_point(|&x| x <= hi - PI);
            for &(_, p) in &sorted[..i2.min(i0)] {
                test(p, k);
            }
        }
    }
    found
}

/// The first interval of the sorted crossings in at least `need` cones (_reference.py's
/// `hull_first_intervals` for one ray).
fn sweep(crossings: &[(f64, u32)], start_inside: &[bool], state: &mut Vec<bool>, need: usize) -> Option<RayInterval> {
    state.clear();
    state.extend_from_slice(start_inside);
    let need = need as isize;
    let base = start_inside.iter().filter(|&&s| s).count() as isize;
    // The ray starts (t = 0+) inside enough cones: the interval starts at the camera.
    let mut t0 = if base >= need { Some(0.0) } else { None };
    let mut count = base;
    for &(t, j) in crossings {
        let j = j as usize;
        let b = count;
        // Inside/outside of cone j alternates at its crossings (even-odd rule).
        state[j] = !state[j];
        count += if state[j] { 1 } else { -1 };
        let a = count;
        if t0.is_none() && b < need && a >= need {
            t0 = Some(t);
        } else if b >= need && a < need {
            // The first leave: after the first enter when the ray starts outside, else it closes
            // the interval that starts at 0.
            return match t0 {
                Some(t0) if t >= t0 => Some(RayInterval { t0, t1: t }),
                _ => None,
            };
        }
    }
    None
}

/// For each ray `origin + t dirs[p]` (world mm), its first interval inside at least `need` of
/// `views`' cones, or `None`. `threads`: workers over the target views (0 = one per core, 1 =
/// this thread); the result is the same for any number.
pub fn first_intervals(
    origin: &Vector,
    dirs: &[Vector],
    views: &[ConeView<'_>],
    need: usize,
    threads: usize,
) -> Result<Vec<Option<RayInterval>>> {
    validate(origin, dirs, views)?;
    let cones: Vec<PreparedCone> = views.iter().map(|v| prepare(origin, v)).collect();
    let start_inside: Vec<bool> = cones.iter().map(|c| c.start_inside).collect();
    // The target views in parallel, merged in view order: the same lists for any thread count.
    let per_view = map_indexed(cones.len(), threads, |j| gather_crossings(&cones[j], dirs))?;
    Ok(merge_and_sweep(dirs.len(), &per_view, &start_inside, need))
}

/// Each ray's first interval from every target view's crossings `per_view[j]` (ray, t):
/// grouped by ray in view order, sorted by (t, view), swept.
fn merge_and_sweep(n_rays: usize, per_view: &[Vec<(u32, f64)>], start_inside: &[bool], need: usize) -> Vec<Option<RayInterval>> {
    // Grouped by ray (a counting sort, stable in view order).
    let mut start = vec![0usize; n_rays + 1];
    for found in per_view {
        for &(p, _) in found {
            start[p as usize + 1] += 1;
        }
    }
    for p in 0..n_rays {
        start[p + 1] += start[p];
    }
    let mut fill = start.clone();
    let mut flat = vec![(0.0f64, 0u32); start[n_rays]];
    for (j, found) in per_view.iter().enumerate() {
        for &(p, t) in found {
            flat[fill[p as usize]] = (t, j as u32);
            fill[p as usize] += 1;
        }
    }
    let mut state = Vec::new();
    (0..n_rays)
        .map(|p| {
            let crossings = &mut flat[start[p]..start[p + 1]];
            // By t; ties by view, so the order never depends on anything but the data.
            crossings.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
            sweep(crossings, start_inside, &mut state, need)
        })
        .collect()
}

/// One source view's targets' start states and crossings (ray, t), in target order.
type SourceCrossings = (Vec<bool>, Vec<Vec<(u32, f64)>>);

/// One source view's rays for [`first_intervals_many`]: `origin + t dirs[p]` (world mm) against
/// the cones `targets` (indices into the views, in this order).
#[derive(Clone, Debug)]
pub struct SourceRays<'a> {
    pub origin: Vector,
    pub dirs: &'a [Vector],
    pub targets: &'a [usize],
}

/// [`first_intervals`] of several source views at once: the (source, target) pairs' crossings
/// and then the sources' sweeps spread over `threads` workers (0 = one per core, 1 = this
/// thread), each computed by the same code as [`first_intervals`] and merged in the same order,
/// so every source's result is bit for bit [`first_intervals`]'s, for any thread count.
pub fn first_intervals_many(
    sources: &[SourceRays<'_>],
    views: &[ConeView<'_>],
    need: usize,
    threads: usize,
) -> Result<Vec<Vec<Option<RayInterval>>>> {
    let mut pairs = Vec::new();
    for (s, src) in sources.iter().enumerate() {
        if let Some(&j) = src.targets.iter().find(|&&j| j >= views.len()) {
            return Err(CoreError::Invalid { what: "hull targets", reason: format!("source {s}: target {j} is not a view (< {})", views.len()) });
        }
        let own: Vec<ConeView<'_>> = src.targets.iter().map(|&j| views[j]).collect();
        validate(&src.origin, src.dirs, &own)?;
        pairs.extend(src.targets.iter().map(|&j| (s, j)));
    }
    let found = map_indexed(pairs.len(), threads, |q| {
        let (s, j) = pairs[q];
        let cone = prepare(&sources[s].origin, &views[j]);
        (cone.start_inside, gather_crossings(&cone, sources[s].dirs))
    })?;
    let mut found = found.into_iter();
    let per_source: Vec<SourceCrossings> = sources.iter().map(|src| found.by_ref().take(src.targets.len()).unzip()).collect();
    map_indexed(sources.len(), threads, |s| {
        let (start_inside, per_view) = &per_source[s];
        merge_and_sweep(sources[s].dirs.len(), per_view, start_inside, need)
    })
}

/// The target views of one source view as they cross from Python: every view's polygon loops
/// stacked into one vertex array, with per-view `offsets` and successor indices `next` into the
/// stacked array. Checked and converted to per-view indices once ([`Cones::from_stacked`]).
#[derive(Clone, Debug)]
pub struct Cones {
    rotations: Vec<Matrix3>,
    translations: Vec<Vector>,
    vertices: Vec<Vector2>,
    /// Successors, as indices within their own view's vertices.
    next: Vec<usize>,
    offsets: Vec<usize>,
    complement: Vec<bool>,
}

impl Cones {
    /// `rotations: (V, 3, 3)` and `translations: (V, 3)` row-major (X_cam = R X_world + T, mm),
    /// `vertices: (M, 2)` row-major (undistorted normalised), `next: (M,)` successor indices into
    /// `vertices` within the view's own range, `offsets: (V + 1,)` rising from 0 to M, and
    /// `complement: (V,)`.
    pub fn from_stacked(
        rotations: &[f64],
        translations: &[f64],
        vertices: &[f64],
        next: &[i64],
        offsets: &[i64],
        complement: &[bool],
    ) -> Result<Self> {
        let shape = |what: &'static str, expected: String, got: usize| Err(CoreError::Shape { what, expected, got: format!("{got} values") });
        let v = complement.len();
        if rotations.len() != 9 * v {
            return shape("hull rotations", format!("({v}, 3, 3), one per view"), rotations.len());
        }
        if translations.len() != 3 * v {
            return shape("hull translations", format!("({v}, 3), one per view"), translations.len());
        }
        if vertices.len() % 2 != 0 {
            return shape("hull vertices", "(M, 2)".into(), vertices.len());
        }
        let m = vertices.len() / 2;
        if next.len() != m {
            return shape("hull next", format!("({m},), one per vertex"), next.len());
        }
        if offsets.len() != v + 1 {
            return shape("hull offsets", format!("({},)", v + 1), offsets.len());
        }
        check_finite("hull rotations", rotations)?;
        check_finite("hull translations", translations)?;
        check_finite("hull vertices", vertices)?;
        let bad = |reason: String| Err(CoreError::Invalid { what: "hull polygons", reason });
        if offsets[0] != 0 || offsets[v] != m as i64 || offsets.windows(2).any(|s| s[1] < s[0]) {
            return bad(format!("offsets must rise from 0 to {m}, got {offsets:?}"));
        }
        let mut local = vec![0usize; m];
        for j in 0..v {
            let (a, b) = (offsets[j], offsets[j + 1]);
            for k in a as usize..b as usize {
                if next[k] < a || next[k] >= b {
                    return bad(format!("view {j}: next[{k}] = {} lies outside its vertices {a}..{b}", next[k]));
                }
                local[k] = (next[k] - a) as usize;
            }
        }
        Ok(Self {
            rotations: rotations.chunks_exact(9).map(Matrix3::from_row_slice).collect(),
            translations: translations.chunks_exact(3).map(Vector::from_row_slice).collect(),
            vertices: vertices.chunks_exact(2).map(Vector2::from_row_slice).collect(),
            next: local,
            offsets: offsets.iter().map(|&o| o as usize).collect(),
            complement: complement.to_vec(),
        })
    }

    /// The views, borrowing their polygons.
    pub fn views(&self) -> Vec<ConeView<'_>> {
        (0..self.complement.len())
            .map(|j| {
                let (a, b) = (self.offsets[j], self.offsets[j + 1]);
                ConeView {
                    rotation: self.rotations[j],
                    translation: self.translations[j],
                    vertices: &self.vertices[a..b],
                    next: &self.next[a..b],
                    complement: self.complement[j],
                }
            })
            .collect()
    }

    /// [`first_intervals_many`] of several sources' rays against these cones.
    pub fn first_intervals_many(&self, sources: &[SourceRays<'_>], need: usize, threads: usize) -> Result<Vec<Vec<Option<RayInterval>>>> {
        first_intervals_many(sources, &self.views(), need, threads)
    }

    /// [`first_intervals`] of the rays `origin + t dirs[p]` against these cones.
    pub fn first_intervals(&self, origin: &Vector, dirs: &[Vector], need: usize, threads: usize) -> Result<Vec<Option<RayInterval>>> {
        first_intervals(origin, dirs, &self.views(), need, threads)
    }
}

/// Which points have at least `need` points (themselves included) at a distance below `radius`
/// (squared distances `dx*dx + dy*dy + dz*dz < radius^2`): hull.py's isolation rule, the same
/// test as `cKDTree(points).query(points, k=need, distance_upper_bound=radius)` giving a finite
/// `need`-th distance. A uniform grid of `radius`-sized cells, its points sorted by cell: each
/// point scans the 27 cells around its own (9 runs of 3 cells, contiguous in the sort order)
/// (its own first) and stops at `need`. The answer does not depend on the order of the points.
pub fn dense_points(points: &[Vector], radius: f64, need: usize) -> Result<Vec<bool>> {
    if !(radius.is_finite() && radius > 0.0) {
        return Err(CoreError::Invalid { what: "hull isolation radius", reason: format!("must be finite and > 0, got {radius}") });
    }
    if let Some(p) = points.iter().position(|q| !q.iter().all(|v| v.is_finite())) {
        return Err(CoreError::Invalid { what: "hull points", reason: format!("point {p} is not finite") });
    }
    if need == 0 {
        return Ok(vec![true; points.len()]);
    }
    let r2 = radius * radius;
    // Cell coordinates (floor(x / radius)); points within `radius` are in adjacent cells.
    let cell = |q: &Vector| -> [i64; 3] { [(q.x / radius).floor() as i64, (q.y / radius).floor() as i64, (q.z / radius).floor() as i64] };
    let cells: Vec<[i64; 3]> = points.iter().map(cell).collect();
    let mut order: Vec<u32> = (0..points.len() as u32).collect();
    order.sort_unstable_by_key(|&i| (cells[i as usize], i));
    let keys: Vec<[i64; 3]> = order.iter().map(|&i| cells[i as usize]).collect();
    let sorted: Vec<Vector> = order.iter().map(|&i| points[i as usize]).collect();
    let mut out = vec![false; points.len()];
    for (i, p) in points.iter().enumerate() {
        let c = cells[i];
        let mut count = 0usize;
        // The point's own column of cells first: the likeliest to hold its neighbours.
        'cells: for dx in [0, -1, 1_i64] {
            for dy in [0, -1, 1_i64] {
                let lo_key = [c[0] + dx, c[1] + dy, c[2] - 1];
                let hi_key = [c[0] + dx, c[1] + dy, c[2] + 1];
                let lo = keys.partition_point(|k| *k < lo_key);
                let hi = lo + keys[lo..].partition_point(|k| *k <= hi_key);
                for q in &sorted[lo..hi] {
                    let (ex, ey, ez) = (q.x - p.x, q.y - p.y, q.z - p.z);
                    if ex * ex + ey * ey + ez * ez < r2 {
                        count += 1;
                        if count >= need {
                            break 'cells;
                        }
                    }
                }
            }
        }
        out[i] = count >= need;
    }
    Ok(out)
}

/// One view's sampled contour pixels (hull.py's `_prepare`): `samples`, the unit image
/// directions `outward` from the silhouette, and the tangent chord's ends `before` / `after`,
/// all moved outwards by the boundary offset; the samples on the image border left out.
#[derive(Clone, Debug, Default, PartialEq)]
pub struct ContourSamples {
    pub samples: Vec<[f64; 2]>,
    pub outward: Vec<[f64; 2]>,
    pub before: Vec<[f64; 2]>,
    pub after: Vec<[f64; 2]>,
}

/// Unit image normal of travel direction `t` (hull.py's `_outward`): `sign (t.y, -t.x)` over its
/// length (left as it is when zero). The same operations as the NumPy form, so the same bits.
#[inline]
fn outward(t: [f64; 2], sign: f64) -> [f64; 2] {
    let n = [sign * t[1], sign * (-t[0])];
    let norm = (n[0] * n[0] + n[1] * n[1]).sqrt();
    let d = if norm > 0.0 { norm } else { 1.0 };
    [n[0] / d, n[1] / d]
}

fn check_loops(what: &'static str, n_points: usize, lengths: &[usize], signs: &[f64]) -> Result<()> {
    if signs.len() != lengths.len() {
        return Err(CoreError::Shape { what, expected: format!("{} signs (one per loop)", lengths.len()), got: format!("{}", signs.len()) });
    }
    if lengths.iter().sum::<usize>() != n_points || lengths.contains(&0) {
        return Err(CoreError::Invalid { what, reason: format!("loop lengths {lengths:?} must be >= 1 and add up to the {n_points} points") });
    }
    Ok(())
}

/// `n` contour pixels sampled evenly over the concatenated closed contours `points` (loop `c`
/// has `lengths[c]` pixels and outward sign `signs[c]`, +1 when the silhouette is on the left of
/// travel), each with the chord between the pixels `step` before and after it (the tangent), the
/// outward normal of that chord, everything moved `offset` px along it; samples whose unshifted
/// pixel lies on the border of the `width x height` image are dropped. Mirrors hull.py's NumPy
/// sampling operation for operation (tests/test_hull.py: the same bits).
#[allow(clippy::too_many_arguments)]
pub fn contour_samples(
    points: &[[f64; 2]],
    lengths: &[usize],
    signs: &[f64],
    n: usize,
    step: usize,
    offset: f64,
    width: usize,
    height: usize,
) -> Result<ContourSamples> {
    check_loops("hull contours", points.len(), lengths, signs)?;
    check_finite("hull contour points", points.as_flattened())?;
    let total = points.len();
    let n = n.min(total);
    let mut starts = Vec::with_capacity(lengths.len());
    let mut acc = 0usize;
    for &l in lengths {
        starts.push(acc);
        acc += l;
    }
    let (w, h) = (width as f64, height as f64);
    let mut out = ContourSamples::default();
    let mut which = 0usize;
    for i in 0..n {
        // The flat index floor((i + 1/2) total / n), then its loop and the place in it.
        let flat = ((i as f64 + 0.5) * total as f64 / n as f64).floor() as usize;
        while which + 1 < starts.len() && starts[which + 1] <= flat {
            which += 1;
        }
        let (s0, len) = (starts[which], lengths[which]);
        let local = flat - s0;
        let pts = &points[s0..s0 + len];
        let b = pts[(local + len - step % len) % len];
        let a = pts[(local + step) % len];
        let o = outward([a[0] - b[0], a[1] - b[1]], signs[which]);
        let shift = [offset * o[0], offset * o[1]];
        let p = pts[local];
        let sample = [p[0] + shift[0], p[1] + shift[1]];
        let raw = [sample[0] - offset * o[0], sample[1] - offset * o[1]];
        if raw[0] < 0.5 || raw[1] < 0.5 || raw[0] > w - 1.5 || raw[1] > h - 1.5 {
            continue;
        }
        out.samples.push(sample);
        out.outward.push(o);
        out.before.push([b[0] + shift[0], b[1] + shift[1]]);
        out.after.push([a[0] + shift[0], a[1] + shift[1]]);
    }
    Ok(out)
}

/// The closed polygons `vertices` (loop `c`: `lengths[c]` vertices, outward sign `signs[c]`)
/// with every vertex moved `offset` px along its normal, the mean of its two edges' outward
/// normals (hull.py's polygon offset, the same bits).
pub fn offset_polygons(vertices: &[[f64; 2]], lengths: &[usize], signs: &[f64], offset: f64) -> Result<Vec<[f64; 2]>> {
    check_loops("hull polygons", vertices.len(), lengths, signs)?;
    check_finite("hull polygon vertices", vertices.as_flattened())?;
    let mut out = Vec::with_capacity(vertices.len());
    let mut s0 = 0usize;
    for (&len, &sign) in lengths.iter().zip(signs) {
        let poly = &vertices[s0..s0 + len];
        let edge = |k: usize| {
            let (p, q) = (poly[k], poly[(k + 1) % len]);
            outward([q[0] - p[0], q[1] - p[1]], sign)
        };
        for (k, p) in poly.iter().enumerate() {
            let (e, e_prev) = (edge(k), edge((k + len - 1) % len));
            let v = [e[0] + e_prev[0], e[1] + e_prev[1]];
            let nv = (v[0] * v[0] + v[1] * v[1]).sqrt();
            let d = if nv > 1e-9 { nv } else { 1.0 };
            out.push([p[0] + offset * v[0] / d, p[1] + offset * v[1] / d]);
        }
        s0 += len;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn i3() -> Matrix3 {
        Matrix3::identity()
    }

    fn v3(x: f64, y: f64, z: f64) -> Vector {
        Vector::new(x, y, z)
    }

    fn square(h: f64) -> (Vec<Vector2>, Vec<usize>) {
        (vec![Vector2::new(-h, -h), Vector2::new(h, -h), Vector2::new(h, h), Vector2::new(-h, h)], vec![1, 2, 3, 0])
    }

    /// Camera j at the world origin looking along +z, a square cone of half-width 0.1: the ray
    /// x = -500 + t, y = 0, z = 1500 crosses x = +-0.1 z = +-150 at t = 350 and 650.
    #[test]
    fn one_cone_gives_its_interval() {
        let (v, n) = square(0.1);
        let view = ConeView { rotation: i3(), translation: Vector::zeros(), vertices: &v, next: &n, complement: false };
        let out = first_intervals(&v3(-500.0, 0.0, 1500.0), &[v3(1.0, 0.0, 0.0)], &[view], 1, 1).unwrap();
        let iv = out[0].unwrap();
        assert!((iv.t0 - 350.0).abs() < 1e-9 && (iv.t1 - 650.0).abs() < 1e-9, "{iv:?}");
        // A ray that misses the cone, and one pointing away.
        let out = first_intervals(&v3(-500.0, 400.0, 1500.0), &[v3(1.0, 0.0, 0.0), v3(-1.0, 0.0, 0.0)], &[view], 1, 1).unwrap();
        assert_eq!(out, vec![None, None]);
    }

    #[test]
    fn complement_starts_inside_and_two_cones_intersect() {
        let (v, n) = square(0.1);
        let (w, m) = square(0.05);
        let a = ConeView { rotation: i3(), translation: Vector::zeros(), vertices: &v, next: &n, complement: false };
        // The same camera shifted by 100 mm along x, with a narrower square: x in [50, 150] * z/1500.
        let b = ConeView { rotation: i3(), translation: v3(-100.0, 0.0, 0.0), vertices: &w, next: &m, complement: false };
        let out = first_intervals(&v3(-500.0, 0.0, 1500.0), &[v3(1.0, 0.0, 0.0)], &[a, b], 2, 1).unwrap();
        let iv = out[0].unwrap();
        // b: x - 100 in [-75, 75] -> x in [25, 175] -> t in [525, 675]; a: t in [350, 650].
        assert!((iv.t0 - 525.0).abs() < 1e-9 && (iv.t1 - 650.0).abs() < 1e-9, "{iv:?}");
        // With need = 1 the first interval is a's.
        let iv = first_intervals(&v3(-500.0, 0.0, 1500.0), &[v3(1.0, 0.0, 0.0)], &[a, b], 1, 1).unwrap()[0].unwrap();
        assert!((iv.t0 - 350.0).abs() < 1e-9 && (iv.t1 - 675.0).abs() < 1e-9, "{iv:?}");
        // A complement of a's square: the ray starts outside it (counted as inside) and leaves at 350.
        let c = ConeView { complement: true, ..a };
        let iv = first_intervals(&v3(-500.0, 0.0, 1500.0), &[v3(1.0, 0.0, 0.0)], &[c], 1, 1).unwrap()[0].unwrap();
        assert!(iv.t0 == 0.0 && (iv.t1 - 350.0).abs() < 1e-9, "{iv:?}");
    }

    #[test]
    fn any_thread_count_gives_the_same_result() {
        let (v, n) = square(0.1);
        let view = ConeView { rotation: i3(), translation: Vector::zeros(), vertices: &v, next: &n, complement: false };
        let dirs: Vec<Vector> = (0..200)
            .map(|i| {
                let a = i as f64 * 0.01;
                v3(a.cos(), 0.3 * a.sin(), 0.1 * (a * 3.0).sin())
            })
            .collect();
        let one = first_intervals(&v3(-500.0, 0.0, 1500.0), &dirs, &[view], 1, 1).unwrap();
        assert!(one.iter().filter(|x| x.is_some()).count() > 10);
        for threads in [0, 2, 3] {
            assert_eq!(first_intervals(&v3(-500.0, 0.0, 1500.0), &dirs, &[view], 1, threads).unwrap(), one);
        }
    }

    #[test]
    fn many_sources_match_one_at_a_time_for_any_thread_count() {
        let (vs, next) = square(0.2);
        let (ws, wnext) = square(0.35);
        let views = [
            ConeView { rotation: i3(), translation: v3(0.0, 0.0, 2000.0), vertices: &vs, next: &next, complement: false },
            ConeView { rotation: rot(0.3, 1.2), translation: v3(100.0, -50.0, 2500.0), vertices: &ws, next: &wnext, complement: false },
            ConeView { rotation: rot(-0.4, -0.9), translation: v3(-80.0, 30.0, 2200.0), vertices: &vs, next: &next, complement: true },
        ];
        let fan = |cx: f64| -> Vec<Vector> { (0..40).map(|k| v3(cx + 0.3 * (k as f64 / 40.0 - 0.5), 0.05 * (k % 7) as f64, 1.0)).collect() };
        let (d0, d1) = (fan(0.3), fan(-0.2));
        let (t0, t1) = ([1usize, 2], [0usize, 2, 1]);
        let sources = [
            SourceRays { origin: v3(-900.0, 20.0, 300.0), dirs: &d0, targets: &t0 },
            SourceRays { origin: v3(700.0, -40.0, 200.0), dirs: &d1, targets: &t1 },
        ];
        let one: Vec<_> = sources
            .iter()
            .map(|s| first_intervals(&s.origin, s.dirs, &s.targets.iter().map(|&j| views[j]).collect::<Vec<_>>(), 1, 1).unwrap())
            .collect();
        assert!(one.iter().flatten().any(|x| x.is_some()));
        for threads in [1, 2, 3] {
            assert_eq!(first_intervals_many(&sources, &views, 1, threads).unwrap(), one);
        }
        let bad = [SourceRays { origin: v3(0.0, 0.0, 0.0), dirs: &d0, targets: &[3] }];
        assert!(first_intervals_many(&bad, &views, 1, 1).is_err());
    }

    /// Every (ray, edge) pair, no culling: the crossings `ray_crossings` must give.
    fn brute_crossings(d: &Vector, cones: &[PreparedCone]) -> Vec<(f64, u32)> {
        let mut out = Vec::new();
        for (j, c) in cones.iter().enumerate() {
            let v = c.rotation * d;
            let l = c.origin.cross(&v);
            for k in 0..c.xs.len() {
                let n = c.next[k];
                if (l.x * c.xs[k] + l.y * c.ys[k] + l.z >= 0.0) != (l.x * c.xs[n] + l.y * c.ys[n] + l.z >= 0.0) {
                    let t = -c.n_dot_o[k] / c.normals[k].dot(&v);
                    let z = c.origin.z + t * v.z;
                    if t.is_finite() && t > 0.0 && t < T_MAX && z > 0.0 {
                        out.push((t, j as u32));
                    }
                }
            }
        }
        out.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
        out
    }

    fn rot(ax: f64, ay: f64) -> Matrix3 {
        let (sx, cx, sy, cy) = (ax.sin(), ax.cos(), ay.sin(), ay.cos());
        // Ry(ay) Rx(ax)
        Matrix3::new(cy, sy * sx, sy * cx, 0.0, cx, -sx, -sy, cy * sx, cy * cx)
    }

    const CULL_CASES: u32 = 64;

    proptest::proptest! {
        #![proptest_config(proptest::prelude::ProptestConfig::with_cases(CULL_CASES))]
        /// The culled crossings are exactly the brute-force ones, for star-shaped random polygons
        /// (two loops, one a hole) seen from random cameras.
        #[test]
        fn culling_keeps_every_crossing(
            radii in proptest::collection::vec(0.05f64..0.4, 40..120),
            ax in -0.5f64..0.5, ay in -0.8f64..0.8, tx in -800.0f64..800.0, tz in 500.0f64..4000.0,
            ox in -1500.0f64..1500.0, oy in -1500.0f64..1500.0, oz in -500.0f64..2500.0,
        ) {
            let m = radii.len();
            let mut verts: Vec<Vector2> = radii.iter().enumerate().map(|(i, r)| {
                let a = i as f64 * std::f64::consts::TAU / m as f64;
                Vector2::new(r * a.cos(), r * a.sin())
            }).collect();
            let mut next: Vec<usize> = (0..m).map(|k| (k + 1) % m).collect();
            for i in 0..7 {
                let a = -(i as f64) * std::f64::consts::TAU / 7.0;
                verts.push(Vector2::new(0.02 * a.cos(), 0.02 * a.sin()));
                next.push(m + (i + 1) % 7);
            }
            let view = ConeView { rotation: rot(ax, ay), translation: v3(tx, 30.0, tz), vertices: &verts, next: &next, complement: false };
            let origin = v3(ox, oy, oz);
            let cone = prepare(&origin, &view);
            // Rays aimed at points inside the cone (a vertex's direction at half its radius,
            // depths 1-3 m) and, every third, anywhere.
            let r = view.rotation;
            let dirs: Vec<Vector> = (0..400).map(|i| {
                if i % 3 == 2 {
                    let a = i as f64 * 0.0157;
                    let b = (i as f64 * 0.61).sin();
                    return v3(a.cos() * b.cos(), a.sin() * b.cos(), b.sin());
                }
                let w = verts[i % m];
                let depth = 1000.0 + 2000.0 * ((i as f64 * 0.37).sin() * 0.5 + 0.5);
                let x_cam = v3(0.5 * w.x * depth - tx, 0.5 * w.y * depth - 30.0, depth - tz);
                // X_world = R^T (X_cam - T), direction from the origin.
                r.tr_mul(&x_cam) - origin
            }).collect();
            let mut lists = vec![Vec::new(); dirs.len()];
            for (p, t) in gather_crossings(&cone, &dirs) {
                lists[p as usize].push((t, 0u32));
            }
            let mut total = 0;
            for (d, found) in dirs.iter().zip(lists.iter_mut()) {
                found.sort_by(|a, b| a.0.total_cmp(&b.0).then(a.1.cmp(&b.1)));
                let want = brute_crossings(d, std::slice::from_ref(&cone));
                total += want.len();
                proptest::prop_assert_eq!(&*found, &want);
            }
            proptest::prop_assert!(total > 50, "only {} crossings", total);
        }
    }

    #[test]
    fn bad_inputs_are_errors_not_panics() {
        let (v, _) = square(0.1);
        let bad_next = vec![1, 2, 3, 4];
        let view = ConeView { rotation: i3(), translation: Vector::zeros(), vertices: &v, next: &bad_next, complement: false };
        assert!(first_intervals(&Vector::zeros(), &[v3(1.0, 0.0, 0.0)], &[view], 1, 1).is_err());
        let short = vec![1, 2, 0];
        let view = ConeView { next: &short, ..view };
        assert!(first_intervals(&Vector::zeros(), &[v3(1.0, 0.0, 0.0)], &[view], 1, 1).is_err());
        let (v, n) = square(0.1);
        let view = ConeView { rotation: i3(), translation: Vector::zeros(), vertices: &v, next: &n, complement: false };
        assert!(first_intervals(&v3(f64::NAN, 0.0, 0.0), &[v3(1.0, 0.0, 0.0)], &[view], 1, 1).is_err());
        // The stacked form: offsets that do not cover the vertices, a successor in another
        // view's range, and shapes that do not match.
        let r = [1.0, 0.0, 0.0, 0.0, 1.0, 0.0, 0.0, 0.0, 1.0].repeat(2);
        let t = [0.0; 6];
        let w: Vec<f64> = v.iter().chain(&v).flat_map(|p| [p.x, p.y]).collect();
        let good_next = [1, 2, 3, 0, 5, 6, 7, 4];
        let cones = Cones::from_stacked(&r, &t, &w, &good_next, &[0, 4, 8], &[false, true]).unwrap();
        assert_eq!(cones.views().len(), 2);
        assert_eq!(cones.views()[1].next, &[1, 2, 3, 0]);
        assert!(Cones::from_stacked(&r, &t, &w, &good_next, &[0, 4, 7], &[false, true]).is_err());
        assert!(Cones::from_stacked(&r, &t, &w, &[1, 2, 3, 4, 5, 6, 7, 4], &[0, 4, 8], &[false, true]).is_err());
        assert!(Cones::from_stacked(&r[..9], &t, &w, &good_next, &[0, 4, 8], &[false, true]).is_err());
        assert!(Cones::from_stacked(&r, &t, &w[..15], &good_next, &[0, 4, 8], &[false, true]).is_err());
    }
    #[test]
    fn dense_points_match_brute_force() {
        let mut seed = 12345u64;
        let mut rnd = || {
            seed = seed.wrapping_mul(6364136223846793005).wrapping_add(1442695040888963407);
            ((seed >> 11) as f64) / ((1u64 << 53) as f64)
        };
        // Clustered and scattered points, some on cell boundaries and exactly `radius` apart.
        let mut pts: Vec<Vector> = (0..400).map(|_| v3(400.0 * rnd() - 200.0, 300.0 * rnd(), -500.0 * rnd())).collect();
        pts.extend([v3(0.0, 0.0, 0.0), v3(60.0, 0.0, 0.0), v3(0.0, -60.0, 0.0), v3(600.0, 600.0, 600.0), v3(600.0, 600.0, 600.0)]);
        for need in [1usize, 2, 3, 5] {
            let got = dense_points(&pts, 60.0, need).unwrap();
            for (i, p) in pts.iter().enumerate() {
                let n = pts.iter().filter(|q| {
                    let (ex, ey, ez) = (q.x - p.x, q.y - p.y, q.z - p.z);
                    ex * ex + ey * ey + ez * ez < 3600.0
                }).count();
                assert_eq!(got[i], n >= need, "point {i}, need {need}");
            }
        }
        // Exactly 60 mm apart is not within 60 mm; the duplicated far point has its twin.
        let got = dense_points(&pts, 60.0, 2).unwrap();
        let k = pts.len();
        assert!(got[k - 1] && got[k - 2]);
        assert!(dense_points(&[], 60.0, 3).unwrap().is_empty());
        assert!(dense_points(&pts, 0.0, 3).is_err());
        assert!(dense_points(&[v3(f64::NAN, 0.0, 0.0)], 60.0, 3).is_err());
    }
    #[test]
    fn contour_samples_cover_a_square_and_point_outwards() {
        // A 10 x 10 square traversed with its interior on the left (sign +1), away from the border.
        let mut sq = Vec::new();
        for x in 0..10 { sq.push([20.0 + x as f64, 20.0]); }
        for y in 0..10 { sq.push([30.0, 20.0 + y as f64]); }
        for x in 0..10 { sq.push([30.0 - x as f64, 30.0]); }
        for y in 0..10 { sq.push([20.0, 30.0 - y as f64]); }
        // Sign +1 puts the outward normal at (dy, -dx): along y = 20 travelling +x that is -y,
        // away from the square's centre, and so for every side.
        let s = contour_samples(&sq, &[40], &[1.0], 8, 1, 0.5, 100, 100).unwrap();
        assert_eq!(s.samples.len(), 8);
        let c = [25.0, 25.0];
        for (p, o) in s.samples.iter().zip(&s.outward) {
            assert!(((o[0] * o[0] + o[1] * o[1]) - 1.0).abs() < 1e-12);
            assert!((p[0] - c[0]) * o[0] + (p[1] - c[1]) * o[1] > 1.0, "sample {p:?} outward {o:?}");
        }
        let polys = offset_polygons(&[[20.0, 20.0], [30.0, 20.0], [30.0, 30.0], [20.0, 30.0]], &[4], &[1.0], 0.5).unwrap();
        assert_eq!(polys.len(), 4);
        // Near the border: all samples dropped; more samples than pixels: capped at the pixels.
        assert!(contour_samples(&sq, &[40], &[1.0], 8, 1, 0.5, 31, 31).unwrap().samples.len() < 8);
        assert_eq!(contour_samples(&sq, &[40], &[1.0], 100, 1, 0.5, 100, 100).unwrap().samples.len(), 40);
        assert!(contour_samples(&sq, &[39], &[1.0], 8, 1, 0.5, 100, 100).is_err());
        assert!(contour_samples(&sq, &[40], &[1.0, 1.0], 8, 1, 0.5, 100, 100).is_err());
        assert!(offset_polygons(&[[f64::NAN, 0.0]], &[1], &[1.0], 0.5).is_err());
    }
}
