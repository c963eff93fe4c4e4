//! The AVX2 passes: the geometry pass 4 pixels per instruction in `f64` (two groups per step)
//! and the texture pass 8 pixels per instruction in `f32` (gathers). Both give the portable
//! passes' bits. Every function needs AVX2 at run time: [`super::Raster`] calls them only for
//! `Level::Avx2` on a CPU that has it.

use std::arch::x86_64::*;

use super::{Chunk, FastPlanes, MAX_FAST_PLANES, NONE};
use crate::surface::T_MIN;
use crate::texture::{Address, Level, Texture};

/// The portable geometry pass (the nearest plane hit of every pixel, its texture coordinates
/// and level of detail, `PlaneFrame::hit`), 4 pixels per AVX2 instruction in `f64`, two such
/// groups per step (the level of detail from the winner's footprint afterwards, 8 pixels at a
/// time), with the same operations in the same order (no fused multiply-add), hence the same
/// bits. Pixel `k` is `(x_start + k + 0.5, py)`; the chunk's length is a multiple of 8.
///
/// # Safety
/// The CPU must support AVX2.
#[target_feature(enable = "avx2")]
pub(super) unsafe fn geometry(planes: &FastPlanes<'_>, chunk: &mut Chunk) {
    let (x_start, py, n) = (chunk.x_start, chunk.py, chunk.len);
    let (planes, t_lower) = (planes.planes(), planes.t_lower());
    let (which, ts, us, vs, lods) = (
        &mut chunk.which[..n],
        &mut chunk.ts[..n],
        &mut chunk.us[..n],
        &mut chunk.vs[..n],
        &mut chunk.lods[..n],
    );
    assert!(n.is_multiple_of(8));
    let lanes = _mm256_setr_pd(0.0, 1.0, 2.0, 3.0);
    let half = _mm256_set1_pd(0.5);
    // The low 32 bits of each 64-bit mask lane of two masks, as one 8 x 32-bit mask.
    let narrow = _mm256_setr_epi32(0, 2, 4, 6, 0, 2, 4, 6);
    let to_ps_mask = |lo: __m256d, hi: __m256d| {
        let n = |m: __m256d| {
            _mm256_castsi256_si128(_mm256_permutevar8x32_epi32(_mm256_castpd_si256(m), narrow))
        };
        _mm256_castsi256_ps(_mm256_set_m128i(n(hi), n(lo)))
    };
    let to_ps =
        |lo: __m256d, hi: __m256d| _mm256_set_m128(_mm256_cvtpd_ps(hi), _mm256_cvtpd_ps(lo));
    // The row's constant terms `a0 + ay * py` of Q, S and T per plane (the same operations as
    // `PlaneFrame::hit`, once per row instead of once per pixel group).
    let mut rows = [[0.0f64; 3]; MAX_FAST_PLANES];
    for (r, p) in rows.iter_mut().zip(planes) {
        if let Some(p) = p {
            *r = [&p.q, &p.s, &p.t].map(|a| a.a0 + a.ay * py);
        }
    }
    // 8 pixels per step, as two groups of 4 lanes: the per-plane tests, branches and
    // broadcasts are shared by both.
    for g in (0..n).step_by(8) {
        let px = [g, g + 4].map(|h| {
            _mm256_add_pd(
                _mm256_add_pd(_mm256_set1_pd((x_start + h) as f64), lanes),
                half,
            )
        });
        let mut best = [_mm256_set1_pd(f64::INFINITY); 2];
        let mut wh = _mm256_set1_epi32(NONE as i32);
        let mut u8s = _mm256_setzero_ps();
        let mut v8s = _mm256_setzero_ps();
        let mut f8 = _mm256_setzero_ps();
        for (idx, ((p, &tl), row)) in planes.iter().zip(t_lower).zip(&rows).enumerate() {
            let Some(p) = p else { continue };
            // Every lane has a hit nearer than this plane can be: skip it (exact, see caller).
            let tlv = _mm256_set1_pd(tl);
            let near = _mm256_and_pd(
                _mm256_cmp_pd::<_CMP_LE_OQ>(best[0], tlv),
                _mm256_cmp_pd::<_CMP_LE_OQ>(best[1], tlv),
            );
            if _mm256_movemask_pd(near) == 0xf {
                continue;
            }
            let [q_row, s_row, t_row] = row.map(|r| _mm256_set1_pd(r));
            let [qx, sx, tx, h] = [p.q.ax, p.s.ax, p.t.ax, p.h].map(|c| _mm256_set1_pd(c));
            let [u0, u1, v0, v1] = p.bounds.map(|b| _mm256_set1_pd(b));
            let tmin = _mm256_set1_pd(T_MIN);
            let hit = |px: __m256d, best: __m256d| {
                let q = _mm256_add_pd(q_row, _mm256_mul_pd(qx, px));
                let inv = _mm256_div_pd(_mm256_set1_pd(1.0), q);
                let t = _mm256_mul_pd(h, inv);
                let u = _mm256_mul_pd(_mm256_add_pd(s_row, _mm256_mul_pd(sx, px)), inv);
                let v = _mm256_mul_pd(_mm256_add_pd(t_row, _mm256_mul_pd(tx, px)), inv);
                let ok = _mm256_and_pd(
                    _mm256_and_pd(
                        _mm256_cmp_pd::<_CMP_GT_OQ>(t, tmin),
                        _mm256_cmp_pd::<_CMP_LT_OQ>(t, best),
                    ),
                    _mm256_and_pd(
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(u, u0),
                            _mm256_cmp_pd::<_CMP_LE_OQ>(u, u1),
                        ),
                        _mm256_and_pd(
                            _mm256_cmp_pd::<_CMP_GE_OQ>(v, v0),
                            _mm256_cmp_pd::<_CMP_LE_OQ>(v, v1),
                        ),
                    ),
                );
                (ok, inv, t, u, v)
            };
            let (ok_a, inv_a, t_a, u_a, v_a) = hit(px[0], best[0]);
            let (ok_b, inv_b, t_b, u_b, v_b) = hit(px[1], best[1]);
            if _mm256_movemask_pd(_mm256_or_pd(ok_a, ok_b)) == 0 {
                continue;
            }
            let [sxw, qxw, txh, qxh, syw, qyw, tyh, qyh] = p.jac.map(|c| _mm256_set1_pd(c));
            let footprint = |inv: __m256d, u: __m256d, v: __m256d| {
                let d =
                    |a: __m256d, w: __m256d, qa: __m256d| _mm256_sub_pd(a, _mm256_mul_pd(w, qa));
                let (ux, vx) = (d(sxw, u, qxw), d(txh, v, qxh));
                let (uy, vy) = (d(syw, u, qyw), d(tyh, v, qyh));
                _mm256_mul_pd(
                    _mm256_max_pd(
                        _mm256_add_pd(_mm256_mul_pd(ux, ux), _mm256_mul_pd(vx, vx)),
                        _mm256_add_pd(_mm256_mul_pd(uy, uy), _mm256_mul_pd(vy, vy)),
                    ),
                    _mm256_mul_pd(inv, inv),
                )
            };
            // The level of detail is a function of the footprint as f32 only: keep the
            // winner's, take the log below.
            let f = to_ps(footprint(inv_a, u_a, v_a), footprint(inv_b, u_b, v_b));
            let ok8 = to_ps_mask(ok_a, ok_b);
            best = [
                _mm256_blendv_pd(best[0], t_a, ok_a),
                _mm256_blendv_pd(best[1], t_b, ok_b),
            ];
            wh = _mm256_castps_si256(_mm256_blendv_ps(
                _mm256_castsi256_ps(wh),
                _mm256_castsi256_ps(_mm256_set1_epi32(idx as i32)),
                ok8,
            ));
            u8s = _mm256_blendv_ps(u8s, to_ps(u_a, u_b), ok8);
            v8s = _mm256_blendv_ps(v8s, to_ps(v_a, v_b), ok8);
            f8 = _mm256_blendv_ps(f8, f, ok8);
        }
        // The plane indices (0..=255) as 8 bytes.
        let w16 = _mm_packus_epi32(
            _mm256_castsi256_si128(wh),
            _mm256_extracti128_si256::<1>(wh),
        );
        let w8 = _mm_packus_epi16(w16, w16);
        which[g..g + 8].copy_from_slice(&_mm_cvtsi128_si64(w8).to_le_bytes());
        let t8 = &mut ts[g..g + 8];
        // SAFETY: the slice has exactly the 8 lanes stored (unaligned stores).
        unsafe {
            _mm256_storeu_pd(t8.as_mut_ptr(), best[0]);
            _mm256_storeu_pd(t8.as_mut_ptr().add(4), best[1]);
        }
        store8(&mut us[g..g + 8], u8s);
        store8(&mut vs[g..g + 8], v8s);
        store8(&mut lods[g..g + 8], f8);
    }
    // lod_from_footprint_sq of the winners' footprints, 8 at a time: 0.5 * fast_log2(f) for
    // f > 1, else 0. A pass of its own, as with AVX-512: in the loop above, the polynomial's
    // chain of dependent operations lengthened each group's latency.
    let c = crate::texture::LOG2_POLY;
    for g in (0..n).step_by(8) {
        let f = load8(&lods[g..g + 8]);
        let bits = _mm256_castps_si256(f);
        let e = _mm256_cvtepi32_ps(_mm256_sub_epi32(
            _mm256_and_si256(_mm256_srli_epi32::<23>(bits), _mm256_set1_epi32(0xff)),
            _mm256_set1_epi32(127),
        ));
        let m = _mm256_castsi256_ps(_mm256_or_si256(
            _mm256_and_si256(bits, _mm256_set1_epi32(0x007f_ffff)),
            _mm256_set1_epi32(0x3f80_0000),
        ));
        let x = _mm256_sub_ps(m, _mm256_set1_ps(1.0));
        // t * (c0 + t * (c1 + t * (c2 + t * (c3 + t * c4)))), as in `fast_log2`.
        let step = |ci: f32, acc: __m256| _mm256_add_ps(_mm256_set1_ps(ci), _mm256_mul_ps(x, acc));
        let poly = step(
            c[0],
            step(c[1], step(c[2], step(c[3], _mm256_set1_ps(c[4])))),
        );
        let log = _mm256_add_ps(e, _mm256_mul_ps(x, poly));
        let lod = _mm256_and_ps(
            _mm256_mul_ps(_mm256_set1_ps(0.5), log),
            _mm256_cmp_ps::<_CMP_GT_OQ>(f, _mm256_set1_ps(1.0)),
        );
        store8(&mut lods[g..g + 8], lod);
    }
}

