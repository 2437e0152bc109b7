//! The silhouette's boundary decided again at full resolution (silhouettes.py's
//! `BackgroundModel._refine` and `_mostly_person`, its NumPy reference; tests/test_segment.py
//! compares the two): the pixels within `band_px` of the upsampled mask's boundary get MOG2's
//! foreground and shadow tests against one Gaussian of the background frames, and, with
//! `mixed_pixels`, a pixel that mixes the person's colour `F` with the background's `mu` is the
//! person's only where the person covers at least half of it:
//! `x = alpha F + (1 - alpha) mu`, `alpha = (x - mu) . (F - mu) / |F - mu|^2 >= 1/2`.
//!
//! The arithmetic is the reference's, in `f32` and in its order; the box sums of sure person
//! pixels are sums of whole numbers below 2^24, exact in any order.

// The per-channel loops index several arrays at once; indices read closest to the equations.
#![allow(clippy::needless_range_loop)]

use crate::error::{CoreError, Result};

/// The tests' settings (silhouettes.py's `SilhouetteConfig`).
#[derive(Clone, Copy, Debug, PartialEq)]
pub struct BandConfig {
    /// Half-width of the band (and of the erosion that finds sure person pixels), pixels.
    pub band_px: usize,
    /// `T_b`: foreground when `|x - mu|^2 > T_b var`.
    pub var_threshold: f32,
    pub shadows: bool,
    /// `tau`: a shadow is darker by a factor in `[tau, 1]`.
    pub shadow_threshold: f32,
    pub mixed_pixels: bool,
    /// MOG2's smallest variance: `F` must differ from `mu` by more than `4 T_b var_min`.
    pub var_min: f32,
}

/// One camera's full-resolution planes: `image (h, w, c)` uint8, the background's mean (`c`
/// floats per pixel) and isotropic variance, row-major: either two arrays, `mean (h, w, c)` and
/// `variance (h, w)` ([`Planes::separate`]), or one, `(h, w, c + 1)` with the variance after each
/// pixel's mean ([`Planes::packed`]: one cache line for both at the band's scattered pixels).
#[derive(Clone, Copy, Debug)]
pub struct Planes<'a> {
    pub height: usize,
    pub width: usize,
    pub channels: usize,
    pub image: &'a [u8],
    /// Pixel `p`'s mean at `mean[p * mean_stride..][..channels]`, its variance at
    /// `variance[p * var_stride]`.
    pub mean: &'a [f32],
    pub variance: &'a [f32],
    pub mean_stride: usize,
    pub var_stride: usize,
}

impl<'a> Planes<'a> {
    /// `mean (h, w, c)` and `variance (h, w)`.
    pub fn separate(height: usize, width: usize, channels: usize, image: &'a [u8], mean: &'a [f32], variance: &'a [f32]) -> Self {
        Self { height, width, channels, image, mean, variance, mean_stride: channels, var_stride: 1 }
    }

    /// `background (h, w, c + 1)`: each pixel's mean, then its variance.
    pub fn packed(height: usize, width: usize, channels: usize, image: &'a [u8], background: &'a [f32]) -> Self {
        let variance = background.get(channels..).unwrap_or(&[]);
        Self { height, width, channels, image, mean: background, variance, mean_stride: channels + 1, var_stride: channels + 1 }
    }

    fn mean_at(&self, p: usize) -> &[f32] {
        &self.mean[p * self.mean_stride..p * self.mean_stride + self.channels]
    }

    fn var_at(&self, p: usize) -> f32 {
        self.variance[p * self.var_stride]
    }

    fn check(&self, mask: &[u8]) -> Result<()> {
        let (h, w, c) = (self.height, self.width, self.channels);
        let bad = |what: &'static str, expected: usize, got: usize| {
            Err(CoreError::Shape { what, expected: format!("{expected} values for ({h}, {w}, {c})"), got: format!("{got}") })
        };
        if !(c == 1 || c == 3) || h == 0 || w == 0 {
            return Err(CoreError::Invalid { what: "boundary refinement", reason: format!("image ({h}, {w}, {c}) must be non-empty with 1 or 3 channels") });
        }
        if mask.len() != h * w {
            return bad("boundary mask", h * w, mask.len());
        }
        if self.image.len() != h * w * c {
            return bad("boundary image", h * w * c, self.image.len());
        }
        let packed = self.mean_stride == c + 1;
        let (mean_len, var_len) = if packed { (h * w * (c + 1), h * w * (c + 1) - c) } else { (h * w * c, h * w) };
        if self.mean.len() != mean_len || !(self.mean_stride == c || packed) {
            return bad("background mean", mean_len, self.mean.len());
        }
        if self.variance.len() != var_len || self.var_stride != if packed { c + 1 } else { 1 } {
            return bad("background variance", var_len, self.variance.len());
        }
        Ok(())
    }
}

