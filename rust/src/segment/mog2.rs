//! One camera's per-pixel Gaussian mixture (MOG2).
//!
//! Each pixel holds up to `n_mixtures` modes `(w_m, mu_m, var_m)` (isotropic variance), sorted by
//! decreasing weight. For a sample `x` and learning rate `alpha` (Zivkovic 2004, Eqs. 4-6, as
//! OpenCV's `bgfg_gaussmix2.cpp` computes them, in `f32` and in the same order):
//!
//! * `w_m <- (1 - alpha) w_m - alpha c_T` (the complexity prior `c_T` prunes weak modes);
//! * the first mode with `|x - mu_m|^2 < T_g var_m` takes the sample: `w_m += alpha`,
//!   `mu_m -= (alpha / w_m) (mu_m - x)`, `var_m += (alpha / w_m) (|x - mu_m|^2 - var_m)`,
//!   clamped to `[var_min, var_max]`, and moves up the ranking;
//! * none takes it: a new mode `(alpha, x, var_init)` replaces the weakest;
//! * the pixel is background when a mode ranked within the first `B` (cumulative weight under
//!   `background_ratio`) has `|x - mu_m|^2 < T_b var_m`; else a shadow when, for a background
//!   mode, `a = x . mu / mu . mu` lies in `[tau, 1]` and `|a mu - x|^2 < T_b var_m a^2`.
//!
//! [`Mog2::classify`] is the test with `alpha = 0` (the person is never learned): it reads the
//! model and never changes it, so one model serves several threads at once.

// The per-channel loops index several arrays at once; indices read closest to the equations.
#![allow(clippy::needless_range_loop)]

use crate::error::{CoreError, Result};

/// Mask value of a background pixel.
pub const BACKGROUND: u8 = 0;
/// Mask value of a shadow (OpenCV's `shadowValue` as silhouettes.py sets it).
pub const SHADOW: u8 = 127;
/// Mask value of a foreground pixel.
pub const FOREGROUND: u8 = 255;

/// MOG2's parameters; the defaults are OpenCV's.
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct Mog2Config {
    /// Modes per pixel (OpenCV's `nmixtures`).
    pub n_mixtures: usize,
    /// Frames of memory: the automatic learning rate is `1 / min(2 n, history)`.
    pub history: usize,
    /// `T_b`, squared Mahalanobis distance under which a background mode explains the pixel.
    pub var_threshold: f32,
    /// `T_g`, the distance under which a mode takes the sample (`varThresholdGen`).
    pub var_threshold_gen: f32,
    /// Cumulative weight of the modes that count as background (`backgroundRatio`, `TB`).
    pub background_ratio: f32,
    /// Variance of a new mode, and its bounds (grey levels squared).
    pub var_init: f32,
    pub var_min: f32,
    pub var_max: f32,
    /// `c_T`, the complexity reduction prior.
    pub complexity_reduction: f32,
    /// Mark shadows (`SHADOW`) instead of foreground.
    pub shadows: bool,
    /// `tau`: how much darker than the background a shadow may be.
    pub shadow_threshold: f32,
}

impl Default for Mog2Config {
    fn default() -> Self {
        Self {
            n_mixtures: 5,
            history: 500,
            var_threshold: 16.0,
            var_threshold_gen: 9.0,
            background_ratio: 0.9,
            var_init: 15.0,
            var_min: 4.0,
            var_max: 75.0,
            complexity_reduction: 0.05,
            shadows: true,
            shadow_threshold: 0.5,
        }
    }
}

impl Mog2Config {
    fn check(&self) -> Result<()> {
        let bad = |reason: String| Err(CoreError::Invalid { what: "MOG2 settings", reason });
        if !(1..=8).contains(&self.n_mixtures) {
            return bad(format!("n_mixtures must lie in [1, 8], got {}", self.n_mixtures));
        }
        if self.history == 0 {
            return bad("history must be >= 1".into());
        }
        let positive = [self.var_threshold, self.var_threshold_gen, self.var_init, self.var_min, self.var_max];
        if positive.iter().any(|v| !(v.is_finite() && *v > 0.0)) || self.var_min > self.var_max {
            return bad("the variances and thresholds must be finite and > 0, var_min <= var_max".into());
        }
        if !(0.0..=1.0).contains(&self.background_ratio) || !(0.0..1.0).contains(&self.shadow_threshold) {
            return bad("background_ratio must lie in [0, 1] and shadow_threshold in [0, 1)".into());
        }
        if !(self.complexity_reduction.is_finite() && self.complexity_reduction >= 0.0) {
            return bad("complexity_reduction must be >= 0".into());
        }
        Ok(())
    }
}

