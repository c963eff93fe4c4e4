//! The AVX-512 passes (F, BW, VL, and AVX2): the geometry pass 8 pixels per instruction in
//! `f64` and the texture pass 16 pixels per instruction in `f32` (masked gathers and stores).
//! Both give the portable passes' bits. Every function needs those instruction sets at run
//! time: [`super::Raster`] calls them only for `Level::Avx512` on
//! a CPU that has them.

use std::arch::x86_64::*;

use super::{Affine, Chunk, FastPlanes, NONE};
use crate::surface::T_MIN;
use crate::texture::{Address, LevelTables, Texture};

/// [`super::avx2::geometry`] with AVX-512: 8 pixels per instruction in `f64` (the texture
/// coordinates and the winner's footprint kept in 8 `f32` lanes), then the level of detail
/// from the footprint 16 pixels at a time; the same operations in the same order as the
/// portable code (no fused multiply-add), hence its bits. Lane masks are `__mmask8` registers
/// instead of vector masks. The chunk's length is a multiple of 8.
///
/// # Safety
/// The CPU must support AVX-512 F, BW, VL and AVX2 (`Level::Avx512`).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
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
    let lanes = _mm512_setr_pd(0.0, 1.0, 2.0, 3.0, 4.0, 5.0, 6.0, 7.0);
    let half = _mm512_set1_pd(0.5);
    for g in (0..n).step_by(8) {
        let px = _mm512_add_pd(
            _mm512_add_pd(_mm512_set1_pd((x_start + g) as f64), lanes),
            half,
        );
        let mut best = _mm512_set1_pd(f64::INFINITY);
        let mut wh = _mm256_set1_epi32(NONE as i32);
        let mut u8s = _mm256_setzero_ps();
        let mut v8s = _mm256_setzero_ps();
        let mut f8 = _mm256_setzero_ps();
        for (idx, (p, &tl)) in planes.iter().zip(t_lower).enumerate() {
            let Some(p) = p else { continue };
            // Every lane has a hit nearer than this plane can be: skip it (exact, see caller).
            if _mm512_cmp_pd_mask::<_CMP_LE_OQ>(best, _mm512_set1_pd(tl)) == 0xff {
                continue;
            }
            let row = |a: &Affine| _mm512_set1_pd(a.a0 + a.ay * py);
            let q = _mm512_add_pd(row(&p.q), _mm512_mul_pd(_mm512_set1_pd(p.q.ax), px));
            let inv = _mm512_div_pd(_mm512_set1_pd(1.0), q);
            let t = _mm512_mul_pd(_mm512_set1_pd(p.h), inv);
            let u = _mm512_mul_pd(
                _mm512_add_pd(row(&p.s), _mm512_mul_pd(_mm512_set1_pd(p.s.ax), px)),
                inv,
            );
            let v = _mm512_mul_pd(
                _mm512_add_pd(row(&p.t), _mm512_mul_pd(_mm512_set1_pd(p.t.ax), px)),
                inv,
            );
            let [u0, u1, v0, v1] = p.bounds.map(|b| _mm512_set1_pd(b));
            let ok = _mm512_cmp_pd_mask::<_CMP_GT_OQ>(t, _mm512_set1_pd(T_MIN));
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_LT_OQ>(ok, t, best);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(ok, u, u0);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_LE_OQ>(ok, u, u1);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_GE_OQ>(ok, v, v0);
            let ok = _mm512_mask_cmp_pd_mask::<_CMP_LE_OQ>(ok, v, v1);
            if ok == 0 {
                continue;
            }
            let [sxw, qxw, txh, qxh, syw, qyw, tyh, qyh] = p.jac;
            let d = |a: f64, w: __m512d, qa: f64| {
                _mm512_sub_pd(_mm512_set1_pd(a), _mm512_mul_pd(w, _mm512_set1_pd(qa)))
            };
            let (ux, vx) = (d(sxw, u, qxw), d(txh, v, qxh));
            let (uy, vy) = (d(syw, u, qyw), d(tyh, v, qyh));
            let fp2 = _mm512_mul_pd(
                _mm512_max_pd(
                    _mm512_add_pd(_mm512_mul_pd(ux, ux), _mm512_mul_pd(vx, vx)),
                    _mm512_add_pd(_mm512_mul_pd(uy, uy), _mm512_mul_pd(vy, vy)),
                ),
                _mm512_mul_pd(inv, inv),
            );
            // The level of detail is a function of the footprint as f32 only: keep the
            // winner's, take the log below.
            let f = _mm512_cvtpd_ps(fp2);
            best = _mm512_mask_blend_pd(ok, best, t);
            wh = _mm256_mask_blend_epi32(ok, wh, _mm256_set1_epi32(idx as i32));
            u8s = _mm256_mask_blend_ps(ok, u8s, _mm512_cvtpd_ps(u));
            v8s = _mm256_mask_blend_ps(ok, v8s, _mm512_cvtpd_ps(v));
            f8 = _mm256_mask_blend_ps(ok, f8, f);
        }
        // The plane indices (0..=255) as 8 bytes.
        let w8 = _mm256_cvtepi32_epi8(wh);
        let (w8s, t8, u8o, v8o, l8o) = (
            &mut which[g..g + 8],
            &mut ts[g..g + 8],
            &mut us[g..g + 8],
            &mut vs[g..g + 8],
            &mut lods[g..g + 8],
        );
        // SAFETY: each slice has exactly the 8 lanes stored (unaligned stores).
        unsafe {
            _mm_storel_epi64(w8s.as_mut_ptr().cast(), w8);
            _mm512_storeu_pd(t8.as_mut_ptr(), best);
            _mm256_storeu_ps(u8o.as_mut_ptr(), u8s);
            _mm256_storeu_ps(v8o.as_mut_ptr(), v8s);
            _mm256_storeu_ps(l8o.as_mut_ptr(), f8);
        }
    }
    // lod_from_footprint_sq of the winners' footprints, 16 at a time: 0.5 * fast_log2(f) for
    // f > 1, else 0. A pass of its own: in the loop above, the polynomial's chain of dependent
    // operations lengthened each group's latency, which bounded the speed.
    let c = crate::texture::LOG2_POLY;
    for g in (0..n).step_by(16) {
        let lanes: __mmask16 = if n - g >= 16 { 0xffff } else { 0x00ff };
        // SAFETY: the lanes of `lanes` are in bounds (g + 8 <= n, or g + 16 <= n); masked lanes
        // are not accessed.
        let f = unsafe { _mm512_maskz_loadu_ps(lanes, lods.as_ptr().add(g)) };
        let bits = _mm512_castps_si512(f);
        let e = _mm512_cvtepi32_ps(_mm512_sub_epi32(
            _mm512_and_si512(_mm512_srli_epi32::<23>(bits), _mm512_set1_epi32(0xff)),
            _mm512_set1_epi32(127),
        ));
        let m = _mm512_castsi512_ps(_mm512_or_si512(
            _mm512_and_si512(bits, _mm512_set1_epi32(0x007f_ffff)),
            _mm512_set1_epi32(0x3f80_0000),
        ));
        let x = _mm512_sub_ps(m, _mm512_set1_ps(1.0));
        // t * (c0 + t * (c1 + t * (c2 + t * (c3 + t * c4)))), as in `fast_log2`.
        let step = |ci: f32, acc: __m512| _mm512_add_ps(_mm512_set1_ps(ci), _mm512_mul_ps(x, acc));
        let poly = step(
            c[0],
            step(c[1], step(c[2], step(c[3], _mm512_set1_ps(c[4])))),
        );
        let log = _mm512_add_ps(e, _mm512_mul_ps(x, poly));
        let above_one = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(f, _mm512_set1_ps(1.0));
        let lod = _mm512_maskz_mul_ps(above_one, _mm512_set1_ps(0.5), log);
        // SAFETY: as for the load.
        unsafe { _mm512_mask_storeu_ps(lods.as_mut_ptr().add(g), lanes, lod) };
    }
}

