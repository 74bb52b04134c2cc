//! COREQA's word loss: the generate and retrieve scores share one softmax (He et al. 2017,
//! eq. 4), and a target word's probability is the sum over every entry that says it — its
//! vocabulary entry and each candidate token equal to it. The negative log of that is
//! `logsumexp(all) − logsumexp(allowed)`, both computed stably; the allowed entries (a few per
//! position) are gathered by index rather than masked in a dense copy of the scores. On the
//! CPU both, and the gradient `softmax − softmax over the allowed`, are one op each way
//! ([`JointNll`]), since the scores, `(positions, words + candidates)`, are a large tensor.

use candle_core::{CpuStorage, CustomOp1, D, Layout, Result, Shape, Tensor};

/// `Σ_p w_p · (lse(x_p) − lse(x_p | allowed_p)) / n`. `index (positions, K)` lists each
/// position's allowed entries of `scores`, padded to `K` with any entry whose `pad` is
/// `MASKED` (`pad` is 0 for a listed entry); every position lists at least one.
pub fn joint_nll(
    scores: &Tensor,
    index: &Tensor,
    pad: &Tensor,
    weights: &Tensor,
    n: usize,
) -> Result<Tensor> {
    let per_position = if scores.device().is_cpu() && scores.dtype() == candle_core::DType::F32 {
        let op = JointNll {
            k: index.dim(1)?,
            index: index.flatten_all()?.to_vec1()?,
            pad: pad.flatten_all()?.to_vec1()?,
        };
        scores.contiguous()?.apply_op1(op)?
    } else {
        let all = log_sum_exp(scores)?;
        let hit = log_sum_exp(&(scores.gather(index, 1)? + pad)?)?;
        (all - hit)?
    };
    ((per_position * weights)?.sum_all()? * (1.0 / n.max(1) as f64))?.reshape(())
}

/// `lse(x_p) − lse(x_p | allowed_p)` of every row of the scores, fused (CPU, f32).
struct JointNll {
    /// Allowed entries, `k` per row, padding marked by a non-zero `pad`.
    index: Vec<u32>,
    pad: Vec<f32>,
    k: usize,
}

impl JointNll {
    /// The two log-sum-exps of one row.
    fn row(&self, x: &[f32], p: usize) -> (f32, f32) {
        let max = x.iter().copied().fold(f32::NEG_INFINITY, f32::max);
        let all = x.iter().map(|&v| (v - max).exp()).sum::<f32>().ln() + max;
        let listed = || {
            (0..self.k)
                .filter(move |&j| self.pad[p * self.k + j] == 0.0)
                .map(move |j| x[self.index[p * self.k + j] as usize])
        };
        let top = listed().fold(f32::NEG_INFINITY, f32::max);
        let hit = listed().map(|v| (v - top).exp()).sum::<f32>().ln() + top;
        (all, hit)
    }
}

impl CustomOp1 for JointNll {
    fn name(&self) -> &'static str {
        "coreqa-joint-nll"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let (n, m) = layout.shape().dims2()?;
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("joint nll: the scores must be contiguous");
        };
        if self.index.len() != n * self.k || self.index.iter().any(|&i| i as usize >= m) {
            candle_core::bail!("joint nll: the allowed entries do not fit the scores");
        }
        let x = &storage.as_slice::<f32>()?[start..end];
        let out: Vec<f32> = (0..n)
            .map(|p| {
                let (all, hit) = self.row(&x[p * m..(p + 1) * m], p);
                all - hit
            })
            .collect();
        Ok((CpuStorage::F32(out), Shape::from(n)))
    }

    /// `∂/∂x_p = g_p (softmax(x_p) − softmax(x_p | allowed_p))`.
    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad_res: &Tensor) -> Result<Option<Tensor>> {
        let (n, m) = arg.dims2()?;
        let x = arg.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let g = grad_res.contiguous()?.to_vec1::<f32>()?;
        let mut d = vec![0f32; n * m];
        for p in 0..n {
            let row = &x[p * m..(p + 1) * m];
            let (all, hit) = self.row(row, p);
            let out = &mut d[p * m..(p + 1) * m];
            for (o, &v) in out.iter_mut().zip(row) {
                *o = g[p] * (v - all).exp();
            }
            for j in 0..self.k {
                if self.pad[p * self.k + j] == 0.0 {
                    let i = self.index[p * self.k + j] as usize;
                    out[i] -= g[p] * (row[i] - hit).exp();
                }
            }
        }
        Ok(Some(Tensor::from_vec(d, (n, m), arg.device())?))
    }
}

