//! The authors' copy scores with their keys inside, as one candle op on the CPU, forward and
//! backward: blended position `l` of decoded row `r` scores `Σ_k tanh(pre[r, l, k]) · q[r, k]`,
//! where `pre` is the fact-weighted sum of the value states' copy products
//! (`Σ_f a_f (value_f W_c)`, one product before the op) and `q = [decoder output; c_KB
//! history]`. The keys, rows × positions × (D + 8H) — 15,000 values a row at the default
//! sizes (D = 200), at every one of a turn's steps — are the largest tensors of the authors'
//! COREQA. Their pre-activations stay a tensor (the product before the op, and its gradient
//! backward), but the keys themselves did too, as graph nodes: a tanh buffer (glibc's scalar
//! `tanhf`) forward and, backward, the batched product's outer-product gradient, candle's
//! zeroed accumulators and adds, and three passes for the tanh's derivative. Here a key lives
//! only in registers while it is scored, and is recomputed backward. Other devices run the
//! same ops unfused ([`copy_unfused`]).

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels::{LANES, tanh};

/// The copy scores `(n, L)` of keys `tanh(pre)`, `pre (n, L, K)`, against `query (n, K)`.
pub fn copy_scores(pre: &Tensor, query: &Tensor) -> Result<Tensor> {
    let (n, len, k) = pre.dims3()?;
    if query.dims2()? != (n, k) {
        candle_core::bail!(
            "copy scores: keys of {:?} against a query of {:?}",
            pre.dims(),
            query.dims()
        );
    }
    if len == 0 || k == 0 {
        // No positions, or keys of no width: every score is an empty sum.
        return Tensor::zeros((n, len), pre.dtype(), pre.device());
    }
    if fusable(pre) && fusable(query) {
        return pre.contiguous()?.apply_op2(&query.contiguous()?, KeyedCopy);
    }
    copy_unfused(pre, query)
}

/// [`copy_scores`] from candle's ops: the keys as a tensor, then a batched product.
pub fn copy_unfused(pre: &Tensor, query: &Tensor) -> Result<Tensor> {
    pre.tanh()?.matmul(&query.unsqueeze(2)?)?.squeeze(2)
}

/// The fused op of [`copy_scores`].
struct KeyedCopy;

crate::simd_dispatch!(fn tanh_dot(p: &[f32], q: &[f32]) -> f32 => tanh_dot_portable);
crate::simd_dispatch!(fn tanh_dot_back(dp: &mut [f32], dq: &mut [f32], p: &[f32], q: &[f32], g: f32) => tanh_dot_back_portable);

/// `Σ tanh(p) q`, in [`LANES`] partial sums so that the loop vectorises.
#[inline(always)]
fn tanh_dot_portable(p: &[f32], q: &[f32]) -> f32 {
    let mut lanes = [0f32; LANES];
    let (pc, qc) = (p.chunks_exact(LANES), q.chunks_exact(LANES));
    let tail: f32 = pc.remainder().iter().zip(qc.remainder()).map(|(&p, &q)| tanh(p) * q).sum();
    for (pc, qc) in pc.zip(qc) {
        for ((s, &p), &q) in lanes.iter_mut().zip(pc).zip(qc) {
            *s += tanh(p) * q;
        }
    }
    tail + lanes.iter().sum::<f32>()
}

/// The gradients of `g · Σ tanh(p) q`: `dp = g q (1 − tanh² p)`, `dq += g tanh p`.
#[inline(always)]
fn tanh_dot_back_portable(dp: &mut [f32], dq: &mut [f32], p: &[f32], q: &[f32], g: f32) {
    for (((dp, dq), &p), &q) in dp.iter_mut().zip(dq.iter_mut()).zip(p).zip(q) {
        let t = tanh(p);
        *dp = g * q * (1.0 - t * t);
        *dq += g * t;
    }
}

