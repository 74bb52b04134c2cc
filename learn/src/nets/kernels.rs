//! The arithmetic inside the fused CPU ops (`fused.rs`, COREQA's kernels), on plain slices:
//!
//! - matrix products: the GRU recurrence multiplies a few rows by `W_hh` at every time step,
//!   and going through a candle `Tensor` there (allocate, copy in, product, copy out) cost
//!   several times the arithmetic. Products wrap the `gemm` crate (the kernels candle-core
//!   itself calls) behind a bounds-checked, safe signature, with an AXPY loop for a few rows;
//! - `exp`, `sigmoid` and `tanh` that the compiler vectorises (libm's `expf` is a call per
//!   value, and the gates' transcendentals were most of the recurrence's time), within 2e-7
//!   of `f32::exp` relative, tested against it;
//! - the row reductions of a softmax ([`max`], [`sum_exp`], [`scaled_exp`] and its in-place
//!   form) in eight lanes;
//! - [`simd_dispatch!`], which runs a loop compiled for AVX-512 or AVX2 + FMA when the CPU
//!   has them.

/// A read-only matrix view: element `(i, j)` is `data[i * row_stride + j * col_stride]`.
#[derive(Clone, Copy, Debug)]
pub struct View<'a> {
    pub data: &'a [f32],
    pub rows: usize,
    pub cols: usize,
    pub row_stride: usize,
    pub col_stride: usize,
}

impl<'a> View<'a> {
    /// A row-major `rows × cols` matrix at the start of `data`.
    pub fn rows(data: &'a [f32], rows: usize, cols: usize) -> View<'a> {
        View { data, rows, cols, row_stride: cols, col_stride: 1 }
    }

    /// This matrix transposed (no copy).
    pub fn t(self) -> View<'a> {
        View {
            data: self.data,
            rows: self.cols,
            cols: self.rows,
            row_stride: self.col_stride,
            col_stride: self.row_stride,
        }
    }

    fn fits(&self) -> bool {
        self.rows == 0
            || self.cols == 0
            || (self.rows - 1) * self.row_stride + (self.cols - 1) * self.col_stride
                < self.data.len()
    }
}

/// `dst = a · b` (or `dst += a · b` when `accumulate`), `dst` row-major `a.rows × b.cols`.
///
/// # Panics
/// When the shapes do not chain or a view reaches past its slice.
pub fn product(dst: &mut [f32], a: View<'_>, b: View<'_>, accumulate: bool) {
    let (m, k, n) = (a.rows, a.cols, b.cols);
    assert_eq!(b.rows, k, "product: {m}×{k} times {}×{n}", b.rows);
    assert!(a.fits() && b.fits(), "product: a view reaches past its data");
    assert!(dst.len() >= m * n, "product: {} values for a {m}×{n} result", dst.len());
    if m == 0 || n == 0 {
        return;
    }
    if k == 0 || (m <= FEW_ROWS && b.col_stride == 1) {
        few_rows(&mut dst[..m * n], a, b, accumulate);
        return;
    }
    // SAFETY: every index the kernel reads, `i * rs + j * cs` with i < rows and j < cols, is
    // within its slice (checked by `fits`), and the `m × n` row-major result fits `dst`;
    // `dst` is borrowed mutably, so it cannot overlap `a` or `b`.
    unsafe {
        gemm::gemm(
            m,
            n,
            k,
            dst.as_mut_ptr(),
            1,
            n as isize,
            accumulate,
            a.data.as_ptr(),
            a.col_stride as isize,
            a.row_stride as isize,
            b.data.as_ptr(),
            b.col_stride as isize,
            b.row_stride as isize,
            1.0,
            1.0,
            false,
            false,
            false,
            gemm::Parallelism::None,
        );
    }
}

/// Up to this many rows of `a`, with `b` row-major, [`few_rows`] is faster than `gemm`, which
/// packs all of `b` on every call (the recurrence multiplies ≤ 8 rows by the same `W_hh` at
/// every step: measured 2× faster per step).
const FEW_ROWS: usize = 16;

// `dst (±)= a · b` as one AXPY over a row of `b` per element of `a`: no packing, and `b`'s
// rows are read in order.
crate::simd_dispatch!(fn few_rows(dst: &mut [f32], a: View<'_>, b: View<'_>, accumulate: bool) => few_rows_portable);

