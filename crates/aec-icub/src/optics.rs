//! Per-eye optics (`[world.optics]`): what an eye's image goes through between the scene and the
//! agent, for the altered-rearing conditions of Klimmasch et al. (2021): a separable Gaussian
//! blur per eye, switched on per fixation interval with a probability (or by a strictly
//! alternating schedule), a fixed deviation of the eye's optical axis (strabismus) and a
//! magnification of its image (aniseikonia). The defaults change nothing (the paper's normal
//! rearing); see `docs/world.md`, "Per-eye optics".

use serde::{Deserialize, Serialize};

use crate::error::IcubParamsError;

/// Largest blur standard deviation (px). The paper's conditions use 33 px; its text names
/// 240 px for monocular deprivation, which fits. The render margin is `3 sigma` on each side.
pub const MAX_BLUR_SIGMA_PX: f64 = 256.0;
/// Largest strabismus deviation (deg) in either direction, horizontal or vertical.
pub const MAX_DEVIATION_DEG: f64 = 30.0;
/// Smallest and largest image magnification.
pub const MAGNIFICATION_RANGE: (f64, f64) = (0.5, 2.0);
/// Largest contrast gain ([`EyeOptics::contrast`]); 0 leaves a uniform mid-gray.
pub const MAX_CONTRAST: f64 = 16.0;
/// Below this standard deviation (px) an axis does not blur: the neighbour weight
/// `exp(-1 / (2 sigma^2))` is then below `2^-24` of the centre weight, under `f32` resolution
/// (so the paper's "normal" 0.1 px is exactly 0).
pub const MIN_EFFECTIVE_SIGMA_PX: f64 = 0.1733;
/// From this standard deviation (px) on, an axis blurs with the fifth-order recursive Gaussian
/// of van Vliet, Young and Verbeek (1998), whose cost per pixel does not depend on sigma;
/// below it with the sampled Gaussian, truncated at `ceil(5 sigma)` px and normalised.
pub const RECURSIVE_FROM_SIGMA_PX: f64 = 2.5;

/// The optics of one eye (`[world.optics.left]`, `[world.optics.right]`).
#[derive(Debug, Clone, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct EyeOptics {
    /// Standard deviation (px of the full camera image) of the Gaussian blur along the image's
    /// horizontal axis (x): it blurs vertical edges away. Default 0; below 0.1733 px no blur
    /// (the paper's "normal" 0.1 px is the same as 0).
    pub blur_sigma_x_px: f64,
    /// Standard deviation (px) of the Gaussian blur along the image's vertical axis (y): it
    /// blurs horizontal edges away (the paper's "vertical rearing" is 33 px here, 0.1 px along
    /// x). Default 0.
    pub blur_sigma_y_px: f64,
    /// Probability that this eye's blur is on for a fixation interval, drawn once per interval
    /// and eye, independently (the lab's `filterLeftProb`/`filterRightProb`). Default 1. Must
    /// stay 1 under `schedule = "alternating"`.
    pub blur_probability: f64,
    /// Fixed extra rotation of the eye's optical axis towards the nose (deg; negative turns it
    /// outwards), on top of the vergence joint: a horizontal strabismus (the paper: 10 deg and
    /// 3 deg of the right eye). Default 0.
    pub inward_deg: f64,
    /// Fixed extra rotation of the eye's optical axis upwards (deg; negative downwards): a
    /// vertical strabismus. Default 0.
    pub upward_deg: f64,
    /// Magnification of the eye's image about its centre (aniseikonia: the paper's 1.10, 1.15,
    /// 1.25 of the right eye), made by a focal length `magnification` times longer, so the
    /// render itself is magnified. Default 1.
    pub magnification: f64,
    /// Gain of the eye's image about mid-gray, `0.5 + contrast (v - 0.5)`, after the render
    /// and the blur: 2 doubles the contrast (the paper's recovery variant with the weak eye's
    /// contrast doubled), 0 leaves a uniform gray. In `[0, 16]`; default 1 (not written to a
    /// configuration then, so the files of earlier runs stay as they were).
    #[serde(skip_serializing_if = "is_unit_gain")]
    pub contrast: f64,
}

fn is_unit_gain(contrast: &f64) -> bool {
    *contrast == 1.0
}

impl Default for EyeOptics {
    fn default() -> Self {
        Self {
            blur_sigma_x_px: 0.0,
            blur_sigma_y_px: 0.0,
            blur_probability: 1.0,
            inward_deg: 0.0,
            upward_deg: 0.0,
            magnification: 1.0,
            contrast: 1.0,
        }
    }
}