impl CustomOp2 for KeyedCopy {
    fn name(&self) -> &'static str {
        "coreqa-based-keyed-copy-scores"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, len, k) = l1.shape().dims3()?;
        let pre = values(s1, l1, "copy scores: the keys' pre-activations")?;
        let q = values(s2, l2, "copy scores: the query")?;
        let mut out = vec![0f32; n * len];
        for (r, scores) in out.chunks_exact_mut(len).enumerate() {
            let qr = &q[r * k..(r + 1) * k];
            let keys = pre[r * len * k..(r + 1) * len * k].chunks_exact(k);
            for (s, key) in scores.iter_mut().zip(keys) {
                *s = tanh_dot(key, qr);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, len))))
    }

    fn bwd(
        &self,
        pre: &Tensor,
        query: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (n, len, k) = pre.dims3()?;
        let grad_res = grad_res.contiguous()?;
        let (mut d_pre, mut d_q) = (vec![0f32; n * len * k], vec![0f32; n * k]);
        with_values(pre, |p| {
            with_values(query, |q| {
                with_values(&grad_res, |g| {
                    for r in 0..n {
                        let (qr, dq) = (&q[r * k..(r + 1) * k], &mut d_q[r * k..(r + 1) * k]);
                        for l in 0..len {
                            let at = (r * len + l) * k..(r * len + l + 1) * k;
                            let (dp, key) = (&mut d_pre[at.clone()], &p[at]);
                            tanh_dot_back(dp, dq, key, qr, g[r * len + l]);
                        }
                    }
                    Ok(())
                })
            })
        })?;
        let device = pre.device();
        Ok((
            Some(Tensor::from_vec(d_pre, (n, len, k), device)?),
            Some(Tensor::from_vec(d_q, (n, k), device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;
    use crate::nets::cpu::checks::{assert_close, ramp, value_and_gradients as run};

    /// The op equals candle's tanh and batched product, forward and backward, with key widths
    /// that leave a remainder after the lanes and ones that do not, and pre-activations far
    /// enough out that the tanh saturates.
    #[test]
    fn equals_the_unfused_keys_and_product_forward_and_backward() {
        let d = Device::Cpu;
        for (n, len, k) in [(1, 1, 1), (3, 5, 7), (2, 4, 16), (4, 15, 37)] {
            let values: Vec<f32> = ramp(n * len * k, 0.3).into_iter().map(|x| 3.0 * x).collect();
            let pre = Var::from_vec(values, (n, len, k), &d).unwrap();
            let q = Var::from_vec(ramp(n * k, 1.1), (n, k), &d).unwrap();
            let vars = [&pre, &q];
            let fused = run(&|| copy_scores(pre.as_tensor(), q.as_tensor()).unwrap(), &vars);
            let unfused = run(&|| copy_unfused(pre.as_tensor(), q.as_tensor()).unwrap(), &vars);
            assert_close(&fused, &unfused);
            assert_eq!(fused[0].len(), n * len, "one score per row and position");
        }
    }

    #[test]
    fn keys_of_no_width_or_no_positions_score_zero() {
        let d = Device::Cpu;
        for (len, k) in [(0, 3), (2, 0)] {
            let pre = Tensor::zeros((2, len, k), candle_core::DType::F32, &d).unwrap();
            let q = Tensor::zeros((2, k), candle_core::DType::F32, &d).unwrap();
            let scores = copy_scores(&pre, &q).unwrap();
            assert_eq!(scores.dims(), [2, len]);
            assert!(
                scores.flatten_all().unwrap().to_vec1::<f32>().unwrap().iter().all(|&x| x == 0.0)
            );
        }
    }

    #[test]
    fn refuses_a_query_of_another_width_naming_both_shapes() {
        let d = Device::Cpu;
        let pre = Tensor::zeros((2, 3, 4), candle_core::DType::F32, &d).unwrap();
        let q = Tensor::zeros((2, 5), candle_core::DType::F32, &d).unwrap();
        let err = copy_scores(&pre, &q).unwrap_err().to_string();
        assert!(err.contains("[2, 3, 4]") && err.contains("[2, 5]"), "{err}");
    }
}
