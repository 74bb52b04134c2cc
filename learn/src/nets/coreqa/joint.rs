//! COREQA's word loss: the generate and retrieve scores share one softmax (He et al. 2017,
//! eq. 4), and a target word's probability is the sum over every entry that says it — its
//! vocabulary entry and each candidate token equal to it. The negative log of that is
//! `logsumexp(all) − logsumexp(allowed)`, both computed stably; the allowed entries (a few per
//! position) are gathered by index rather than masked in a dense copy of the scores. On the
//! CPU both, and the gradient `softmax − softmax over the allowed`, are one op each way
//! ([`JointNll`]) over the generate and retrieve scores side by side, never concatenated:
//! they are the two largest tensors of a batch.

use candle_core::{CpuStorage, CustomOp2, D, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels;

/// `Σ_p w_p · (lse(x_p) − lse(x_p | allowed_p)) / n` where row `x_p` is `[generate_p;
/// retrieve_p]`. `index (positions, K)` lists each position's allowed entries of that row
/// (retrieve entries offset by the generate width), padded to `K` with any entry whose `pad`
/// is `MASKED` (`pad` is 0 for a listed entry); every position lists at least one.
pub fn joint_nll(
    generate: &Tensor,
    retrieve: &Tensor,
    index: &Tensor,
    pad: &Tensor,
    weights: &Tensor,
    n: usize,
) -> Result<Tensor> {
    let per_position = if fusable(generate) {
        let op = JointNll {
            k: index.dim(1)?,
            index: index.flatten_all()?.to_vec1()?,
            pad: pad.flatten_all()?.to_vec1()?,
        };
        generate.contiguous()?.apply_op2(&retrieve.contiguous()?, op)?
    } else {
        let scores = Tensor::cat(&[generate, retrieve], 1)?;
        let all = log_sum_exp(&scores)?;
        let hit = log_sum_exp(&(scores.gather(index, 1)? + pad)?)?;
        (all - hit)?
    };
    ((per_position * weights)?.sum_all()? * (1.0 / n.max(1) as f64))?.reshape(())
}

/// `lse(x_p) − lse(x_p | allowed_p)` of every row `x_p = [generate_p; retrieve_p]`, fused (CPU,
/// f32).
struct JointNll {
    /// Allowed entries, `k` per row, padding marked by a non-zero `pad`.
    index: Vec<u32>,
    pad: Vec<f32>,
    k: usize,
}

impl JointNll {
    /// The two log-sum-exps of one row, split into its generate part `g` and retrieve part
    /// `r`.
    fn row(&self, g: &[f32], r: &[f32], p: usize) -> (f32, f32) {
        let max = kernels::max(g).max(kernels::max(r));
        let all = (kernels::sum_exp(g, max) + kernels::sum_exp(r, max)).ln() + max;
        let listed = || {
            (0..self.k)
                .filter(move |&j| self.pad[p * self.k + j] == 0.0)
                .map(move |j| entry(g, r, self.index[p * self.k + j] as usize))
        };
        let top = listed().fold(f32::NEG_INFINITY, f32::max);
        let hit = listed().map(|v| (v - top).exp()).sum::<f32>().ln() + top;
        (all, hit)
    }
}

/// Entry `i` of the row `[g; r]`.
fn entry(g: &[f32], r: &[f32], i: usize) -> f32 {
    if i < g.len() { g[i] } else { r[i - g.len()] }
}

impl CustomOp2 for JointNll {
    fn name(&self) -> &'static str {
        "coreqa-joint-nll"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, v) = l1.shape().dims2()?;
        let (n2, c) = l2.shape().dims2()?;
        if n != n2 {
            candle_core::bail!("joint nll: {n} generate rows but {n2} retrieve rows");
        }
        if self.index.len() != n * self.k || self.index.iter().any(|&i| i as usize >= v + c) {
            candle_core::bail!("joint nll: the allowed entries do not fit the scores");
        }
        let (g, r) = (
            values(s1, l1, "joint nll: the generate")?,
            values(s2, l2, "joint nll: the retrieve")?,
        );
        let out: Vec<f32> = (0..n)
            .map(|p| {
                let (all, hit) = self.row(&g[p * v..(p + 1) * v], &r[p * c..(p + 1) * c], p);
                all - hit
            })
            .collect();
        Ok((CpuStorage::F32(out), Shape::from(n)))
    }

    /// `∂/∂x_p = g_p (softmax(x_p) − softmax(x_p | allowed_p))`, split back into its generate
    /// and retrieve parts.
    fn bwd(
        &self,
        generate: &Tensor,
        retrieve: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let ((n, v), c) = (generate.dims2()?, retrieve.dim(1)?);
        let grad = grad_res.contiguous()?.to_vec1::<f32>()?;
        let (mut d_g, mut d_r) = (vec![0f32; n * v], vec![0f32; n * c]);
        with_values(generate, |g| {
            with_values(retrieve, |r| {
                for p in 0..n {
                    let (gp, rp) = (&g[p * v..(p + 1) * v], &r[p * c..(p + 1) * c]);
                    let (all, hit) = self.row(gp, rp, p);
                    let (dg, dr) = (&mut d_g[p * v..(p + 1) * v], &mut d_r[p * c..(p + 1) * c]);
                    kernels::scaled_exp(dg, gp, all, grad[p]);
                    kernels::scaled_exp(dr, rp, all, grad[p]);
                    for j in 0..self.k {
                        if self.pad[p * self.k + j] == 0.0 {
                            let i = self.index[p * self.k + j] as usize;
                            let d = grad[p] * (entry(gp, rp, i) - hit).exp();
                            if i < v { dg[i] -= d } else { dr[i - v] -= d }
                        }
                    }
                }
                Ok(())
            })
        })?;
        let device = generate.device();
        Ok((
            Some(Tensor::from_vec(d_g, (n, v), device)?),
            Some(Tensor::from_vec(d_r, (n, c), device)?),
        ))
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

    /// The loss and its gradients with respect to `[generate; retrieve]`, side by side.
    fn fused(
        g: &Var,
        r: &Var,
        index: &Tensor,
        pad: &Tensor,
        w: &Tensor,
        n: usize,
    ) -> (f32, Vec<Vec<f32>>) {
        let l = joint_nll(g.as_tensor(), r.as_tensor(), index, pad, w, n).unwrap();
        let grads = l.backward().unwrap();
        let both =
            Tensor::cat(&[grads.get(g.as_tensor()).unwrap(), grads.get(r.as_tensor()).unwrap()], 1);
        (l.to_scalar::<f32>().unwrap(), both.unwrap().to_vec2::<f32>().unwrap())
    }

    /// The same through candle's own ops (what other devices run).
    fn unfused(
        x: &Var,
        index: &Tensor,
        pad: &Tensor,
        w: &Tensor,
        n: usize,
    ) -> (f32, Vec<Vec<f32>>) {
        let all = log_sum_exp(x.as_tensor()).unwrap();
        let hit = log_sum_exp(&(x.as_tensor().gather(index, 1).unwrap() + pad).unwrap());
        let l = ((all - hit.unwrap()).unwrap() * w).unwrap().sum_all().unwrap();
        let l = (l * (1.0 / n as f64)).unwrap();
        let g = l.backward().unwrap().get(x.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        (l.to_scalar::<f32>().unwrap(), g)
    }

    #[test]
    fn sums_the_probability_of_every_entry_that_says_the_word() {
        let d = Device::Cpu;
        // Rows [1, 2 | 0.5] and [−1, 0 | 3]: two generate entries, one retrieve entry.
        let g = Var::from_vec(vec![1.0f32, 2.0, -1.0, 0.0], (2, 2), &d).unwrap();
        let r = Var::from_vec(vec![0.5f32, 3.0], (2, 1), &d).unwrap();
        let (index, pad) = allowed_index(&[vec![0, 2], vec![2]], -1e9, &d).unwrap();
        assert_eq!(index.to_vec2::<u32>().unwrap(), [[0, 2], [2, 2]]);
        let w = Tensor::from_vec(vec![1.0f32, 0.5], 2, &d).unwrap();
        let (got, grad) = fused(&g, &r, &index, &pad, &w, 2);
        let p0 = (1f32.exp() + 0.5f32.exp()) / (1f32.exp() + 2f32.exp() + 0.5f32.exp());
        let p1 = 3f32.exp() / ((-1f32).exp() + 1.0 + 3f32.exp());
        let expect = (-p0.ln() - 0.5 * p1.ln()) / 2.0;
        assert!((got - expect).abs() < 1e-5, "{got} vs {expect}");
        // ∂/∂x = w (softmax − softmax over the allowed entries) / n.
        let z = 1f32.exp() + 2f32.exp() + 0.5f32.exp();
        let za = 1f32.exp() + 0.5f32.exp();
        let expect0 = [
            (1f32.exp() / z - 1f32.exp() / za) / 2.0,
            2f32.exp() / z / 2.0,
            (0.5f32.exp() / z - 0.5f32.exp() / za) / 2.0,
        ];
        for (a, b) in grad[0].iter().zip(expect0) {
            assert!((a - b).abs() < 1e-5, "{grad:?}");
        }
        // The padded entry of row 1 neither counts nor gets a gradient.
        let z1 = (-1f32).exp() + 1.0 + 3f32.exp();
        assert!((grad[1][2] - 0.5 * (3f32.exp() / z1 - 1.0) / 2.0).abs() < 1e-5, "{grad:?}");
        // A masked-out score (−1e9) neither counts nor gets a gradient.
        let (near, far) =
            (Var::from_vec(vec![0.0f32], (1, 1), &d), Var::from_vec(vec![-1e9f32], (1, 1), &d));
        let (index, pad) = allowed_index(&[vec![0]], -1e9, &d).unwrap();
        let ones = Tensor::ones(1, candle_core::DType::F32, &d).unwrap();
        let (l, grad) = fused(&near.unwrap(), &far.unwrap(), &index, &pad, &ones, 1);
        assert!(l.abs() < 1e-6 && grad[0].iter().all(|x| x.abs() < 1e-6), "{l} {grad:?}");
    }

    /// Rows wider than the kernels' lanes, allowed entries on both sides of the split, padded
    /// lists: the fused op equals candle's ops on the concatenated scores, value and gradient.
    #[test]
    fn equals_the_unfused_ops_on_the_concatenated_scores() {
        let d = Device::Cpu;
        let (n, v, c) = (5, 21, 11);
        let values = |len: usize, seed: f32| -> Vec<f32> {
            (0..len).map(|i| ((i as f32 * 0.71 + seed).sin()) * 4.0).collect()
        };
        let (gv, rv) = (values(n * v, 0.3), values(n * c, 1.9));
        let mut both = Vec::new();
        for p in 0..n {
            both.extend_from_slice(&gv[p * v..(p + 1) * v]);
            both.extend_from_slice(&rv[p * c..(p + 1) * c]);
        }
        let g = Var::from_vec(gv, (n, v), &d).unwrap();
        let r = Var::from_vec(rv, (n, c), &d).unwrap();
        let x = Var::from_vec(both, (n, v + c), &d).unwrap();
        let lists = [vec![3], vec![1, 21, 30], vec![25], vec![0, 20], vec![22, 23]];
        let (index, pad) = allowed_index(&lists, -1e9, &d).unwrap();
        let w = Tensor::from_vec(vec![1.0f32, 0.5, 2.0, 1.0, 0.25], n, &d).unwrap();
        let (a, ga) = fused(&g, &r, &index, &pad, &w, 4);
        let (b, gb) = unfused(&x, &index, &pad, &w, 4);
        assert!((a - b).abs() < 1e-5 * b.abs().max(1.0), "{a} vs {b}");
        for (p, (x, y)) in ga.iter().zip(&gb).enumerate() {
            assert!(x.iter().zip(y).all(|(x, y)| (x - y).abs() < 1e-5), "row {p}: {x:?} vs {y:?}");
        }
    }
}
