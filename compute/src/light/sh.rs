//! Order-2 spherical-harmonic irradiance of a dome's lat-long environment (Ramamoorthi &
//! Hanrahan 2001, "An Efficient Representation for Irradiance Environment Maps").
//!
//! [`irradiance_coefficients`] projects the image onto the nine real SH basis functions and folds
//! in the clamped-cosine convolution (R&H eq. 8: A_0 = pi, A_1 = 2 pi / 3, A_2 = pi / 4) and
//! relit's 1/pi (docs/lights.md: `diff = Kd * ao * C * E(N) / pi`). Both the GPU light (which
//! uploads the coefficients in its parameters) and the CPU reference use it, so the two evaluate
//! [`irradiance_over_pi`] from the same bits.
//!
//! Projection: each texel is taken as constant over its cell of the sphere and the basis
//! functions are integrated over the cell exactly (closed forms in theta and phi; separable, so
//! the cost is O(width x height)). A uniform environment is thereby projected exactly (up to f64
//! rounding): L_00 = sqrt(4 pi) * value and every other coefficient 0, so a uniform white dome of
//! intensity 1 gives E / pi = 1 to f32 precision.
//!
//! Directions: world space, +Y up; texel (i, j) covers u in [i, i+1] / W, v in [j, j+1] / H with
//! `u = 0.5 + atan2(x, -z) / (2 pi)`, `v = acos(y) / pi` (docs/lights.md, "dome"), i.e.
//! theta = pi v from +Y, phi = 2 pi (u - 0.5), x = sin(theta) sin(phi), y = cos(theta),
//! z = -sin(theta) cos(phi).

use std::f64::consts::PI;

use super::model::Image;
use super::vec3::Vec3;

/// Basis constants as the kernel (`brdf.glsl`) spells them (the shortest decimals of the f32
/// nearest to each definition); the order of the nine functions is
/// Y00, Y1-1 (y), Y10 (z), Y11 (x), Y2-2 (xy), Y2-1 (yz), Y20 (3z^2 - 1), Y21 (xz), Y22 (x^2 - y^2).
pub const SH_C0: f32 = 0.282_094_8; // 1 / (2 sqrt(pi))
pub const SH_C1: f32 = 0.488_602_52; // sqrt(3 / (4 pi))
pub const SH_C2: f32 = 1.092_548_5; // sqrt(15 / (4 pi))
pub const SH_C20: f32 = 0.315_391_57; // sqrt(5 / (16 pi))
pub const SH_C22: f32 = 0.546_274_24; // sqrt(15 / (16 pi))

/// The nine rgb coefficients of E(N) / pi: `A_l L_lm / pi`.
pub type Sh9 = [[f32; 3]; 9];

/// Integrals of the basis monomials over a texel row (theta in [t0, t1]), with d omega =
/// sin(theta) d theta d phi: the theta factors.
struct RowIntegrals {
    one: f64,     // int sin
    cos: f64,     // int cos sin
    cos2: f64,    // int cos^2 sin
    sin: f64,     // int sin^2
    sin_cos: f64, // int sin^2 cos
    sin2: f64,    // int sin^3
}

impl RowIntegrals {
    fn new(t0: f64, t1: f64) -> Self {
        let (c0, c1) = (t0.cos(), t1.cos());
        let (s0, s1) = (t0.sin(), t1.sin());
        let one = c0 - c1;
        let cos2 = (c0.powi(3) - c1.powi(3)) / 3.0;
        RowIntegrals {
            one,
            cos: (c0 * c0 - c1 * c1) / 2.0,
            cos2,
            sin: (t1 - t0) / 2.0 - ((2.0 * t1).sin() - (2.0 * t0).sin()) / 4.0,
            sin_cos: (s1.powi(3) - s0.powi(3)) / 3.0,
            sin2: one - cos2,
        }
    }
}

/// The phi factors over a texel column (phi in [p0, p1]).
struct ColumnIntegrals {
    one: f64,
    sin: f64,
    cos: f64,
    sin2: f64,
    cos2: f64,
    sin_cos: f64,
}

