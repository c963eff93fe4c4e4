//! 2-D Gabor model (eqs. 3-6) and its least-squares fit to one square sub-field (`side x side`,
//! row-major: 8 x 8 in the paper, [`aec_whiten::BinocularLayout::patch`] in general).
//!
//! # Coordinates
//! Pixel (column `c`, row `r`) of a row-major sub-field sits at `(x, y) = (c + 1, r + 1)`:
//! the patch's 1-based pixel coordinates in which DESIGN.md reads the paper's centre range
//! `[8/3, 8]` px. Row 0 is at the top, so `y` grows downwards and `theta` turns from `+x` towards
//! `+y` (clockwise on screen). `theta = 0` is a carrier varying along `x`: vertical stripes.
//!
//! # Model
//! `g(x, y) = a * exp(-(x'^2 + beta^2 y'^2) / (2 sigma^2)) * cos(2 pi x' / lambda + psi)` with
//! `x', y'` of eqs. 5-6. The paper's eq. 3 has no amplitude; the fit needs one because atoms are
//! unit-norm over all four sub-fields, not Gabors of unit peak.
//!
//! # Fit
//! A small bounded Levenberg-Marquardt on plain `f64` arrays (8 parameters, one residual per
//! pixel, analytic Jacobian), started from several seeds: the peak of a zero-padded DFT of the sub-field
//! gives an orientation and a wavelength, a grid of orientations and wavelengths around it gives
//! the other seeds, and for every seed the amplitude and phase are solved exactly (the model is
//! linear in `a cos psi` and `a sin psi`). The best seeds get a short refinement each; the best
//! of those is refined to convergence.

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::AnalysisError;

const N_PARAMS: usize = 8;
/// Levenberg-Marquardt iterations each start gets before the best one is refined further.
const SCOUT_ITERATIONS: usize = 20;

/// Parameters of a 2-D Gabor function (eqs. 3-6) plus an amplitude, in the sub-field's 1-based
/// pixel coordinates (see the module docs).
///
/// After a fit the parameters are canonical: `amplitude >= 0`, `theta` in `[0, pi)`,
/// `psi` in `(-pi, pi]` (see [`GaborParams::canonical`]).
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaborParams {
    /// Amplitude `a` multiplying eq. 3.
    pub amplitude: f64,
    /// Wavelength `lambda` of the carrier, px.
    pub lambda: f64,
    /// Orientation `theta`, rad.
    pub theta: f64,
    /// Phase offset `psi`, rad.
    pub psi: f64,
    /// Standard deviation `sigma` of the envelope along `x'`, px.
    pub sigma: f64,
    /// Aspect ratio `beta` (the envelope's SD along `y'` is `sigma / beta`).
    pub beta: f64,
    /// Centre `x_c`, px (1-based).
    pub x_c: f64,
    /// Centre `y_c`, px (1-based).
    pub y_c: f64,
}

/// Wraps an angle into `(-pi, pi]`.
pub fn wrap_angle(a: f64) -> f64 {
    let w = a - 2.0 * PI * (a / (2.0 * PI)).round();
    // `round` leaves `w` in [-pi, pi]; move the lower end to the upper one.
    if w <= -PI { w + 2.0 * PI } else { w }
}

impl GaborParams {
    /// The same function with canonical parameters: `amplitude >= 0` (a negative amplitude is
    /// `psi + pi`), `theta` in `[0, pi)` (`theta + pi` is the same function with `-psi`) and
    /// `psi` in `(-pi, pi]`.
    pub fn canonical(self) -> Self {
        let mut p = self;
        if p.amplitude < 0.0 {
            p.amplitude = -p.amplitude;
            p.psi += PI;
        }
        let mut theta = p.theta.rem_euclid(2.0 * PI);
        if theta >= PI {
            theta -= PI;
            p.psi = -p.psi;
        }
        // rem_euclid can return exactly 2 pi for tiny negative inputs.
        if theta >= PI {
            theta = 0.0;
        }
        p.theta = theta;
        p.psi = wrap_angle(p.psi);
        p
    }