/// Trilinear sampling of 16 pixels at a time with AVX-512: the AVX2 sampler's arithmetic
/// lane for lane (same operations, same order, no fused multiply-add), hence the scalar
/// sampler's bits (tested). Differences that change no value: the per-level offsets come from
/// a register table (`vpermt2d`) instead of a gather, only the lanes of the plane are gathered
/// and stored (write masks), and a last group of 8 pixels runs with the upper half masked off.
///
/// [`super::avx2::sample`] (same contract and results), 16 pixels at a time.
///
/// # Safety
/// The CPU must support AVX-512 F, BW, VL and AVX2 (`Level::Avx512`).
///
/// # Panics
/// If `texture` has no SIMD tables (its indices do not fit 32 bits).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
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
    // Checked because the gathers' safety relies on it (`Raster::new` checked it already).
    let tables = texture
        .simd_tables()
        .expect("the SIMD samplers need a texture with SIMD tables");
    let levels = Tables::load(tables);
    let top = _mm512_set1_epi32(texture.mip_levels().len() as i32 - 1);
    let idv = _mm_set1_epi8(id as i8);
    for g in (0..n).step_by(16) {
        let lanes: __mmask16 = if n - g >= 16 { 0xffff } else { 0x00ff };
        // SAFETY: the lanes of `lanes` are in bounds (g + 8 <= n, or g + 16 <= n); masked
        // lanes are not accessed. Unaligned, masked loads.
        let (wb, u, v, lod) = unsafe {
            (
                _mm_maskz_loadu_epi8(lanes, which.as_ptr().add(g).cast()),
                _mm512_maskz_loadu_ps(lanes, us.as_ptr().add(g)),
                _mm512_maskz_loadu_ps(lanes, vs.as_ptr().add(g)),
                _mm512_maskz_loadu_ps(lanes, lods.as_ptr().add(g)),
            )
        };
        let mask = _mm_mask_cmpeq_epi8_mask(lanes, wb, idv);
        if mask == 0 {
            continue;
        }
        let u = address_coord(u, address);
        let v = address_coord(v, address);
        let pos = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(lod, _mm512_setzero_ps());
        let lod_c = _mm512_min_ps(lod, _mm512_set1_ps(1.0e4));
        let k = _mm512_maskz_min_epi32(pos, _mm512_cvttps_epi32(lod_c), top);
        let below_top = _mm512_cmpgt_epi32_mask(top, k);
        let f = _mm512_maskz_sub_ps(pos & below_top, lod, _mm512_cvtepi32_ps(k));
        let k1 = _mm512_min_epi32(_mm512_add_epi32(k, _mm512_set1_epi32(1)), top);
        // SAFETY: AVX-512 is enabled here; every k, k1 is a level index.
        let (a, b) = unsafe {
            (
                bilinear(texture, &levels, mask, k, u, v),
                bilinear(texture, &levels, mask, k1, u, v),
            )
        };
        let r = _mm512_add_ps(a, _mm512_mul_ps(f, _mm512_sub_ps(b, a)));
        // SAFETY: the lanes of `mask` are within `lanes`, in bounds; masked store.
        unsafe { _mm512_mask_storeu_ps(vals.as_mut_ptr().add(g), mask, r) };
    }
}