impl ColumnIntegrals {
    fn new(p0: f64, p1: f64) -> Self {
        let one = p1 - p0;
        let half_sin2 = ((2.0 * p1).sin() - (2.0 * p0).sin()) / 4.0;
        ColumnIntegrals {
            one,
            sin: p0.cos() - p1.cos(),
            cos: p1.sin() - p0.sin(),
            sin2: one / 2.0 - half_sin2,
            cos2: one / 2.0 + half_sin2,
            sin_cos: (p1.sin().powi(2) - p0.sin().powi(2)) / 2.0,
        }
    }
}

/// The projection L_lm of `env` onto the nine basis functions (f64, rgb), texels constant over
/// their cells. Panics if `env.rgb` does not hold `width * height` triples (validated lights do).
pub fn project(env: &Image) -> [[f64; 3]; 9] {
    let (w, h) = (env.width as usize, env.height as usize);
    assert_eq!(env.rgb.len(), w * h * 3, "environment {}: size", env.source);
    let columns: Vec<ColumnIntegrals> = (0..w)
        .map(|i| {
            let p0 = 2.0 * PI * (i as f64 / w as f64 - 0.5);
            let p1 = 2.0 * PI * ((i + 1) as f64 / w as f64 - 0.5);
            ColumnIntegrals::new(p0, p1)
        })
        .collect();
    let mut l = [[0.0f64; 3]; 9];
    for j in 0..h {
        let row = RowIntegrals::new(PI * j as f64 / h as f64, PI * (j + 1) as f64 / h as f64);
        // Per channel: sum over the row of texel * each phi factor.
        let mut s = [[0.0f64; 6]; 3];
        for (i, col) in columns.iter().enumerate() {
            for (c, sc) in s.iter_mut().enumerate() {
                let t = f64::from(env.rgb[(j * w + i) * 3 + c]);
                sc[0] += t * col.one;
                sc[1] += t * col.sin;
                sc[2] += t * col.cos;
                sc[3] += t * col.sin2;
                sc[4] += t * col.cos2;
                sc[5] += t * col.sin_cos;
            }
        }
        for c in 0..3 {
            let [one, sin, cos, sin2, cos2, sin_cos] = s[c];
            // Monomial integrals over this row: x = sin t sin p, y = cos t, z = -sin t cos p.
            let m1 = row.one * one;
            let my = row.cos * one;
            let mz = -row.sin * cos;
            let mx = row.sin * sin;
            let mxy = row.sin_cos * sin;
            let myz = -row.sin_cos * cos;
            let mzz = row.sin2 * cos2;
            let mxz = -row.sin2 * sin_cos;
            let mxx = row.sin2 * sin2;
            let myy = row.cos2 * one;
            let c0 = 0.5 / PI.sqrt();
            let c1 = (3.0 / (4.0 * PI)).sqrt();
            let c2 = (15.0 / (4.0 * PI)).sqrt();
            let c20 = (5.0 / (16.0 * PI)).sqrt();
            let c22 = (15.0 / (16.0 * PI)).sqrt();
            l[0][c] += c0 * m1;
            l[1][c] += c1 * my;
            l[2][c] += c1 * mz;
            l[3][c] += c1 * mx;
            l[4][c] += c2 * mxy;
            l[5][c] += c2 * myz;
            l[6][c] += c20 * (3.0 * mzz - m1);
            l[7][c] += c2 * mxz;
            l[8][c] += c22 * (mxx - myy);
        }
    }
    l
}

/// The coefficients the kernel evaluates: `A_l L_lm / pi` in f32 (R&H 2001 eq. 8).
pub fn irradiance_coefficients(env: &Image) -> Sh9 {
    let l = project(env);
    // A_l / pi for bands 0, 1, 2.
    let band = [1.0, 2.0 / 3.0, 0.25];
    let band_of = [0, 1, 1, 1, 2, 2, 2, 2, 2];
    let mut out = [[0.0f32; 3]; 9];
    for k in 0..9 {
        for c in 0..3 {
            out[k][c] = (band[band_of[k]] * l[k][c]) as f32;
        }
    }
    out
}