    /// Value of the model at `(x, y)` (1-based pixel coordinates).
    pub fn eval(&self, x: f64, y: f64) -> f64 {
        let (s, c) = self.theta.sin_cos();
        let dx = x - self.x_c;
        let dy = y - self.y_c;
        let xp = dx * c + dy * s;
        let yp = -dx * s + dy * c;
        let env =
            (-(xp * xp + self.beta * self.beta * yp * yp) / (2.0 * self.sigma * self.sigma)).exp();
        self.amplitude * env * (2.0 * PI * xp / self.lambda + self.psi).cos()
    }

    /// Renders the model on the `side x side` grid, row-major (pixel `(c, r)` at
    /// `(c + 1, r + 1)`; `side = 8` for the paper's sub-fields).
    pub fn render(&self, side: usize) -> Vec<f64> {
        let mut out = Vec::with_capacity(side * side);
        for r in 0..side {
            for c in 0..side {
                out.push(self.eval((c + 1) as f64, (r + 1) as f64));
            }
        }
        out
    }
}

/// Result of fitting one sub-field.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct GaborFit {
    /// Fitted parameters, canonical.
    pub params: GaborParams,
    /// Squared norm of the residual `||s - g||^2` (the paper's `r`, section 3.1).
    pub residual: f64,
    /// Squared norm of the sub-field `||s||^2` (a quarter of the atom's energy on average).
    pub energy: f64,
}

/// Unchecked options of the Gabor fit; [`GaborFitParams::check`] turns them into
/// [`GaborFitValidParams`].
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
pub struct GaborFitParams {
    /// Seeds refined by Levenberg-Marquardt (the best of the seed grid by their exact
    /// amplitude/phase residual). Default 4.
    pub starts: usize,
    /// Levenberg-Marquardt iterations of the fit: each start runs for up to 20 of them, then
    /// the best start continues for the rest. Default 100.
    pub max_iterations: usize,
    /// Stop when an accepted step lowers the cost by less than this fraction. Default 1e-10.
    pub tolerance: f64,
    /// Bounds of `lambda`, px. Default `[2, 32]`: 2 px is the Nyquist limit, 32 px four patch
    /// widths (a carrier that long is a ramp across the patch).
    pub lambda_range: (f64, f64),
    /// Bounds of `sigma`, px. Default `[0.5, 16]`.
    pub sigma_range: (f64, f64),
    /// Bounds of `beta`. Default `[0.1, 10]`.
    pub beta_range: (f64, f64),
    /// Bounds of `x_c` and of `y_c`, px (1-based). Default `[-2, 11]`: up to 3 px outside the
    /// patch.
    pub centre_range: (f64, f64),
    /// Also fit the four pairs of sub-fields jointly (one shape, two phases: the lab's reading
    /// of disparity and velocity, [`crate::pair`]). Default `true`; about four times the time.
    pub joint: bool,
}

impl Default for GaborFitParams {
    fn default() -> Self {
        Self {
            starts: 4,
            max_iterations: 100,
            tolerance: 1e-10,
            lambda_range: (2.0, 32.0),
            sigma_range: (0.5, 16.0),
            beta_range: (0.1, 10.0),
            centre_range: (-2.0, 11.0),
            joint: true,
        }
    }
}

/// Checked options of the Gabor fit (see [`GaborFitParams`]).
#[derive(Debug, Clone, PartialEq, Default)]
pub struct GaborFitValidParams(GaborFitParams);

impl GaborFitValidParams {
    /// The checked options.
    pub fn get(&self) -> &GaborFitParams {
        &self.0
    }
}

fn check_range(name: &'static str, r: (f64, f64), positive: bool) -> Result<(), AnalysisError> {
    let ok = r.0.is_finite() && r.1.is_finite() && r.0 < r.1 && (!positive || r.0 > 0.0);
    if ok {
        Ok(())
    } else {
        Err(AnalysisError::InvalidRange {
            name,
            low: r.0,
            high: r.1,
        })
    }
}

