//! The body model's silhouette in each camera and its overlap with the measured masks, for many
//! poses at once (python/hybridtrack/overlay.py draws the same silhouette with OpenCV;
//! python/hybridtrack/silhouette_fit.py searches poses with this).
//!
//! Each of the ten parts is a cylinder (the torso an elliptic one), the convex hull of its two
//! end caps, so its image under a pinhole camera is the convex hull of the caps' images: 24
//! points per cap (as `overlay._cap_outlines`), projected with the camera's lens distortion
//! (OpenCV's `k1 k2 p1 p2 k3`, as `Camera.project`), moved to the mask's resolution
//! (`u' = s (u + 0.5) - 0.5`, cv2.resize's pixel centres), hulled and scan-converted: on each
//! pixel row the part covers one span of columns. A part with a point less than 1 mm in front
//! of the camera is skipped (as overlay.py does).
//!
//! The silhouette is drawn as bits only: the parts' spans set 64 pixels per word in a scratch
//! bitmap, counted against the mask's bits over their bounding box (popcount), so a pose costs
//! O(rows x parts + rows x width / 64). `IoU = |S & M| / (|S| + |M| - |S & M|)`, NaN when both are empty.
//!
//! Span rule (`polygon_spans`): row `r` (pixel centres at integers) gets the rounded extent of
//! the hull at `y = r`, widened to the pixel centres within its extent over `r +- 1/2`, which
//! is what cv2.fillConvexPoly (shift 4, LINE_8: the rounded spans and the outline's line)
//! fills, up to a pixel here and there along the outline (tests/test_silhouette_kernel.py
//! states the tolerance).
//! Poses are split over threads; each pose's numbers come from the same sequential code, so
//! the results are identical for any thread count.

use crate::batch::map_indexed;
use crate::body::kinematics::{forward_kinematics_unchecked, BodyFrames};
use crate::body::{BodyDims, HEAD, N_DOF, N_PARTS, TORSO};
use crate::error::{check_finite, CoreError, Result};
use crate::math::{Matrix3, Vector};

/// Points per cap outline (overlay.py's `_N_CAP`).
pub const N_CAP: usize = 24;

/// One camera as `hybridtrack.cameras.Camera` holds it, and the factor to its mask's pixels.
#[derive(Clone, Debug)]
pub struct MaskCamera {
    /// `[[fx, s, cx], [0, fy, cy], [0, 0, 1]]`, pixels.
    pub k: Matrix3,
    /// OpenCV's `k1 k2 p1 p2 k3`.
    pub dist: [f64; 5],
    /// `X_cam = rotation X_world + translation` (mm).
    pub rotation: Matrix3,
    pub translation: Vector,
    /// Mask pixels per image pixel.
    pub scale: f64,
}

impl MaskCamera {
    /// Pixel `(u, v)` at the mask's resolution, and the depth (mm), of a world point.
    #[inline]
    fn project(&self, p: &Vector) -> (f64, f64, f64) {
        let c = self.rotation * p + self.translation;
        let (x, y) = (c[0] / c[2], c[1] / c[2]);
        let [k1, k2, p1, p2, k3] = self.dist;
        let r2 = x * x + y * y;
        let radial = 1.0 + r2 * (k1 + r2 * (k2 + r2 * k3));
        let xd = x * radial + 2.0 * p1 * x * y + p2 * (r2 + 2.0 * x * x);
        let yd = y * radial + p1 * (r2 + 2.0 * y * y) + 2.0 * p2 * x * y;
        let u = self.k[(0, 0)] * xd + self.k[(0, 1)] * yd + self.k[(0, 2)];
        let v = self.k[(1, 1)] * yd + self.k[(1, 2)];
        (self.scale * (u + 0.5) - 0.5, self.scale * (v + 0.5) - 0.5, c[2])
    }

    fn check(&self, view: usize) -> Result<()> {
        let k = &self.k;
        let mut all: Vec<f64> = k.iter().chain(self.rotation.iter()).chain(self.translation.iter()).copied().collect();
        all.extend_from_slice(&self.dist);
        all.push(self.scale);
        check_finite("mask camera", &all)?;
        if !(k[(0, 0)] > 0.0 && k[(1, 1)] > 0.0 && k[(1, 0)] == 0.0 && k[(2, 0)] == 0.0 && k[(2, 1)] == 0.0 && k[(2, 2)] == 1.0)
        {
            return Err(CoreError::Invalid { what: "mask camera", reason: format!("view {view}: K must be [[fx, s, cx], [0, fy, cy], [0, 0, 1]] with fx, fy > 0") });
        }
        if self.scale <= 0.0 {
            return Err(CoreError::Invalid { what: "mask camera", reason: format!("view {view}: scale must be > 0, got {}", self.scale) });
        }
        Ok(())
    }
}

