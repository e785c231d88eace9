//! Small numeric kernels shared by the structure, the vortex lattice and the coupled system.

/// Σ a_i b_i over the common length of `a` and `b`, with four independent accumulators over
/// exact chunks of four (no bounds checks, vectorisable) and a fixed summation order, so that
/// every caller gets the same, reproducible result.
// always inlined: the exact beam's kernels call it from code compiled for AVX2 (pulp), where a
// call would run the baseline instructions
#[inline(always)]
pub(crate) fn dot(a: &[f64], b: &[f64]) -> f64 {
    let mut acc = [0.0f64; 4];
    let (ca, cb) = (a.chunks_exact(4), b.chunks_exact(4));
    let (ra, rb) = (ca.remainder(), cb.remainder());
    for (x, y) in ca.zip(cb) {
        for i in 0..4 {
            acc[i] += x[i] * y[i];
        }
    }
    let mut s = (acc[0] + acc[1]) + (acc[2] + acc[3]);
    for (x, y) in ra.iter().zip(rb) {
        s += x * y;
    }
    s
}

/// out_r = [`dot`](row r of a, x) for the rows of the row-major matrix a (out.len() rows of
/// x.len() columns), every row with [`dot`]'s accumulators and order (the same results to the
/// bit), four rows side by side so that their sums overlap.
#[inline(always)]
pub(crate) fn dot_rows(a: &[f64], x: &[f64], out: &mut [f64]) {
    dot_rows_into::<false>(a, x, out)
}

/// out_r −= [`dot`](row r of a, x): [`dot_rows`] subtracted from out.
#[inline(always)]
pub(crate) fn sub_dot_rows(a: &[f64], x: &[f64], out: &mut [f64]) {
    dot_rows_into::<true>(a, x, out)
}

#[inline(always)]
fn dot_rows_into<const SUBTRACT: bool>(a: &[f64], x: &[f64], out: &mut [f64]) {
    let put = |o: &mut f64, s: f64| {
        if SUBTRACT { *o -= s } else { *o = s }
    };
    let len = x.len();
    if len == 0 {
        out.iter_mut().for_each(|o| put(o, 0.0));
        return;
    }
    let rows = out.len();
    let a = &a[..rows * len];
    let mut blocks = a.chunks_exact(4 * len);
    let mut outs = out.chunks_exact_mut(4);
    for (block, out) in (&mut blocks).zip(&mut outs) {
        let r: [&[f64]; 4] = std::array::from_fn(|k| &block[k * len..(k + 1) * len]);
        let mut acc = [[0.0f64; 4]; 4];
        let chunks = len / 4;
        for c in 0..chunks {
            let xc = &x[4 * c..4 * c + 4];
            for k in 0..4 {
                let rc = &r[k][4 * c..4 * c + 4];
                for i in 0..4 {
                    acc[k][i] += rc[i] * xc[i];
                }
            }
        }
        for k in 0..4 {
            let mut s = (acc[k][0] + acc[k][1]) + (acc[k][2] + acc[k][3]);
            for (a, b) in r[k][4 * chunks..].iter().zip(&x[4 * chunks..]) {
                s += a * b;
            }
            put(&mut out[k], s);
        }
    }
    for (row, o) in blocks
        .remainder()
        .chunks_exact(len)
        .zip(outs.into_remainder())
    {
        put(o, dot(row, x));
    }
}

/// out = aᵀ x for the row-major matrix a (x.len() rows of out.len() columns): out = 0, then
/// out += x_r (row r) for r = 0, 1, … in order, so every caller sums an entry alike.
#[inline(always)]
pub(crate) fn transpose_rows(a: &[f64], x: &[f64], out: &mut [f64]) {
    out.fill(0.0);
    for (row, &xr) in a.chunks_exact(out.len().max(1)).zip(x) {
        for (o, &c) in out.iter_mut().zip(row) {
            *o += c * xr;
        }
    }
}