/// Each position's allowed entries as `(index, pad)` for [`joint_nll`]: `(positions, K)`
/// with `K` the longest list, shorter lists padded with their first entry at `masked`.
pub fn allowed_index(
    lists: &[Vec<u32>],
    masked: f32,
    device: &candle_core::Device,
) -> Result<(Tensor, Tensor)> {
    let k = lists.iter().map(Vec::len).max().unwrap_or(1).max(1);
    let mut index = Vec::with_capacity(lists.len() * k);
    let mut pad = Vec::with_capacity(lists.len() * k);
    for list in lists {
        let first = list.first().copied().unwrap_or(0);
        for j in 0..k {
            index.push(list.get(j).copied().unwrap_or(first));
            pad.push(if j < list.len() { 0.0 } else { masked });
        }
    }
    Ok((
        Tensor::from_vec(index, (lists.len(), k), device)?,
        Tensor::from_vec(pad, (lists.len(), k), device)?,
    ))
}

/// `log Σ_c e^{x_c}` of every row, stably.
fn log_sum_exp(xs: &Tensor) -> Result<Tensor> {
    let max = xs.max_keepdim(D::Minus1)?.detach();
    let sum = xs.broadcast_sub(&max)?.exp()?.sum_keepdim(D::Minus1)?;
    (sum.log()? + max)?.squeeze(D::Minus1)
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;

    #[test]
    fn sums_the_probability_of_every_entry_that_says_the_word() {
        let d = Device::Cpu;
        let x = Var::from_vec(vec![1.0f32, 2.0, 0.5, -1.0, 0.0, 3.0], (2, 3), &d).unwrap();
        let (index, pad) = allowed_index(&[vec![0, 2], vec![2]], -1e9, &d).unwrap();
        assert_eq!(index.to_vec2::<u32>().unwrap(), [[0, 2], [2, 2]]);
        let w = Tensor::from_vec(vec![1.0f32, 0.5], 2, &d).unwrap();
        let l = joint_nll(x.as_tensor(), &index, &pad, &w, 2).unwrap();
        let p0 = (1f32.exp() + 0.5f32.exp()) / (1f32.exp() + 2f32.exp() + 0.5f32.exp());
        let p1 = 3f32.exp() / ((-1f32).exp() + 1.0 + 3f32.exp());
        let expect = (-p0.ln() - 0.5 * p1.ln()) / 2.0;
        let got = l.to_scalar::<f32>().unwrap();
        assert!((got - expect).abs() < 1e-5, "{got} vs {expect}");
        // ∂/∂x = w (softmax − softmax over the allowed entries) / n.
        let g = l.backward().unwrap().get(x.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        let z = 1f32.exp() + 2f32.exp() + 0.5f32.exp();
        let za = 1f32.exp() + 0.5f32.exp();
        let expect0 = [
            (1f32.exp() / z - 1f32.exp() / za) / 2.0,
            2f32.exp() / z / 2.0,
            (0.5f32.exp() / z - 0.5f32.exp() / za) / 2.0,
        ];
        for (a, b) in g[0].iter().zip(expect0) {
            assert!((a - b).abs() < 1e-5, "{g:?}");
        }
        // The padded entry of row 1 neither counts nor gets a gradient.
        let g1 = &g[1];
        let z1 = (-1f32).exp() + 1.0 + 3f32.exp();
        assert!((g1[2] - 0.5 * (3f32.exp() / z1 - 1.0) / 2.0).abs() < 1e-5, "{g:?}");
        // A masked-out score (−1e9) neither counts nor gets a gradient.
        let far = Tensor::from_vec(vec![0.0f32, -1e9], (1, 2), &d).unwrap();
        let (index, pad) = allowed_index(&[vec![0]], -1e9, &d).unwrap();
        let ones = Tensor::ones(1, candle_core::DType::F32, &d).unwrap();
        let l = joint_nll(&far, &index, &pad, &ones, 1).unwrap().to_scalar::<f32>().unwrap();
        assert!(l.abs() < 1e-6, "{l}");
        // The unfused form (other devices) gives the same value.
        let (index, pad) = allowed_index(&[vec![0, 2], vec![2]], -1e9, &d).unwrap();
        let all = log_sum_exp(x.as_tensor()).unwrap();
        let hit = log_sum_exp(&(x.as_tensor().gather(&index, 1).unwrap() + pad).unwrap());
        let unfused = ((all - hit.unwrap()).unwrap() * &w).unwrap().sum_all().unwrap();
        let unfused = unfused.to_scalar::<f32>().unwrap() / 2.0;
        assert!((unfused - expect).abs() < 1e-5, "{unfused} vs {expect}");
    }
}