/// One view: its camera and its mask, kept as per-row prefix sums.
struct MaskView {
    camera: MaskCamera,
    width: usize,
    height: usize,
    /// The mask's bits, row-major, `words` 64-bit words per row (bit `x % 64` of word `x / 64`).
    bits: Vec<u64>,
    words: usize,
    area: u64,
}

/// The masks of one frame, one per camera, ready to score poses against.
pub struct MaskScorer {
    views: Vec<MaskView>,
}

/// A span of columns `x0 ..= x1` on row `y`.
#[derive(Clone, Copy, Debug, PartialEq, Eq, PartialOrd, Ord)]
struct Span {
    y: i32,
    x0: i32,
    x1: i32,
}

/// The caps' outline points of every part at `pose`, world mm: `[part][2 * N_CAP]`.
fn cap_outlines(pose: &[f64], dims: &BodyDims) -> Vec<[Vector; 2 * N_CAP]> {
    let frames = forward_kinematics_unchecked(pose, dims);
    (0..N_PARTS).map(|k| part_outline(&frames, dims, k)).collect()
}

/// Part `k`'s two cap outlines, world mm, from the pose's part frames.
fn part_outline(frames: &BodyFrames, dims: &BodyDims, k: usize) -> [Vector; 2 * N_CAP] {
    let r = dims.radius[k];
    let ry = if k == TORSO { dims.torso_radius_y } else { r };
    // Torso and head extend along +z, the limbs along -z.
    let far = if k == TORSO || k == HEAD { dims.surface_length(k) } else { -dims.surface_length(k) };
    let f = &frames.part[k];
    std::array::from_fn(|i| {
        let phi = 2.0 * std::f64::consts::PI * (i % N_CAP) as f64 / N_CAP as f64;
        let z = if i < N_CAP { 0.0 } else { far };
        f.apply(&Vector::new(r * phi.cos(), ry * phi.sin(), z))
    })
}

/// Andrew's monotone chain: the convex hull of `pts`, counter-clockwise (in a y-down image,
/// clockwise on screen), without collinear points. Fewer than 3 distinct points give them as they are.
fn convex_hull(mut pts: Vec<(f64, f64)>) -> Vec<(f64, f64)> {
    pts.sort_unstable_by(|a, b| a.0.total_cmp(&b.0).then(a.1.total_cmp(&b.1)));
    pts.dedup();
    if pts.len() < 3 {
        return pts;
    }
    let cross = |o: (f64, f64), a: (f64, f64), b: (f64, f64)| (a.0 - o.0) * (b.1 - o.1) - (a.1 - o.1) * (b.0 - o.0);
    let mut hull: Vec<(f64, f64)> = Vec::with_capacity(2 * pts.len());
    for &p in &pts {
        while hull.len() >= 2 && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    let lower = hull.len() + 1;
    for &p in pts.iter().rev().skip(1) {
        while hull.len() >= lower && cross(hull[hull.len() - 2], hull[hull.len() - 1], p) <= 0.0 {
            hull.pop();
        }
        hull.push(p);
    }
    hull.pop();
    hull
}

/// x of the segment `a b` at height `y` (`a.1 <= y <= b.1` or the reverse).
#[inline]
fn x_at(a: (f64, f64), b: (f64, f64), y: f64) -> f64 {
    let dy = b.1 - a.1;
    if dy.abs() < 1e-12 {
        return a.0;
    }
    let t = ((y - a.1) / dy).clamp(0.0, 1.0);
    a.0 + t * (b.0 - a.0)
}

/// Walks a convex polygon's two chains from its top vertex to its bottom one, for rising `y`.
struct ChainWalk<'a> {
    hull: &'a [(f64, f64)],
    /// The current vertex of the forward and of the backward chain.
    fwd: usize,
    bwd: usize,
    hi: usize,
    ymin: f64,
    ymax: f64,
    /// x extent of the vertices on the top and the bottom row (a flat edge there).
    top: (f64, f64),
    bottom: (f64, f64),
}