/// The mixture of every pixel of one camera's image (`height x width x channels`, row-major).
#[derive(Clone, Debug)]
pub struct Mog2 {
    config: Mog2Config,
    width: usize,
    height: usize,
    channels: usize,
    /// Frames learned so far (for the automatic learning rate).
    frames: usize,
    /// Per pixel, one record of `n_mixtures` weights, `n_mixtures` variances and
    /// `n_mixtures x channels` means, modes ranked (one record = one or two cache lines: the
    /// pixels the first mode does not explain are scattered, and each reads its whole record).
    state: Vec<f32>,
    /// Floats per record, `n_mixtures * (2 + channels)`.
    record: usize,
    /// Modes in use per pixel.
    used: Vec<u8>,
    /// The first mode of every pixel, structure of arrays (rebuilt after every learned frame):
    /// its mean, channel `c` of pixel `p` at `c * n + p` (channels past the image's are 0), and
    /// `T_b var` (`-inf` where it cannot decide). A pixel within it is background whatever the
    /// other modes say: [`Mog2::classify`] tests whole rows of pixels against it at once.
    first_mean: Vec<f32>,
    first_limit: Vec<f32>,
}

impl Mog2 {
    /// An empty model for images of `height x width x channels` (1 or 3 channels).
    pub fn new(config: Mog2Config, height: usize, width: usize, channels: usize) -> Result<Self> {
        config.check()?;
        if height == 0 || width == 0 || !(channels == 1 || channels == 3) {
            return Err(CoreError::Invalid {
                what: "MOG2 image",
                reason: format!("needs a non-empty (h, w) or (h, w, 3) image, got ({height}, {width}, {channels})"),
            });
        }
        let n = height * width;
        let k = config.n_mixtures;
        Ok(Self {
            config,
            width,
            height,
            channels,
            frames: 0,
            state: vec![0.0; n * k * (2 + channels)],
            record: k * (2 + channels),
            used: vec![0; n],
            first_mean: vec![0.0; 3 * n],
            first_limit: vec![f32::NEG_INFINITY; n],
        })
    }

    /// `(height, width, channels)`.
    pub fn shape(&self) -> (usize, usize, usize) {
        (self.height, self.width, self.channels)
    }

    /// Frames learned so far.
    pub fn frames(&self) -> usize {
        self.frames
    }

    fn check_image(&self, image: &[u8]) -> Result<()> {
        let n = self.height * self.width * self.channels;
        if image.len() != n {
            return Err(CoreError::Shape {
                what: "MOG2 image",
                expected: format!("({}, {}, {}) = {n} bytes", self.height, self.width, self.channels),
                got: format!("{} bytes", image.len()),
            });
        }
        Ok(())
    }

    /// Learn one frame (OpenCV's `apply(image, learningRate)`): a negative `learning_rate`
    /// means the automatic `1 / min(2 n, history)`, as does any rate on the first frame.
    /// Returns the frame's mask (`BACKGROUND`, `SHADOW`, `FOREGROUND`) before the update.
    pub fn learn(&mut self, image: &[u8], learning_rate: f64) -> Result<Vec<u8>> {
        self.check_image(image)?;
        if learning_rate.is_nan() || learning_rate > 1.0 {
            return Err(CoreError::Invalid { what: "MOG2 learning rate", reason: format!("must be <= 1, got {learning_rate}") });
        }
        self.frames += 1;
        let rate = if learning_rate >= 0.0 && self.frames > 1 {
            learning_rate
        } else {
            1.0 / (2 * self.frames).min(self.config.history) as f64
        };
        let alpha = rate as f32;
        let c = self.config;
        let (k, ch) = (c.n_mixtures, self.channels);
        let alpha1 = 1.0 - alpha;
        let prune = -alpha * c.complexity_reduction;
        let mut mask = vec![BACKGROUND; self.height * self.width];
        let mut x = [0.0f32; 3];
        let mut d = [0.0f32; 3];
        for (p, out) in mask.iter_mut().enumerate() {
            for (xc, b) in x.iter_mut().zip(&image[p * ch..(p + 1) * ch]) {
                *xc = f32::from(*b);
            }
            let (w, rest) = self.state[p * self.record..(p + 1) * self.record].split_at_mut(k);
            let (v, mu) = rest.split_at_mut(k);
            let mut background = false;
            let mut fits = false;
            let mut modes = usize::from(self.used[p]);
            let mut total = 0.0f32;
            let mut mode = 0;
            while mode < modes {
                let mut weight = alpha1 * w[mode] + prune;
                let mut swaps = 0;
                if !fits {
                    let var = v[mode];
                    let mut dist2 = 0.0f32;
                    for c in 0..ch {
                        d[c] = mu[mode * ch + c] - x[c];
                        dist2 += d[c] * d[c];
                    }
                    if total < c.background_ratio && dist2 < c.var_threshold * var {
                        background = true;
                    }
                    if dist2 < c.var_threshold_gen * var {
                        fits = true;
                        weight += alpha;
                        let kk = alpha / weight;
                        for c in 0..ch {
                            mu[mode * ch + c] -= kk * d[c];
                        }
                        v[mode] = (var + kk * (dist2 - var)).max(c.var_min).min(c.var_max);
                        // Move the mode up past the modes it now outweighs.
                        let mut i = mode;
                        while i > 0 && weight >= w[i - 1] {
                            w.swap(i, i - 1);
                            v.swap(i, i - 1);
                            for c in 0..ch {
                                mu.swap(i * ch + c, (i - 1) * ch + c);
                            }
                            swaps += 1;
                            i -= 1;
                        }
                    }
                }
                if weight < -prune {
                    weight = 0.0;
                    modes -= 1;
                }
                w[mode - swaps] = weight;
                total += weight;
                mode += 1;
            }
            let inv = if total.abs() > f32::EPSILON { 1.0 / total } else { 0.0 };
            for wm in w.iter_mut().take(modes) {
                *wm *= inv;
            }
            if !fits && alpha > 0.0 {
                // Replace the weakest mode, or add one.
                let m = if modes == k {
                    k - 1
                } else {
                    modes += 1;
                    modes - 1
                };
                if modes == 1 {
                    w[m] = 1.0;
                } else {
                    w[m] = alpha;
                    for wm in w.iter_mut().take(modes - 1) {
                        *wm *= alpha1;
                    }
                }
                mu[m * ch..(m + 1) * ch].copy_from_slice(&x[..ch]);
                v[m] = c.var_init;
                let mut i = modes - 1;
                while i > 0 && alpha >= w[i - 1] {
                    w.swap(i, i - 1);
                    v.swap(i, i - 1);
                    for c in 0..ch {
                        mu.swap(i * ch + c, (i - 1) * ch + c);
                    }
                    i -= 1;
                }
            }
            // At most n_mixtures <= 8 modes.
            self.used[p] = modes as u8;
            *out = label(&c, background, &x[..ch], modes, w, v, mu);
        }
        self.rebuild_first();
        Ok(mask)
    }