impl EyeOptics {
    /// Whether either axis blurs (a sigma of at least [`MIN_EFFECTIVE_SIGMA_PX`]).
    pub fn blurs(&self) -> bool {
        effective(self.blur_sigma_x_px) || effective(self.blur_sigma_y_px)
    }

    /// Whether the optical axis deviates or the image is magnified.
    pub fn deviates_or_magnifies(&self) -> bool {
        self.inward_deg != 0.0 || self.upward_deg != 0.0 || self.magnification != 1.0
    }

    /// Whether the image's contrast is changed ([`EyeOptics::contrast`] other than 1).
    pub fn changes_contrast(&self) -> bool {
        self.contrast != 1.0
    }

    fn check(&self, eye: &'static str, alternating: bool) -> Result<(), IcubParamsError> {
        let name = |key: &'static str| -> &'static str {
            match (eye, key) {
                ("left", "x") => "optics.left.blur_sigma_x_px",
                ("left", "y") => "optics.left.blur_sigma_y_px",
                ("left", "p") => "optics.left.blur_probability",
                ("left", "in") => "optics.left.inward_deg",
                ("left", "up") => "optics.left.upward_deg",
                ("left", "m") => "optics.left.magnification",
                ("left", "c") => "optics.left.contrast",
                ("right", "c") => "optics.right.contrast",
                ("right", "x") => "optics.right.blur_sigma_x_px",
                ("right", "y") => "optics.right.blur_sigma_y_px",
                ("right", "p") => "optics.right.blur_probability",
                ("right", "in") => "optics.right.inward_deg",
                ("right", "up") => "optics.right.upward_deg",
                _ => "optics.right.magnification",
            }
        };
        let (lo, hi) = MAGNIFICATION_RANGE;
        for (key, value, min, max) in [
            ("x", self.blur_sigma_x_px, 0.0, MAX_BLUR_SIGMA_PX),
            ("y", self.blur_sigma_y_px, 0.0, MAX_BLUR_SIGMA_PX),
            ("p", self.blur_probability, 0.0, 1.0),
            ("in", self.inward_deg, -MAX_DEVIATION_DEG, MAX_DEVIATION_DEG),
            ("up", self.upward_deg, -MAX_DEVIATION_DEG, MAX_DEVIATION_DEG),
            ("m", self.magnification, lo, hi),
            ("c", self.contrast, 0.0, MAX_CONTRAST),
        ] {
            let name = name(key);
            if !value.is_finite() {
                return Err(IcubParamsError::NotFinite { name, value });
            }
            if !(min..=max).contains(&value) {
                return Err(IcubParamsError::OutOfRange {
                    name,
                    value,
                    min,
                    max,
                });
            }
        }
        if alternating && self.blur_probability != 1.0 {
            return Err(IcubParamsError::ProbabilityUnderAlternating {
                name: name("p"),
                value: self.blur_probability,
            });
        }
        Ok(())
    }
}

/// When the eyes' blurs are on.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum BlurSchedule {
    /// Each eye's blur is on for an interval with its `blur_probability`, drawn once per
    /// interval and eye, independently (default).
    #[default]
    Independent,
    /// Strictly alternating: the left eye's blur is on in even intervals (0, 2, ...), the right
    /// eye's in odd ones, never both (alternating occlusion, with a strong blur per eye).
    Alternating,
}

/// The per-eye optics of the world (`[world.optics]`). The defaults change nothing.
#[derive(Debug, Clone, Default, PartialEq, Serialize, Deserialize)]
#[serde(default, deny_unknown_fields)]
pub struct OpticsParams {
    /// The left eye.
    pub left: EyeOptics,
    /// The right eye.
    pub right: EyeOptics,
    /// When the blurs are on: `independent` (default) or `alternating`.
    pub schedule: BlurSchedule,
    /// Whether the test trials see these optics. Default `false`: the paper tests with normal
    /// input and the strabismus removed; `true` tests with them (e.g. a normally reared agent
    /// tested with induced aniseikonia, the paper's Figure 8C).
    pub in_testing: bool,
}

impl OpticsParams {
    /// Whether these are the defaults (nothing changes; `config.toml` then leaves the section
    /// out, so a default run's files stay what they were before the optics existed).
    pub fn is_default(&self) -> bool {
        *self == Self::default()
    }