/// Trilinear sampling of 8 pixels at a time with AVX2 gathers: the same arithmetic, in the
/// same order, as [`Texture::sample_lod`] (no fused multiply-add), so the results are
/// bit-identical to the scalar sampler (tested).
///
/// For every group of 8 pixels of the chunk with at least one `which[k] == id`, samples
/// `texture` at `(us[k], vs[k])` with level of detail `lods[k]` and stores the result in
/// `vals[k]` for the pixels with `which[k] == id` (the others keep their value). The chunk's
/// length is a multiple of 8. Any input value is safe (NaN and out-of-range coordinates are
/// clamped).
///
/// # Safety
/// The CPU must support AVX2.
///
/// # Panics
/// If `texture` has no SIMD tables (its indices do not fit 32 bits).
#[target_feature(enable = "avx2")]
pub(super) unsafe fn sample(texture: &Texture, address: Address, id: u8, chunk: &mut Chunk) {
    let n = chunk.len;
    let (which, us, vs, lods, vals) = (
        &chunk.which[..n],
        &chunk.us[..n],
        &chunk.vs[..n],
        &chunk.lods[..n],
        &mut chunk.vals[..n],
    );
    assert!(n.is_multiple_of(8));
    let levels = texture.mip_levels();
    let top = _mm256_set1_epi32(levels.len() as i32 - 1);
    let w0 = _mm256_set1_epi32(levels[0].width as i32);
    let h0 = _mm256_set1_epi32(levels[0].height as i32);
    let idv = _mm256_set1_epi32(id as i32);
    // Checked because the gathers' safety relies on it (`Raster::new` checked it already).
    let table = &texture
        .simd_tables()
        .expect("the SIMD samplers need a texture with SIMD tables")
        .offset;
    // SAFETY: 32 readable entries; unaligned loads.
    let offsets: [__m256i; 4] =
        std::array::from_fn(|j| unsafe { _mm256_loadu_si256(table.as_ptr().add(8 * j).cast()) });
    for g in (0..n).step_by(8) {
        // which[g..g + 8] as i32 lanes.
        let wb = load8_u8(&which[g..g + 8]);
        let mask = _mm256_cmpeq_epi32(_mm256_cvtepu8_epi32(wb), idv);
        if _mm256_movemask_ps(_mm256_castsi256_ps(mask)) == 0 {
            continue;
        }
        let u = address_coord(load8(&us[g..g + 8]), address);
        let v = address_coord(load8(&vs[g..g + 8]), address);
        let lod = load8(&lods[g..g + 8]);
        // Scalar: lod NaN or <= 0 reads level 0 only; else k = min(floor(lod), top) and
        // the blend with level k + 1 unless k == top. A zero blend weight reproduces
        // "level k only" exactly (a + 0 * (b - a) = a).
        let pos = _mm256_cmp_ps::<_CMP_GT_OQ>(lod, _mm256_setzero_ps());
        let lod_c = _mm256_min_ps(lod, _mm256_set1_ps(1.0e4));
        let k = _mm256_and_si256(
            _mm256_min_epi32(_mm256_cvttps_epi32(lod_c), top),
            _mm256_castps_si256(pos),
        );
        let below_top = _mm256_cmpgt_epi32(top, k);
        let f = _mm256_and_ps(
            _mm256_sub_ps(lod, _mm256_cvtepi32_ps(k)),
            _mm256_and_ps(pos, _mm256_castsi256_ps(below_top)),
        );
        let k1 = _mm256_min_epi32(_mm256_add_epi32(k, _mm256_set1_epi32(1)), top);
        // The levels as broadcasts if all the plane's lanes have the same k (the other
        // lanes are not stored, and any level keeps their reads in bounds), else per lane.
        let k_first = _mm256_cvtsi256_si32(k);
        let same = _mm256_or_si256(
            _mm256_cmpeq_epi32(k, _mm256_set1_epi32(k_first)),
            _mm256_xor_si256(mask, _mm256_set1_epi32(-1)),
        );
        let (la, lb) = if _mm256_movemask_ps(_mm256_castsi256_ps(same)) == 0xff {
            // k_first is a level index (0 ..= top).
            let k = k_first as usize;
            (
                LevelLanes::broadcast(&levels[k]),
                LevelLanes::broadcast(&levels[(k + 1).min(levels.len() - 1)]),
            )
        } else {
            (
                LevelLanes::per_lane(&offsets, w0, h0, k),
                LevelLanes::per_lane(&offsets, w0, h0, k1),
            )
        };
        // SAFETY: AVX2 is enabled here; `la`, `lb` are levels of `texture`.
        let (a, b) = unsafe { (bilinear(texture, &la, u, v), bilinear(texture, &lb, u, v)) };
        let r = _mm256_add_ps(a, _mm256_mul_ps(f, _mm256_sub_ps(b, a)));
        let old = load8(&vals[g..g + 8]);
        let out = _mm256_blendv_ps(old, r, _mm256_castsi256_ps(mask));
        store8(&mut vals[g..g + 8], out);
    }
}