/// out_r = Σ_c a_rc x_c (or out_r −= … with `subtract`) for the rows of the row-major matrix a
/// (out.len() rows of x.len() columns), on the vectors of `arch`: four rows at a time sharing
/// the loads of x, fused multiply-adds.
pub(crate) fn matrix_rows_with(
    arch: pulp::Arch,
    a: &[f64],
    x: &[f64],
    out: &mut [f64],
    subtract: bool,
) {
    struct Op<'a>(&'a [f64], &'a [f64], &'a mut [f64], bool);
    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, simd: S) {
            matrix_rows(simd, self.0, self.1, self.2, self.3)
        }
    }
    arch.dispatch(Op(a, x, out, subtract));
}

/// [`matrix_rows_with`] inside code already dispatched for `simd`.
#[inline(always)]
pub(crate) fn matrix_rows<S: pulp::Simd>(
    simd: S,
    a: &[f64],
    x: &[f64],
    out: &mut [f64],
    subtract: bool,
) {
    let len = x.len();
    let rows = out.len();
    assert!(a.len() >= rows * len);
    let (xv, xt) = S::as_simd_f64s(x);
    let store = |o: &mut f64, v: f64| {
        if subtract { *o -= v } else { *o = v }
    };
    let mut r = 0;
    while r + 4 <= rows {
        let ra: [&[f64]; 4] = std::array::from_fn(|i| &a[(r + i) * len..(r + i + 1) * len]);
        let rv: [&[S::f64s]; 4] = std::array::from_fn(|i| S::as_simd_f64s(ra[i]).0);
        let mut acc = [simd.splat_f64s(0.0); 4];
        for (k, &xk) in xv.iter().enumerate() {
            for i in 0..4 {
                acc[i] = simd.mul_add_f64s(rv[i][k], xk, acc[i]);
            }
        }
        for i in 0..4 {
            let mut v = simd.reduce_sum_f64s(acc[i]);
            for (c, &xc) in xt.iter().enumerate() {
                v = ra[i][xv.len() * S::F64_LANES + c].mul_add(xc, v);
            }
            store(&mut out[r + i], v);
        }
        r += 4;
    }
    while r < rows {
        let row = &a[r * len..(r + 1) * len];
        let (rv, rt) = S::as_simd_f64s(row);
        let mut acc = simd.splat_f64s(0.0);
        for (&ak, &xk) in rv.iter().zip(xv) {
            acc = simd.mul_add_f64s(ak, xk, acc);
        }
        let mut v = simd.reduce_sum_f64s(acc);
        for (&ac, &xc) in rt.iter().zip(xt) {
            v = ac.mul_add(xc, v);
        }
        store(&mut out[r], v);
        r += 1;
    }
}