impl GaborFitParams {
    /// Checks the options.
    ///
    /// # Errors
    /// [`AnalysisError::InvalidCount`] for zero starts or iterations,
    /// [`AnalysisError::InvalidTolerance`] for a tolerance that is not finite and positive,
    /// [`AnalysisError::InvalidRange`] for an empty or non-finite bound (and a non-positive
    /// lower bound of `lambda`, `sigma` or `beta`).
    pub fn check(&self) -> Result<GaborFitValidParams, AnalysisError> {
        if self.starts == 0 {
            return Err(AnalysisError::InvalidCount {
                name: "starts",
                value: 0,
            });
        }
        if self.max_iterations == 0 {
            return Err(AnalysisError::InvalidCount {
                name: "max_iterations",
                value: 0,
            });
        }
        if !(self.tolerance.is_finite() && self.tolerance > 0.0) {
            return Err(AnalysisError::InvalidTolerance(self.tolerance));
        }
        check_range("lambda_range", self.lambda_range, true)?;
        check_range("sigma_range", self.sigma_range, true)?;
        check_range("beta_range", self.beta_range, true)?;
        check_range("centre_range", self.centre_range, false)?;
        Ok(GaborFitValidParams(self.clone()))
    }
}

/// Internal parameter vector: `[a, ln lambda, theta, psi, ln sigma, ln beta, x_c, y_c]`.
type Vector = [f64; N_PARAMS];

pub(crate) struct Bounds {
    pub(crate) low: Vector,
    pub(crate) high: Vector,
}

impl Bounds {
    pub(crate) fn new(p: &GaborFitParams) -> Self {
        let inf = f64::INFINITY;
        Self {
            low: [
                -inf,
                p.lambda_range.0.ln(),
                -inf,
                -inf,
                p.sigma_range.0.ln(),
                p.beta_range.0.ln(),
                p.centre_range.0,
                p.centre_range.0,
            ],
            high: [
                inf,
                p.lambda_range.1.ln(),
                inf,
                inf,
                p.sigma_range.1.ln(),
                p.beta_range.1.ln(),
                p.centre_range.1,
                p.centre_range.1,
            ],
        }
    }

    fn clamp(&self, v: &mut Vector) {
        for ((x, lo), hi) in v.iter_mut().zip(&self.low).zip(&self.high) {
            *x = x.clamp(*lo, *hi);
        }
    }
}

fn to_params(v: &Vector) -> GaborParams {
    GaborParams {
        amplitude: v[0],
        lambda: v[1].exp(),
        theta: v[2],
        psi: v[3],
        sigma: v[4].exp(),
        beta: v[5].exp(),
        x_c: v[6],
        y_c: v[7],
    }
}

/// A `side x side` row-major sub-field as `f64`.
struct Grid<'a> {
    values: &'a [f64],
    side: usize,
}

impl Grid<'_> {
    /// `(index, x, y, value)` of every pixel in row-major order, `(x, y)` 1-based.
    fn pixels(&self) -> impl Iterator<Item = (usize, f64, f64, f64)> + '_ {
        self.values.iter().enumerate().map(|(i, &t)| {
            let (r, c) = (i / self.side, i % self.side);
            (i, (c + 1) as f64, (r + 1) as f64, t)
        })
    }
}

/// Sum of squared residuals of parameter vector `v` against sub-field `s`.
fn cost(v: &Vector, s: &Grid) -> f64 {
    let p = to_params(v);
    s.pixels()
        .map(|(_, x, y, t)| {
            let g = p.eval(x, y);
            (g - t) * (g - t)
        })
        .sum()
}

