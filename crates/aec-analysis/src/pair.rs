//! Joint Gabor fits of two sub-fields: one Gabor with a shared envelope, orientation,
//! wavelength, centre and amplitude and a phase of its own for each sub-field. The phase
//! difference alone then gives the disparity (left and right at t) or the velocity (one eye at
//! t and t-1).
//!
//! This is how the lab's MATLAB analysis read the disparity preferences of its binocular atoms
//! (a joint fit with two phases, `lsqcurvefit` from random starts; atoms whose joint residual
//! is 0.2 or more of their energy are left out of the statistics), while section 3.1 of the
//! paper describes independent fits (eqs. 3-6, 16-17; [`crate::tuning`]). Both readings are
//! reported so that the difference is measured rather than guessed (docs/analysis.md).

use std::f64::consts::PI;

use serde::{Deserialize, Serialize};

use crate::gabor::{
    Bounds, GaborFit, GaborFitParams, GaborParams, LeastSquares, levenberg_marquardt, mirror,
    pixel_jacobian, wrap_angle,
};

/// Parameters of the joint model: `[a, ln lambda, theta, psi_a, psi_b, ln sigma, ln beta, x_c,
/// y_c]`.
type PairVector = [f64; 9];

/// A joint fit of two sub-fields.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
pub struct PairFit {
    /// The shared parameters, with the first sub-field's phase in `psi` (canonical: amplitude
    /// `>= 0`, `theta` in `[0, pi)`).
    pub params: GaborParams,
    /// The phase of the second sub-field, in the same representation as `params.psi`.
    pub psi_b: f64,
    /// Squared norm of the residual over both sub-fields.
    pub residual: f64,
    /// Squared norm of both sub-fields.
    pub energy: f64,
}

impl PairFit {
    /// `psi_a - psi_b`, wrapped to `(-pi, pi]`.
    pub fn phase_difference(&self) -> f64 {
        wrap_angle(self.params.psi - self.psi_b)
    }

    /// The share of the pair's energy the joint model leaves unexplained (0 for a perfect fit;
    /// 1 for an empty pair).
    pub fn unexplained(&self) -> f64 {
        if self.energy > 0.0 {
            self.residual / self.energy
        } else {
            1.0
        }
    }

    /// Disparity `lambda (psi_left - psi_right) / (2 pi cos theta)` in px (eq. 16 with the
    /// joint fit's shared wavelength and orientation), for a pair fitted as (left, right).
    pub fn disparity_px(&self) -> f64 {
        self.params.lambda * self.phase_difference() / (2.0 * PI * self.params.theta.cos())
    }

    /// Speed `lambda |psi_t - psi_t-1| / (2 pi)` in px per iteration along the carrier's normal
    /// (eq. 17), for a pair fitted as (t, t-1).
    pub fn velocity_px(&self) -> f64 {
        self.params.lambda * self.phase_difference().abs() / (2.0 * PI)
    }
}

struct PairProblem<'a> {
    a: &'a [f64],
    b: &'a [f64],
    side: usize,
    low: PairVector,
    high: PairVector,
}

impl PairProblem<'_> {
    fn params(v: &PairVector, second: bool) -> GaborParams {
        GaborParams {
            amplitude: v[0],
            lambda: v[1].exp(),
            theta: v[2],
            psi: if second { v[4] } else { v[3] },
            sigma: v[5].exp(),
            beta: v[6].exp(),
            x_c: v[7],
            y_c: v[8],
        }
    }

    fn pixels(&self) -> impl Iterator<Item = (f64, f64, f64, f64)> + '_ {
        let side = self.side;
        self.a
            .iter()
            .zip(self.b)
            .enumerate()
            .map(move |(i, (&a, &b))| (((i % side) + 1) as f64, ((i / side) + 1) as f64, a, b))
    }
}