/// [`LevelTables`] in registers: each table as its two 16-lane halves.
struct Tables {
    offset: [__m512i; 2],
    width: [__m512i; 2],
    width_f: [__m512; 2],
    height_f: [__m512; 2],
    last_xf: [__m512; 2],
    last_y: [__m512i; 2],
    last_yf: [__m512; 2],
}

impl Tables {
    #[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
    fn load(t: &LevelTables) -> Self {
        // SAFETY: each table has 32 readable entries; unaligned loads.
        let i = |a: &[i32; 32]| unsafe {
            [
                _mm512_loadu_si512(a.as_ptr().cast()),
                _mm512_loadu_si512(a.as_ptr().add(16).cast()),
            ]
        };
        // SAFETY: as above.
        let f = |a: &[f32; 32]| unsafe {
            [
                _mm512_loadu_ps(a.as_ptr()),
                _mm512_loadu_ps(a.as_ptr().add(16)),
            ]
        };
        Self {
            offset: i(&t.offset),
            width: i(&t.width),
            width_f: f(&t.width_f),
            height_f: f(&t.height_f),
            last_xf: f(&t.last_xf),
            last_y: i(&t.last_y),
            last_yf: f(&t.last_yf),
        }
    }
}

/// Entry `k` (per lane, `< 32`) of a 32-entry table.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
fn look_up_i(t: &[__m512i; 2], k: __m512i) -> __m512i {
    _mm512_permutex2var_epi32(t[0], k, t[1])
}

/// Entry `k` (per lane, `< 32`) of a 32-entry table.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
fn look_up_f(t: &[__m512; 2], k: __m512i) -> __m512 {
    _mm512_permutex2var_ps(t[0], k, t[1])
}

/// Scalar `address_coord`, lane-wise (as the AVX2 one).
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
fn address_coord(u: __m512, address: Address) -> __m512 {
    match address {
        Address::Clamp => u,
        Address::Mirror => {
            // max first: it maps NaN to -1e6 like the scalar `max`.
            let u = _mm512_min_ps(
                _mm512_max_ps(u, _mm512_set1_ps(-1.0e6)),
                _mm512_set1_ps(1.0e6),
            );
            let q = _mm512_mul_ps(_mm512_set1_ps(0.5), u);
            let t = _mm512_cvtepi32_ps(_mm512_cvttps_epi32(q));
            let gt = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(t, q);
            let fl = _mm512_mask_sub_ps(t, gt, t, _mm512_set1_ps(1.0));
            let m = _mm512_sub_ps(u, _mm512_mul_ps(_mm512_set1_ps(2.0), fl));
            let over = _mm512_cmp_ps_mask::<_CMP_GT_OQ>(m, _mm512_set1_ps(1.0));
            _mm512_mask_sub_ps(m, over, _mm512_set1_ps(2.0), m)
        }
    }
}