/// The model's value at pixel `(x, y)` and its derivatives with respect to the parameter
/// vector (`[a, ln lambda, theta, psi, ln sigma, ln beta, x_c, y_c]`).
pub(crate) fn pixel_jacobian(p: &GaborParams, x: f64, y: f64) -> (f64, Vector) {
    let (sn, cs) = p.theta.sin_cos();
    let inv_s2 = 1.0 / (p.sigma * p.sigma);
    let b2 = p.beta * p.beta;
    let k = 2.0 * PI / p.lambda;
    let dx = x - p.x_c;
    let dy = y - p.y_c;
    let xp = dx * cs + dy * sn;
    let yp = -dx * sn + dy * cs;
    let q = (xp * xp + b2 * yp * yp) * inv_s2;
    let env = (-0.5 * q).exp();
    let (ss, cc) = (k * xp + p.psi).sin_cos();
    let ae = p.amplitude * env;
    let g = ae * cc;
    // Derivatives of g with respect to x' and y'.
    let g_xp = ae * (-cc * xp * inv_s2 - ss * k);
    let g_yp = -g * b2 * yp * inv_s2;
    let j: Vector = [
        env * cc,
        ae * ss * k * xp,
        g_xp * yp - g_yp * xp,
        -ae * ss,
        g * q,
        -g * b2 * yp * yp * inv_s2,
        -cs * g_xp + sn * g_yp,
        -sn * g_xp - cs * g_yp,
    ];
    (g, j)
}

/// Normal equations `J^T J` (upper and lower filled) and gradient `J^T r` at `v`.
fn normal_equations(v: &Vector, s: &Grid) -> ([[f64; N_PARAMS]; N_PARAMS], Vector) {
    let p = to_params(v);
    let mut jtj = [[0.0; N_PARAMS]; N_PARAMS];
    let mut jtr = [0.0; N_PARAMS];
    for (_, x, y, target) in s.pixels() {
        let (g, j) = pixel_jacobian(&p, x, y);
        let r = g - target;
        for a in 0..N_PARAMS {
            jtr[a] += j[a] * r;
            for b in 0..=a {
                jtj[a][b] += j[a] * j[b];
            }
        }
    }
    mirror(&mut jtj);
    (jtj, jtr)
}

/// Fills the upper triangle of `m` from its lower one.
#[allow(clippy::needless_range_loop)] // matrix indices read as the maths
pub(crate) fn mirror<const N: usize>(m: &mut [[f64; N]; N]) {
    for a in 0..N {
        for b in 0..a {
            m[b][a] = m[a][b];
        }
    }
}

/// Solves `m x = rhs` for a symmetric positive definite `N x N` `m` by Cholesky; `None` if `m`
/// is not numerically positive definite.
#[allow(clippy::needless_range_loop)] // matrix indices read as the maths
fn cholesky_solve<const N: usize>(m: &[[f64; N]; N], rhs: &[f64; N]) -> Option<[f64; N]> {
    let mut l = [[0.0; N]; N];
    for i in 0..N {
        for j in 0..=i {
            let mut sum = m[i][j];
            for k in 0..j {
                sum -= l[i][k] * l[j][k];
            }
            if i == j {
                if sum <= 0.0 || !sum.is_finite() {
                    return None;
                }
                l[i][i] = sum.sqrt();
            } else {
                l[i][j] = sum / l[j][j];
            }
        }
    }
    let mut y = [0.0; N];
    for i in 0..N {
        let mut sum = rhs[i];
        for k in 0..i {
            sum -= l[i][k] * y[k];
        }
        y[i] = sum / l[i][i];
    }
    let mut x = [0.0; N];
    for i in (0..N).rev() {
        let mut sum = y[i];
        for k in i + 1..N {
            sum -= l[k][i] * x[k];
        }
        x[i] = sum / l[i][i];
    }
    Some(x)
}

/// A bounded least-squares problem in `N` parameters for [`levenberg_marquardt`].
pub(crate) trait LeastSquares<const N: usize> {
    /// Sum of squared residuals at `v`.
    fn cost(&self, v: &[f64; N]) -> f64;
    /// `J^T J` (both triangles) and `J^T r` at `v`.
    fn normal_equations(&self, v: &[f64; N]) -> ([[f64; N]; N], [f64; N]);
    /// Projects `v` onto the bounds.
    fn clamp(&self, v: &mut [f64; N]);
    /// Squared norm of the data (the cost of a zero model).
    fn energy(&self) -> f64;
}