    fn rebuild_first(&mut self) {
        let (k, ch) = (self.config.n_mixtures, self.channels);
        let n = self.height * self.width;
        let tb = self.config.var_threshold;
        // The background test needs `total < background_ratio`, true for the first mode (total 0)
        // unless the ratio is 0.
        let usable = self.config.background_ratio > 0.0;
        for p in 0..n {
            let set = usable && self.used[p] > 0;
            for c in 0..3 {
                self.first_mean[c * n + p] = if set && c < ch { self.state[p * self.record + 2 * k + c] } else { 0.0 };
            }
            self.first_limit[p] = if set { tb * self.state[p * self.record + k] } else { f32::NEG_INFINITY };
        }
    }

    /// The mask of `image` against the model, which is left as it is (OpenCV's
    /// `apply(image, learningRate=0)` on a learned model).
    pub fn classify(&self, image: &[u8]) -> Result<Vec<u8>> {
        self.check_image(image)?;
        Ok(self.classify_rows(image, false, false))
    }

    /// The foreground of `image` against the model (255 where [`Mog2::classify`] says
    /// `FOREGROUND`, 0 for background and shadows), the model left as it is. With `halve`,
    /// `image` is `(2 h, 2 w, c)` and is first averaged over 2 x 2 blocks with OpenCV's rounding,
    /// `(a + b + c + d + 2) >> 2` (`cv2.resize(..., INTER_AREA)` to exactly half: the same bytes),
    /// so that the full-resolution frame goes in and the half-resolution mask comes out in one pass.
    pub fn foreground(&self, image: &[u8], halve: bool) -> Result<Vec<u8>> {
        if halve {
            let n = 4 * self.height * self.width * self.channels;
            if image.len() != n {
                return Err(CoreError::Shape {
                    what: "MOG2 image",
                    expected: format!("({}, {}, {}) = {n} bytes (twice the model's size)", 2 * self.height, 2 * self.width, self.channels),
                    got: format!("{} bytes", image.len()),
                });
            }
        } else {
            self.check_image(image)?;
        }
        Ok(self.classify_rows(image, halve, true))
    }

    /// `classify` (or, `binary`, `foreground`) row by row: the row's samples deinterleaved, the
    /// whole row tested against the first modes (the common background case, in SIMD lanes),
    /// then the full test for the pixels left.
    fn classify_rows(&self, image: &[u8], halve: bool, binary: bool) -> Vec<u8> {
        let (h, w, ch) = (self.height, self.width, self.channels);
        let n = h * w;
        let mut mask = vec![BACKGROUND; n];
        let mut xs = vec![0.0f32; 3 * w];
        let mut hit = vec![false; w];
        for (y, out) in mask.chunks_exact_mut(w).enumerate() {
            let row = y * w;
            let (x0, rest) = xs.split_at_mut(w);
            let (x1, x2) = rest.split_at_mut(w);
            let planes = FirstRow {
                m0: &self.first_mean[row..row + w],
                m1: &self.first_mean[n + row..n + row + w],
                m2: &self.first_mean[2 * n + row..2 * n + row + w],
                limit: &self.first_limit[row..row + w],
            };
            let src = if halve {
                let (a, b) = (2 * y * 2 * w * ch, (2 * y + 1) * 2 * w * ch);
                (&image[a..a + 2 * w * ch], Some(&image[b..b + 2 * w * ch]))
            } else {
                (&image[row * ch..(row + w) * ch], None)
            };
            simd::row_first_test(src, ch, [x0, x1, x2], &planes, &mut hit);
            for (j, o) in out.iter_mut().enumerate() {
                if hit[j] {
                    continue;
                }
                let x = [xs[j], xs[w + j], xs[2 * w + j]];
                let label = self.full_test(row + j, &x[..ch]);
                *o = if !binary { label } else if label == FOREGROUND { FOREGROUND } else { BACKGROUND };
            }
        }
        mask
    }