/// A rectangle `(y0, y1, x0, x1)`, rows `y0..y1` and columns `x0..x1`.
type Rect = (usize, usize, usize, usize);

/// Min and max of `mask` (`width` columns) over the square window of half-width `r` about every
/// pixel of `out`, the window clipped to `clip` (OpenCV's erode and dilate ignore the outside);
/// `out` lies within `clip`. Row-major over `out`. Separable: rows first (the window as `2 r`
/// shifted copies of the row, whole slices at a time), then columns.
fn window_min_max(mask: &[u8], width: usize, out: Rect, clip: Rect, r: usize) -> (Vec<u8>, Vec<u8>) {
    let (oy0, oy1, ox0, ox1) = out;
    let (cy0, cy1, cx0, cx1) = clip;
    let ow = ox1 - ox0;
    let (hy0, hy1) = (oy0.saturating_sub(r).max(cy0), (oy1 + r).min(cy1));
    let mut hmin = vec![0u8; (hy1 - hy0) * ow];
    let mut hmax = vec![0u8; (hy1 - hy0) * ow];
    for y in hy0..hy1 {
        let row = &mask[y * width..(y + 1) * width];
        let o = (y - hy0) * ow;
        let (hmn, hmx) = (&mut hmin[o..o + ow], &mut hmax[o..o + ow]);
        hmn.copy_from_slice(&row[ox0..ox1]);
        hmx.copy_from_slice(&row[ox0..ox1]);
        for s in 1..=r {
            // The neighbour s to the left (x - s >= cx0), then s to the right (x + s < cx1).
            let a = ox0.max(cx0 + s);
            if a < ox1 {
                let pairs = hmn[a - ox0..].iter_mut().zip(hmx[a - ox0..].iter_mut());
                for ((mn, mx), &v) in pairs.zip(&row[a - s..ox1 - s]) {
                    *mn = (*mn).min(v);
                    *mx = (*mx).max(v);
                }
            }
            let b = ox1.min(cx1.saturating_sub(s));
            if b > ox0 {
                let pairs = hmn[..b - ox0].iter_mut().zip(hmx[..b - ox0].iter_mut());
                for ((mn, mx), &v) in pairs.zip(&row[ox0 + s..b + s]) {
                    *mn = (*mn).min(v);
                    *mx = (*mx).max(v);
                }
            }
        }
    }
    let mut lo = vec![u8::MAX; (oy1 - oy0) * ow];
    let mut hi = vec![u8::MIN; (oy1 - oy0) * ow];
    for y in oy0..oy1 {
        let o = (y - oy0) * ow;
        let (lo_row, hi_row) = (&mut lo[o..o + ow], &mut hi[o..o + ow]);
        for yy in y.saturating_sub(r).max(hy0)..(y + r + 1).min(hy1) {
            let h = (yy - hy0) * ow;
            for (a, &b) in lo_row.iter_mut().zip(&hmin[h..h + ow]) {
                *a = (*a).min(b);
            }
            for (a, &b) in hi_row.iter_mut().zip(&hmax[h..h + ow]) {
                *a = (*a).max(b);
            }
        }
    }
    (lo, hi)
}

/// The bounding rectangle of the non-zero pixels of `mask`, or `None`.
fn bounding_rect(mask: &[u8], height: usize, width: usize) -> Option<Rect> {
    // ORs over whole rows (vectorised) rather than early-exit searches: the rows first, then
    // the columns from the OR of the rows in between.
    let any = |row: &[u8]| row.iter().fold(0u8, |a, &v| a | v) != 0;
    let y0 = mask.chunks_exact(width).position(any)?;
    let y1 = height - mask.chunks_exact(width).rev().position(any).unwrap_or(0);
    let mut cols = vec![0u8; width];
    for row in mask[y0 * width..y1 * width].chunks_exact(width) {
        for (a, &v) in cols.iter_mut().zip(row) {
            *a |= v;
        }
    }
    let x0 = cols.iter().position(|&v| v != 0)?;
    let x1 = width - cols.iter().rev().position(|&v| v != 0).unwrap_or(0);
    Some((y0, y1, x0, x1))
}