impl<'a> ChainWalk<'a> {
    fn new(hull: &'a [(f64, f64)]) -> Self {
        let (mut lo, mut hi) = (0usize, 0usize);
        for (i, p) in hull.iter().enumerate() {
            if p.1 < hull[lo].1 {
                lo = i;
            }
            if p.1 > hull[hi].1 {
                hi = i;
            }
        }
        let (ymin, ymax) = (hull[lo].1, hull[hi].1);
        let row = |y: f64| {
            hull.iter().filter(|p| p.1 == y).fold((f64::INFINITY, f64::NEG_INFINITY), |(a, b), p| (a.min(p.0), b.max(p.0)))
        };
        Self { hull, fwd: lo, bwd: lo, hi, ymin, ymax, top: row(ymin), bottom: row(ymax) }
    }

    /// Move both chains down to height `y` (clamped to the polygon, never upwards): the x
    /// extent of the polygon at `y`, and of the vertices passed on the way.
    fn advance(&mut self, y: f64) -> ((f64, f64), (f64, f64)) {
        let n = self.hull.len();
        let y = y.clamp(self.ymin, self.ymax);
        let mut passed = (f64::INFINITY, f64::NEG_INFINITY);
        while self.fwd != self.hi && self.hull[(self.fwd + 1) % n].1 < y {
            self.fwd = (self.fwd + 1) % n;
            passed = (passed.0.min(self.hull[self.fwd].0), passed.1.max(self.hull[self.fwd].0));
        }
        while self.bwd != self.hi && self.hull[(self.bwd + n - 1) % n].1 < y {
            self.bwd = (self.bwd + n - 1) % n;
            passed = (passed.0.min(self.hull[self.bwd].0), passed.1.max(self.hull[self.bwd].0));
        }
        let fb = if self.fwd == self.hi { self.fwd } else { (self.fwd + 1) % n };
        let bb = if self.bwd == self.hi { self.bwd } else { (self.bwd + n - 1) % n };
        let (xa, xb) = (x_at(self.hull[self.fwd], self.hull[fb], y), x_at(self.hull[self.bwd], self.hull[bb], y));
        let mut ext = (xa.min(xb), xa.max(xb));
        if y == self.ymin {
            ext = (ext.0.min(self.top.0), ext.1.max(self.top.1));
        }
        if y == self.ymax {
            ext = (ext.0.min(self.bottom.0), ext.1.max(self.bottom.1));
        }
        (ext, passed)
    }
}

/// The spans of a convex polygon `hull` (pixel coordinates) clipped to `width x height`.
///
/// Row `r` gets the columns from `round` of the hull's extent at `y = r`, widened to the
/// pixel centres inside the hull's extent over the row's strip `r - 1/2 <= y <= r + 1/2`:
/// cv2.fillConvexPoly fills the rounded extent and draws the outline's 8-connected line over
/// it, which reaches that far along a shallow edge (this halves the disagreement with it
/// against the rounded extent alone).
fn polygon_spans(hull: &[(f64, f64)], width: usize, height: usize, out: &mut Vec<Span>) {
    if hull.is_empty() {
        return;
    }
    let mut walk = ChainWalk::new(hull);
    let r0 = ((walk.ymin - 0.5).ceil() as i64).max(0);
    let r1 = ((walk.ymax + 0.5).floor() as i64).min(height as i64 - 1);
    if r0 > r1 {
        return;
    }
    let round = |x: f64| (x + 0.5).floor();
    let (mut e_lo, _) = walk.advance(r0 as f64 - 0.5);
    for row in r0..=r1 {
        let y = row as f64;
        let (e_mid, p1) = walk.advance(y);
        let (e_hi, p2) = walk.advance(y + 0.5);
        let strip_l = e_lo.0.min(e_mid.0).min(e_hi.0).min(p1.0).min(p2.0);
        let strip_r = e_lo.1.max(e_mid.1).max(e_hi.1).max(p1.1).max(p2.1);
        e_lo = e_hi;
        let xl = round(e_mid.0).min(strip_l.ceil());
        let xr = round(e_mid.1).max(strip_r.floor());
        let x0 = (xl as i64).max(0);
        let x1 = (xr as i64).min(width as i64 - 1);
        if x0 <= x1 {
            out.push(Span { y: row as i32, x0: x0 as i32, x1: x1 as i32 });
        }
    }
}