    /// MOG2's test of sample `x` against every mode of pixel `p` (with `alpha = 0`) and its label.
    fn full_test(&self, p: usize, x: &[f32]) -> u8 {
        let c = &self.config;
        let (k, ch) = (c.n_mixtures, self.channels);
        let (w, rest) = self.state[p * self.record..(p + 1) * self.record].split_at(k);
        let (v, mu) = rest.split_at(k);
        let modes = usize::from(self.used[p]);
        let mut background = false;
        let mut total = 0.0f32;
        for m in 0..modes {
            let mut dist2 = 0.0f32;
            for (xc, mc) in x.iter().zip(&mu[m * ch..(m + 1) * ch]) {
                let dc = mc - xc;
                dist2 += dc * dc;
            }
            if total < c.background_ratio && dist2 < c.var_threshold * v[m] {
                background = true;
            }
            if dist2 < c.var_threshold_gen * v[m] {
                break;
            }
            total += w[m];
        }
        label(c, background, x, modes, w, v, mu)
    }
}

/// One row of the first modes' planes (see `Mog2::first_mean`).
struct FirstRow<'a> {
    m0: &'a [f32],
    m1: &'a [f32],
    m2: &'a [f32],
    limit: &'a [f32],
}

/// The row kernel: samples in, first-mode verdicts out. Lanes are pixels; each lane does the
/// scalar code's operations in its order (no fused multiply-add: Rust never contracts), so the
/// AVX2 build of the same source gives the same bits as the baseline (SSE2) one, its twin.
mod simd {
    use super::FirstRow;