/// The 8 values of `s` (length 8).
#[target_feature(enable = "avx2")]
fn load8(s: &[f32]) -> __m256 {
    assert!(s.len() == 8);
    // SAFETY: 8 readable f32 (checked); unaligned load.
    unsafe { _mm256_loadu_ps(s.as_ptr()) }
}

/// Stores 8 values into `s` (length 8).
#[target_feature(enable = "avx2")]
fn store8(s: &mut [f32], x: __m256) {
    assert!(s.len() == 8);
    // SAFETY: 8 writable f32 (checked); unaligned store.
    unsafe { _mm256_storeu_ps(s.as_mut_ptr(), x) }
}

/// The 8 bytes of `s` (length 8) in the low half of a vector.
#[target_feature(enable = "avx2")]
fn load8_u8(s: &[u8]) -> __m128i {
    assert!(s.len() == 8);
    // SAFETY: 8 readable bytes (checked); unaligned load.
    unsafe { _mm_loadl_epi64(s.as_ptr().cast()) }
}

/// Scalar `address_coord`, lane-wise.
#[target_feature(enable = "avx2")]
fn address_coord(u: __m256, address: Address) -> __m256 {
    match address {
        Address::Clamp => u,
        Address::Mirror => {
            // max first: it maps NaN to -1e6 like the scalar `max`.
            let u = _mm256_min_ps(
                _mm256_max_ps(u, _mm256_set1_ps(-1.0e6)),
                _mm256_set1_ps(1.0e6),
            );
            let q = _mm256_mul_ps(_mm256_set1_ps(0.5), u);
            let t = _mm256_cvtepi32_ps(_mm256_cvttps_epi32(q));
            let gt = _mm256_cmp_ps::<_CMP_GT_OQ>(t, q);
            let fl = _mm256_blendv_ps(t, _mm256_sub_ps(t, _mm256_set1_ps(1.0)), gt);
            let m = _mm256_sub_ps(u, _mm256_mul_ps(_mm256_set1_ps(2.0), fl));
            let over = _mm256_cmp_ps::<_CMP_GT_OQ>(m, _mm256_set1_ps(1.0));
            _mm256_blendv_ps(m, _mm256_sub_ps(_mm256_set1_ps(2.0), m), over)
        }
    }
}