/// E(N) / pi at the unit normal `n` from the coefficients, clamped at 0 (the order-2 truncation
/// rings below zero behind small bright sources). Same f32 operations as `brdf.glsl`
/// `sh9_irradiance_over_pi`.
pub fn irradiance_over_pi(sh: &Sh9, n: Vec3) -> Vec3 {
    let c = |k: usize| Vec3::from_array(sh[k]);
    let e = c(0) * SH_C0
        + c(1) * (SH_C1 * n.y)
        + c(2) * (SH_C1 * n.z)
        + c(3) * (SH_C1 * n.x)
        + c(4) * (SH_C2 * (n.x * n.y))
        + c(5) * (SH_C2 * (n.y * n.z))
        + c(6) * (SH_C20 * (3.0 * n.z * n.z - 1.0))
        + c(7) * (SH_C2 * (n.x * n.z))
        + c(8) * (SH_C22 * (n.x * n.x - n.y * n.y));
    e.max(0.0)
}

#[cfg(test)]
mod tests {
    use super::*;

    fn image(w: u32, h: u32, f: impl Fn(Vec3) -> f32) -> Image {
        let mut rgb = Vec::new();
        for j in 0..h {
            for i in 0..w {
                let theta = std::f32::consts::PI * (j as f32 + 0.5) / h as f32;
                let phi = 2.0 * std::f32::consts::PI * ((i as f32 + 0.5) / w as f32 - 0.5);
                let d = Vec3::new(theta.sin() * phi.sin(), theta.cos(), -theta.sin() * phi.cos());
                let v = f(d);
                rgb.extend_from_slice(&[v, 0.5 * v, 2.0 * v]);
            }
        }
        Image { source: "test".into(), width: w, height: h, rgb }
    }

    #[test]
    fn basis_constants_match_their_definitions() {
        assert_eq!(SH_C0, (0.5 / PI.sqrt()) as f32);
        assert_eq!(SH_C1, (3.0 / (4.0 * PI)).sqrt() as f32);
        assert_eq!(SH_C2, (15.0 / (4.0 * PI)).sqrt() as f32);
        assert_eq!(SH_C20, (5.0 / (16.0 * PI)).sqrt() as f32);
        assert_eq!(SH_C22, (15.0 / (16.0 * PI)).sqrt() as f32);
    }

    /// A uniform environment projects exactly: L00 only, E / pi = value everywhere.
    #[test]
    fn uniform_environment_is_exact() {
        let sh = irradiance_coefficients(&image(16, 8, |_| 1.0));
        for (k, c) in sh.iter().enumerate().skip(1) {
            for v in c {
                assert!(v.abs() < 1e-12, "coefficient {k} = {v}");
            }
        }
        for n in [Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.6, 0.0, -0.8), Vec3::new(0.0, 0.0, 1.0)] {
            let e = irradiance_over_pi(&sh, n);
            for (got, want) in e.to_array().iter().zip([1.0, 0.5, 2.0]) {
                // f32 rounding of the coefficient and of SH_C0: a few 1e-8.
                assert!((got - want).abs() < 1e-6 * want, "E/pi at {n:?}: {got} vs {want}");
            }
        }
    }

    /// L = 1 + 0.5 y (linear, so bands 0-1 hold it): the clamped-cosine irradiance is
    /// E = pi + 0.5 (2 pi / 3) n.y, i.e. E / pi = 1 + n.y / 3. The image holds the function
    /// sampled at texel centres and is integrated as piecewise constant: error O(1/H^2).
    #[test]
    fn linear_environment_gives_the_analytic_irradiance() {
        let sh = irradiance_coefficients(&image(128, 64, |d| 1.0 + 0.5 * d.y));
        for n in [Vec3::new(0.0, 1.0, 0.0), Vec3::new(0.0, -1.0, 0.0), Vec3::new(0.6, 0.0, -0.8), Vec3::new(0.0, 0.6, 0.8)] {
            let e = irradiance_over_pi(&sh, n).x;
            let want = 1.0 + n.y / 3.0;
            assert!((e - want).abs() < 1e-3, "E/pi at {n:?}: {e} vs {want}");
        }
    }
}