    /// Whether any eye blurs, deviates, is magnified or has its contrast changed.
    pub fn is_active(&self) -> bool {
        [&self.left, &self.right]
            .iter()
            .any(|e| e.blurs() || e.deviates_or_magnifies() || e.changes_contrast())
    }

    /// The optics of one eye.
    pub fn eye(&self, eye: crate::Eye) -> &EyeOptics {
        match eye {
            crate::Eye::Left => &self.left,
            crate::Eye::Right => &self.right,
        }
    }

    /// Checks every value.
    ///
    /// # Errors
    /// [`IcubParamsError`] naming the key: a sigma outside `[0, 256]` px, a probability outside
    /// `[0, 1]` (or other than 1 under the alternating schedule), a deviation outside
    /// `[-30, 30]` deg, a magnification outside `[0.5, 2]`, a contrast outside `[0, 16]`, or
    /// anything not finite.
    pub fn check(&self) -> Result<(), IcubParamsError> {
        let alternating = self.schedule == BlurSchedule::Alternating;
        self.left.check("left", alternating)?;
        self.right.check("right", alternating)
    }

    /// Which eyes' blurs are on in interval `interval` (left, right), for the key `key` of the
    /// run's optics stream: a pure function of the three, so nothing needs a checkpoint.
    pub fn blur_on(&self, key: u64, interval: u64) -> [bool; 2] {
        match self.schedule {
            BlurSchedule::Alternating => [interval.is_multiple_of(2), !interval.is_multiple_of(2)],
            BlurSchedule::Independent => [
                self.left.blurs() && unit_draw(key, interval, 0) < self.left.blur_probability,
                self.right.blurs() && unit_draw(key, interval, 1) < self.right.blur_probability,
            ],
        }
    }
}

fn effective(sigma: f64) -> bool {
    sigma >= MIN_EFFECTIVE_SIGMA_PX
}

/// SplitMix64's finaliser: a bijective mix of 64 bits.
fn mix(mut z: u64) -> u64 {
    z = (z ^ (z >> 30)).wrapping_mul(0xbf58_476d_1ce4_e5b9);
    z = (z ^ (z >> 27)).wrapping_mul(0x94d0_49bb_1331_11eb);
    z ^ (z >> 31)
}

/// A uniform number in `[0, 1)` from `(key, interval, eye)`, counter-based (no state).
pub fn unit_draw(key: u64, interval: u64, eye: u64) -> f64 {
    let z = mix(key ^ mix(interval.wrapping_mul(2).wrapping_add(eye) ^ 0x9e37_79b9_7f4a_7c15));
    (z >> 11) as f64 * (1.0 / (1u64 << 53) as f64)
}

/// How one image axis is blurred.
#[derive(Debug, Clone, PartialEq)]
enum Axis {
    /// No blur.
    Identity,
    /// The sampled Gaussian `exp(-k^2 / (2 sigma^2))`, `|k| <= radius = ceil(5 sigma)`,
    /// normalised to sum 1 (the tail it leaves out is below `6e-7`). It reads
    /// `margin = ceil(3 sigma)` rendered pixels beyond the output; taps beyond those read the
    /// border pixel, as the recursive filter does.
    Direct {
        weights: Vec<f32>,
        radius: usize,
        margin: usize,
    },
    /// The fifth-order recursive Gaussian of van Vliet, Young and Verbeek (1998), in `f64`,
    /// run forwards and then backwards: `w[n] = b x[n] - sum_k a_k w[n-k]`, the same backwards
    /// on `w`. `margin = ceil(3 sigma)` rendered pixels, the border pixel replicated before
    /// them and for `pad` pixels beyond them for the backward pass to settle in.
    Recursive {
        b: f64,
        a: [f64; ORDER],
        margin: usize,
        pad: usize,
    },
}

/// Order of the recursive filter.
const ORDER: usize = 5;

/// The unscaled poles of van Vliet, Young and Verbeek's fifth-order filter (one real pole and
/// two complex pairs); the filter of a given sigma has the poles `d^(1/q)`.
const VYV_POLES: [(f64, f64); ORDER] = [
    (0.8643, 1.45389),
    (0.8643, -1.45389),
    (1.61433, 0.83134),
    (1.61433, -0.83134),
    (1.87504, 0.0),
];

/// The taps of the sampled Gaussian reach this many sigma.
const DIRECT_RADIUS_SIGMAS: f64 = 5.0;
/// The render margin on each side of a blurred axis, in sigma.
const MARGIN_SIGMAS: f64 = 3.0;

