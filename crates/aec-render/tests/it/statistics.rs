//! Image statistics of the procedural textures against real photographs: the radially averaged
//! amplitude spectrum falls roughly as 1/f, and the man-made variant has the horizontal/vertical
//! bias of urban scenes.

use std::path::PathBuf;

use aec_render::{DeadLeavesParams, ImageLoader, Texture};

/// A complex number as (re, im).
type Complex = (f64, f64);

/// The discrete Fourier transform of `x` (any length), by recursive Cooley-Tukey decimation in
/// time over the smallest prime factor: O(n * sum of the prime factors). A test-only transform
/// (rustfft's planner, instantiated for the test alone, cost 20 s of compile time in CI).
fn dft(x: &[Complex]) -> Vec<Complex> {
    let n = x.len();
    if n <= 1 {
        return x.to_vec();
    }
    let p = (2..=n).find(|&p| n.is_multiple_of(p)).unwrap_or(n);
    let m = n / p;
    let subs: Vec<Vec<Complex>> = (0..p)
        .map(|r| dft(&x.iter().skip(r).step_by(p).copied().collect::<Vec<_>>()))
        .collect();
    let twiddles: Vec<Complex> = (0..n)
        .map(|j| {
            let angle = -2.0 * std::f64::consts::PI * j as f64 / n as f64;
            (angle.cos(), angle.sin())
        })
        .collect();
    (0..n)
        .map(|k| {
            subs.iter().enumerate().fold((0.0, 0.0), |acc, (r, sub)| {
                let (c, s) = twiddles[(r * k) % n];
                let (a, b) = sub[k % m];
                (acc.0 + a * c - b * s, acc.1 + a * s + b * c)
            })
        })
        .collect()
}

#[test]
fn the_test_transform_is_the_dft() {
    for n in [1, 2, 7, 12, 30] {
        let x: Vec<Complex> = (0..n)
            .map(|i| ((i as f64 * 0.7).sin(), (i as f64 * 1.3).cos()))
            .collect();
        let fast = dft(&x);
        for (k, &(re, im)) in fast.iter().enumerate() {
            let naive = x.iter().enumerate().fold((0.0, 0.0), |acc, (j, &(a, b))| {
                let angle = -2.0 * std::f64::consts::PI * (j * k) as f64 / n as f64;
                let (c, s) = (angle.cos(), angle.sin());
                (acc.0 + a * c - b * s, acc.1 + a * s + b * c)
            });
            assert!(
                (re - naive.0).abs() < 1e-9 && (im - naive.1).abs() < 1e-9,
                "n = {n}, k = {k}: {re}, {im} against {naive:?}"
            );
        }
    }
}

/// Log-log slope of the radially averaged amplitude spectrum of a square image over
/// `[0.02, 0.2]` cycles/pixel (mean removed, Hann window against edge leakage; least-squares
/// line through the per-radius log means).
fn amplitude_slope(n: usize, px: &[f32]) -> f64 {
    let mean = px.iter().map(|&v| v as f64).sum::<f64>() / px.len() as f64;
    let hann =
        |i: usize| 0.5 - 0.5 * (2.0 * std::f64::consts::PI * (i as f64 + 0.5) / n as f64).cos();
    let mut data: Vec<Complex> = (0..n * n)
        .map(|i| ((px[i] as f64 - mean) * hann(i % n) * hann(i / n), 0.0))
        .collect();
    for row in data.chunks_exact_mut(n) {
        let transformed = dft(row);
        row.copy_from_slice(&transformed);
    }
    for x in 0..n {
        let col: Vec<Complex> = (0..n).map(|y| data[y * n + x]).collect();
        for (y, v) in dft(&col).into_iter().enumerate() {
            data[y * n + x] = v;
        }
    }
    let mut sum = vec![0.0f64; n];
    let mut count = vec![0usize; n];
    for y in 0..n {
        let ky = if y <= n / 2 {
            y as f64
        } else {
            y as f64 - n as f64
        };
        for x in 0..n {
            let kx = if x <= n / 2 {
                x as f64
            } else {
                x as f64 - n as f64
            };
            let k = (kx * kx + ky * ky).sqrt().round() as usize;
            if k < n {
                sum[k] += data[y * n + x].0.hypot(data[y * n + x].1);
                count[k] += 1;
            }
        }
    }
    let (lo, hi) = (
        (0.02 * n as f64).ceil() as usize,
        (0.2 * n as f64).floor() as usize,
    );
    let pts: Vec<(f64, f64)> = (lo..=hi)
        .map(|k| ((k as f64 / n as f64).ln(), (sum[k] / count[k] as f64).ln()))
        .collect();
    let m = pts.len() as f64;
    let (sx, sy) = pts.iter().fold((0.0, 0.0), |a, p| (a.0 + p.0, a.1 + p.1));
    let (mx, my) = (sx / m, sy / m);
    let cov: f64 = pts.iter().map(|p| (p.0 - mx) * (p.1 - my)).sum();
    let var: f64 = pts.iter().map(|p| (p.0 - mx).powi(2)).sum();
    cov / var
}