/// Whether this CPU runs the AVX2 + FMA versions of the loops (checked once; cached by std).
#[inline(always)]
pub fn has_avx2() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        std::arch::is_x86_feature_detected!("avx2") && std::arch::is_x86_feature_detected!("fma")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Whether this CPU also runs the AVX-512 versions (512-bit vectors; same values as the
/// AVX2 ones: the loops are element-wise or reduce in a fixed number of lanes).
#[inline(always)]
pub fn has_avx512() -> bool {
    #[cfg(target_arch = "x86_64")]
    {
        has_avx2() && std::arch::is_x86_feature_detected!("avx512f")
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        false
    }
}

/// Defines `$name`, which runs the `#[inline(always)]` function `$body` compiled for
/// AVX-512 or AVX2 + FMA when the CPU has them ([`has_avx512`], [`has_avx2`]), and as it is
/// otherwise.
#[macro_export]
macro_rules! simd_dispatch {
    ($vis:vis fn $name:ident($($arg:ident: $ty:ty),* $(,)?) $(-> $ret:ty)? => $body:path) => {
        $vis fn $name($($arg: $ty),*) $(-> $ret)? {
            #[cfg(target_arch = "x86_64")]
            {
                #[target_feature(enable = "avx512f,avx2,fma")]
                fn wide($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                #[target_feature(enable = "avx2,fma")]
                fn fast($($arg: $ty),*) $(-> $ret)? {
                    $body($($arg),*)
                }
                if $crate::nets::kernels::has_avx512() {
                    // SAFETY: the CPU has the features `wide` is compiled for.
                    return unsafe { wide($($arg),*) };
                }
                if $crate::nets::kernels::has_avx2() {
                    // SAFETY: the CPU has the features `fast` is compiled for.
                    return unsafe { fast($($arg),*) };
                }
            }
            $body($($arg),*)
        }
    };
}

/// `eˣ` for `x` clamped to [−87, 88] (Cephes' `expf`: a degree-5 polynomial on
/// [−ln 2 / 2, ln 2 / 2] scaled by 2ⁿ), branch-free so loops over it vectorise.
#[inline(always)]
pub fn exp(x: f32) -> f32 {
    const LOG2E: f32 = std::f32::consts::LOG2_E;
    const LN2_HI: f32 = 0.693_359_4;
    const LN2_LO: f32 = -2.121_944_4e-4;
    let x = x.clamp(-87.0, 88.0);
    let n = (x * LOG2E + 0.5).floor();
    let r = x - n * LN2_HI - n * LN2_LO;
    // (`mul_add` would be a library call wherever FMA is not compiled in.)
    let p = ((((1.987_569_1e-4_f32 * r + 1.398_2e-3) * r + 8.333_452e-3) * r + 4.166_579_6e-2) * r
        + 1.666_666_5e-1)
        * r
        + 0.5;
    let y = p * r * r + r + 1.0;
    // 2ⁿ: n + 127 ∈ [1, 254] lands in the low mantissa bits of `n + 127 + 2²³`, and the shift
    // moves it into the exponent field. (`n as i32` would saturate, which keeps the loop
    // from vectorising: eight scalar conversions per vector.)
    let biased = (n + 127.0 + 8_388_608.0).to_bits();
    y * f32::from_bits(biased << 23)
}

#[inline(always)]
pub fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + exp(-x))
}

/// `tanh x = 2σ(2x) − 1`.
#[inline(always)]
pub fn tanh(x: f32) -> f32 {
    2.0 * sigmoid(2.0 * x) - 1.0
}

/// Lanes of the reductions below: eight partial results, so the loops vectorise (a single
/// running sum or maximum is a dependency chain the compiler must keep in order).
pub(crate) const LANES: usize = 8;

crate::simd_dispatch!(pub fn max(x: &[f32]) -> f32 => max_portable);
crate::simd_dispatch!(pub fn sum_exp(x: &[f32], shift: f32) -> f32 => sum_exp_portable);
crate::simd_dispatch!(pub fn scaled_exp(out: &mut [f32], x: &[f32], shift: f32, scale: f32) => scaled_exp_portable);
crate::simd_dispatch!(pub fn scaled_exp_in_place(x: &mut [f32], shift: f32, scale: f32) => scaled_exp_in_place_portable);

/// The largest value of `x`, NaN ignored (−∞ when there is none).
#[inline(always)]
fn max_portable(x: &[f32]) -> f32 {
    let mut lanes = [f32::NEG_INFINITY; LANES];
    let chunks = x.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (m, &v) in lanes.iter_mut().zip(chunk) {
            *m = if v > *m { v } else { *m };
        }
    }
    tail.iter().chain(&lanes).copied().fold(f32::NEG_INFINITY, f32::max)
}

/// `Σ e^(x − shift)`.
#[inline(always)]
fn sum_exp_portable(x: &[f32], shift: f32) -> f32 {
    let mut lanes = [0f32; LANES];
    let chunks = x.chunks_exact(LANES);
    let tail = chunks.remainder();
    for chunk in chunks {
        for (s, &v) in lanes.iter_mut().zip(chunk) {
            *s += exp(v - shift);
        }
    }
    tail.iter().map(|&v| exp(v - shift)).sum::<f32>() + lanes.iter().sum::<f32>()
}

/// `out = scale · e^(x − shift)`.
#[inline(always)]
fn scaled_exp_portable(out: &mut [f32], x: &[f32], shift: f32, scale: f32) {
    for (o, &v) in out.iter_mut().zip(x) {
        *o = scale * exp(v - shift);
    }
}

