//! COREQA's word loss: the generate and retrieve scores share one softmax (He et al. 2017,
//! eq. 4), and a target word's probability is the sum over every entry that says it — its
//! vocabulary entry and each candidate token equal to it. The negative log of that is
//! `logsumexp(all) − logsumexp(allowed)`, both computed stably; the allowed entries (a few per
//! position) are gathered by index rather than masked in a dense copy of the scores.
//!
//! On the CPU the generate layer is inside the op ([`GenerateNll`]): its scores, positions ×
//! vocabulary, are the largest table of a batch, and as a graph node they cost candle a
//! zeroed gradient buffer and an accumulation besides the gradient itself; inside, they are a
//! scratch table kept from the forward pass for the backward one, overwritten in place by
//! their gradient `softmax − softmax over the allowed`, and never concatenated with the
//! retrieve scores. The op also finds each position's arg-max entry (for accuracy) while the
//! row is at hand. Other devices compose candle's ops.

use std::sync::{Arc, Mutex};

use candle_core::{CpuStorage, CustomOp3, D, Layout, Result, Shape, Tensor};
use candle_nn::Linear;

use crate::nets::affine::linear;
use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels::{self, View, product};

/// The loss and each position's arg-max entry of the joint scores.
pub struct JointLoss {
    /// `Σ_p w_p · (lse(x_p) − lse(x_p | allowed_p)) / n`, a scalar.
    pub loss: Tensor,
    /// Each position's first largest entry of `x_p` (retrieve entries offset by the
    /// vocabulary size).
    pub best: Vec<u32>,
}

/// The joint word loss where row `x_p` is `[generate(states_p); retrieve_p]`. `index
/// (positions, K)` lists each position's allowed entries of that row (retrieve entries offset
/// by the vocabulary size), padded to `K` with any entry whose `pad` is `MASKED` (`pad` is 0
/// for a listed entry); every position lists at least one.
pub fn joint_nll(
    states: &Tensor,
    generate: &Linear,
    retrieve: &Tensor,
    index: &Tensor,
    pad: &Tensor,
    weights: &Tensor,
    n: usize,
) -> Result<JointLoss> {
    let (per_position, best) = match generate.bias() {
        Some(bias) if fusable(states) => {
            let best = Arc::new(Mutex::new(Vec::new()));
            let op = GenerateNll {
                k: index.dim(1)?,
                index: index.flatten_all()?.to_vec1()?,
                pad: pad.flatten_all()?.to_vec1()?,
                scores: Mutex::new(Vec::new()),
                best: Arc::clone(&best),
            };
            // The bias rides as the weight's last column, so the op has three inputs.
            let weight = Tensor::cat(&[generate.weight(), &bias.unsqueeze(1)?], 1)?;
            let per_position =
                states.contiguous()?.apply_op3(&weight, &retrieve.contiguous()?, op)?;
            let best = std::mem::take(&mut *best.lock().expect("never poisoned"));
            (per_position, best)
        }
        _ => {
            let scores = Tensor::cat(&[&linear(generate, states)?, retrieve], 1)?;
            let best = scores.argmax(1)?.to_vec1::<u32>()?;
            (unfused(&scores, index, pad)?, best)
        }
    };
    let loss = ((per_position * weights)?.sum_all()? * (1.0 / n.max(1) as f64))?.reshape(())?;
    Ok(JointLoss { loss, best })
}

/// `lse(x_p) − lse(x_p | allowed_p)` of every row of the joint scores, from candle's ops.
fn unfused(scores: &Tensor, index: &Tensor, pad: &Tensor) -> Result<Tensor> {
    let all = log_sum_exp(scores)?;
    let hit = log_sum_exp(&(scores.gather(index, 1)? + pad)?)?;
    all - hit
}

/// `lse(x_p) − lse(x_p | allowed_p)` of every row `x_p = [states_p Wᵀ + b; retrieve_p]`,
/// fused (CPU, f32): inputs `states (positions, H)`, `[W b] (words, H + 1)` and `retrieve
/// (positions, C)`.
struct GenerateNll {
    /// Allowed entries, `k` per row, padding marked by a non-zero `pad`.
    index: Vec<u32>,
    pad: Vec<f32>,
    k: usize,
    /// The generate scores, from the forward pass for the backward one.
    scores: Mutex<Vec<f32>>,
    /// Each row's arg-max entry, for the caller.
    best: Arc<Mutex<Vec<u32>>>,
}

