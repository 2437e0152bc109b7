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

/// One camera's full-resolution planes: `image (h, w, c)` uint8, the background's `mean (h, w, c)`
/// and isotropic `variance (h, w)`, row-major.
#[derive(Clone, Copy, Debug)]
pub struct Planes<'a> {
    pub height: usize,
    pub width: usize,
    pub channels: usize,
    pub image: &'a [u8],
    pub mean: &'a [f32],
    pub variance: &'a [f32],
}

impl Planes<'_> {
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
        if self.mean.len() != h * w * c {
            return bad("background mean", h * w * c, self.mean.len());
        }
        if self.variance.len() != h * w {
            return bad("background variance", h * w, self.variance.len());
        }
        Ok(())
    }
}

/// A rectangle `(y0, y1, x0, x1)`, rows `y0..y1` and columns `x0..x1`.
type Rect = (usize, usize, usize, usize);

/// Min and max of `mask` (`width` columns) over the square window of half-width `r` about every
/// pixel of `out`, the window clipped to `clip` (OpenCV's erode and dilate ignore the outside);
/// `out` lies within `clip`. Row-major over `out`. Separable: rows first, then columns.
fn window_min_max(mask: &[u8], width: usize, out: Rect, clip: Rect, r: usize) -> (Vec<u8>, Vec<u8>) {
    let (oy0, oy1, ox0, ox1) = out;
    let (cy0, cy1, cx0, cx1) = clip;
    let ow = ox1 - ox0;
    let (hy0, hy1) = (oy0.saturating_sub(r).max(cy0), (oy1 + r).min(cy1));
    let mut hmin = vec![0u8; (hy1 - hy0) * ow];
    let mut hmax = vec![0u8; (hy1 - hy0) * ow];
    for y in hy0..hy1 {
        let row = &mask[y * width + cx0..y * width + cx1];
        let o = (y - hy0) * ow;
        let (hmn, hmx) = (&mut hmin[o..o + ow], &mut hmax[o..o + ow]);
        for (i, x) in (ox0..ox1).enumerate() {
            let j = x - cx0;
            let win = &row[j.saturating_sub(r)..(j + r + 1).min(row.len())];
            // One pass for both (an empty window cannot occur: x lies within the clip).
            let (mn, mx) = win.iter().fold((u8::MAX, u8::MIN), |(mn, mx), &v| (mn.min(v), mx.max(v)));
            hmn[i] = mn;
            hmx[i] = mx;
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
    // An OR over the row (vectorised) rather than an early-exit search.
    let any = |row: &[u8]| row.iter().fold(0u8, |a, &v| a | v) != 0;
    let rows = || (0..height).map(|y| &mask[y * width..(y + 1) * width]);
    let y0 = rows().position(any)?;
    let y1 = height - rows().rev().position(any).unwrap_or(0);
    let mut x0 = width;
    let mut x1 = 0;
    for row in rows().take(y1).skip(y0) {
        if let Some(a) = row.iter().position(|&v| v != 0) {
            x0 = x0.min(a);
            x1 = x1.max(width - row.iter().rev().position(|&v| v != 0).unwrap_or(0));
        }
    }
    Some((y0, y1, x0, x1))
}

/// `mask` (0/255, `h x w`) with its boundary band decided again; see the module's doc.
pub fn refine_boundary(mask: &[u8], planes: &Planes<'_>, config: &BandConfig) -> Result<Vec<u8>> {
    planes.check(mask)?;
    let (h, w, ch) = (planes.height, planes.width, planes.channels);
    let b = config.band_px;
    let mut out = mask.to_vec();
    // The band: where the dilation and the erosion differ, within b of the mask's bounding box.
    let Some((y0, y1, x0, x1)) = bounding_rect(mask, h, w) else {
        return Ok(out);
    };
    let region = (y0.saturating_sub(b), (y1 + b).min(h), x0.saturating_sub(b), (x1 + b).min(w));
    let (lo, hi) = window_min_max(mask, w, region, (0, h, 0, w), b);
    let rw = region.3 - region.2;
    let band: Vec<(usize, usize)> =
        (0..lo.len()).filter(|&i| lo[i] != hi[i]).map(|i| (region.0 + i / rw, region.2 + i % rw)).collect();
    if band.is_empty() {
        return Ok(out);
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
            let mu = &planes.mean[p * ch..(p + 1) * ch];
            let v = planes.variance[p];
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
        out[y * w + x] = if f { 255 } else { 0 };
    }
    Ok(out)
}

/// `fg &= (the person covers at least half of the pixel)` where that can be told.
fn mostly_person(mask: &[u8], planes: &Planes<'_>, config: &BandConfig, band: &[(usize, usize)], fg: &mut [bool]) {
    let (h, w, ch) = (planes.height, planes.width, planes.channels);
    let b = config.band_px;
    let r = 2 * b + 3;
    let (y0, y1) = (band.iter().map(|p| p.0).min().unwrap_or(0), band.iter().map(|p| p.0).max().unwrap_or(0) + 1);
    let (x0, x1) = (band.iter().map(|p| p.1).min().unwrap_or(0), band.iter().map(|p| p.1).max().unwrap_or(0) + 1);
    let crop = (y0.saturating_sub(r), (y1 + r).min(h), x0.saturating_sub(r), (x1 + r).min(w));
    let (cy0, cy1, cx0, cx1) = crop;
    let (ch_, cw) = (cy1 - cy0, cx1 - cx0);
    // Integral images (one row and column of zeros in front) of the sure person pixels (the
    // mask eroded within the crop) and of their colours.
    let stride = cw + 1;
    let mut count = vec![0u32; (ch_ + 1) * stride];
    let mut colour = vec![0u32; (ch_ + 1) * stride * ch];
    let (eroded, _) = window_min_max(mask, w, crop, crop, b);
    // Row by row: a running sum along the row plus the row above (the same whole numbers as
    // the four-term recurrence, with no index checks in the inner loop).
    let mut run = [0u32; 3];
    for yy in 0..ch_ {
        let (above, here) = count.split_at_mut((yy + 1) * stride);
        let (above, here) = (&above[yy * stride..], &mut here[..stride]);
        let (cabove, chere) = colour.split_at_mut((yy + 1) * stride * ch);
        let (cabove, chere) = (&cabove[yy * stride * ch..], &mut chere[..stride * ch]);
        let sure_row = &eroded[yy * cw..(yy + 1) * cw];
        let y = cy0 + yy;
        let img_row = &planes.image[(y * w + cx0) * ch..(y * w + cx1) * ch];
        let mut n_run = 0u32;
        run[..ch].fill(0);
        for xx in 0..cw {
            let sure = u32::from(sure_row[xx] > 0);
            n_run += sure;
            here[xx + 1] = n_run + above[xx + 1];
            for c in 0..ch {
                run[c] += sure * u32::from(img_row[xx * ch + c]);
                chere[(xx + 1) * ch + c] = run[c] + cabove[(xx + 1) * ch + c];
            }
        }
    }
    let boxed = |table: &[u32], c: usize, k: usize, y: usize, x: usize| -> f32 {
        // The (2r + 1)^2 window about (y, x), crop coordinates, clipped to the crop.
        let (ya, yb) = (y.saturating_sub(r), (y + r + 1).min(ch_));
        let (xa, xb) = (x.saturating_sub(r), (x + r + 1).min(cw));
        let at = |yy: usize, xx: usize| table[(yy * stride + xx) * k + c];
        (at(yb, xb) + at(ya, xa) - at(ya, xb) - at(yb, xa)) as f32
    };
    let vt = config.var_threshold;
    for (&(y, x), f) in band.iter().zip(fg.iter_mut()) {
        let (ly, lx) = (y - cy0, x - cx0);
        let n = boxed(&count, 0, 1, ly, lx);
        let p = y * w + x;
        let mu = &planes.mean[p * ch..(p + 1) * ch];
        let (mut dd, mut dot) = (0.0f32, 0.0f32);
        let mut dv = [0.0f32; 3];
        for c in 0..ch {
            let fc = boxed(&colour, c, ch, ly, lx) / n.max(1.0);
            dv[c] = fc - mu[c];
            dd += dv[c] * dv[c];
        }
        for c in 0..ch {
            dot += (f32::from(planes.image[p * ch + c]) - mu[c]) * dv[c];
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
        let planes = Planes { height: h, width: w, channels: 3, image: &image, mean: &mean, variance: &variance };
        let out = refine_boundary(&mask, &planes, &cfg()).unwrap();
        for y in 0..h {
            for x in 0..w {
                assert_eq!(out[y * w + x] == 255, (10..20).contains(&x), "pixel ({y}, {x})");
            }
        }
    }

    #[test]
    fn an_empty_mask_is_returned_as_it_is_and_bad_shapes_are_errors() {
        let (h, w) = (4, 5);
        let image = vec![0u8; h * w];
        let mean = vec![0.0f32; h * w];
        let variance = vec![4.0f32; h * w];
        let planes = Planes { height: h, width: w, channels: 1, image: &image, mean: &mean, variance: &variance };
        assert_eq!(refine_boundary(&vec![0; h * w], &planes, &cfg()).unwrap(), vec![0; h * w]);
        assert!(refine_boundary(&[0; 3], &planes, &cfg()).is_err());
        let bad = Planes { channels: 2, ..planes };
        assert!(refine_boundary(&vec![0; h * w], &bad, &cfg()).is_err());
    }
}