/// A complex number, for the poles.
#[derive(Debug, Clone, Copy)]
struct Complex(f64, f64);

impl Complex {
    fn add(self, o: Self) -> Self {
        Complex(self.0 + o.0, self.1 + o.1)
    }
    fn mul(self, o: Self) -> Self {
        Complex(self.0 * o.0 - self.1 * o.1, self.0 * o.1 + self.1 * o.0)
    }
    fn div(self, o: Self) -> Self {
        let n = o.0 * o.0 + o.1 * o.1;
        Complex(
            (self.0 * o.0 + self.1 * o.1) / n,
            (self.1 * o.0 - self.0 * o.1) / n,
        )
    }
    /// `self^e` for real `e` (principal branch) and `ln self`.
    fn pow_and_ln(self, e: f64) -> (Self, Self) {
        let (r, t) = (self.0.hypot(self.1), self.1.atan2(self.0));
        let m = r.powf(e);
        (
            Complex(m * (t * e).cos(), m * (t * e).sin()),
            Complex(r.ln(), t),
        )
    }
}

/// The poles `d^(1/q)` of the filter whose impulse response has variance `sigma^2`: `q` by
/// Newton's method on the impulse response's variance `var(q) = 2 sum_k z_k / (z_k - 1)^2`,
/// `z_k = d_k^(1/q)`, from `q = sigma / 2`.
fn vyv_poles(sigma: f64) -> [Complex; ORDER] {
    let one = Complex(1.0, 0.0);
    let mut q = 0.5 * sigma;
    for _ in 0..20 {
        let (mut var, mut dvar) = (0.0, 0.0);
        for &(re, im) in &VYV_POLES {
            let (z, ln_d) = Complex(re, im).pow_and_ln(1.0 / q);
            let zm1 = z.add(Complex(-1.0, 0.0));
            var += 2.0 * z.div(zm1.mul(zm1)).0;
            // d/dq [z / (z - 1)^2] = z (z + 1) ln d / (q^2 (z - 1)^3)
            let num = z.mul(z.add(one)).mul(ln_d);
            dvar += 2.0 * num.div(zm1.mul(zm1).mul(zm1)).0 / (q * q);
        }
        let step = (var - sigma * sigma) / dvar;
        q -= step;
        if step.abs() < 1e-12 * q {
            break;
        }
    }
    VYV_POLES.map(|(re, im)| Complex(re, im).pow_and_ln(1.0 / q).0)
}

impl Axis {
    fn new(sigma: f64) -> Self {
        if !effective(sigma) {
            return Axis::Identity;
        }
        let margin = (MARGIN_SIGMAS * sigma).ceil() as usize;
        if sigma < RECURSIVE_FROM_SIGMA_PX {
            let radius = (DIRECT_RADIUS_SIGMAS * sigma).ceil() as usize;
            let raw: Vec<f64> = (0..=2 * radius)
                .map(|i| {
                    let k = i as f64 - radius as f64;
                    (-k * k / (2.0 * sigma * sigma)).exp()
                })
                .collect();
            let sum: f64 = raw.iter().sum();
            return Axis::Direct {
                weights: raw.iter().map(|w| (w / sum) as f32).collect(),
                radius,
                margin,
            };
        }
        // prod_k (p_k - z^-1) / p_k = 1 + sum_j a_j z^-j, expanded with complex
        // coefficients (the imaginary parts cancel).
        let mut poly = [Complex(0.0, 0.0); ORDER + 1];
        poly[0] = Complex(1.0, 0.0);
        for (k, p) in vyv_poles(sigma).into_iter().enumerate() {
            let inv = Complex(1.0, 0.0).div(p);
            for j in (1..=k + 1).rev() {
                poly[j] = poly[j].add(Complex(-inv.0, -inv.1).mul(poly[j - 1]));
            }
        }
        let a: [f64; ORDER] = std::array::from_fn(|j| poly[j + 1].0);
        Axis::Recursive {
            b: 1.0 + a.iter().sum::<f64>(),
            a,
            margin,
            pad: margin,
        }
    }

    /// Pixels needed on each side of the output along this axis.
    fn margin(&self) -> usize {
        match self {
            Axis::Identity => 0,
            Axis::Direct { margin, .. } | Axis::Recursive { margin, .. } => *margin,
        }
    }