    /// Fill `xs[c][j]` with channel `c` of the row's sample `j` (`src.0` the row; with `src.1`,
    /// the two full-resolution rows averaged over 2 x 2 blocks, OpenCV's rounding), and
    /// `hit[j]` with "the first mode explains it": `sum_c (mu_c - x_c)^2 < T_b var`, the sum
    /// from 0 in channel order (channels past the image's add `0 * 0`: the same sum).
    pub(super) fn row_first_test(src: (&[u8], Option<&[u8]>), ch: usize, xs: [&mut [f32]; 3], first: &FirstRow<'_>, hit: &mut [bool]) {
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("avx2") {
            // SAFETY: the CPU has AVX2 (checked just above); the function is otherwise safe.
            return unsafe { row_first_test_avx2(src, ch, xs, first, hit) };
        }
        row_first_test_scalar(src, ch, xs, first, hit);
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "avx2")]
    fn row_first_test_avx2(src: (&[u8], Option<&[u8]>), ch: usize, xs: [&mut [f32]; 3], first: &FirstRow<'_>, hit: &mut [bool]) {
        // (AVX2 implies SSSE3: the closures, like this function, may call those safely.)
        body(src, ch, xs, first, hit, |px| deinterleave16_ssse3(px), |a, b| pair_sums_ssse3(a, b));
    }

    /// The scalar (baseline target) twin; public within the module for the parity tests.
    pub(super) fn row_first_test_scalar(src: (&[u8], Option<&[u8]>), ch: usize, xs: [&mut [f32]; 3], first: &FirstRow<'_>, hit: &mut [bool]) {
        body(src, ch, xs, first, hit, deinterleave16, pair_sums);
    }

    /// `a[2 t] + a[2 t + 1] + b[2 t] + b[2 t + 1]` for `t` in `0..8`: the 2 x 2 blocks' sums.
    pub(super) fn pair_sums(a: &[u8; 16], b: &[u8; 16]) -> [u16; 8] {
        std::array::from_fn(|t| u16::from(a[2 * t]) + u16::from(a[2 * t + 1]) + u16::from(b[2 * t]) + u16::from(b[2 * t + 1]))
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "ssse3")]
    pub(super) fn pair_sums_ssse3(a: &[u8; 16], b: &[u8; 16]) -> [u16; 8] {
        use std::arch::x86_64::{__m128i, _mm_add_epi16, _mm_loadu_si128, _mm_maddubs_epi16, _mm_set1_epi8, _mm_storeu_si128};
        let mut out = [0u16; 8];
        // SAFETY: 16-byte loads from the two 16-byte arrays, one 16-byte store into `out`.
        unsafe {
            let ones = _mm_set1_epi8(1);
            // u8 x 1 summed over adjacent pairs (<= 510, exact in i16), then the two rows.
            let sa = _mm_maddubs_epi16(_mm_loadu_si128(a.as_ptr().cast::<__m128i>()), ones);
            let sb = _mm_maddubs_epi16(_mm_loadu_si128(b.as_ptr().cast::<__m128i>()), ones);
            _mm_storeu_si128(out.as_mut_ptr().cast::<__m128i>(), _mm_add_epi16(sa, sb));
        }
        out
    }

    /// 16 BGR pixels (48 bytes) as three planes of 16 bytes.
    pub(super) fn deinterleave16(px: &[u8; 48]) -> [[u8; 16]; 3] {
        let mut out = [[0u8; 16]; 3];
        for (j, p) in px.chunks_exact(3).enumerate() {
            for c in 0..3 {
                out[c][j] = p[c];
            }
        }
        out
    }

    /// `pshufb` masks: for channel `c` and 16-byte block `b` of the 48, where slot `j` of the plane
    /// finds byte `3 j + c` in the block (or 0x80: "not in this block", a zero).
    const fn shuffle_masks() -> [[[u8; 16]; 3]; 3] {
        let mut m = [[[0x80u8; 16]; 3]; 3];
        let mut c = 0;
        while c < 3 {
            let mut j = 0;
            while j < 16 {
                let i = 3 * j + c;
                m[c][i / 16][j] = (i % 16) as u8;
                j += 1;
            }
            c += 1;
        }
        m
    }

    #[cfg(target_arch = "x86_64")]
    #[target_feature(enable = "ssse3")]
    pub(super) fn deinterleave16_ssse3(px: &[u8; 48]) -> [[u8; 16]; 3] {
        use std::arch::x86_64::{__m128i, _mm_loadu_si128, _mm_or_si128, _mm_shuffle_epi8, _mm_storeu_si128};
        const MASKS: [[[u8; 16]; 3]; 3] = shuffle_masks();
        let mut out = [[0u8; 16]; 3];
        // SAFETY: every load reads 16 bytes within the 48 of `px` or of a 16-byte mask; every
        // store writes one 16-byte plane of `out`. Unaligned loads and stores.
        unsafe {
            let b0 = _mm_loadu_si128(px.as_ptr().cast::<__m128i>());
            let b1 = _mm_loadu_si128(px.as_ptr().add(16).cast::<__m128i>());
            let b2 = _mm_loadu_si128(px.as_ptr().add(32).cast::<__m128i>());
            for c in 0..3 {
                let mut v = _mm_shuffle_epi8(b0, _mm_loadu_si128(MASKS[c][0].as_ptr().cast()));
                v = _mm_or_si128(v, _mm_shuffle_epi8(b1, _mm_loadu_si128(MASKS[c][1].as_ptr().cast())));
                v = _mm_or_si128(v, _mm_shuffle_epi8(b2, _mm_loadu_si128(MASKS[c][2].as_ptr().cast())));
                _mm_storeu_si128(out[c].as_mut_ptr().cast::<__m128i>(), v);
            }
        }
        out
    }

    #[inline(always)]
    fn body(
        src: (&[u8], Option<&[u8]>),
        ch: usize,
        xs: [&mut [f32]; 3],
        first: &FirstRow<'_>,
        hit: &mut [bool],
        deinterleave: impl Fn(&[u8; 48]) -> [[u8; 16]; 3],
        pair_sums: impl Fn(&[u8; 16], &[u8; 16]) -> [u16; 8],
    ) {
        let [x0, x1, x2] = xs;
        let n = hit.len();
        let blocks = n / 16;
        match (src, ch) {
            ((a, Some(b)), 3) => {
                let (a, b) = (&a[..6 * n], &b[..6 * n]);
                // 16 samples from 32 pixels of each row: planes, then 2 x 2 means per plane.
                for k in 0..blocks {
                    let at = |row: &[u8], o: usize| -> [[u8; 16]; 3] {
                        let mut buf = [0u8; 48];
                        buf.copy_from_slice(&row[96 * k + o..96 * k + o + 48]);
                        deinterleave(&buf)
                    };
                    let (a0, a1, b0, b1) = (at(a, 0), at(a, 48), at(b, 0), at(b, 48));
                    let r = 16 * k..16 * k + 16;
                    let halve = |out: &mut [f32], c: usize| {
                        let (lo, hi) = (pair_sums(&a0[c], &b0[c]), pair_sums(&a1[c], &b1[c]));
                        let out = &mut out[..16];
                        for t in 0..8 {
                            out[t] = rounded_quarter(lo[t]);
                            out[8 + t] = rounded_quarter(hi[t]);
                        }
                    };
                    halve(&mut x0[r.clone()], 0);
                    halve(&mut x1[r.clone()], 1);
                    halve(&mut x2[r], 2);
                }
                for j in 16 * blocks..n {
                    x0[j] = avg4(a[6 * j], a[6 * j + 3], b[6 * j], b[6 * j + 3]);
                    x1[j] = avg4(a[6 * j + 1], a[6 * j + 4], b[6 * j + 1], b[6 * j + 4]);
                    x2[j] = avg4(a[6 * j + 2], a[6 * j + 5], b[6 * j + 2], b[6 * j + 5]);
                }
            }
            ((a, Some(b)), _) => {
                let (a, b, x0) = (&a[..2 * n], &b[..2 * n], &mut x0[..n]);
                for j in 0..n {
                    x0[j] = avg4(a[2 * j], a[2 * j + 1], b[2 * j], b[2 * j + 1]);
                }
            }
            ((a, None), 3) => {
                let a = &a[..3 * n];
                for k in 0..blocks {
                    let mut buf = [0u8; 48];
                    buf.copy_from_slice(&a[48 * k..48 * k + 48]);
                    let planes = deinterleave(&buf);
                    let r = 16 * k..16 * k + 16;
                    widen(&mut x0[r.clone()], &planes[0]);
                    widen(&mut x1[r.clone()], &planes[1]);
                    widen(&mut x2[r], &planes[2]);
                }
                for j in 16 * blocks..n {
                    x0[j] = f32::from(a[3 * j]);
                    x1[j] = f32::from(a[3 * j + 1]);
                    x2[j] = f32::from(a[3 * j + 2]);
                }
            }
            ((a, None), _) => {
                for (p, o0) in a[..n].iter().zip(x0[..n].iter_mut()) {
                    *o0 = f32::from(*p);
                }
            }
        }
        if ch == 1 {
            x1.fill(0.0);
            x2.fill(0.0);
        }
        let (m0, m1, m2, lim) = (&first.m0[..n], &first.m1[..n], &first.m2[..n], &first.limit[..n]);
        let (x0, x1, x2) = (&x0[..n], &x1[..n], &x2[..n]);
        for j in 0..n {
            let d0 = m0[j] - x0[j];
            let d1 = m1[j] - x1[j];
            let d2 = m2[j] - x2[j];
            let mut dist2 = 0.0f32;
            dist2 += d0 * d0;
            dist2 += d1 * d1;
            dist2 += d2 * d2;
            hit[j] = dist2 < lim[j];
        }
    }

    /// 16 bytes as `f32`.
    #[inline(always)]
    fn widen(out: &mut [f32], p: &[u8; 16]) {
        for (o, &v) in out[..16].iter_mut().zip(p) {
            *o = f32::from(v);
        }
    }

    /// A 2 x 2 block's sum as its mean, OpenCV's rounding: `(s + 2) >> 2`, as `f32`.
    #[inline(always)]
    fn rounded_quarter(sum: u16) -> f32 {
        f32::from(((sum + 2) >> 2) as u8)
    }

    /// OpenCV's 2 x 2 area average of bytes, `(a + b + c + d + 2) >> 2`, as `f32`.
    #[inline(always)]
    fn avg4(a: u8, b: u8, c: u8, d: u8) -> f32 {
        rounded_quarter(u16::from(a) + u16::from(b) + u16::from(c) + u16::from(d))
    }
}