/// One sub-field's fit as a [`LeastSquares`] problem.
struct SubFieldProblem<'a> {
    grid: &'a Grid<'a>,
    bounds: &'a Bounds,
}

impl LeastSquares<N_PARAMS> for SubFieldProblem<'_> {
    fn cost(&self, v: &Vector) -> f64 {
        cost(v, self.grid)
    }
    fn normal_equations(&self, v: &Vector) -> ([[f64; N_PARAMS]; N_PARAMS], Vector) {
        normal_equations(v, self.grid)
    }
    fn clamp(&self, v: &mut Vector) {
        self.bounds.clamp(v);
    }
    fn energy(&self) -> f64 {
        self.grid.values.iter().map(|x| x * x).sum()
    }
}

/// Bounded Levenberg-Marquardt from `v` (projected onto the bounds after every step, with
/// Marquardt's diagonal scaling), for at most `iterations` iterations; stops when an accepted
/// step lowers the cost by less than `tolerance` (relative). Returns the final vector and its
/// cost.
pub(crate) fn levenberg_marquardt<const N: usize>(
    problem: &impl LeastSquares<N>,
    mut v: [f64; N],
    tolerance: f64,
    iterations: usize,
) -> ([f64; N], f64) {
    problem.clamp(&mut v);
    let mut c = problem.cost(&v);
    let mut mu = 1e-3;
    let floor = 1e-12 * problem.energy().max(f64::MIN_POSITIVE);
    for _ in 0..iterations {
        if c <= floor {
            break;
        }
        let (jtj, jtr) = problem.normal_equations(&v);
        let mut accepted = false;
        // Raise the damping until a step lowers the cost (bounded number of tries).
        for _ in 0..30 {
            let mut m = jtj;
            for a in 0..N {
                m[a][a] += mu * jtj[a][a].max(1e-12);
            }
            let neg: [f64; N] = jtr.map(|g| -g);
            if let Some(step) = cholesky_solve(&m, &neg) {
                let mut trial = v;
                for (t, d) in trial.iter_mut().zip(&step) {
                    *t += d;
                }
                problem.clamp(&mut trial);
                let ct = problem.cost(&trial);
                if ct < c {
                    let rel = (c - ct) / c;
                    v = trial;
                    c = ct;
                    mu = (mu / 3.0).max(1e-12);
                    accepted = true;
                    if rel < tolerance {
                        return (v, c);
                    }
                    break;
                }
            }
            mu *= 4.0;
        }
        if !accepted {
            break;
        }
    }
    (v, c)
}

/// Seed vector for a given orientation, wavelength and centre: the amplitude and phase are the
/// exact least-squares solution for these (the model is linear in `a cos psi`, `a sin psi`).
fn seed(theta: f64, lambda: f64, centre: (f64, f64), sigma: f64, s: &Grid) -> (Vector, f64) {
    let (sn, cs) = theta.sin_cos();
    let k = 2.0 * PI / lambda;
    let (mut aa, mut ab, mut bb, mut sa, mut sb) = (0.0, 0.0, 0.0, 0.0, 0.0);
    for (_, x, y, t) in s.pixels() {
        let dx = x - centre.0;
        let dy = y - centre.1;
        let xp = dx * cs + dy * sn;
        let yp = -dx * sn + dy * cs;
        let env = (-(xp * xp + yp * yp) / (2.0 * sigma * sigma)).exp();
        // g = env (A cos(k x') + B sin(k x')) with A = a cos psi, B = -a sin psi.
        let u = env * (k * xp).cos();
        let w = env * (k * xp).sin();
        aa += u * u;
        ab += u * w;
        bb += w * w;
        sa += u * t;
        sb += w * t;
    }
    let det = aa * bb - ab * ab;
    let (a_cos, b_sin) = if det > 1e-12 * (aa * bb).max(f64::MIN_POSITIVE) {
        ((bb * sa - ab * sb) / det, (aa * sb - ab * sa) / det)
    } else if aa > 0.0 {
        (sa / aa, 0.0)
    } else {
        (0.0, 0.0)
    };
    let amplitude = a_cos.hypot(b_sin);
    let psi = (-b_sin).atan2(a_cos);
    let energy: f64 = s.values.iter().map(|x| x * x).sum();
    // Residual of the linear solve: ||s||^2 - c^T (M) c with the normal equations satisfied.
    let explained = a_cos * sa + b_sin * sb;
    let v = [
        amplitude,
        lambda.ln(),
        theta,
        psi,
        sigma.ln(),
        0.0,
        centre.0,
        centre.1,
    ];
    (v, (energy - explained).max(0.0))
}

