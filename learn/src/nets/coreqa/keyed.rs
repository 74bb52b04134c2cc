//! Teacher forcing's retrieve scores with the keys inside, as one candle op on the CPU,
//! forward and backward: position p of decoded row r scores candidate c as
//! `s_p · tanh(part[slot(r), c] + e[r])`. The keys, rows × candidates × hidden, were the
//! largest tensor of a COREQA batch (~1.3 M values a shard, four times the generate scores);
//! as a graph node they cost their own buffer forward, and backward a gradient buffer, candle's
//! zeroed accumulator and an add over it, then a pass to reach the parts and the encoding
//! share. Here each row's keys live only in a scratch block of `C × H` (in cache) while its
//! positions are scored, and are recomputed backward; padded candidates are never keyed.
//! Other devices run the same ops unfused (`retrieve::keys`, then `scores::retrieve_scores`).

use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};

use super::layout::row_starts;
use super::model::MASKED;
use super::retrieve::keys;
use super::scores::retrieve_scores;
use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels::{View, product};

/// Where each decoded row's positions and candidates are.
#[derive(Clone, Debug)]
pub struct KeyedRows {
    /// Positions of each row, packed row after row in `states`.
    pub steps: Vec<usize>,
    /// Each row's own candidates (the first of its `width` columns; the rest are [`MASKED`]).
    pub counts: Vec<usize>,
    /// Each row's database slot: its candidates' parts are rows `slot · width ..` of `parts`.
    pub row_slot: Vec<usize>,
    /// Candidate columns per slot.
    pub width: usize,
}

/// The retrieve scores `(n, width)` of the packed positions `states (n, H)`, from the
/// candidates' key parts `parts (slots × width, H)` and each row's encoding share
/// `e (rows, H)` (bias included).
pub fn keyed_scores(
    states: &Tensor,
    parts: &Tensor,
    e: &Tensor,
    rows: &KeyedRows,
) -> Result<Tensor> {
    let r = rows.steps.len();
    if rows.counts.len() != r || rows.row_slot.len() != r || e.dim(0)? != r {
        candle_core::bail!("keyed scores: {r} rows of steps, {} of encodings", e.dim(0)?);
    }
    let slots_width = parts.dim(0)?;
    if rows.counts.iter().any(|&k| k > rows.width)
        || rows.row_slot.iter().any(|&s| (s + 1) * rows.width > slots_width)
    {
        candle_core::bail!("keyed scores: a row's candidates are past the parts");
    }
    if fusable(states) {
        let op = rows.clone();
        return states.contiguous()?.apply_op3(&parts.contiguous()?, &e.contiguous()?, op);
    }
    let keys = keys(parts, e, rows.width, &rows.row_slot)?;
    retrieve_scores(states, &keys, &rows.steps, &rows.counts)
}

// One key vector, `o = tanh(p + e)`, and its backward, `dp += d ⊙ (1 − k²)`, `de += …` the
// same, compiled for AVX2 + FMA where the CPU has them (the tanh is most of the keys' cost).
crate::simd_dispatch!(fn key(o: &mut [f32], p: &[f32], e: &[f32]) => key_portable);
crate::simd_dispatch!(fn key_back(dp: &mut [f32], de: &mut [f32], dk: &[f32], k: &[f32]) => key_back_portable);

#[inline(always)]
fn key_portable(o: &mut [f32], p: &[f32], e: &[f32]) {
    for ((o, &p), &e) in o.iter_mut().zip(p).zip(e) {
        *o = crate::nets::kernels::tanh(p + e);
    }
}

#[inline(always)]
fn key_back_portable(dp: &mut [f32], de: &mut [f32], dk: &[f32], k: &[f32]) {
    for (((dp, de), &dk), &k) in dp.iter_mut().zip(de.iter_mut()).zip(dk).zip(k) {
        let d = dk * (1.0 - k * k);
        *dp += d;
        *de += d;
    }
}

impl KeyedRows {
    /// Row `r`'s keys, `counts[r] × h`, into `out`.
    fn keys_of(&self, r: usize, parts: &[f32], e: &[f32], h: usize, out: &mut [f32]) {
        let base = self.row_slot[r] * self.width;
        let er = &e[r * h..(r + 1) * h];
        for c in 0..self.counts[r] {
            key(&mut out[c * h..(c + 1) * h], &parts[(base + c) * h..(base + c + 1) * h], er);
        }
    }
}