/// Entry `k` (per lane, `< 32`) of a 32-entry table held as 4 registers: a permute of
/// each, selected by bits 3 and 4 of `k` (instead of a gather, which AMD Zen 3 runs as
/// ~40 micro-ops).
#[target_feature(enable = "avx2")]
fn look_up(t: &[__m256i; 4], k: __m256i) -> __m256i {
    let pick = |a: __m256i, b: __m256i, sign: __m256i| {
        _mm256_castps_si256(_mm256_blendv_ps(
            _mm256_castsi256_ps(a),
            _mm256_castsi256_ps(b),
            _mm256_castsi256_ps(sign),
        ))
    };
    let bit3 = _mm256_slli_epi32::<28>(k);
    let lo = pick(
        _mm256_permutevar8x32_epi32(t[0], k),
        _mm256_permutevar8x32_epi32(t[1], k),
        bit3,
    );
    let hi = pick(
        _mm256_permutevar8x32_epi32(t[2], k),
        _mm256_permutevar8x32_epi32(t[3], k),
        bit3,
    );
    pick(lo, hi, _mm256_slli_epi32::<27>(k))
}

/// The constants of each lane's mip level, the values of the scalar `Level` fields.
#[derive(Clone, Copy)]
struct LevelLanes {
    offset: __m256i,
    width: __m256i,
    last_y: __m256i,
    width_f: __m256,
    height_f: __m256,
    last_xf: __m256,
    last_yf: __m256,
}