/// out[j]_r = Σ_c a_rc x[j]_c for two vectors x[0], x[1] in one pass over the rows of the
/// row-major matrix a (out[0].len() rows of x[0].len() columns): two rows at a time, each row
/// load shared by both products, fused multiply-adds.
#[inline(always)]
pub(crate) fn matrix_rows2<S: pulp::Simd>(
    simd: S,
    a: &[f64],
    x: [&[f64]; 2],
    out: [&mut [f64]; 2],
) {
    let len = x[0].len();
    let rows = out[0].len();
    assert!(a.len() >= rows * len && x[1].len() == len && out[1].len() == rows);
    let (x0v, x0t) = S::as_simd_f64s(x[0]);
    let (x1v, x1t) = S::as_simd_f64s(x[1]);
    let [out0, out1] = out;
    let mut blocks = a[..rows * len].chunks_exact((2 * len).max(1));
    let mut r = 0;
    for block in blocks.by_ref() {
        let (ra, rb) = block.split_at(len);
        let (av, at) = S::as_simd_f64s(ra);
        let (bv, bt) = S::as_simd_f64s(rb);
        let zero = simd.splat_f64s(0.0);
        let mut acc = [zero; 4];
        for (((&a, &b), &x0), &x1) in av.iter().zip(bv).zip(x0v).zip(x1v) {
            acc[0] = simd.mul_add_f64s(a, x0, acc[0]);
            acc[1] = simd.mul_add_f64s(a, x1, acc[1]);
            acc[2] = simd.mul_add_f64s(b, x0, acc[2]);
            acc[3] = simd.mul_add_f64s(b, x1, acc[3]);
        }
        let mut v = acc.map(|v| simd.reduce_sum_f64s(v));
        for (((&a, &b), &x0), &x1) in at.iter().zip(bt).zip(x0t).zip(x1t) {
            v[0] = a.mul_add(x0, v[0]);
            v[1] = a.mul_add(x1, v[1]);
            v[2] = b.mul_add(x0, v[2]);
            v[3] = b.mul_add(x1, v[3]);
        }
        out0[r] = v[0];
        out1[r] = v[1];
        out0[r + 1] = v[2];
        out1[r + 1] = v[3];
        r += 2;
    }
    if r < rows {
        let row = &a[r * len..(r + 1) * len];
        out0[r] = row
            .iter()
            .zip(x[0])
            .fold(0.0, |s, (&a, &x)| a.mul_add(x, s));
        out1[r] = row
            .iter()
            .zip(x[1])
            .fold(0.0, |s, (&a, &x)| a.mul_add(x, s));
    }
}

/// 2/π.
const FRAC_2_PI: f64 = std::f64::consts::FRAC_2_PI;
/// The first 33 bits of π/2 (j·PIO2_HI is exact for |j| < 2²⁰) and the rest of π/2.
const PIO2_HI: f64 = f64::from_bits(0x3FF9_21FB_5440_0000);
const PIO2_LO: f64 = f64::from_bits(0x3DD0_B461_1A62_6331);
/// 1.5·2⁵²: adding it rounds to an integer held in the low mantissa bits.
const ROUND_MAGIC: f64 = 6_755_399_441_055_744.0;
/// Largest |x| of the vector path; beyond it (and where the reduction cancels more than 16
/// bits) [`sin_cos_slice`] calls the C library.
const SIN_COS_FAST_LIMIT: f64 = 1.0e5;

/// sin and cos of every x (rad) into `sin` and `cos` (same lengths), branch-free and
/// vectorisable: x = jπ/2 + r with |r| ≤ π/4 as a double-double (Cody–Waite), then the
/// minimax polynomials of fdlibm's `__kernel_sin` / `__kernel_cos` with the reduction's tail,
/// and the quadrant j mod 4. Measured against the C library's sin and cos over |x| ≤ 10⁵ the
/// results differ by at most 1 ulp (the unit test `sin_cos_slice_matches_libm`). |x| > 10⁵,
/// non-finite x, and the rare x within 2⁻¹⁶|x| of a multiple of π/2 go to [`f64::sin_cos`].
///
/// Reference: K. C. Ng, "Argument reduction for huge arguments: good to the last bit" (1992),
/// and the fdlibm/FreeBSD msun sources `k_sin.c`, `k_cos.c`, `e_rem_pio2.c`.
// always inlined: the exact beam calls it from code compiled for AVX2 (pulp)
#[inline(always)]
pub(crate) fn sin_cos_slice(x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    let len = x.len().min(sin.len()).min(cos.len());
    let (x, sin, cos) = (&x[..len], &mut sin[..len], &mut cos[..len]);
    let mut slow = false;
    for k in 0..len {
        let (s, c, ok) = sin_cos_fast(x[k]);
        sin[k] = s;
        cos[k] = c;
        slow |= !ok;
    }
    if slow {
        for k in 0..len {
            if !sin_cos_fast(x[k]).2 {
                (sin[k], cos[k]) = x[k].sin_cos();
            }
        }
    }
}

