//! Numeric comparison in the manner of OpenImageIO's `idiff` (`ImageBufAlgo::compare`): over
//! every channel of every pixel, the mean and RMS of the absolute difference, PSNR against a
//! peak of 1, the largest difference and where it is, and how many pixels have any channel over
//! the warning and failure thresholds.
use super::Image;

/// idiff's thresholds; the defaults are idiff's (any difference over 1e-6 fails).
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Thresholds {
    /// A pixel fails when any channel differs by more than this.
    pub fail: f64,
    /// The comparison fails when more than this percentage of the pixels fail...
    pub fail_percent: f64,
    /// ...or when any channel of any pixel differs by more than this.
    pub hard_fail: f64,
    pub warn: f64,
    pub warn_percent: f64,
    pub hard_warn: f64,
}

impl Default for Thresholds {
    fn default() -> Self {
        Thresholds { fail: 1e-6, fail_percent: 0.0, hard_fail: f64::INFINITY, warn: 1e-6, warn_percent: 0.0, hard_warn: f64::INFINITY }
    }
}

/// Where the largest difference is: pixel column, row (0 at the top) and channel index.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Location {
    pub x: u32,
    pub y: u32,
    pub channel: usize,
}

#[derive(Debug, Clone, PartialEq)]
pub struct Stats {
    pub pixels: usize,
    /// Mean absolute difference per channel per pixel.
    pub mean: f64,
    pub rms: f64,
    /// 20 log10(1 / rms); infinite for identical images.
    pub psnr: f64,
    pub max: f64,
    /// The first pixel (in row order) and channel with the largest difference; None when equal.
    pub max_at: Option<Location>,
    /// Pixels with any channel over `Thresholds::warn` / `Thresholds::fail`.
    pub over_warn: usize,
    pub over_fail: usize,
}

#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Verdict {
    Pass,
    Warning,
    Failure,
}

/// The difference of two stored values. Equal values (including equal infinities) and two NaNs
/// differ by 0; any other pairing with a NaN or infinity differs infinitely, so it always fails.
pub fn difference(a: f32, b: f32) -> f64 {
    if a == b || (a.is_nan() && b.is_nan()) {
        return 0.0;
    }
    let d = (a as f64 - b as f64).abs();
    if d.is_nan() {
        f64::INFINITY
    } else {
        d
    }
}

/// Why two images cannot be compared pixel by pixel, if they cannot (idiff's "do not match in
/// size": a different resolution or a different number of channels).
pub fn shape_mismatch(a: &Image, b: &Image) -> Option<String> {
    let shape = |i: &Image| format!("{} x {}, {} channels ({})", i.width, i.height, i.channels.len(), i.channels.concat());
    (a.width != b.width || a.height != b.height || a.channels.len() != b.channels.len())
        .then(|| format!("images do not match in size: {} vs {}", shape(a), shape(b)))
}

/// Compares `a` with `b`, which must have the same shape (see `shape_mismatch`).
pub fn compare(a: &Image, b: &Image, t: &Thresholds) -> Stats {
    assert!(shape_mismatch(a, b).is_none(), "compare: {}", shape_mismatch(a, b).unwrap());
    let nc = a.channels.len();
    let (mut sum, mut sum_sq, mut max) = (0.0f64, 0.0f64, 0.0f64);
    let (mut max_at, mut over_warn, mut over_fail) = (None, 0, 0);
    for (p, (pa, pb)) in a.values.chunks_exact(nc).zip(b.values.chunks_exact(nc)).enumerate() {
        let (mut warned, mut failed) = (false, false);
        for (c, (&va, &vb)) in pa.iter().zip(pb).enumerate() {
            let d = difference(va, vb);
            sum += d;
            sum_sq += d * d;
            warned |= d > t.warn;
            failed |= d > t.fail;
            if d > max {
                max = d;
                max_at = Some(Location { x: (p % a.width as usize) as u32, y: (p / a.width as usize) as u32, channel: c });
            }
        }
        over_warn += warned as usize;
        over_fail += failed as usize;
    }
    let pixels = a.width as usize * a.height as usize;
    let samples = (pixels * nc).max(1) as f64;
    let rms = (sum_sq / samples).sqrt();
    Stats {
        pixels,
        mean: sum / samples,
        rms,
        psnr: if rms == 0.0 { f64::INFINITY } else { 20.0 * (1.0 / rms).log10() },
        max,
        max_at,
        over_warn,
        over_fail,
    }
}

impl Stats {
    /// idiff's rule: failure when more than fail_percent % of the pixels fail or the largest
    /// difference exceeds hard_fail; else a warning by the same rule with the warning thresholds.
    pub fn verdict(&self, t: &Thresholds) -> Verdict {
        let allowed = |percent: f64| percent / 100.0 * self.pixels as f64;
        if self.over_fail as f64 > allowed(t.fail_percent) || self.max > t.hard_fail {
            Verdict::Failure
        } else if self.over_warn as f64 > allowed(t.warn_percent) || self.max > t.hard_warn {
            Verdict::Warning
        } else {
            Verdict::Pass
        }
    }
}