impl MaskScorer {
    /// One view per camera: `masks[v]` is `(width, height, pixels row-major, non-zero = in)`.
    pub fn new(cameras: Vec<MaskCamera>, masks: &[(usize, usize, &[u8])]) -> Result<Self> {
        if cameras.len() != masks.len() || cameras.is_empty() {
            return Err(CoreError::Shape { what: "mask scorer", expected: format!("one mask per camera ({})", cameras.len()), got: format!("{} masks", masks.len()) });
        }
        let mut views = Vec::with_capacity(cameras.len());
        for (v, (camera, &(w, h, px))) in cameras.into_iter().zip(masks).enumerate() {
            camera.check(v)?;
            if w == 0 || h == 0 || px.len() != w * h || w >= i32::MAX as usize || h >= i32::MAX as usize {
                return Err(CoreError::Shape { what: "mask", expected: format!("view {v}: a non-empty (height, width) image"), got: format!("{} pixels for {h} x {w}", px.len()) });
            }
            let words = w.div_ceil(64);
            let mut bits = vec![0u64; h * words];
            for y in 0..h {
                for (x, &p) in px[y * w..(y + 1) * w].iter().enumerate() {
                    if p != 0 {
                        bits[y * words + x / 64] |= 1u64 << (x % 64);
                    }
                }
            }
            let area = bits.iter().map(|b| u64::from(b.count_ones())).sum();
            views.push(MaskView { camera, width: w, height: h, bits, words, area });
        }
        Ok(Self { views })
    }

    pub fn n_views(&self) -> usize {
        self.views.len()
    }

    /// `(height, width)` of each view's mask.
    pub fn shapes(&self) -> Vec<(usize, usize)> {
        self.views.iter().map(|v| (v.height, v.width)).collect()
    }

    /// Mask pixels per view.
    pub fn areas(&self) -> Vec<u64> {
        self.views.iter().map(|v| v.area).collect()
    }

    /// The parts' spans of the model's silhouette in view `v` (overlapping, unsorted).
    fn raw_spans(&self, outlines: &[[Vector; 2 * N_CAP]], v: usize) -> Vec<Span> {
        let mut raw = Vec::with_capacity(N_PARTS * 64);
        for pts in outlines {
            self.part_spans(pts, v, &mut raw);
        }
        raw
    }

    /// One part's spans in view `v` (nothing when a point is less than 1 mm in front of the camera).
    fn part_spans(&self, pts: &[Vector; 2 * N_CAP], v: usize, out: &mut Vec<Span>) {
        let view = &self.views[v];
        let mut uv = Vec::with_capacity(2 * N_CAP);
        for p in pts.iter() {
            let (u, w, z) = view.camera.project(p);
            if z <= 1.0 || !u.is_finite() || !w.is_finite() {
                return;
            }
            // OpenCV's fixed point (shift 4): vertices on a 1/16 pixel grid.
            uv.push(((u * 16.0).round() / 16.0, (w * 16.0).round() / 16.0));
        }
        polygon_spans(&convex_hull(uv), view.width, view.height, out);
    }

    /// The merged spans of the model's silhouette in view `v`, sorted by row and column.
    fn spans(&self, outlines: &[[Vector; 2 * N_CAP]], v: usize) -> Vec<Span> {
        let mut raw = self.raw_spans(outlines, v);
        raw.sort_unstable();
        let mut merged: Vec<Span> = Vec::with_capacity(raw.len());
        for s in raw {
            match merged.last_mut() {
                Some(m) if m.y == s.y && s.x0 <= m.x1 + 1 => m.x1 = m.x1.max(s.x1),
                _ => merged.push(s),
            }
        }
        merged
    }

    /// `(|S|, |S & M|)` of view `v`: the parts' spans set in `scratch` (the view's bit layout,
    /// all zero, left all zero), then counted against the mask's bits over their bounding box.
    fn counts(&self, spans: &[Span], v: usize, scratch: &mut Vec<u64>) -> (u64, u64) {
        let view = &self.views[v];
        let nw = view.words;
        scratch.resize(view.bits.len(), 0);
        let (mut r0, mut r1, mut w0, mut w1) = (usize::MAX, 0usize, usize::MAX, 0usize);
        for s in spans {
            let (y, x0, x1) = (s.y as usize, s.x0 as usize, s.x1 as usize);
            let row = &mut scratch[y * nw..(y + 1) * nw];
            let (a, b) = (x0 / 64, x1 / 64);
            let first = u64::MAX << (x0 % 64);
            let last = u64::MAX >> (63 - x1 % 64);
            if a == b {
                row[a] |= first & last;
            } else {
                row[a] |= first;
                row[a + 1..b].fill(u64::MAX);
                row[b] |= last;
            }
            (r0, r1, w0, w1) = (r0.min(y), r1.max(y), w0.min(a), w1.max(b));
        }
        let (mut area, mut inter) = (0u64, 0u64);
        if r0 <= r1 {
            for y in r0..=r1 {
                for w in w0..=w1 {
                    let k = y * nw + w;
                    let m = scratch[k];
                    area += u64::from(m.count_ones());
                    inter += u64::from((m & view.bits[k]).count_ones());
                    scratch[k] = 0;
                }
            }
        }
        (area, inter)
    }

