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
    /// Per pixel, `n_mixtures` weights and variances, ranked.
    weight: Vec<f32>,
    variance: Vec<f32>,
    /// Per pixel, `n_mixtures x channels` means.
    mean: Vec<f32>,
    /// Modes in use per pixel.
    used: Vec<u8>,
    /// Per pixel, the first mode's mean and `T_b var`: a pixel within it is background
    /// whatever the other modes say (rebuilt after every learned frame).
    first: Vec<[f32; 4]>,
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
            weight: vec![0.0; n * k],
            variance: vec![0.0; n * k],
            mean: vec![0.0; n * k * channels],
            used: vec![0; n],
            first: vec![[0.0, 0.0, 0.0, f32::NEG_INFINITY]; n],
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
            let w = &mut self.weight[p * k..(p + 1) * k];
            let v = &mut self.variance[p * k..(p + 1) * k];
            let mu = &mut self.mean[p * k * ch..(p + 1) * k * ch];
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
        let tb = self.config.var_threshold;
        // The background test needs `total < background_ratio`, true for the first mode (total 0)
        // unless the ratio is 0.
        let usable = self.config.background_ratio > 0.0;
        for (p, f) in self.first.iter_mut().enumerate() {
            *f = [0.0, 0.0, 0.0, f32::NEG_INFINITY];
            if usable && self.used[p] > 0 {
                f[..ch].copy_from_slice(&self.mean[p * k * ch..p * k * ch + ch]);
                f[3] = tb * self.variance[p * k];
            }
        }
    }

    /// The mask of `image` against the model, which is left as it is (OpenCV's
    /// `apply(image, learningRate=0)` on a learned model).
    pub fn classify(&self, image: &[u8]) -> Result<Vec<u8>> {
        self.check_image(image)?;
        let c = &self.config;
        let (k, ch) = (c.n_mixtures, self.channels);
        let mut mask = vec![BACKGROUND; self.height * self.width];
        let pixels = mask
            .iter_mut()
            .zip(image.chunks_exact(ch))
            .zip(self.weight.chunks_exact(k).zip(self.variance.chunks_exact(k)))
            .zip(self.mean.chunks_exact(k * ch).zip(&self.used));
        for ((((out, px), (w, v)), (mu, &used)), first) in pixels.zip(&self.first) {
            let mut x = [0.0f32; 3];
            let mut dist2 = 0.0f32;
            for ((xc, b), mc) in x.iter_mut().zip(px).zip(first) {
                *xc = f32::from(*b);
                let dc = mc - *xc;
                dist2 += dc * dc;
            }
            // The first mode explains the pixel (its distance as the full test computes it).
            if dist2 < first[3] {
                continue;
            }
            let modes = usize::from(used);
            let mut background = false;
            let mut total = 0.0f32;
            for m in 0..modes {
                let mut dist2 = 0.0f32;
                for (xc, mc) in x[..ch].iter().zip(&mu[m * ch..(m + 1) * ch]) {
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
            *out = label(c, background, &x[..ch], modes, w, v, mu);
        }
        Ok(mask)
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
            let s: f32 = m.weight[p * k..p * k + n].iter().sum();
            assert!((s - 1.0).abs() < 1e-4, "pixel {p}: weights sum to {s}");
            let ranked = m.weight[p * k..p * k + n].windows(2).all(|ww| ww[0] >= ww[1]);
            assert!(ranked, "pixel {p}: modes out of order");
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