    /// Filters along the rows index of the row-major `src` (`rows_in` rows of `width`): output
    /// row `i` (of `rows_out = rows_in - 2 margin`) is the filtered value at source row
    /// `i + margin`, the first and last source rows replicated beyond the ends. `work` is
    /// resized on first use only.
    fn filter_rows(
        &self,
        src: &[f32],
        width: usize,
        rows_in: usize,
        out: &mut [f32],
        work: &mut Vec<f64>,
    ) {
        let margin = self.margin();
        let rows_out = rows_in - 2 * margin;
        let row = |i: usize| &src[i * width..(i + 1) * width];
        match self {
            Axis::Identity => out[..rows_out * width]
                .copy_from_slice(&src[margin * width..(margin + rows_out) * width]),
            Axis::Direct {
                weights, radius, ..
            } => {
                for (i, o) in out.chunks_exact_mut(width).take(rows_out).enumerate() {
                    o.fill(0.0);
                    let centre = i + margin;
                    for (k, &w) in weights.iter().enumerate() {
                        let s = row((centre + k).saturating_sub(*radius).min(rows_in - 1));
                        for (o, &s) in o.iter_mut().zip(s) {
                            *o += w * s;
                        }
                    }
                }
            }
            Axis::Recursive { b, a, pad, .. } => {
                let total = rows_in + pad;
                // Column strips of at most STRIP_COLUMNS: each column is filtered on its own, so
                // a strip gives the same bits as the whole width, and its work rows (forward
                // pass, then backward in place) stay in the core's cache.
                let strip = width.min(STRIP_COLUMNS);
                let len = (total + 2 * ORDER) * strip;
                if work.len() < len {
                    work.resize(len, 0.0);
                }
                for c0 in (0..width).step_by(strip) {
                    let cols = strip.min(width - c0);
                    let work = &mut work[..(total + 2 * ORDER) * cols];
                    recursive_strip(
                        (*b, a),
                        |n| &src[n.min(rows_in - 1) * width + c0..][..cols],
                        (total, margin, rows_out),
                        cols,
                        work,
                        |i, filtered| {
                            for (o, &v) in out[i * width + c0..][..cols].iter_mut().zip(filtered) {
                                *o = v as f32;
                            }
                        },
                    );
                }
            }
        }
    }
}

/// Columns of the recursive filter's work at a time ([`Axis::filter_rows`]): 64 columns of
/// `f64` over the ~460 rows of a 33-px blur of the 160-px view are 240 KB.
const STRIP_COLUMNS: usize = 64;

/// The recursive filter of `(b, a)` down `cols` columns: `row(n)` is source row `n` of them
/// (`n < total`, the replicated rows included), `(total, margin, rows_out)` the rows run, the
/// first output row's index and the outputs; `work` holds `total + 2 ORDER` rows of `cols`.
/// Rows 0..ORDER are the history before source row 0 (the steady state of a constant row 0),
/// ORDER..ORDER + total the forward pass, then ORDER rows of the backward pass's future (the
/// steady state of the last forward row); `emit(i, row)` takes output row `i`.
fn recursive_strip<'s>(
    (b, a): (f64, &[f64; ORDER]),
    row: impl Fn(usize) -> &'s [f32],
    (total, margin, rows_out): (usize, usize, usize),
    cols: usize,
    work: &mut [f64],
    mut emit: impl FnMut(usize, &[f64]),
) {
    for h in work[..ORDER * cols].chunks_exact_mut(cols) {
        for (h, &x) in h.iter_mut().zip(row(0)) {
            *h = f64::from(x);
        }
    }
    for n in 0..total {
        let x = row(n);
        let (done, rest) = work.split_at_mut((n + ORDER) * cols);
        let cur = &mut rest[..cols];
        let back = |k: usize| &done[(n + ORDER - k) * cols..][..cols];
        let (p1, p2, p3, p4, p5) = (back(1), back(2), back(3), back(4), back(5));
        for j in 0..cols {
            cur[j] = b * f64::from(x[j])
                - a[0] * p1[j]
                - a[1] * p2[j]
                - a[2] * p3[j]
                - a[3] * p4[j]
                - a[4] * p5[j];
        }
    }
    let (body, future) = work.split_at_mut((total + ORDER) * cols);
    let last = &body[(total + ORDER - 1) * cols..];
    for f in future.chunks_exact_mut(cols) {
        f.copy_from_slice(last);
    }
    // Backwards, in place: row n of the forward pass becomes row n of the output.
    for n in (margin..total).rev() {
        let h = n + ORDER;
        let (head, tail) = work.split_at_mut((h + 1) * cols);
        let cur = &mut head[h * cols..];
        let ahead = |k: usize| &tail[(k - 1) * cols..][..cols];
        let (f1, f2, f3, f4, f5) = (ahead(1), ahead(2), ahead(3), ahead(4), ahead(5));
        for j in 0..cols {
            cur[j] = b * cur[j]
                - a[0] * f1[j]
                - a[1] * f2[j]
                - a[2] * f3[j]
                - a[3] * f4[j]
                - a[4] * f5[j];
        }
    }
    for i in 0..rows_out {
        emit(i, &work[(margin + i + ORDER) * cols..][..cols]);
    }
}

