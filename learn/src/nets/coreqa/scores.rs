//! Retrieve scores over keys already built, as one candle op on the CPU, forward and
//! backward: `k_c · s` of every position over its own row's candidates. Greedy decoding builds
//! its keys once per batch and scores each step with this; teacher forcing uses `keyed.rs`,
//! which builds the keys inside its op, and falls back to this on other devices. Built from
//! tensor ops the scores were padded to the longest utterance, masked, reshaped and gathered
//! back — each a full-size pass and a gradient buffer. Other devices run those ops unfused.

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

use super::layout::row_starts;
use super::model::MASKED;
use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels::{View, product};

/// The retrieve scores of packed positions: `states (n, H)` holds each decoded row's
/// positions one after another, `steps[r]` of them for row `r`; `keys (rows, C, H)`; row `r`
/// has `counts[r]` candidates and its other columns are [`MASKED`]. Returns `(n, C)`.
pub fn retrieve_scores(
    states: &Tensor,
    keys: &Tensor,
    steps: &[usize],
    counts: &[usize],
) -> Result<Tensor> {
    let (rows, c, _) = keys.dims3()?;
    if steps.len() != rows || counts.len() != rows || counts.iter().any(|&k| k > c) {
        candle_core::bail!("retrieve scores: {rows} rows of keys, {} of steps", steps.len());
    }
    if fusable(states) {
        let op = Retrieve { steps: steps.to_vec(), counts: counts.to_vec() };
        return states.contiguous()?.apply_op2(&keys.contiguous()?, op);
    }
    retrieve_unfused(states, keys, steps, counts)
}

/// [`retrieve_scores`] from tensor ops (other devices): every position's row of keys.
pub(super) fn retrieve_unfused(
    states: &Tensor,
    keys: &Tensor,
    steps: &[usize],
    counts: &[usize],
) -> Result<Tensor> {
    let (rows, c, _) = keys.dims3()?;
    let device = states.device();
    let row_of: Vec<u32> =
        steps.iter().enumerate().flat_map(|(r, &t)| std::iter::repeat_n(r as u32, t)).collect();
    // Masked entries are constants (no gradient through them), as in the fused op.
    let keep: Vec<f32> =
        counts.iter().flat_map(|&k| (0..c).map(move |j| f32::from(u8::from(j < k)))).collect();
    let n = row_of.len();
    let row_of = Tensor::from_vec(row_of, n, device)?;
    let keep = Tensor::from_vec(keep, (rows, c), device)?.index_select(&row_of, 0)?;
    let fill = ((1.0 - &keep)? * f64::from(MASKED))?;
    let keys = keys.index_select(&row_of, 0)?;
    (keys.matmul(&states.unsqueeze(2)?)?.squeeze(2)? * keep)? + fill
}

struct Retrieve {
    steps: Vec<usize>,
    counts: Vec<usize>,
}

impl CustomOp2 for Retrieve {
    fn name(&self) -> &'static str {
        "coreqa-retrieve-scores"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, h) = l1.shape().dims2()?;
        let (_, c, h2) = l2.shape().dims3()?;
        if h != h2 || self.steps.iter().sum::<usize>() != n {
            candle_core::bail!("retrieve scores: shapes do not fit");
        }
        let (s, k) =
            (values(s1, l1, "coreqa scores: states")?, values(s2, l2, "coreqa scores: keys")?);
        let mut out = vec![MASKED; n * c];
        for (r, (start, t)) in row_starts(&self.steps).enumerate() {
            let block = &mut out[start * c..(start + t) * c];
            let states = View::rows(&s[start * h..(start + t) * h], t, h);
            let keys = View::rows(&k[r * c * h..(r + 1) * c * h], c, h).t();
            product(block, states, keys, false);
            for row in block.chunks_exact_mut(c) {
                row[self.counts[r]..].fill(MASKED);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, c))))
    }

    fn bwd(
        &self,
        states: &Tensor,
        keys: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let ((n, h), (rows, c, _)) = (states.dims2()?, keys.dims3()?);
        let mut g = grad_res.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let (mut d_s, mut d_k) = (vec![0f32; n * h], vec![0f32; rows * c * h]);
        with_values(states, |s| {
            with_values(keys, |k| {
                for (r, (start, t)) in row_starts(&self.steps).enumerate() {
                    // The masked columns are constants: no gradient flows through them.
                    let block = &mut g[start * c..(start + t) * c];
                    for row in block.chunks_exact_mut(c) {
                        row[self.counts[r]..].fill(0.0);
                    }
                    let block = View::rows(block, t, c);
                    let keys = View::rows(&k[r * c * h..(r + 1) * c * h], c, h);
                    product(&mut d_s[start * h..(start + t) * h], block, keys, false);
                    let states = View::rows(&s[start * h..(start + t) * h], t, h);
                    product(&mut d_k[r * c * h..(r + 1) * c * h], block.t(), states, false);
                }
                Ok(())
            })
        })?;
        let device = states.device();
        Ok((
            Some(Tensor::from_vec(d_s, (n, h), device)?),
            Some(Tensor::from_vec(d_k, (rows, c, h), device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;
    use crate::nets::cpu::checks::{WEIGHT_OFFSET, assert_close, ramp, value_and_gradients as run};

    /// The op equals plain loops and candle's ops, forward and backward, with rows of 0, 1
    /// and more positions (more than the products' AXPY limit) and rows with fewer candidates.
    #[test]
    fn equal_the_unfused_ops_forward_and_backward() {
        let d = Device::Cpu;
        let (h, c) = (6, 5);
        let steps = [3, 0, 1, 20];
        let counts = [5, 2, 4, 3];
        let n: usize = steps.iter().sum();
        let s = Var::from_vec(ramp(n * h, 0.1), (n, h), &d).unwrap();
        let k = Var::from_vec(ramp(steps.len() * c * h, 0.9), (steps.len(), c, h), &d).unwrap();
        let fused = run(
            &|| retrieve_scores(s.as_tensor(), k.as_tensor(), &steps, &counts).unwrap(),
            &[&s, &k],
        );
        // By plain loops: the value, and the gradients of `Σ weight · value`.
        let (sv, kv) = (ramp(n * h, 0.1), ramp(steps.len() * c * h, 0.9));
        let w = ramp(n * c, WEIGHT_OFFSET);
        let (mut out, mut d_s, mut d_k) =
            (vec![MASKED; n * c], vec![0f32; n * h], vec![0f32; steps.len() * c * h]);
        let mut p = 0;
        for (r, (&t, &count)) in steps.iter().zip(&counts).enumerate() {
            for _ in 0..t {
                for j in 0..count {
                    let key = &kv[(r * c + j) * h..][..h];
                    let state = &sv[p * h..][..h];
                    out[p * c + j] = state.iter().zip(key).map(|(a, b)| a * b).sum();
                    for x in 0..h {
                        d_s[p * h + x] += w[p * c + j] * key[x];
                        d_k[(r * c + j) * h + x] += w[p * c + j] * state[x];
                    }
                }
                p += 1;
            }
        }
        assert_close(&fused, &[out, d_s, d_k]);
        let unfused = run(
            &|| retrieve_unfused(s.as_tensor(), k.as_tensor(), &steps, &counts).unwrap(),
            &[&s, &k],
        );
        assert_close(&fused, &unfused);
        assert!(fused[0].chunks(c).nth(3).unwrap()[4] == MASKED, "row 0 has 5, row 2 has 4");
    }
}