/// Per pixel, the largest absolute difference over its channels (for heat maps).
pub fn max_channel_difference(a: &Image, b: &Image) -> Vec<f32> {
    assert!(shape_mismatch(a, b).is_none(), "max_channel_difference: shapes differ");
    let nc = a.channels.len();
    a.values
        .chunks_exact(nc)
        .zip(b.values.chunks_exact(nc))
        .map(|(pa, pb)| pa.iter().zip(pb).map(|(&x, &y)| difference(x, y)).fold(0.0, f64::max) as f32)
        .collect()
}

#[cfg(test)]
mod tests {
    use super::super::Encoding;
    use super::*;

    fn rgb(width: u32, height: u32, values: Vec<f32>) -> Image {
        Image { width, height, channels: vec!["R", "G", "B"], values, encoding: Encoding::Linear }
    }

    #[test]
    fn stats_of_a_known_pair() {
        let a = rgb(2, 1, vec![0.0, 0.0, 0.0, 1.0, 1.0, 1.0]);
        let b = rgb(2, 1, vec![0.0, 0.5, 0.0, 1.0, 1.0, 0.75]);
        let s = compare(&a, &b, &Thresholds::default());
        // Differences 0, .5, 0, 0, 0, .25: all exact in binary, so the sums are exact.
        assert_eq!(s.mean, 0.75 / 6.0);
        assert_eq!(s.rms, (0.3125f64 / 6.0).sqrt());
        assert_eq!(s.max, 0.5);
        assert_eq!(s.max_at, Some(Location { x: 0, y: 0, channel: 1 }));
        assert_eq!((s.over_warn, s.over_fail), (2, 2));
        assert_eq!(s.verdict(&Thresholds::default()), Verdict::Failure);
    }

    #[test]
    fn identical_images_pass_with_infinite_psnr() {
        let a = rgb(1, 1, vec![0.25, f32::INFINITY, f32::NAN]);
        let s = compare(&a, &a.clone(), &Thresholds::default());
        assert_eq!((s.mean, s.max, s.max_at, s.over_fail), (0.0, 0.0, None, 0));
        assert_eq!(s.psnr, f64::INFINITY);
        assert_eq!(s.verdict(&Thresholds::default()), Verdict::Pass);
    }

    #[test]
    fn non_finite_against_finite_always_fails() {
        let a = rgb(1, 1, vec![f32::NAN, 0.0, f32::INFINITY]);
        let b = rgb(1, 1, vec![0.0, 0.0, 1.0]);
        assert_eq!(difference(f32::INFINITY, f32::NEG_INFINITY), f64::INFINITY);
        let s = compare(&a, &b, &Thresholds::default());
        assert_eq!(s.max, f64::INFINITY);
        let lax = Thresholds { fail: 1e30, fail_percent: 0.0, warn: 1e30, ..Thresholds::default() };
        assert_eq!(s.verdict(&lax), Verdict::Failure);
    }

    #[test]
    fn percent_and_hard_limits_follow_idiff() {
        // 10 pixels, one of which is off by 0.5.
        let a = rgb(10, 1, vec![0.0; 30]);
        let mut v = vec![0.0; 30];
        v[3] = 0.5;
        let s = compare(&a, &rgb(10, 1, v), &Thresholds::default());
        let t = |fail_percent, hard_fail, warn, warn_percent| Thresholds {
            fail: 0.1,
            fail_percent,
            hard_fail,
            warn,
            warn_percent,
            hard_warn: f64::INFINITY,
        };
        // Exactly 10 % failing is not "more than" 10 %.
        assert_eq!(s.verdict(&t(10.0, f64::INFINITY, 0.01, 10.0)), Verdict::Pass);
        assert_eq!(s.verdict(&t(9.9, f64::INFINITY, 0.01, 10.0)), Verdict::Failure);
        assert_eq!(s.verdict(&t(10.0, 0.4, 0.01, 10.0)), Verdict::Failure);
        assert_eq!(s.verdict(&t(10.0, f64::INFINITY, 0.01, 5.0)), Verdict::Warning);
        let hard_warn = Thresholds { hard_warn: 0.4, ..t(10.0, f64::INFINITY, 0.01, 10.0) };
        assert_eq!(s.verdict(&hard_warn), Verdict::Warning);
    }

    #[test]
    fn shapes_must_match() {
        let a = rgb(2, 1, vec![0.0; 6]);
        assert!(shape_mismatch(&a, &rgb(1, 2, vec![0.0; 6])).unwrap().contains("2 x 1, 3 channels (RGB) vs 1 x 2"));
        let rgba = Image { channels: vec!["R", "G", "B", "A"], values: vec![0.0; 8], ..a.clone() };
        assert!(shape_mismatch(&a, &rgba).unwrap().contains("4 channels (RGBA)"));
        assert!(shape_mismatch(&a, &a.clone()).is_none());
    }
}