/// `dst` (`cols x rows`) = the transpose of `src` (`rows x cols`, row-major).
fn transpose(src: &[f32], rows: usize, cols: usize, dst: &mut [f32]) {
    const B: usize = 16;
    for r0 in (0..rows).step_by(B) {
        for c0 in (0..cols).step_by(B) {
            for r in r0..(r0 + B).min(rows) {
                for c in c0..(c0 + B).min(cols) {
                    dst[c * rows + r] = src[r * cols + c];
                }
            }
        }
    }
}

/// A separable Gaussian blur of one eye's image: sigma along x and along y (px), each axis the
/// sampled Gaussian for small sigma or the recursive one of van Vliet, Young and Verbeek from
/// [`RECURSIVE_FROM_SIGMA_PX`] on. It blurs a render that extends [`GaussianBlur::margins`]
/// pixels beyond the output on each side, so the output's edges are the blur of the scene, not
/// of a border. Allocation-free after the first call with a given size.
#[derive(Debug, Clone)]
pub struct GaussianBlur {
    x: Axis,
    y: Axis,
    transposed: Vec<f32>,
    filtered: Vec<f32>,
    between: Vec<f32>,
    work: Vec<f64>,
}

impl GaussianBlur {
    /// The blur with standard deviations `sigma_x_px` and `sigma_y_px` (checked values:
    /// finite, `>= 0`); an axis below [`MIN_EFFECTIVE_SIGMA_PX`] does not blur.
    pub fn new(sigma_x_px: f64, sigma_y_px: f64) -> Self {
        Self {
            x: Axis::new(sigma_x_px),
            y: Axis::new(sigma_y_px),
            transposed: Vec::new(),
            filtered: Vec::new(),
            between: Vec::new(),
            work: Vec::new(),
        }
    }

    /// Whether it blurs at all.
    pub fn is_identity(&self) -> bool {
        self.x == Axis::Identity && self.y == Axis::Identity
    }

    /// The pixels the source needs beyond the output on each side, along x and along y.
    pub fn margins(&self) -> (usize, usize) {
        (self.x.margin(), self.y.margin())
    }

    /// Blurs `src`, `(width + 2 mx) x (height + 2 my)` row-major with `(mx, my)` the
    /// [`GaussianBlur::margins`], into `out`, `width x height`: the blurred centre.
    ///
    /// # Panics
    /// If a buffer is shorter than its size says (the world sizes them).
    pub fn apply(&mut self, src: &[f32], width: usize, height: usize, out: &mut [f32]) {
        let (mx, my) = self.margins();
        let (src_w, src_h) = (width + 2 * mx, height + 2 * my);
        let src = &src[..src_w * src_h];
        let out = &mut out[..width * height];
        // Along x: transpose, filter along what are then the rows, transpose back.
        let after_x: &[f32] = if self.x == Axis::Identity {
            src
        } else {
            grow(&mut self.transposed, src_w * src_h);
            transpose(src, src_h, src_w, &mut self.transposed);
            grow(&mut self.filtered, width * src_h);
            self.x.filter_rows(
                &self.transposed,
                src_h,
                src_w,
                &mut self.filtered,
                &mut self.work,
            );
            let target: &mut [f32] = if my == 0 {
                out
            } else {
                grow(&mut self.between, width * src_h);
                &mut self.between[..width * src_h]
            };
            transpose(&self.filtered[..width * src_h], width, src_h, target);
            if my == 0 {
                return;
            }
            &self.between[..width * src_h]
        };
        self.y
            .filter_rows(after_x, width, src_h, out, &mut self.work);
    }
}

fn grow(buffer: &mut Vec<f32>, len: usize) {
    if buffer.len() < len {
        buffer.resize(len, 0.0);
    }
}