    fn check_poses(poses: &[f64]) -> Result<usize> {
        if poses.len() % N_DOF != 0 {
            return Err(CoreError::Shape { what: "poses", expected: format!("(P, {N_DOF})"), got: format!("{} values", poses.len()) });
        }
        check_finite("poses", poses)?;
        Ok(poses.len() / N_DOF)
    }

    /// IoU of the model's silhouette at each of `poses` (`P x 25`, row-major) with each view's
    /// mask: `P x V` row-major, NaN where silhouette and mask are both empty. Poses on `threads`
    /// workers (0 = one per core), the same numbers for any count.
    ///
    /// `base`: a pose most of `poses` share parts with (a search's current pose, whose
    /// neighbours change one entry): its parts' spans are computed once, and a pose's part whose
    /// frame equals the base's bit for bit reuses them (the same numbers as without `base`).
    pub fn iou(&self, poses: &[f64], dims: &BodyDims, threads: usize, base: Option<&[f64]>) -> Result<Vec<f64>> {
        let p = Self::check_poses(poses)?;
        let nv = self.views.len();
        let shared = match base {
            Some(b) => {
                if b.len() != N_DOF {
                    return Err(CoreError::Shape { what: "base pose", expected: format!("({N_DOF},)"), got: format!("{} values", b.len()) });
                }
                check_finite("base pose", b)?;
                let frames = forward_kinematics_unchecked(b, dims);
                let spans: Vec<Vec<Vec<Span>>> = (0..nv)
                    .map(|v| {
                        (0..N_PARTS)
                            .map(|k| {
                                let mut out = Vec::new();
                                self.part_spans(&part_outline(&frames, dims, k), v, &mut out);
                                out
                            })
                            .collect()
                    })
                    .collect();
                Some((frames, spans))
            }
            None => None,
        };
        let rows = map_indexed(p, threads, |i| {
            let frames = forward_kinematics_unchecked(&poses[i * N_DOF..(i + 1) * N_DOF], dims);
            let same: [bool; N_PARTS] = std::array::from_fn(|k| shared.as_ref().is_some_and(|(f, _)| f.part[k] == frames.part[k]));
            let outlines: Vec<Option<[Vector; 2 * N_CAP]>> =
                (0..N_PARTS).map(|k| if same[k] { None } else { Some(part_outline(&frames, dims, k)) }).collect();
            let mut scratch = Vec::new();
            let mut raw = Vec::with_capacity(N_PARTS * 64);
            (0..nv)
                .map(|v| {
                    raw.clear();
                    for (k, o) in outlines.iter().enumerate() {
                        match (o, &shared) {
                            (Some(pts), _) => self.part_spans(pts, v, &mut raw),
                            (None, Some((_, spans))) => raw.extend_from_slice(&spans[v][k]),
                            (None, None) => {} // never: a part is shared only with a base
                        }
                    }
                    let (area, inter) = self.counts(&raw, v, &mut scratch);
                    let union = area + self.views[v].area - inter;
                    if union == 0 { f64::NAN } else { inter as f64 / union as f64 }
                })
                .collect::<Vec<f64>>()
        })?;
        Ok(rows.concat())
    }