/// A pixel's mask value from the background test's verdict and, if not background, the shadow test.
fn label(c: &Mog2Config, background: bool, x: &[f32], modes: usize, w: &[f32], v: &[f32], mu: &[f32]) -> u8 {
    if background {
        BACKGROUND
    } else if c.shadows && is_shadow(c, x, modes, w, v, mu) {
        SHADOW
    } else {
        FOREGROUND
    }
}

/// The shadow test over the background modes (OpenCV's `detectShadowGMM`).
fn is_shadow(c: &Mog2Config, x: &[f32], modes: usize, w: &[f32], v: &[f32], mu: &[f32]) -> bool {
    let ch = x.len();
    let mut total = 0.0f32;
    for m in 0..modes {
        let mean = &mu[m * ch..(m + 1) * ch];
        let mut num = 0.0f32;
        let mut den = 0.0f32;
        for (xc, mc) in x.iter().zip(mean) {
            num += xc * mc;
            den += mc * mc;
        }
        if den == 0.0 {
            return false;
        }
        // Darker than the background by a factor a in [tau, 1], with little colour distortion.
        if num <= den && num >= c.shadow_threshold * den {
            let a = num / den;
            let mut dist2a = 0.0f32;
            for (xc, mc) in x.iter().zip(mean) {
                let dd = a * mc - xc;
                dist2a += dd * dd;
            }
            if dist2a < c.var_threshold * v[m] * a * a {
                return true;
            }
        }
        total += w[m];
        if total > c.background_ratio {
            return false;
        }
    }
    false
}

#[cfg(test)]
mod tests {
    use super::*;

    fn scene(h: usize, w: usize, seed: u32) -> Vec<u8> {
        // A fixed textured background with a little deterministic noise.
        let mut s = seed;
        (0..h * w * 3)
            .map(|i| {
                s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
                let base = (40 + (i * 7) % 150) as i32;
                (base + ((s >> 24) as i32 % 5) - 2).clamp(0, 255) as u8
            })
            .collect()
    }

    fn learned(h: usize, w: usize) -> Mog2 {
        let cfg = Mog2Config { n_mixtures: 3, var_threshold: 9.0, ..Mog2Config::default() };
        let mut m = Mog2::new(cfg, h, w, 3).unwrap();
        for f in 0..30 {
            m.learn(&scene(h, w, f), -1.0).unwrap();
        }
        m
    }