/// [`sin_cos_slice`] compiled for the vector instruction set of `arch` (FMA where the CPU has
/// it: the reduction and the polynomials use fused multiply-adds, exactly rounded on every
/// instruction set).
pub(crate) fn sin_cos_slice_with(arch: pulp::Arch, x: &[f64], sin: &mut [f64], cos: &mut [f64]) {
    struct Op<'a>(&'a [f64], &'a mut [f64], &'a mut [f64]);
    impl pulp::WithSimd for Op<'_> {
        type Output = ();
        #[inline(always)]
        fn with_simd<S: pulp::Simd>(self, _: S) {
            sin_cos_slice(self.0, self.1, self.2)
        }
    }
    arch.dispatch(Op(x, sin, cos));
}

/// (sin x, cos x, valid): valid is false where the result must come from the C library.
#[inline(always)]
fn sin_cos_fast(x: f64) -> (f64, f64, bool) {
    let shifted = x.mul_add(FRAC_2_PI, ROUND_MAGIC);
    let j = shifted - ROUND_MAGIC;
    let quadrant = shifted.to_bits() & 3;
    // x − j·PIO2_HI is exact; y0 + y1 = x − j π/2 to about 2⁻⁸⁵ |j|
    let r = (-j).mul_add(PIO2_HI, x);
    let w = j * PIO2_LO;
    let y0 = r - w;
    let y1 = (r - y0) - w;
    // fdlibm's medium-argument test: fewer than 17 bits lost to cancellation
    let ex = (x.to_bits() >> 52) & 0x7ff;
    let ey = (y0.to_bits() >> 52) & 0x7ff;
    let valid = x.abs() <= SIN_COS_FAST_LIMIT && ex <= ey + 16;
    let s = kernel_sin(y0, y1);
    let c = kernel_cos(y0, y1);
    let swap = quadrant & 1 == 1;
    let (sv, cv) = if swap { (c, s) } else { (s, c) };
    // sin is negative in quadrants 2 and 3, cos in quadrants 1 and 2
    let sin_sign = (quadrant & 2) << 62;
    let cos_sign = ((quadrant + 1) & 2) << 62;
    (
        f64::from_bits(sv.to_bits() ^ sin_sign),
        f64::from_bits(cv.to_bits() ^ cos_sign),
        valid,
    )
}

/// sin(x + y) for |x| ≤ π/4, |y| ≤ ulp(x)/2 (fdlibm `__kernel_sin`, error < 1 ulp).
#[inline(always)]
#[allow(clippy::excessive_precision)] // fdlibm's constants as published
fn kernel_sin(x: f64, y: f64) -> f64 {
    const S1: f64 = -1.666_666_666_666_663_243_48e-1;
    const S2: f64 = 8.333_333_333_322_489_461_24e-3;
    const S3: f64 = -1.984_126_982_985_794_931_34e-4;
    const S4: f64 = 2.755_731_370_707_006_767_89e-6;
    const S5: f64 = -2.505_076_025_340_686_341_95e-8;
    const S6: f64 = 1.589_690_995_211_550_102_21e-10;
    let z = x * x;
    let v = z * x;
    let r = z.mul_add(z.mul_add(z.mul_add(z.mul_add(S6, S5), S4), S3), S2);
    x - ((z * (0.5 * y - v * r) - y) - v * S1)
}

/// cos(x + y) for |x| ≤ π/4, |y| ≤ ulp(x)/2 (fdlibm `__kernel_cos`, error < 1 ulp).
#[inline(always)]
#[allow(clippy::excessive_precision)] // fdlibm's constants as published
fn kernel_cos(x: f64, y: f64) -> f64 {
    const C1: f64 = 4.166_666_666_666_660_190_37e-2;
    const C2: f64 = -1.388_888_888_887_410_957_49e-3;
    const C3: f64 = 2.480_158_728_947_672_941_78e-5;
    const C4: f64 = -2.755_731_435_139_066_330_35e-7;
    const C5: f64 = 2.087_572_321_298_174_827_90e-9;
    const C6: f64 = -1.135_964_755_778_819_482_65e-11;
    let z = x * x;
    let w = z * z;
    let r = z * z.mul_add(z.mul_add(C3, C2), C1) + w * w * z.mul_add(z.mul_add(C6, C5), C4);
    let hz = 0.5 * z;
    let w = 1.0 - hz;
    w + (((1.0 - w) - hz) + (z * r - x * y))
}