impl LeastSquares<9> for PairProblem<'_> {
    fn cost(&self, v: &PairVector) -> f64 {
        let (pa, pb) = (Self::params(v, false), Self::params(v, true));
        self.pixels()
            .map(|(x, y, a, b)| {
                let (ra, rb) = (pa.eval(x, y) - a, pb.eval(x, y) - b);
                ra * ra + rb * rb
            })
            .sum()
    }

    fn normal_equations(&self, v: &PairVector) -> ([[f64; 9]; 9], PairVector) {
        let (pa, pb) = (Self::params(v, false), Self::params(v, true));
        let mut jtj = [[0.0; 9]; 9];
        let mut jtr = [0.0; 9];
        for (x, y, a, b) in self.pixels() {
            for (p, target, own) in [(&pa, a, 3), (&pb, b, 4)] {
                let (g, j8) = pixel_jacobian(p, x, y);
                // Map [a, ln l, theta, psi, ln s, ln b, xc, yc] onto the joint vector.
                let mut j = [0.0; 9];
                j[..3].copy_from_slice(&j8[..3]);
                j[own] = j8[3];
                j[5..].copy_from_slice(&j8[4..]);
                let r = g - target;
                for m in 0..9 {
                    jtr[m] += j[m] * r;
                    for n in 0..=m {
                        jtj[m][n] += j[m] * j[n];
                    }
                }
            }
        }
        mirror(&mut jtj);
        (jtj, jtr)
    }

    fn clamp(&self, v: &mut PairVector) {
        for ((x, lo), hi) in v.iter_mut().zip(&self.low).zip(&self.high) {
            *x = x.clamp(*lo, *hi);
        }
    }

    fn energy(&self) -> f64 {
        self.a.iter().chain(self.b).map(|x| x * x).sum()
    }
}

/// Fits one Gabor with two phases to the sub-fields `a` and `b` (`side x side` row-major each),
/// started from their independent fits `fit_a`, `fit_b` (as [`crate::fit_gabor`] returns them):
/// `a`'s shape and `b`'s shape, each with both fits' phases, and `a`'s shape with one phase;
/// 10 iterations each, the best refined for the rest of `opts.max_iterations`. Bounds are those
/// of `opts`.
pub(crate) fn fit_pair(
    a: &[f64],
    b: &[f64],
    side: usize,
    fit_a: &GaborFit,
    fit_b: &GaborFit,
    opts: &GaborFitParams,
) -> PairFit {
    // The single fit's bounds, with the phase's (none) for both phases.
    let bounds = Bounds::new(opts);
    let widen = |v: [f64; 8]| [v[0], v[1], v[2], v[3], v[3], v[4], v[5], v[6], v[7]];
    let problem = PairProblem {
        a,
        b,
        side,
        low: widen(bounds.low),
        high: widen(bounds.high),
    };
    let vector = |g: &GaborParams, psi_a: f64, psi_b: f64| -> PairVector {
        [
            g.amplitude,
            g.lambda.ln(),
            g.theta,
            psi_a,
            psi_b,
            g.sigma.ln(),
            g.beta.ln(),
            g.x_c,
            g.y_c,
        ]
    };
    // `b`'s fit expressed with `a`'s orientation (theta + pi is the same function with -psi).
    let (ga, gb) = (fit_a.params, fit_b.params);
    let gb_psi = if (gb.theta - ga.theta).abs() > PI / 2.0 {
        -gb.psi
    } else {
        gb.psi
    };
    let ga_psi = if (gb.theta - ga.theta).abs() > PI / 2.0 {
        -ga.psi
    } else {
        ga.psi
    };
    let seeds = [
        vector(&ga, ga.psi, gb_psi),
        vector(&gb, ga_psi, gb.psi),
        vector(&ga, ga.psi, ga.psi),
    ];
    let scout = opts.max_iterations.min(10);
    let mut best: Option<(PairVector, f64)> = None;
    for seed in seeds {
        let (v, c) = levenberg_marquardt(&problem, seed, opts.tolerance, scout);
        if best.is_none_or(|b| c < b.1) {
            best = Some((v, c));
        }
    }
    let energy = problem.energy();
    let (mut v, mut c) = best.unwrap_or(([0.0; 9], energy));
    if opts.max_iterations > scout {
        (v, c) = levenberg_marquardt(&problem, v, opts.tolerance, opts.max_iterations - scout);
    }
    // Canonical form of the shared parameters, applied to both phases alike.
    let mut params = PairProblem::params(&v, false);
    let mut psi_b = v[4];
    if params.amplitude < 0.0 {
        params.amplitude = -params.amplitude;
        params.psi += PI;
        psi_b += PI;
    }
    let mut theta = params.theta.rem_euclid(2.0 * PI);
    if theta >= PI {
        theta -= PI;
        params.psi = -params.psi;
        psi_b = -psi_b;
    }
    params.theta = if theta >= PI { 0.0 } else { theta };
    params.psi = wrap_angle(params.psi);
    PairFit {
        params,
        psi_b: wrap_angle(psi_b),
        residual: c,
        energy,
    }
}