/// Gradient energy within 10 degrees of the axes over that within 10 degrees of the diagonals.
fn axis_to_oblique_energy(t: &Texture) -> f64 {
    let (n, px) = (t.width(), t.pixels());
    let (mut axis, mut oblique) = (0.0, 0.0);
    for y in 1..n - 1 {
        for x in 1..n - 1 {
            let gx = (px[y * n + x + 1] - px[y * n + x - 1]) as f64;
            let gy = (px[(y + 1) * n + x] - px[(y - 1) * n + x]) as f64;
            let e = gx * gx + gy * gy;
            if e == 0.0 {
                continue;
            }
            let a = gy.atan2(gx).to_degrees().rem_euclid(90.0);
            if !(10.0..=80.0).contains(&a) {
                axis += e;
            } else if (35.0..=55.0).contains(&a) {
                oblique += e;
            }
        }
    }
    axis / oblique
}

fn kodak_dir() -> Option<PathBuf> {
    let p = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../../../shared/data/kodak-gray");
    if p.is_dir() {
        Some(p)
    } else {
        eprintln!("skipping: {} not found", p.display());
        None
    }
}

#[test]
fn dead_leaves_spectra_fall_as_one_over_f() {
    for (name, params) in [
        ("man-made", DeadLeavesParams::man_made()),
        ("natural", DeadLeavesParams::natural()),
    ] {
        for seed in 0..2 {
            let t = params.clone().seed(seed).generate().unwrap();
            let slope = amplitude_slope(t.width(), t.pixels());
            println!("dead-leaves {name} seed {seed}: amplitude slope {slope:.3}");
            assert!(
                (-1.4..=-0.6).contains(&slope),
                "{name} seed {seed}: slope {slope}"
            );
        }
    }
}

#[test]
fn man_made_textures_prefer_horizontal_and_vertical_edges() {
    let man_made = DeadLeavesParams::man_made().seed(5).generate().unwrap();
    let natural = DeadLeavesParams::natural().seed(5).generate().unwrap();
    let (m, n) = (
        axis_to_oblique_energy(&man_made),
        axis_to_oblique_energy(&natural),
    );
    println!("axis/oblique gradient energy: man-made {m:.2}, natural {n:.2}");
    assert!(m > 2.5, "man-made {m}");
    assert!(m > 3.0 * n, "man-made {m} vs natural {n}");
}

#[test]
fn kodak_reference_slopes() {
    let Some(dir) = kodak_dir() else { return };
    // Loaded as the agent would (512 px centre crop, rescaled to 600).
    let loader = ImageLoader::new(600).unwrap();
    let files = loader.list_folder(&dir).unwrap();
    let mut slopes = Vec::new();
    for f in files.iter().step_by(4) {
        let t = loader.load(f).unwrap();
        let s = amplitude_slope(t.width(), t.pixels());
        println!(
            "{}: amplitude slope {s:.3}",
            f.file_name().unwrap().to_string_lossy()
        );
        slopes.push(s);
    }
    let mean = slopes.iter().sum::<f64>() / slopes.len() as f64;
    println!("kodak mean slope over {} images: {mean:.3}", slopes.len());
    assert!((-1.6..=-0.7).contains(&mean), "mean {mean}");
}