    #[test]
    fn the_background_is_background_and_a_bright_patch_foreground() {
        let (h, w) = (12, 16);
        let m = learned(h, w);
        let bg = m.classify(&scene(h, w, 99)).unwrap();
        assert!(bg.iter().all(|&v| v == BACKGROUND), "{bg:?}");
        let mut img = scene(h, w, 99);
        for y in 2..6 {
            for x in 3..9 {
                img[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[250, 10, 250]);
            }
        }
        let fg = m.classify(&img).unwrap();
        for y in 0..h {
            for x in 0..w {
                let inside = (2..6).contains(&y) && (3..9).contains(&x);
                assert_eq!(fg[y * w + x] == FOREGROUND, inside, "pixel ({y}, {x})");
            }
        }
    }

    #[test]
    fn a_darker_copy_of_the_background_is_a_shadow() {
        let (h, w) = (8, 8);
        let m = learned(h, w);
        let dark: Vec<u8> = scene(h, w, 5).iter().map(|&v| (f32::from(v) * 0.7) as u8).collect();
        let out = m.classify(&dark).unwrap();
        let shadows = out.iter().filter(|&&v| v == SHADOW).count();
        assert!(shadows > out.len() * 9 / 10, "{shadows} of {}", out.len());
    }

    #[test]
    fn classify_agrees_with_learning_at_rate_zero_and_leaves_the_model() {
        let (h, w) = (10, 10);
        let mut m = learned(h, w);
        let mut img = scene(h, w, 7);
        img[..30].fill(255);
        let a = m.classify(&img).unwrap();
        let b = m.learn(&img, 0.0).unwrap();
        assert_eq!(a, b);
        assert_eq!(m.classify(&img).unwrap(), a);
    }

    #[test]
    fn weights_stay_normalised_and_modes_bounded() {
        let (h, w) = (6, 7);
        let m = learned(h, w);
        let k = m.config.n_mixtures;
        for p in 0..h * w {
            let n = usize::from(m.used[p]);
            assert!((1..=k).contains(&n));
            let weights = &m.state[p * m.record..p * m.record + k];
            let s: f32 = weights[..n].iter().sum();
            assert!((s - 1.0).abs() < 1e-4, "pixel {p}: weights sum to {s}");
            let ranked = weights[..n].windows(2).all(|ww| ww[0] >= ww[1]);
            assert!(ranked, "pixel {p}: modes out of order");
        }
    }

    /// The 2 x 2 area average, written out plainly (OpenCV's `INTER_AREA` to exactly half).
    fn halve(img: &[u8], h: usize, w: usize, ch: usize) -> Vec<u8> {
        let mut out = vec![0u8; h * w * ch];
        for y in 0..h {
            for x in 0..w {
                for c in 0..ch {
                    let at = |yy: usize, xx: usize| u32::from(img[(yy * 2 * w + xx) * ch + c]);
                    let s = at(2 * y, 2 * x) + at(2 * y, 2 * x + 1) + at(2 * y + 1, 2 * x) + at(2 * y + 1, 2 * x + 1);
                    out[(y * w + x) * ch + c] = ((s + 2) >> 2) as u8;
                }
            }
        }
        out
    }

    #[test]
    fn the_fused_foreground_is_the_halved_image_classified() {
        let (h, w) = (10, 13);
        let m = learned(h, w);
        // A full-resolution frame whose 2 x 2 blocks average to the scene, plus a bright patch
        // and a darker (shadow) patch, and rounding cases (sums = 2 mod 4).
        let small = scene(h, w, 3);
        let mut full = vec![0u8; 4 * h * w * 3];
        for y in 0..2 * h {
            for x in 0..2 * w {
                for c in 0..3 {
                    let v = small[((y / 2) * w + x / 2) * 3 + c];
                    full[(y * 2 * w + x) * 3 + c] = if (x + y) % 2 == 0 { v } else { v.saturating_add(((x * 7 + c) % 3) as u8) };
                }
            }
        }
        for y in 4..9 {
            for x in 6..14 {
                full[(y * 2 * w + x) * 3..(y * 2 * w + x) * 3 + 3].copy_from_slice(&[250, 20, 240]);
            }
        }
        for y in 12..18 {
            for x in 2..10 {
                for c in 0..3 {
                    full[(y * 2 * w + x) * 3 + c] = (f32::from(full[(y * 2 * w + x) * 3 + c]) * 0.7) as u8;
                }
            }
        }
        let labels = m.classify(&halve(&full, h, w, 3)).unwrap();
        let fg = m.foreground(&full, true).unwrap();
        assert!(labels.contains(&FOREGROUND) && labels.contains(&SHADOW) && labels.contains(&BACKGROUND));
        let want: Vec<u8> = labels.iter().map(|&l| if l == FOREGROUND { FOREGROUND } else { BACKGROUND }).collect();
        assert_eq!(fg, want);
        assert_eq!(m.foreground(&halve(&full, h, w, 3), false).unwrap(), want);
        // Against the learning path's own test (no first-mode shortcut, no row kernel).
        let mut copy = m.clone();
        assert_eq!(copy.learn(&halve(&full, h, w, 3), 0.0).unwrap(), labels);
        assert!(m.foreground(&full[1..], true).is_err() && m.foreground(&full, false).is_err());
    }