/// `mask` (0/255, `h x w`) with its boundary band decided again; see the module's doc.
pub fn refine_boundary(mask: &[u8], planes: &Planes<'_>, config: &BandConfig) -> Result<Vec<u8>> {
    planes.check(mask)?;
    let mut out = mask.to_vec();
    if let Some(rect) = bounding_rect(mask, planes.height, planes.width) {
        refine_in_place(&mut out, rect, planes, config);
    }
    Ok(out)
}

/// [`refine_boundary`] of the half-resolution `half` (`h/2 x w/2`, `h` and `w` even) upsampled
/// to the planes' size by repeating each pixel over its 2 x 2 block. For a 0/255 mask that is
/// `cv2.resize(half, (w, h), INTER_LINEAR)` thresholded at 127 (the nearest source pixel has
/// weight 9/16, the other three 7/16 together: the result is >= 143 exactly where the nearest is
/// 255, <= 112 elsewhere); tests/test_segment.py checks it against OpenCV.
pub fn refine_boundary_upsampled(half: &[u8], planes: &Planes<'_>, config: &BandConfig) -> Result<Vec<u8>> {
    let (h, w) = (planes.height, planes.width);
    if h % 2 != 0 || w % 2 != 0 || half.len() != (h / 2) * (w / 2) {
        return Err(CoreError::Shape {
            what: "boundary mask",
            expected: format!("({}, {}) for a ({h}, {w}) image of even size", h / 2, w / 2),
            got: format!("{} values", half.len()),
        });
    }
    let mut out = vec![0u8; h * w];
    planes.check(&out)?;
    let (hw, ww) = (h / 2, w / 2);
    let Some((y0, y1, x0, x1)) = bounding_rect(half, hw, ww) else {
        return Ok(out);
    };
    // Outside the bounding rectangle both are 0.
    for y in y0..y1 {
        let src = &half[y * ww + x0..y * ww + x1];
        let row = &mut out[2 * y * w + 2 * x0..2 * y * w + 2 * x1];
        for (pair, &v) in row.chunks_exact_mut(2).zip(src) {
            pair[0] = v;
            pair[1] = v;
        }
        out.copy_within(2 * y * w + 2 * x0..2 * y * w + 2 * x1, (2 * y + 1) * w + 2 * x0);
    }
    refine_in_place(&mut out, (2 * y0, 2 * y1, 2 * x0, 2 * x1), planes, config);
    Ok(out)
}

/// The band of `mask` (bounding rectangle `rect`) decided again, in place: every decision reads
/// the mask as it came in (the band's pixels are written last).
fn refine_in_place(mask: &mut [u8], rect: Rect, planes: &Planes<'_>, config: &BandConfig) {
    let (h, w, ch) = (planes.height, planes.width, planes.channels);
    let b = config.band_px;
    let (y0, y1, x0, x1) = rect;
    // The band: where the dilation and the erosion differ, within b of the mask's bounding box.
    let region = (y0.saturating_sub(b), (y1 + b).min(h), x0.saturating_sub(b), (x1 + b).min(w));
    let (lo, hi) = window_min_max(mask, w, region, (0, h, 0, w), b);
    let rw = region.3 - region.2;
    let mut band: Vec<(usize, usize)> = Vec::new();
    for (i, (l, u)) in lo.chunks_exact(rw).zip(hi.chunks_exact(rw)).enumerate() {
        // 32 pixels at a time: a bit per pixel where the two differ (vectorised), then the set
        // bits in order; most of the region is inside or outside, not in the band.
        for (k, (lc, uc)) in l.chunks(32).zip(u.chunks(32)).enumerate() {
            let mut bits = lc.iter().zip(uc).enumerate().fold(0u32, |acc, (t, (p, q))| acc | (u32::from(p != q) << t));
            while bits != 0 {
                band.push((region.0 + i, region.2 + 32 * k + bits.trailing_zeros() as usize));
                bits &= bits - 1;
            }
        }
    }
    if band.is_empty() {
        return;
    }
    let vt = config.var_threshold;
    let pixel = |y: usize, x: usize| -> [f32; 3] {
        let mut v = [0.0f32; 3];
        for c in 0..ch {
            v[c] = f32::from(planes.image[(y * w + x) * ch + c]);
        }
        v
    };
    let mut fg: Vec<bool> = band
        .iter()
        .map(|&(y, x)| {
            let p = y * w + x;
            let xv = pixel(y, x);
            let mu = planes.mean_at(p);
            let v = planes.var_at(p);
            let mut d2 = 0.0f32;
            for c in 0..ch {
                let d = xv[c] - mu[c];
                d2 += d * d;
            }
            let mut is_fg = d2 > vt * v;
            if config.shadows {
                let (mut num, mut den) = (0.0f32, 0.0f32);
                for c in 0..ch {
                    num += xv[c] * mu[c];
                    den += mu[c] * mu[c];
                }
                let a = num / den.max(1e-6);
                let mut d2a = 0.0f32;
                for c in 0..ch {
                    let d = xv[c] - a * mu[c];
                    d2a += d * d;
                }
                let shadow = a >= config.shadow_threshold && a <= 1.0 && d2a < vt * v * a * a;
                is_fg &= !shadow;
            }
            is_fg
        })
        .collect();
    if config.mixed_pixels {
        mostly_person(mask, planes, config, &band, &mut fg);
    }
    for (&(y, x), &f) in band.iter().zip(&fg) {
        mask[y * w + x] = if f { 255 } else { 0 };
    }
}