impl LevelLanes {
    /// Level `k` (per lane, a level index) of a texture whose level 0 is `w0 x h0`, with
    /// the level offsets `offsets`.
    #[target_feature(enable = "avx2")]
    fn per_lane(offsets: &[__m256i; 4], w0: __m256i, h0: __m256i, k: __m256i) -> Self {
        let one = _mm256_set1_epi32(1);
        let width = _mm256_max_epi32(_mm256_srlv_epi32(w0, k), one);
        let height = _mm256_max_epi32(_mm256_srlv_epi32(h0, k), one);
        let last_y = _mm256_sub_epi32(height, one);
        Self {
            offset: look_up(offsets, k),
            width,
            last_y,
            width_f: _mm256_cvtepi32_ps(width),
            height_f: _mm256_cvtepi32_ps(height),
            last_xf: _mm256_cvtepi32_ps(_mm256_sub_epi32(width, one)),
            last_yf: _mm256_cvtepi32_ps(last_y),
        }
    }

    /// One level in every lane (the common case: all pixels of a group on one level).
    #[target_feature(enable = "avx2")]
    fn broadcast(l: &Level) -> Self {
        // All below the data length, which fits an i32 (`LevelTables::new`).
        let i = |x: usize| _mm256_set1_epi32(x as i32);
        Self {
            offset: i(l.offset),
            width: i(l.width),
            last_y: i(l.last_y),
            width_f: _mm256_set1_ps(l.width_f),
            height_f: _mm256_set1_ps(l.height_f),
            last_xf: _mm256_set1_ps(l.last_xf),
            last_yf: _mm256_set1_ps(l.last_yf),
        }
    }
}