impl GenerateNll {
    /// The two log-sum-exps of row `p`, split into its generate part `g` and retrieve part
    /// `r`, and the row's arg-max entry.
    fn row(&self, g: &[f32], r: &[f32], p: usize) -> (f32, f32, u32) {
        let (gm, rm) = (kernels::max(g), kernels::max(r));
        let max = gm.max(rm);
        let all = (kernels::sum_exp(g, max) + kernels::sum_exp(r, max)).ln() + max;
        let listed = || {
            (0..self.k)
                .filter(move |&j| self.pad[p * self.k + j] == 0.0)
                .map(move |j| entry(g, r, self.index[p * self.k + j] as usize))
        };
        let top = listed().fold(f32::NEG_INFINITY, f32::max);
        let hit = listed().map(|v| (v - top).exp()).sum::<f32>().ln() + top;
        // The first largest entry, as `argmax` over `[g; r]`.
        let first = |x: &[f32], m: f32| x.iter().position(|&y| y == m).unwrap_or(0);
        let best = if rm > gm { g.len() + first(r, rm) } else { first(g, gm) };
        (all, hit, best as u32)
    }
}

/// Entry `i` of the row `[g; r]`.
fn entry(g: &[f32], r: &[f32], i: usize) -> f32 {
    if i < g.len() { g[i] } else { r[i - g.len()] }
}

/// `W` of `[W b] (words, H + 1)` as a view, and transposed.
fn weight_view(w: &[f32], words: usize, h: usize) -> View<'_> {
    View { data: w, rows: words, cols: h, row_stride: h + 1, col_stride: 1 }
}