    #[test]
    fn grey_images_take_the_same_row_kernel() {
        let (h, w) = (6, 9);
        let cfg = Mog2Config { n_mixtures: 3, var_threshold: 9.0, ..Mog2Config::default() };
        let mut m = Mog2::new(cfg, h, w, 1).unwrap();
        for f in 0..20 {
            m.learn(&scene(h, w, f)[..h * w], -1.0).unwrap();
        }
        let mut full: Vec<u8> = scene(2 * h, 2 * w, 50)[..4 * h * w].to_vec();
        full[..40].fill(255);
        let small = halve(&full, h, w, 1);
        let labels = m.classify(&small).unwrap();
        let mut copy = m.clone();
        assert_eq!(copy.learn(&small, 0.0).unwrap(), labels);
        let want: Vec<u8> = labels.iter().map(|&l| if l == FOREGROUND { FOREGROUND } else { BACKGROUND }).collect();
        assert_eq!(m.foreground(&full, true).unwrap(), want);
    }

    #[test]
    fn the_shuffle_deinterleave_matches_the_plain_one() {
        let px: [u8; 48] = std::array::from_fn(|i| (i * 37 % 251) as u8);
        let plain = simd::deinterleave16(&px);
        assert_eq!(plain[1][5], px[16]);
        #[cfg(target_arch = "x86_64")]
        if std::arch::is_x86_feature_detected!("ssse3") {
            // SAFETY: the CPU has SSSE3 (checked just above).
            assert_eq!(unsafe { simd::deinterleave16_ssse3(&px) }, plain);
            let (a, b) = (plain[0], [255u8; 16]);
            // SAFETY: as above.
            assert_eq!(unsafe { simd::pair_sums_ssse3(&a, &b) }, simd::pair_sums(&a, &b));
        }
    }

    #[test]
    fn the_simd_row_kernel_matches_its_scalar_twin() {
        // Random rows (odd lengths: SIMD tails), ties at the limit included.
        let mut s = 12_345u32;
        let mut next = || {
            s = s.wrapping_mul(1_664_525).wrapping_add(1_013_904_223);
            s >> 8
        };
        for (n, ch) in [(37usize, 3usize), (64, 3), (21, 1), (320, 3)] {
            let a: Vec<u8> = (0..2 * n * ch).map(|_| (next() % 256) as u8).collect();
            let b: Vec<u8> = (0..2 * n * ch).map(|_| (next() % 256) as u8).collect();
            let m: Vec<f32> = (0..3 * n).map(|_| (next() % 25_600) as f32 / 100.0).collect();
            let limit: Vec<f32> = (0..n).map(|j| if j % 5 == 0 { f32::NEG_INFINITY } else { (next() % 400_000) as f32 / 10.0 }).collect();
            let first = FirstRow { m0: &m[..n], m1: &m[n..2 * n], m2: &m[2 * n..], limit: &limit };
            for halve in [true, false] {
                let src = if halve { (&a[..], Some(&b[..])) } else { (&a[..n * ch], None) };
                let (mut xa, mut xb) = (vec![0.0f32; 3 * n], vec![0.0f32; 3 * n]);
                let (mut ha, mut hb) = (vec![false; n], vec![false; n]);
                let (a0, r) = xa.split_at_mut(n);
                let (a1, a2) = r.split_at_mut(n);
                simd::row_first_test(src, ch, [a0, a1, a2], &first, &mut ha);
                let (b0, r) = xb.split_at_mut(n);
                let (b1, b2) = r.split_at_mut(n);
                simd::row_first_test_scalar(src, ch, [b0, b1, b2], &first, &mut hb);
                assert_eq!(ha, hb);
                assert!(xa.iter().zip(&xb).all(|(p, q)| p.to_bits() == q.to_bits()));
                assert!(ha.iter().any(|&v| v) && ha.iter().any(|&v| !v), "{ha:?}");
            }
        }
    }

    #[test]
    fn bad_input_is_an_error_not_a_panic() {
        assert!(Mog2::new(Mog2Config::default(), 0, 4, 3).is_err());
        assert!(Mog2::new(Mog2Config::default(), 4, 4, 2).is_err());
        assert!(Mog2::new(Mog2Config { n_mixtures: 0, ..Mog2Config::default() }, 4, 4, 3).is_err());
        let mut m = Mog2::new(Mog2Config::default(), 4, 4, 3).unwrap();
        assert!(m.learn(&[0; 5], -1.0).is_err());
        assert!(m.learn(&[0; 48], f64::NAN).is_err());
        assert!(m.classify(&[0; 47]).is_err());
    }
}