    /// The silhouette of `pose` in view `v` as an image (`height x width`, 0 or 255).
    pub fn silhouette(&self, pose: &[f64], dims: &BodyDims, v: usize) -> Result<Vec<u8>> {
        Self::check_poses(pose)?;
        if pose.len() != N_DOF {
            return Err(CoreError::Shape { what: "pose", expected: format!("({N_DOF},)"), got: format!("{} values", pose.len()) });
        }
        let view = self.views.get(v).ok_or_else(|| CoreError::Invalid { what: "view", reason: format!("{v} is not below {}", self.views.len()) })?;
        let mut img = vec![0u8; view.width * view.height];
        for s in self.spans(&cap_outlines(pose, dims), v) {
            let row = s.y as usize * view.width;
            img[row + s.x0 as usize..=row + s.x1 as usize].fill(255);
        }
        Ok(img)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn camera(scale: f64) -> MaskCamera {
        // 4 m in front of the origin on -y, looking along +y, image y down (world z up).
        let rotation = Matrix3::new(1.0, 0.0, 0.0, 0.0, 0.0, -1.0, 0.0, 1.0, 0.0);
        let c = Vector::new(0.0, -4000.0, 900.0);
        MaskCamera {
            k: Matrix3::new(800.0, 0.0, 320.0, 0.0, 800.0, 240.0, 0.0, 0.0, 1.0),
            dist: [0.0; 5],
            rotation,
            translation: -(rotation * c),
            scale,
        }
    }

    fn scorer_with(mask: &[u8], w: usize, h: usize, scale: f64) -> MaskScorer {
        MaskScorer::new(vec![camera(scale)], &[(w, h, mask)]).unwrap()
    }

    #[test]
    fn the_silhouette_scored_against_itself_has_iou_one_and_against_nothing_zero() {
        let dims = BodyDims::default();
        let pose = [0.0; N_DOF];
        let (w, h) = (640, 480);
        let blank = vec![0u8; w * h];
        let s = scorer_with(&blank, w, h, 1.0);
        let sil = s.silhouette(&pose, &dims, 0).unwrap();
        let n = sil.iter().filter(|&&p| p != 0).count();
        assert!(n > 5_000, "a standing person 4 m away covers thousands of pixels, got {n}");
        assert_eq!(s.iou(&pose, &dims, 1, None).unwrap(), vec![0.0]);
        let own = scorer_with(&sil, w, h, 1.0);
        assert_eq!(own.iou(&pose, &dims, 1, None).unwrap(), vec![1.0]);
    }

    #[test]
    fn results_are_the_same_for_any_thread_count_and_nan_poses_are_refused() {
        let dims = BodyDims::default();
        let (w, h) = (160, 120);
        let mask: Vec<u8> = (0..w * h).map(|i| u8::from((i % w) > 70 && (i % w) < 90)).collect();
        let s = scorer_with(&mask, w, h, 0.25);
        let poses: Vec<f64> = (0..40 * N_DOF).map(|i| if i % N_DOF < 3 { 0.0 } else { 0.02 * ((i * 7) % 13) as f64 - 0.1 }).collect();
        let one = s.iou(&poses, &dims, 1, None).unwrap();
        let two = s.iou(&poses, &dims, 2, None).unwrap();
        let based = s.iou(&poses, &dims, 2, Some(&poses[N_DOF..2 * N_DOF])).unwrap();
        assert!(one.iter().zip(&based).all(|(a, b)| a.to_bits() == b.to_bits()));
        assert_eq!(one.len(), 40);
        assert!(one.iter().zip(&two).all(|(a, b)| a.to_bits() == b.to_bits()));
        let mut bad = poses.clone();
        bad[3] = f64::NAN;
        assert!(matches!(s.iou(&bad, &dims, 1, None), Err(CoreError::NotFinite { .. })));
        assert!(matches!(s.iou(&poses[..24], &dims, 1, None), Err(CoreError::Shape { .. })));
    }

    #[test]
    fn a_person_behind_the_camera_draws_nothing() {
        let dims = BodyDims::default();
        let (w, h) = (64, 48);
        let s = scorer_with(&vec![1u8; w * h], w, h, 0.1);
        let mut pose = [0.0; N_DOF];
        pose[1] = -9000.0;
        assert_eq!(s.iou(&pose, &dims, 1, None).unwrap(), vec![0.0]);
        assert!(MaskScorer::new(vec![camera(1.0)], &[(0, 0, &[][..])]).is_err());
    }

    #[test]
    fn a_convex_polygon_fills_its_rounded_extent_per_row() {
        let mut out = Vec::new();
        polygon_spans(&convex_hull(vec![(1.0, 1.0), (5.0, 1.0), (5.0, 4.0), (1.0, 4.0), (3.0, 2.0)]), 10, 10, &mut out);
        assert_eq!(out.len(), 4);
        assert!(out.iter().all(|s| s.x0 == 1 && s.x1 == 5));
        assert_eq!((out[0].y, out[3].y), (1, 4));
    }
}