#[cfg(test)]
mod tests {
    use super::*;

    /// |a − b| in units of the spacing of doubles at b.
    fn ulps(a: f64, b: f64) -> f64 {
        let spacing = f64::from_bits(b.abs().to_bits() + 1) - b.abs();
        (a - b).abs() / spacing.max(f64::MIN_POSITIVE)
    }

    #[test]
    fn dot_rows_is_dot_of_every_row_to_the_bit() {
        // 0..=9 rows (full blocks of four and the rest), lengths with and without a remainder
        for len in [0usize, 1, 3, 4, 7, 12, 35] {
            for rows in 0..=9 {
                let a: Vec<f64> = (0..rows * len)
                    .map(|k| ((k * 7919) % 1000) as f64 / 997.0 - 0.41)
                    .collect();
                let x: Vec<f64> = (0..len).map(|k| 1.0 / (k as f64 + 1.3)).collect();
                let mut out = vec![f64::NAN; rows];
                dot_rows(&a, &x, &mut out);
                let mut less: Vec<f64> = (0..rows).map(|r| 0.3 * r as f64 - 1.0).collect();
                sub_dot_rows(&a, &x, &mut less);
                for r in 0..rows {
                    let expected = dot(&a[r * len..(r + 1) * len], &x);
                    assert_eq!(out[r].to_bits(), expected.to_bits(), "len {len}, row {r}");
                    let start = 0.3 * r as f64 - 1.0;
                    assert_eq!(
                        less[r].to_bits(),
                        (start - expected).to_bits(),
                        "len {len}, row {r}"
                    );
                }
            }
        }
    }

    #[test]
    fn sin_cos_slice_matches_libm() {
        // dense on |x| ≤ 8, a pseudo-random spread up to 10⁵ (past it: libm), the neighbours
        // of multiples of π/2, and special values
        let mut x: Vec<f64> = (0..200_001)
            .map(|k| -8.0 + 16.0 * k as f64 / 200_000.0)
            .collect();
        let mut state = 0x9E37_79B9_7F4A_7C15u64;
        for _ in 0..200_000 {
            state ^= state << 13;
            state ^= state >> 7;
            state ^= state << 17;
            let u = (state >> 11) as f64 / (1u64 << 53) as f64;
            x.push((2.0 * u - 1.0) * 1.2e5);
        }
        for j in -2000..2000 {
            let c = j as f64 * std::f64::consts::FRAC_PI_2;
            let mut v = c;
            for _ in 0..4 {
                x.push(v);
                v = v.next_up();
            }
        }
        x.extend([0.0, -0.0, 1e-300, -1e-310, 1e5, -1e5, 3e5, 1e300]);
        let mut s = vec![0.0; x.len()];
        let mut c = vec![0.0; x.len()];
        sin_cos_slice_with(pulp::Arch::new(), &x, &mut s, &mut c);
        let mut worst = 0.0f64;
        for k in 0..x.len() {
            let (rs, rc) = x[k].sin_cos();
            worst = worst.max(ulps(s[k], rs)).max(ulps(c[k], rc));
        }
        assert!(worst <= 1.0, "largest difference from libm: {worst} ulp");
        for v in [f64::NAN, f64::INFINITY, f64::NEG_INFINITY] {
            let (mut s, mut c) = ([0.0], [0.0]);
            sin_cos_slice_with(pulp::Arch::new(), &[v], &mut s, &mut c);
            assert!(s[0].is_nan() && c[0].is_nan(), "{v}: {s:?} {c:?}");
        }
    }
}