/// Orientation and wavelength of the largest peak of the sub-field's spectrum (zero-padded to
/// `pad x pad`, half plane, DC excluded, wavelengths inside `lambda_range`). Separable DFT with
/// a table of the `pad` roots of unity. `pad` is 32 for sub-fields up to 8 x 8 (the paper's),
/// four times the side rounded up to a power of two for larger ones.
fn spectral_peak(s: &Grid, lambda_range: (f64, f64)) -> (f64, f64) {
    let side = s.side;
    let pad = (4 * side).next_power_of_two().max(32);
    let half = pad / 2;
    let roots: Vec<(f64, f64)> = (0..pad)
        .map(|k| (-2.0 * PI * k as f64 / pad as f64).sin_cos())
        .collect();
    // rows[r][u] = sum_c s[r, c] exp(-2 pi i u c / pad), u = 0..=pad / 2.
    let mut rows = vec![vec![(0.0, 0.0); half + 1]; side];
    for (r, row) in rows.iter_mut().enumerate() {
        for (u, acc) in row.iter_mut().enumerate() {
            for c in 0..side {
                let (sn, cs) = roots[(u * c) % pad];
                let t = s.values[r * side + c];
                acc.0 += t * cs;
                acc.1 += t * sn;
            }
        }
    }
    let mut best = (0.0, 8.0, f64::NEG_INFINITY);
    for v in -(half as i64) + 1..=half as i64 {
        for u in 0..=half {
            if u == 0 && v <= 0 {
                continue;
            }
            let lambda = pad as f64 / ((u * u) as f64 + (v * v) as f64).sqrt();
            if lambda < lambda_range.0 || lambda > lambda_range.1 {
                continue;
            }
            let (mut re, mut im) = (0.0, 0.0);
            for (r, row) in rows.iter().enumerate() {
                let (sn, cs) = roots[(v * r as i64).rem_euclid(pad as i64) as usize];
                let (a, b) = row[u];
                re += a * cs - b * sn;
                im += a * sn + b * cs;
            }
            let power = re * re + im * im;
            if power > best.2 {
                best = ((v as f64).atan2(u as f64), lambda, power);
            }
        }
    }
    (best.0, best.1)
}

/// Fits the model of eqs. 3-6 (plus an amplitude) to one `side x side` row-major sub-field
/// (`side = 8` in the paper: [`aec_whiten::BinocularLayout::patch`]), as it is (no
/// normalisation: the residual is in the units of the atom, see docs/analysis.md).
///
/// # Errors
/// [`AnalysisError::InvalidCount`] for `side = 0`, [`AnalysisError::WrongLength`] if
/// `sub_field` does not have `side * side` values, [`AnalysisError::NonFinite`] if a value is
/// NaN or infinite.
pub fn fit_gabor(
    sub_field: &[f32],
    side: usize,
    opts: &GaborFitValidParams,
) -> Result<GaborFit, AnalysisError> {
    check_side(side)?;
    if sub_field.len() != side * side {
        return Err(AnalysisError::WrongLength {
            expected: side * side,
            got: sub_field.len(),
        });
    }
    if let Some(index) = sub_field.iter().position(|x| !x.is_finite()) {
        return Err(AnalysisError::NonFinite { index });
    }
    let values: Vec<f64> = sub_field.iter().map(|&x| f64::from(x)).collect();
    Ok(fit_gabor_f64(
        &Grid {
            values: &values,
            side,
        },
        opts.get(),
    ))
}

