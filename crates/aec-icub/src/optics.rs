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
/// Below this standard deviation (px) an axis does not blur: the neighbour weight
/// `exp(-1 / (2 sigma^2))` is then below `2^-24` of the centre weight, under `f32` resolution
/// (so the paper's "normal" 0.1 px is exactly 0).
pub const MIN_EFFECTIVE_SIGMA_PX: f64 = 0.1733;
/// From this standard deviation (px) on, an axis blurs with the recursive Gaussian of Young and
/// van Vliet (1995), whose cost per pixel does not depend on sigma; below it with the sampled
/// Gaussian, truncated at `ceil(3 sigma)` px and normalised.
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

    fn check(&self, eye: &'static str, alternating: bool) -> Result<(), IcubParamsError> {
        let name = |key: &'static str| -> &'static str {
            match (eye, key) {
                ("left", "x") => "optics.left.blur_sigma_x_px",
                ("left", "y") => "optics.left.blur_sigma_y_px",
                ("left", "p") => "optics.left.blur_probability",
                ("left", "in") => "optics.left.inward_deg",
                ("left", "up") => "optics.left.upward_deg",
                ("left", "m") => "optics.left.magnification",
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

    /// Whether any eye blurs, deviates or is magnified.
    pub fn is_active(&self) -> bool {
        [&self.left, &self.right]
            .iter()
            .any(|e| e.blurs() || e.deviates_or_magnifies())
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
    /// `[-30, 30]` deg, a magnification outside `[0.5, 2]`, or anything not finite.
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
    /// The sampled Gaussian `exp(-k^2 / (2 sigma^2))`, `|k| <= radius = ceil(3 sigma)`,
    /// normalised to sum 1.
    Direct { weights: Vec<f32>, radius: usize },
    /// Young and van Vliet's (1995) third-order recursive Gaussian, run forwards and
    /// backwards: `w[n] = b x[n] + a1 w[n-1] + a2 w[n-2] + a3 w[n-3]`, then the same backwards
    /// on `w`. `margin = ceil(3 sigma)` rendered pixels, and `pad` replicated ones beyond them
    /// for the backward pass to settle in.
    Recursive {
        b: f32,
        a: [f32; 3],
        margin: usize,
        pad: usize,
    },
}

impl Axis {
    fn new(sigma: f64) -> Self {
        if !effective(sigma) {
            return Axis::Identity;
        }
        if sigma < RECURSIVE_FROM_SIGMA_PX {
            let radius = (3.0 * sigma).ceil() as usize;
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
            };
        }
        let q = 0.98711 * sigma - 0.96330;
        let (q2, q3) = (q * q, q * q * q);
        let b0 = 1.57825 + 2.44413 * q + 1.4281 * q2 + 0.422205 * q3;
        let b1 = 2.44413 * q + 2.85619 * q2 + 1.26661 * q3;
        let b2 = -(1.4281 * q2 + 1.26661 * q3);
        let b3 = 0.422205 * q3;
        let a = [b1 / b0, b2 / b0, b3 / b0];
        let margin = (3.0 * sigma).ceil() as usize;
        Axis::Recursive {
            b: (1.0 - (a[0] + a[1] + a[2])) as f32,
            a: a.map(|v| v as f32),
            margin,
            pad: margin,
        }
    }

    /// Pixels needed on each side of the output along this axis.
    fn margin(&self) -> usize {
        match self {
            Axis::Identity => 0,
            Axis::Direct { radius, .. } => *radius,
            Axis::Recursive { margin, .. } => *margin,
        }
    }

    /// Filters along the rows index of the row-major `src` (`rows_in` rows of `width`): output
    /// row `i` (of `rows_out = rows_in - 2 margin`) is the filtered value at source row
    /// `i + margin`. `work` is resized on first use only.
    fn filter_rows(
        &self,
        src: &[f32],
        width: usize,
        rows_in: usize,
        out: &mut [f32],
        work: &mut Vec<f32>,
    ) {
        let margin = self.margin();
        let rows_out = rows_in - 2 * margin;
        let row = |i: usize| &src[i * width..(i + 1) * width];
        match self {
            Axis::Identity => out[..rows_out * width]
                .copy_from_slice(&src[margin * width..(margin + rows_out) * width]),
            Axis::Direct { weights, radius } => {
                for (i, o) in out.chunks_exact_mut(width).take(rows_out).enumerate() {
                    o.fill(0.0);
                    for (k, &w) in weights.iter().enumerate() {
                        let s = row(i + margin - radius + k);
                        for (o, &s) in o.iter_mut().zip(s) {
                            *o += w * s;
                        }
                    }
                }
            }
            Axis::Recursive { b, a, pad, .. } => {
                let (b, [a1, a2, a3]) = (*b, *a);
                let total = rows_in + pad;
                // Rows 0..total: the forward pass; rows total..total + 3: the future of the
                // backward pass, the steady state of the last forward row.
                grow(work, (total + 3) * width);
                let work = &mut work[..(total + 3) * width];
                // Forwards, the history before row 0 the steady state of a constant row 0.
                let first = row(0);
                for n in 0..total {
                    let x = row(n.min(rows_in - 1));
                    let (done, rest) = work.split_at_mut(n * width);
                    let back = |k: usize| {
                        if n >= k {
                            &done[(n - k) * width..(n - k + 1) * width]
                        } else {
                            first
                        }
                    };
                    let (p1, p2, p3) = (back(1), back(2), back(3));
                    let cur = &mut rest[..width];
                    for ((((c, &x), &p1), &p2), &p3) in
                        cur.iter_mut().zip(x).zip(p1).zip(p2).zip(p3)
                    {
                        *c = b * x + a1 * p1 + a2 * p2 + a3 * p3;
                    }
                }
                let (body, future) = work.split_at_mut(total * width);
                for f in future.chunks_exact_mut(width) {
                    f.copy_from_slice(&body[(total - 1) * width..]);
                }
                // Backwards, in place.
                for n in (margin..total).rev() {
                    let (head, tail) = work.split_at_mut((n + 1) * width);
                    let cur = &mut head[n * width..];
                    let (f1, rest) = tail.split_at(width);
                    let (f2, rest) = rest.split_at(width);
                    let f3 = &rest[..width];
                    for (((c, &f1), &f2), &f3) in cur.iter_mut().zip(f1).zip(f2).zip(f3) {
                        *c = b * *c + a1 * f1 + a2 * f2 + a3 * f3;
                    }
                }
                out[..rows_out * width]
                    .copy_from_slice(&work[margin * width..(margin + rows_out) * width]);
            }
        }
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
/// sampled Gaussian for small sigma or the recursive one of Young and van Vliet from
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
    work: Vec<f32>,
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