/// Scalar `bilinear` on level `k` (per lane) of `texture`, for the lanes of `mask` (the
/// others read 0). The level's sizes come from `levels` (the same values as the scalar
/// `Level` fields, so the same arithmetic).
///
/// # Safety
/// AVX-512 (F, BW, VL); `levels` holds `texture`'s tables and every `k` of `mask` is a
/// level index.
#[target_feature(enable = "avx512f,avx512bw,avx512vl,avx2")]
unsafe fn bilinear(
    texture: &Texture,
    levels: &Tables,
    mask: __mmask16,
    k: __m512i,
    u: __m512,
    v: __m512,
) -> __m512 {
    let one = _mm512_set1_epi32(1);
    let w = look_up_i(&levels.width, k);
    let last_y = look_up_i(&levels.last_y, k);
    let half = _mm512_set1_ps(0.5);
    let zero = _mm512_setzero_ps();
    // max(x, 0) returns 0 for NaN x, like the scalar `max`.
    let x = _mm512_min_ps(
        _mm512_max_ps(
            _mm512_sub_ps(_mm512_mul_ps(u, look_up_f(&levels.width_f, k)), half),
            zero,
        ),
        look_up_f(&levels.last_xf, k),
    );
    let y = _mm512_min_ps(
        _mm512_max_ps(
            _mm512_sub_ps(_mm512_mul_ps(v, look_up_f(&levels.height_f, k)), half),
            zero,
        ),
        look_up_f(&levels.last_yf, k),
    );
    let x0 = _mm512_cvttps_epi32(x);
    let y0 = _mm512_cvttps_epi32(y);
    let fx = _mm512_sub_ps(x, _mm512_cvtepi32_ps(x0));
    let fy = _mm512_sub_ps(y, _mm512_cvtepi32_ps(y0));
    let y1 = _mm512_min_epi32(_mm512_add_epi32(y0, one), last_y);
    let off = look_up_i(&levels.offset, k);
    let r0 = _mm512_add_epi32(off, _mm512_mullo_epi32(y0, w));
    let r1 = _mm512_add_epi32(off, _mm512_mullo_epi32(y1, w));
    // Each texel with its right neighbour, as one 64-bit gather per 8 lanes (half the
    // loads of four 32-bit gathers). At the right edge (x0 = last_x) the scalar code reads
    // x1 = x0 and this reads the next texel instead, which changes no bit: there x = x0
    // exactly, so fx = 0, and a0 + 0 * (a1 - a0) is a0 + (+-0), the bits of the scalar
    // a0 + 0 * 0 for every finite texel value (texels lie in [0, 1]; for a0 = -0 both give
    // +0).
    let d = texture.texels_padded().as_ptr();
    let lo = mask as __mmask8;
    let hi = (mask >> 8) as __mmask8;
    let even = _mm512_setr_epi32(0, 2, 4, 6, 8, 10, 12, 14, 16, 18, 20, 22, 24, 26, 28, 30);
    let odd = _mm512_add_epi32(even, one);
    // SAFETY: for the lanes of `mask`, every index i = offset + y * w + x has x < w, y < h
    // of level k, so i and i + 1 lie inside `data` (`texels_padded`, which ends with a padding
    // texel); the other lanes are not read.
    let pairs = |row: __m512i| unsafe {
        let i = _mm512_add_epi32(row, x0);
        let p_lo = _mm512_castsi512_ps(_mm512_mask_i32gather_epi64::<4>(
            _mm512_setzero_si512(),
            lo,
            _mm512_castsi512_si256(i),
            d.cast(),
        ));
        let p_hi = _mm512_castsi512_ps(_mm512_mask_i32gather_epi64::<4>(
            _mm512_setzero_si512(),
            hi,
            _mm512_extracti64x4_epi64::<1>(i),
            d.cast(),
        ));
        let left = _mm512_permutex2var_ps(p_lo, even, p_hi);
        let right = _mm512_permutex2var_ps(p_lo, odd, p_hi);
        (left, right)
    };
    let (a0, a1) = pairs(r0);
    let (b0, b1) = pairs(r1);
    let a = _mm512_add_ps(a0, _mm512_mul_ps(fx, _mm512_sub_ps(a1, a0)));
    let b = _mm512_add_ps(b0, _mm512_mul_ps(fx, _mm512_sub_ps(b1, b0)));
    _mm512_add_ps(a, _mm512_mul_ps(fy, _mm512_sub_ps(b, a)))
}