/// [`AnalysisError::InvalidCount`] for a sub-field side of 0.
pub(crate) fn check_side(side: usize) -> Result<(), AnalysisError> {
    if side == 0 {
        return Err(AnalysisError::InvalidCount {
            name: "sub-field side",
            value: 0,
        });
    }
    Ok(())
}

fn fit_gabor_f64(s: &Grid, opts: &GaborFitParams) -> GaborFit {
    let energy: f64 = s.values.iter().map(|x| x * x).sum();
    let bounds = Bounds::new(opts);
    let centre_mid = (s.side as f64 + 1.0) / 2.0;
    if energy == 0.0 {
        let params = GaborParams {
            amplitude: 0.0,
            lambda: 8.0f64.clamp(opts.lambda_range.0, opts.lambda_range.1),
            theta: 0.0,
            psi: 0.0,
            sigma: 2.5f64.clamp(opts.sigma_range.0, opts.sigma_range.1),
            beta: 1.0f64.clamp(opts.beta_range.0, opts.beta_range.1),
            x_c: centre_mid.clamp(opts.centre_range.0, opts.centre_range.1),
            y_c: centre_mid.clamp(opts.centre_range.0, opts.centre_range.1),
        };
        return GaborFit {
            params,
            residual: 0.0,
            energy,
        };
    }
    // Energy-weighted centroid of the sub-field.
    let (mut cx, mut cy) = (0.0, 0.0);
    for (_, x, y, t) in s.pixels() {
        cx += t * t * x;
        cy += t * t * y;
    }
    let centroid = (cx / energy, cy / energy);
    let (theta0, lambda0) = spectral_peak(s, opts.lambda_range);
    let lambdas = [lambda0, lambda0 * 0.7, lambda0 * 1.4, 3.0, 5.0, 8.0, 14.0];
    let mut seeds: Vec<(Vector, f64)> = Vec::with_capacity(2 * 4 * lambdas.len());
    for centre in [centroid, (centre_mid, centre_mid)] {
        for dt in [0.0, 0.25 * PI, 0.5 * PI, 0.75 * PI] {
            for &lambda in &lambdas {
                let lambda = lambda.clamp(opts.lambda_range.0, opts.lambda_range.1);
                let sigma = 2.5f64.clamp(opts.sigma_range.0, opts.sigma_range.1);
                seeds.push(seed(theta0 + dt, lambda, centre, sigma, s));
            }
        }
    }
    // Stable sort: ties keep the seed order, so the result is deterministic.
    seeds.sort_by(|a, b| a.1.total_cmp(&b.1));
    // Every start gets a short run; only the best one is refined to convergence.
    let scout = opts.max_iterations.min(SCOUT_ITERATIONS);
    let problem = SubFieldProblem {
        grid: s,
        bounds: &bounds,
    };
    let mut best: Option<(Vector, f64)> = None;
    for (v, _) in seeds.iter().take(opts.starts) {
        let (v, c) = levenberg_marquardt(&problem, *v, opts.tolerance, scout);
        if best.is_none_or(|b| c < b.1) {
            best = Some((v, c));
        }
    }
    // `starts >= 1` is checked and there are always seeds, so `best` is set; fall back to the
    // zero-amplitude residual (the sub-field's energy) rather than panic.
    let (mut v, mut c) = best.unwrap_or((seeds[0].0, energy));
    if opts.max_iterations > scout {
        (v, c) = levenberg_marquardt(&problem, v, opts.tolerance, opts.max_iterations - scout);
    }
    GaborFit {
        params: to_params(&v).canonical(),
        residual: c,
        energy,
    }
}

#[cfg(test)]
#[allow(clippy::needless_range_loop)] // matrix indices read as the maths
mod tests {
    use super::*;

    fn sub_field(seed: u64) -> [f64; 64] {
        // Small deterministic pseudo-random field (xorshift), no RNG crate needed.
        let mut x = seed.wrapping_mul(0x9E37_79B9_7F4A_7C15) | 1;
        std::array::from_fn(|_| {
            x ^= x << 13;
            x ^= x >> 7;
            x ^= x << 17;
            (x >> 11) as f64 / (1u64 << 53) as f64 - 0.5
        })
    }