/// `x = scale · e^(x − shift)`.
#[inline(always)]
fn scaled_exp_in_place_portable(x: &mut [f32], shift: f32, scale: f32) {
    for v in x.iter_mut() {
        *v = scale * exp(*v - shift);
    }
}

#[inline(always)]
fn few_rows_portable(dst: &mut [f32], a: View<'_>, b: View<'_>, accumulate: bool) {
    let n = b.cols;
    for (i, out) in dst.chunks_exact_mut(n).enumerate() {
        if !accumulate {
            out.fill(0.0);
        }
        for kk in 0..a.cols {
            let x = a.data[i * a.row_stride + kk * a.col_stride];
            if x == 0.0 {
                continue;
            }
            let row = &b.data[kk * b.row_stride..kk * b.row_stride + n];
            for (o, &w) in out.iter_mut().zip(row) {
                *o += x * w;
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn naive(a: View<'_>, b: View<'_>) -> Vec<f32> {
        let mut out = vec![0.0; a.rows * b.cols];
        for i in 0..a.rows {
            for j in 0..b.cols {
                out[i * b.cols + j] = (0..a.cols)
                    .map(|k| {
                        a.data[i * a.row_stride + k * a.col_stride]
                            * b.data[k * b.row_stride + j * b.col_stride]
                    })
                    .sum();
            }
        }
        out
    }

    #[test]
    fn equals_the_naive_product_for_plain_and_transposed_views() {
        let values: Vec<f32> = (0..600).map(|i| ((i as f32) * 0.61).sin()).collect();
        let check = |a: View<'_>, b: View<'_>| {
            let expected = naive(a, b);
            let mut got = vec![7.0; expected.len()];
            product(&mut got, a, b, false);
            for (x, y) in got.iter().zip(&expected) {
                assert!((x - y).abs() < 1e-4, "{x} vs {y}");
            }
            // Accumulating adds the product once more.
            product(&mut got, a, b, true);
            for (x, y) in got.iter().zip(&expected) {
                assert!((x - 2.0 * y).abs() < 1e-4, "{x} vs {}", 2.0 * y);
            }
        };
        check(View::rows(&values, 3, 7), View::rows(&values[30..], 7, 5));
        check(View::rows(&values, 7, 3).t(), View::rows(&values[100..], 5, 7).t());
        check(View::rows(&values[1..], 1, 40), View::rows(&values, 40, 12));
        // More rows than the AXPY loop takes: gemm, with plain and transposed views.
        check(View::rows(&values, 20, 9), View::rows(&values[7..], 9, 11));
        check(View::rows(&values, 9, 20).t(), View::rows(&values[3..], 11, 9).t());
    }

    #[test]
    fn exp_sigmoid_and_tanh_match_the_standard_library() {
        for i in -2000..=2000 {
            let x = i as f32 * 0.045;
            if x.abs() < 87.0 {
                let e = x.exp();
                assert!((exp(x) - e).abs() <= 2e-7 * e, "exp({x}) = {} vs {e}", exp(x));
            }
            let s = 1.0 / (1.0 + (-x).exp());
            assert!((sigmoid(x) - s).abs() < 1e-7, "sigmoid({x})");
            assert!((tanh(x) - x.tanh()).abs() < 3e-7, "tanh({x}) = {} vs {}", tanh(x), x.tanh());
        }
        // The ends of the clamp, where 2ⁿ is 2⁻¹²⁶ and 2¹²⁷.
        for x in [-87.0f32, 88.0] {
            assert!((exp(x) - x.exp()).abs() <= 2e-7 * x.exp(), "exp({x})");
        }
        // Clamped, not infinite or NaN, far out.
        assert_eq!(sigmoid(-1e4), sigmoid(-100.0));
        assert_eq!(sigmoid(1e4), 1.0);
        assert!((tanh(-1e4) + 1.0).abs() < 1e-7);
    }

    #[test]
    fn reductions_match_plain_loops() {
        for n in [0, 1, 7, 8, 9, 31, 674] {
            let x: Vec<f32> = (0..n).map(|i| ((i as f32) * 1.37).sin() * 9.0 - 2.0).collect();
            let top = x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(max(&x), top, "{n} values");
            let sum: f32 = x.iter().map(|&v| (v - 3.0).exp()).sum();
            assert!((sum_exp(&x, 3.0) - sum).abs() <= 1e-5 * sum.max(1.0), "{n} values");
            let mut out = vec![0.0; n];
            scaled_exp(&mut out, &x, 3.0, 0.5);
            for (o, &v) in out.iter().zip(&x) {
                assert!((o - 0.5 * (v - 3.0).exp()).abs() <= 1e-6 * o.abs().max(1e-3));
            }
        }
        assert_eq!(max(&[f32::NAN, 2.0, f32::NEG_INFINITY]), 2.0);
    }

    #[test]
    #[should_panic(expected = "reaches past")]
    fn refuses_a_view_past_its_data() {
        let values = [1.0_f32; 10];
        let mut out = [0.0; 4];
        product(&mut out, View::rows(&values, 2, 6), View::rows(&values, 6, 2), false);
    }
}