impl CustomOp3 for KeyedRows {
    fn name(&self) -> &'static str {
        "coreqa-keyed-retrieve-scores"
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
        let ((_, h2), (_, h3)) = (l2.shape().dims2()?, l3.shape().dims2()?);
        if h != h2 || h != h3 || self.steps.iter().sum::<usize>() != n {
            candle_core::bail!("keyed scores: shapes do not fit");
        }
        let s = values(s1, l1, "keyed scores: states")?;
        let parts = values(s2, l2, "keyed scores: candidate parts")?;
        let e = values(s3, l3, "keyed scores: encoding share")?;
        let w = self.width;
        let mut out = vec![MASKED; n * w];
        let (mut keys, mut block) = (vec![0f32; w * h], Vec::new());
        for (r, (start, t)) in row_starts(&self.steps).enumerate() {
            let k = self.counts[r];
            if t == 0 || k == 0 {
                continue;
            }
            self.keys_of(r, parts, e, h, &mut keys);
            block.resize(t * k, 0.0);
            let states = View::rows(&s[start * h..(start + t) * h], t, h);
            product(&mut block, states, View::rows(&keys, k, h).t(), false);
            for (row, scores) in
                out[start * w..(start + t) * w].chunks_exact_mut(w).zip(block.chunks_exact(k))
            {
                row[..k].copy_from_slice(scores);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, w))))
    }

    fn bwd(
        &self,
        states: &Tensor,
        parts: &Tensor,
        e: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let ((n, h), (slots_width, _), rows) = (states.dims2()?, parts.dims2()?, e.dim(0)?);
        let w = self.width;
        let grad_res = grad_res.contiguous()?;
        let (mut d_s, mut d_parts, mut d_e) =
            (vec![0f32; n * h], vec![0f32; slots_width * h], vec![0f32; rows * h]);
        with_values(states, |s| {
            with_values(parts, |p| {
                with_values(e, |ev| {
                    with_values(&grad_res, |g| {
                        let (mut keys, mut d_keys) = (vec![0f32; w * h], vec![0f32; w * h]);
                        let mut block = Vec::new();
                        for (r, (start, t)) in row_starts(&self.steps).enumerate() {
                            let k = self.counts[r];
                            if t == 0 || k == 0 {
                                continue;
                            }
                            self.keys_of(r, p, ev, h, &mut keys);
                            // The row's gradient over its own candidates (the masked columns
                            // are constants: no gradient flows through them).
                            block.clear();
                            for row in g[start * w..(start + t) * w].chunks_exact(w) {
                                block.extend_from_slice(&row[..k]);
                            }
                            let grad = View::rows(&block, t, k);
                            let keys_r = View::rows(&keys, k, h);
                            product(&mut d_s[start * h..(start + t) * h], grad, keys_r, false);
                            let states_r = View::rows(&s[start * h..(start + t) * h], t, h);
                            product(&mut d_keys, grad.t(), states_r, false);
                            let base = self.row_slot[r] * w;
                            let de = &mut d_e[r * h..(r + 1) * h];
                            for c in 0..k {
                                let dp = &mut d_parts[(base + c) * h..(base + c + 1) * h];
                                let at = c * h..(c + 1) * h;
                                key_back(dp, de, &d_keys[at.clone()], &keys[at]);
                            }
                        }
                        Ok(())
                    })
                })
            })
        })?;
        let device = states.device();
        Ok((
            Some(Tensor::from_vec(d_s, (n, h), device)?),
            Some(Tensor::from_vec(d_parts, (slots_width, h), device)?),
            Some(Tensor::from_vec(d_e, (rows, h), device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;
    use crate::nets::coreqa::scores::retrieve_unfused;
    use crate::nets::cpu::checks::{assert_close, ramp, value_and_gradients as run};

    /// The op equals the keys and scores of candle's ops, forward and backward, with rows of 0, 1 and many positions, rows sharing a
    /// slot, rows with fewer candidates than the width and a row with none.
    #[test]
    fn equals_the_unfused_keys_and_scores_forward_and_backward() {
        let d = Device::Cpu;
        let (h, width, slots) = (7, 5, 2);
        let rows = KeyedRows {
            steps: vec![3, 0, 1, 20, 2],
            counts: vec![5, 2, 4, 3, 0],
            row_slot: vec![1, 0, 1, 0, 1],
            width,
        };
        let r = rows.steps.len();
        let n: usize = rows.steps.iter().sum();
        let s = Var::from_vec(ramp(n * h, 0.1), (n, h), &d).unwrap();
        let p = Var::from_vec(ramp(slots * width * h, 0.9), (slots * width, h), &d).unwrap();
        let e = Var::from_vec(ramp(r * h, 1.7), (r, h), &d).unwrap();
        let vars = [&s, &p, &e];
        let fused = run(
            &|| keyed_scores(s.as_tensor(), p.as_tensor(), e.as_tensor(), &rows).unwrap(),
            &vars,
        );
        let unfused = run(
            &|| {
                let k = keys(p.as_tensor(), e.as_tensor(), width, &rows.row_slot).unwrap();
                retrieve_unfused(s.as_tensor(), &k, &rows.steps, &rows.counts).unwrap()
            },
            &vars,
        );
        assert_close(&fused, &unfused);
        let scores = &fused[0];
        assert!(scores[..3 * width].chunks(width).all(|row| row.iter().all(|&x| x > MASKED)));
        assert_eq!(scores[3 * width + 4], MASKED, "row 2 has 4 of 5");
        assert!(scores[(n - 2) * width..].iter().all(|&x| x == MASKED), "row 4 has none");
    }
}