/// `fg &= (the person covers at least half of the pixel)` where that can be told.
fn mostly_person(mask: &[u8], planes: &Planes<'_>, config: &BandConfig, band: &[(usize, usize)], fg: &mut [bool]) {
    let (h, w) = (planes.height, planes.width);
    let b = config.band_px;
    let r = 2 * b + 3;
    let (y0, y1) = (band.iter().map(|p| p.0).min().unwrap_or(0), band.iter().map(|p| p.0).max().unwrap_or(0) + 1);
    let (x0, x1) = (band.iter().map(|p| p.1).min().unwrap_or(0), band.iter().map(|p| p.1).max().unwrap_or(0) + 1);
    let crop = (y0.saturating_sub(r), (y1 + r).min(h), x0.saturating_sub(r), (x1 + r).min(w));
    let (cy0, cy1, cx0, cx1) = crop;
    let (ch_, cw) = (cy1 - cy0, cx1 - cx0);
    // One integral image (a row and a column of zeros in front) of the sure person pixels (the
    // mask eroded within the crop) and of their colours, packed per pixel: [count, c0, c1, c2].
    let stride = cw + 1;
    let (eroded, _) = window_min_max(mask, w, crop, crop, b);
    // The table lives in a per-thread scratch buffer (about 0.6 MB for a standing person at
    // 640 x 480): a fresh zeroed one per call costs more than the sums themselves. Every cell
    // read below is written first: row 0 and column 0 here, the others by the row loop.
    SCRATCH.with_borrow_mut(|table| {
        let len = (ch_ + 1) * stride;
        if table.len() < len {
            table.resize(len, [0u32; 4]);
        }
        let table = &mut table[..len];
        table[..stride].fill([0u32; 4]);
        for row in table.chunks_exact_mut(stride) {
            row[0] = [0u32; 4];
        }
        integral_and_test(table, &eroded, planes, config, crop, band, fg);
    });
}

thread_local! {
    static SCRATCH: std::cell::RefCell<Vec<[u32; 4]>> = const { std::cell::RefCell::new(Vec::new()) };
}