    #[test]
    fn separable_spectral_peak_matches_a_direct_dft() {
        for seed in 1..20 {
            let s = sub_field(seed);
            let mut best = (0.0, 0.0, f64::NEG_INFINITY);
            for v in -15i32..=16 {
                for u in 0i32..=16 {
                    let lambda = 32.0 / f64::from(u * u + v * v).sqrt();
                    if (u == 0 && v <= 0) || !(2.0..=32.0).contains(&lambda) {
                        continue;
                    }
                    let (mut re, mut im) = (0.0, 0.0);
                    for (i, t) in s.iter().enumerate() {
                        let ph =
                            -2.0 * PI * f64::from(u * (i % 8) as i32 + v * (i / 8) as i32) / 32.0;
                        re += t * ph.cos();
                        im += t * ph.sin();
                    }
                    if re * re + im * im > best.2 {
                        best = (f64::from(v).atan2(f64::from(u)), lambda, re * re + im * im);
                    }
                }
            }
            let grid = Grid {
                values: &s,
                side: 8,
            };
            let (theta, lambda) = spectral_peak(&grid, (2.0, 32.0));
            assert!(
                (theta - best.0).abs() < 1e-12 && (lambda - best.1).abs() < 1e-12,
                "seed {seed}"
            );
        }
    }

    #[test]
    fn analytic_jacobian_matches_finite_differences() {
        let s = sub_field(3);
        let s = Grid {
            values: &s,
            side: 8,
        };
        let v: Vector = [
            0.4,
            5.0f64.ln(),
            0.7,
            -1.1,
            2.2f64.ln(),
            0.8f64.ln(),
            4.3,
            5.1,
        ];
        let (jtj, jtr) = normal_equations(&v, &s);
        // Gradient of the cost 0.5 ||r||^2 is J^T r.
        for a in 0..N_PARAMS {
            let h = 1e-6;
            let (mut p, mut m) = (v, v);
            p[a] += h;
            m[a] -= h;
            let fd = (0.5 * cost(&p, &s) - 0.5 * cost(&m, &s)) / (2.0 * h);
            assert!(
                (fd - jtr[a]).abs() < 1e-6 * (1.0 + fd.abs()),
                "param {a}: {fd} vs {}",
                jtr[a]
            );
        }
        // J^T J is symmetric positive semi-definite.
        for a in 0..N_PARAMS {
            assert!(jtj[a][a] >= 0.0);
            for b in 0..N_PARAMS {
                assert_eq!(jtj[a][b], jtj[b][a]);
            }
        }
    }

    #[test]
    fn cholesky_solves_and_rejects_indefinite_matrices() {
        let mut m = [[0.0; 8]; 8];
        for a in 0..8 {
            for b in 0..8 {
                m[a][b] = if a == b {
                    4.0
                } else {
                    1.0 / (1.0 + (a + b) as f64)
                };
            }
        }
        let x: Vector = std::array::from_fn(|i| i as f64 - 3.0);
        let rhs: Vector = std::array::from_fn(|a| (0..8).map(|b| m[a][b] * x[b]).sum());
        let got = cholesky_solve(&m, &rhs).unwrap();
        for (g, w) in got.iter().zip(&x) {
            assert!((g - w).abs() < 1e-12);
        }
        m[0][0] = -1.0;
        assert!(cholesky_solve(&m, &rhs).is_none());
    }

    #[test]
    fn wrap_angle_range() {
        for k in -20..=20 {
            let a = k as f64 * 0.7;
            let w = wrap_angle(a);
            assert!(w > -PI && w <= PI);
            assert!(
                ((a - w) / (2.0 * PI)).fract().abs() < 1e-9
                    || ((a - w) / (2.0 * PI)).fract().abs() > 1.0 - 1e-9
            );
        }
        assert_eq!(wrap_angle(-PI), PI);
        assert_eq!(wrap_angle(PI), PI);
    }
}