/// Scalar `bilinear`, lane-wise, on the levels `l` of `texture`.
///
/// # Safety
/// AVX2; `l` holds level constants of `texture`.
#[target_feature(enable = "avx2")]
unsafe fn bilinear(texture: &Texture, l: &LevelLanes, u: __m256, v: __m256) -> __m256 {
    let one = _mm256_set1_epi32(1);
    let half = _mm256_set1_ps(0.5);
    let zero = _mm256_setzero_ps();
    // max(x, 0) returns 0 for NaN x, like the scalar `max`.
    let x = _mm256_min_ps(
        _mm256_max_ps(_mm256_sub_ps(_mm256_mul_ps(u, l.width_f), half), zero),
        l.last_xf,
    );
    let y = _mm256_min_ps(
        _mm256_max_ps(_mm256_sub_ps(_mm256_mul_ps(v, l.height_f), half), zero),
        l.last_yf,
    );
    let x0 = _mm256_cvttps_epi32(x);
    let y0 = _mm256_cvttps_epi32(y);
    let fx = _mm256_sub_ps(x, _mm256_cvtepi32_ps(x0));
    let fy = _mm256_sub_ps(y, _mm256_cvtepi32_ps(y0));
    let y1 = _mm256_min_epi32(_mm256_add_epi32(y0, one), l.last_y);
    let r0 = _mm256_add_epi32(l.offset, _mm256_mullo_epi32(y0, l.width));
    let r1 = _mm256_add_epi32(l.offset, _mm256_mullo_epi32(y1, l.width));
    // Each texel with its right neighbour as one 64-bit element: two 4-element gathers
    // per row instead of two 8-element ones (the AVX-512 sampler's pairs; the same
    // argument for the right edge). The index lanes go in the order 0, 1, 4, 5 | 2, 3, 6,
    // 7, so that `shuffle_ps` of the two gathers gives the left and the right texels in
    // pixel order.
    let d = texture.texels_padded().as_ptr().cast::<f64>();
    // SAFETY: every index i = offset + y * w + x has x < w, y < h of level k, so i and
    // i + 1 lie inside `data` (`texels_padded`, which ends with a padding texel).
    let pairs = |row: __m256i| unsafe {
        let i = _mm256_permute4x64_epi64::<0b11_01_10_00>(_mm256_add_epi32(row, x0));
        let p = _mm256_castpd_ps(_mm256_i32gather_pd::<4>(d, _mm256_castsi256_si128(i)));
        let q = _mm256_castpd_ps(_mm256_i32gather_pd::<4>(
            d,
            _mm256_extracti128_si256::<1>(i),
        ));
        (
            _mm256_shuffle_ps::<0b10_00_10_00>(p, q),
            _mm256_shuffle_ps::<0b11_01_11_01>(p, q),
        )
    };
    let (a0, a1) = pairs(r0);
    let (b0, b1) = pairs(r1);
    let a = _mm256_add_ps(a0, _mm256_mul_ps(fx, _mm256_sub_ps(a1, a0)));
    let b = _mm256_add_ps(b0, _mm256_mul_ps(fx, _mm256_sub_ps(b1, b0)));
    _mm256_add_ps(a, _mm256_mul_ps(fy, _mm256_sub_ps(b, a)))
}