/// `mostly_person`'s integral image of `eroded` over `crop` (in `table`), then its test at the band's pixels.
fn integral_and_test(table: &mut [[u32; 4]], eroded: &[u8], planes: &Planes<'_>, config: &BandConfig, crop: Rect, band: &[(usize, usize)], fg: &mut [bool]) {
    let (w, ch) = (planes.width, planes.channels);
    let r = 2 * config.band_px + 3;
    let (cy0, cy1, cx0, cx1) = crop;
    let (ch_, cw) = (cy1 - cy0, cx1 - cx0);
    let stride = cw + 1;
    // Row by row: a running sum along the row plus the row above (the same whole numbers as
    // the four-term recurrence, exact in any order).
    for yy in 0..ch_ {
        let (above, here) = table.split_at_mut((yy + 1) * stride);
        let (above, here) = (&above[yy * stride + 1..(yy + 1) * stride], &mut here[1..stride]);
        let sure_row = &eroded[yy * cw..(yy + 1) * cw];
        let y = cy0 + yy;
        let img_row = &planes.image[(y * w + cx0) * ch..(y * w + cx1) * ch];
        let (mut n, mut c0, mut c1, mut c2) = (0u32, 0u32, 0u32, 0u32);
        if ch == 3 {
            for x in 0..cw {
                // All ones where sure, else zero: the pixel's colour or nothing, no branch.
                let m = 0u32.wrapping_sub(u32::from(sure_row[x] > 0));
                n += m & 1;
                c0 += m & u32::from(img_row[3 * x]);
                c1 += m & u32::from(img_row[3 * x + 1]);
                c2 += m & u32::from(img_row[3 * x + 2]);
                let up = above[x];
                here[x] = [n + up[0], c0 + up[1], c1 + up[2], c2 + up[3]];
            }
        } else {
            for x in 0..cw {
                let m = 0u32.wrapping_sub(u32::from(sure_row[x] > 0));
                n += m & 1;
                c0 += m & u32::from(img_row[x]);
                let up = above[x];
                here[x] = [n + up[0], c0 + up[1], 0, 0];
            }
        }
    }
    let vt = config.var_threshold;
    for (&(y, x), f) in band.iter().zip(fg.iter_mut()) {
        let (ly, lx) = (y - cy0, x - cx0);
        // The (2r + 1)^2 window about (y, x), crop coordinates, clipped to the crop.
        let (ya, yb) = (ly.saturating_sub(r), (ly + r + 1).min(ch_));
        let (xa, xb) = (lx.saturating_sub(r), (lx + r + 1).min(cw));
        let (p, q, u, v) = (table[yb * stride + xb], table[ya * stride + xa], table[ya * stride + xb], table[yb * stride + xa]);
        let boxed = |k: usize| (p[k] + q[k] - u[k] - v[k]) as f32;
        let n = boxed(0);
        let pix = y * w + x;
        let mu = planes.mean_at(pix);
        let (mut dd, mut dot) = (0.0f32, 0.0f32);
        let mut dv = [0.0f32; 3];
        for c in 0..ch {
            let fc = boxed(1 + c) / n.max(1.0);
            dv[c] = fc - mu[c];
            dd += dv[c] * dv[c];
        }
        for c in 0..ch {
            dot += (f32::from(planes.image[pix * ch + c]) - mu[c]) * dv[c];
        }
        let alpha = dot / dd.max(1e-6);
        let decided = n >= 1.0 && dd > vt * 4.0 * config.var_min;
        *f &= !decided || alpha >= 0.5;
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn cfg() -> BandConfig {
        BandConfig { band_px: 1, var_threshold: 9.0, shadows: true, shadow_threshold: 0.5, mixed_pixels: true, var_min: 4.0 }
    }

    #[test]
    fn a_coarse_square_snaps_to_the_true_edge() {
        // Background grey 100 (variance 4); the person, red, covers x in 10..20; the mask is a
        // pixel too wide on the right.
        let (h, w) = (16, 32);
        let mut image = vec![100u8; h * w * 3];
        for y in 0..h {
            for x in 10..20 {
                image[(y * w + x) * 3..(y * w + x) * 3 + 3].copy_from_slice(&[20, 20, 230]);
            }
        }
        let mean = vec![100.0f32; h * w * 3];
        let variance = vec![4.0f32; h * w];
        let mut mask = vec![0u8; h * w];
        for y in 0..h {
            for x in 10..21 {
                mask[y * w + x] = 255;
            }
        }
        let planes = Planes::separate(h, w, 3, &image, &mean, &variance);
        let out = refine_boundary(&mask, &planes, &cfg()).unwrap();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(out[y * w + x] == 255, (10..20).contains(&x), "pixel ({y}, {x})");
            }
        }
        // The same planes packed (mean then variance per pixel): the same mask.
        let background: Vec<f32> = mean.chunks_exact(3).zip(&variance).flat_map(|(m, &v)| [m[0], m[1], m[2], v]).collect();
        let packed = Planes::packed(h, w, 3, &image, &background);
        assert_eq!(refine_boundary(&mask, &packed, &cfg()).unwrap(), out);
        assert!(refine_boundary(&mask, &Planes::packed(h, w, 3, &image, &background[1..]), &cfg()).is_err());
    }

    #[test]
    fn an_empty_mask_is_returned_as_it_is_and_bad_shapes_are_errors() {
        let (h, w) = (4, 5);
        let image = vec![0u8; h * w];
        let mean = vec![0.0f32; h * w];
        let variance = vec![4.0f32; h * w];
        let planes = Planes::separate(h, w, 1, &image, &mean, &variance);
        assert_eq!(refine_boundary(&vec![0; h * w], &planes, &cfg()).unwrap(), vec![0; h * w]);
        assert!(refine_boundary(&[0; 3], &planes, &cfg()).is_err());
        let bad = Planes { channels: 2, ..planes };
        assert!(refine_boundary(&vec![0; h * w], &bad, &cfg()).is_err());
    }
}