impl CustomOp3 for GenerateNll {
    fn name(&self) -> &'static str {
        "coreqa-generate-nll"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, h) = l1.shape().dims2()?;
        let (v, h1) = l2.shape().dims2()?;
        let (n3, c) = l3.shape().dims2()?;
        if h1 != h + 1 || n3 != n {
            candle_core::bail!("joint nll: states {n}×{h}, [W b] {v}×{h1}, retrieve {n3}×{c}");
        }
        if self.index.len() != n * self.k || self.index.iter().any(|&i| i as usize >= v + c) {
            candle_core::bail!("joint nll: the allowed entries do not fit the scores");
        }
        let states = values(s1, l1, "joint nll: the states")?;
        let w = values(s2, l2, "joint nll: the generate weights")?;
        let r = values(s3, l3, "joint nll: the retrieve scores")?;
        let mut g = vec![0f32; n * v];
        product(&mut g, View::rows(states, n, h), weight_view(w, v, h).t(), false);
        let mut out = Vec::with_capacity(n);
        let mut best = Vec::with_capacity(n);
        for (p, gp) in g.chunks_exact_mut(v.max(1)).enumerate() {
            for (j, x) in gp.iter_mut().enumerate() {
                *x += w[j * (h + 1) + h];
            }
            let (all, hit, top) = self.row(gp, &r[p * c..(p + 1) * c], p);
            out.push(all - hit);
            best.push(top);
        }
        *self.scores.lock().expect("never poisoned") = g;
        *self.best.lock().expect("never poisoned") = best;
        Ok((CpuStorage::F32(out), Shape::from(n)))
    }

    /// `∂/∂x_p = g_p (softmax(x_p) − softmax(x_p | allowed_p))`, its generate part taken back
    /// through the layer: `∂states = ∂g W`, `∂W = ∂gᵀ states`, `∂b = Σ_p ∂g_p`.
    fn bwd(
        &self,
        states: &Tensor,
        weight: &Tensor,
        retrieve: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let ((n, h), (v, _), c) = (states.dims2()?, weight.dims2()?, retrieve.dim(1)?);
        let mut d_g = std::mem::take(&mut *self.scores.lock().expect("never poisoned"));
        if d_g.len() != n * v {
            candle_core::bail!("joint nll: backward without a forward pass");
        }
        let grad = grad_res.contiguous()?.to_vec1::<f32>()?;
        let mut d_r = vec![0f32; n * c];
        let mut d_b = vec![0f32; v];
        with_values(retrieve, |r| {
            for (p, dg) in d_g.chunks_exact_mut(v.max(1)).enumerate() {
                let rp = &r[p * c..(p + 1) * c];
                let (all, hit, _) = self.row(dg, rp, p);
                let listed: Vec<(usize, f32)> = (0..self.k)
                    .filter(|&j| self.pad[p * self.k + j] == 0.0)
                    .map(|j| {
                        let i = self.index[p * self.k + j] as usize;
                        (i, grad[p] * (entry(dg, rp, i) - hit).exp())
                    })
                    .collect();
                kernels::scaled_exp_in_place(dg, all, grad[p]);
                let dr = &mut d_r[p * c..(p + 1) * c];
                kernels::scaled_exp(dr, rp, all, grad[p]);
                for (i, d) in listed {
                    if i < v { dg[i] -= d } else { dr[i - v] -= d }
                }
                for (b, &d) in d_b.iter_mut().zip(dg.iter()) {
                    *b += d;
                }
            }
            Ok(())
        })?;
        let (mut d_states, mut d_w) = (vec![0f32; n * h], vec![0f32; v * h]);
        let d_g = View::rows(&d_g, n, v);
        with_values(&weight.contiguous()?, |w| {
            product(&mut d_states, d_g, weight_view(w, v, h), false);
            Ok(())
        })?;
        with_values(&states.contiguous()?, |x| {
            product(&mut d_w, d_g.t(), View::rows(x, n, h), false);
            Ok(())
        })?;
        let mut d_weight = Vec::with_capacity(v * (h + 1));
        for (row, b) in d_w.chunks_exact(h.max(1)).zip(&d_b) {
            d_weight.extend_from_slice(row);
            d_weight.push(*b);
        }
        let device = states.device();
        Ok((
            Some(Tensor::from_vec(d_states, (n, h), device)?),
            Some(Tensor::from_vec(d_weight, (v, h + 1), device)?),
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
    use candle_nn::Module;

    use super::*;
    use crate::nets::cpu::checks::{assert_close, ramp, value_and_gradients};

    /// The loss on given joint scores, through candle's ops, and its gradient.
    fn on_scores(x: &Var, lists: &[Vec<u32>], w: &Tensor, n: usize) -> (f32, Vec<Vec<f32>>) {
        let (index, pad) = allowed_index(lists, -1e9, x.device()).unwrap();
        let per_position = unfused(x.as_tensor(), &index, &pad).unwrap();
        let l = ((per_position * w).unwrap().sum_all().unwrap() * (1.0 / n as f64)).unwrap();
        let g = l.backward().unwrap().get(x.as_tensor()).unwrap().to_vec2::<f32>().unwrap();
        (l.to_scalar::<f32>().unwrap(), g)
    }

    #[test]
    fn sums_the_probability_of_every_entry_that_says_the_word() {
        let d = Device::Cpu;
        // Rows [1, 2 | 0.5] and [−1, 0 | 3]: two generate entries, one retrieve entry.
        let x = Var::from_vec(vec![1.0f32, 2.0, 0.5, -1.0, 0.0, 3.0], (2, 3), &d).unwrap();
        let lists = [vec![0, 2], vec![2]];
        let (index, _) = allowed_index(&lists, -1e9, &d).unwrap();
        assert_eq!(index.to_vec2::<u32>().unwrap(), [[0, 2], [2, 2]]);
        let w = Tensor::from_vec(vec![1.0f32, 0.5], 2, &d).unwrap();
        let (got, grad) = on_scores(&x, &lists, &w, 2);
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
        let x = Var::from_vec(vec![0.0f32, -1e9], (1, 2), &d).unwrap();
        let ones = Tensor::ones(1, candle_core::DType::F32, &d).unwrap();
        let (l, grad) = on_scores(&x, &[vec![0]], &ones, 1);
        assert!(l.abs() < 1e-6 && grad[0].iter().all(|x| x.abs() < 1e-6), "{l} {grad:?}");
    }

    /// Rows wider than the kernels' lanes, allowed entries on both sides of the split, padded
    /// lists, a tie for the arg-max: the fused op equals candle's ops on the concatenated
    /// scores — value, every gradient (states, weight, bias, retrieve) and arg-max.
    #[test]
    fn equals_the_unfused_ops_on_the_concatenated_scores() {
        let d = Device::Cpu;
        let (n, h, v, c) = (5, 7, 21, 11);
        let states = Var::from_vec(ramp(n * h, 0.3), (n, h), &d).unwrap();
        let weight = Var::from_vec(ramp(v * h, 1.1), (v, h), &d).unwrap();
        let bias = Var::from_vec(ramp(v, 0.6), v, &d).unwrap();
        let mut r = ramp(n * c, 1.9);
        r[2 * c + 4] = 40.0;
        r[2 * c + 6] = 40.0;
        let retrieve = Var::from_vec(r, (n, c), &d).unwrap();
        let layer = Linear::new(weight.as_tensor().clone(), Some(bias.as_tensor().clone()));
        let lists = [vec![3], vec![1, 21, 30], vec![25], vec![0, 20], vec![22, 23]];
        let (index, pad) = allowed_index(&lists, -1e9, &d).unwrap();
        let w = Tensor::from_vec(vec![1.0f32, 0.5, 2.0, 1.0, 0.25], n, &d).unwrap();
        let vars = [&states, &weight, &bias, &retrieve];
        let (s, r) = (states.as_tensor(), retrieve.as_tensor());
        let loss = || joint_nll(s, &layer, r, &index, &pad, &w, 4).unwrap();
        let fused = value_and_gradients(&|| loss().loss, &vars);
        let plain = value_and_gradients(
            &|| {
                let scores = Tensor::cat(&[&layer.forward(s).unwrap(), r], 1).unwrap();
                let per_position = unfused(&scores, &index, &pad).unwrap();
                ((per_position * &w).unwrap().sum_all().unwrap() * 0.25).unwrap()
            },
            &vars,
        );
        assert_close(&fused, &plain);
        let scores = Tensor::cat(&[&layer.forward(s).unwrap(), r], 1).unwrap();
        assert_eq!(loss().best, scores.argmax(1).unwrap().to_vec1::<u32>().unwrap());
        assert_eq!(loss().best[2], (v + 4) as u32, "the first of two equal largest");
    }
}
