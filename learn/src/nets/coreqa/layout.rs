//! The decoder's teacher-forced inputs laid out for the recurrence, one candle op on the CPU:
//! the word and selective-read share of every target position (row by row) plus its row's
//! interaction share, moved to the recurrence's packed order (`nets::fused`,
//! `Recurrence::packed`: step 0 of every row, then step 1 of the rows still running, … with
//! the rows longest first), so no padding is stored, computed or given a gradient. Built from
//! tensor ops this is two gathers and an add — three buffers and gradients of the batch's
//! largest width; fused it is one pass each way.

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{fusable, values, with_values};

/// Where each target position goes: position `p` (row by row, `steps[r]` each) moves to
/// `at[p]` of the packed order, a permutation of the positions.
#[derive(Clone, Debug)]
pub struct Packing {
    pub at: Vec<u32>,
    pub steps: Vec<usize>,
}

impl Packing {
    /// The packed order of rows with `steps[r]` positions each, run longest first (ties in
    /// row order): row r's step t goes to `starts[t] + rank[r]`, `starts[t]` being the places
    /// of the steps before t.
    pub fn longest_first(steps: &[usize]) -> Packing {
        let mut order: Vec<usize> = (0..steps.len()).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(steps[i]));
        let mut rank = vec![0; steps.len()];
        for (place, &i) in order.iter().enumerate() {
            rank[i] = place;
        }
        let longest = steps.iter().copied().max().unwrap_or(0);
        let mut starts = Vec::with_capacity(longest);
        let mut at = 0;
        for t in 0..longest {
            starts.push(at);
            at += steps.iter().filter(|&&s| s > t).count();
        }
        let mut at = Vec::with_capacity(steps.iter().sum());
        for (r, &t) in steps.iter().enumerate() {
            at.extend((0..t).map(|t| (starts[t] + rank[r]) as u32));
        }
        Packing { at, steps: steps.to_vec() }
    }

    /// The rows' steps in the packed order's row order (longest first), what
    /// `Recurrence::packed` takes.
    pub fn sorted_steps(&self) -> Vec<usize> {
        let mut sorted = self.steps.clone();
        sorted.sort_by(|a, b| b.cmp(a));
        sorted
    }

    /// The row of each position, row by row.
    fn row_of(&self) -> impl Iterator<Item = usize> + '_ {
        self.steps.iter().enumerate().flat_map(|(r, &t)| std::iter::repeat_n(r, t))
    }
}

/// Each row's first position and its length, for rows of `steps[r]` positions packed one after
/// another (the decoder inputs here, the retrieve scores in `scores.rs` and `keyed.rs`).
pub(super) fn row_starts(steps: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    steps.iter().scan(0, |at, &t| {
        let start = *at;
        *at += t;
        Some((start, t))
    })
}

/// `out[at[p]] = words[p] + encoding[row of p]`: `words (positions, 3H)`, `encoding (rows,
/// 3H)` → `(positions, 3H)` in the packed order.
pub fn lay_out(words: &Tensor, encoding: &Tensor, packing: &Packing) -> Result<Tensor> {
    let positions: usize = packing.steps.iter().sum();
    if packing.at.len() != positions
        || words.dim(0)? != positions
        || encoding.dim(0)? != packing.steps.len()
        || packing.at.iter().any(|&a| a as usize >= positions)
    {
        candle_core::bail!("decoder inputs: the packing does not fit {positions} positions");
    }
    if fusable(words) {
        return words.contiguous()?.apply_op2(&encoding.contiguous()?, packing.clone());
    }
    unfused(words, encoding, packing)
}

/// [`lay_out`] from tensor ops (other devices).
fn unfused(words: &Tensor, encoding: &Tensor, packing: &Packing) -> Result<Tensor> {
    let (positions, device) = (packing.at.len(), words.device());
    let mut from = vec![0u32; positions];
    let mut row = vec![0u32; positions];
    for (p, r) in packing.row_of().enumerate() {
        from[packing.at[p] as usize] = p as u32;
        row[packing.at[p] as usize] = r as u32;
    }
    let from = Tensor::from_vec(from, positions, device)?;
    let row = Tensor::from_vec(row, positions, device)?;
    words.index_select(&from, 0)? + encoding.index_select(&row, 0)?
}

impl CustomOp2 for Packing {
    fn name(&self) -> &'static str {
        "coreqa-decoder-inputs"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, d) = l1.shape().dims2()?;
        let (words, encoding) =
            (values(s1, l1, "decoder inputs: words")?, values(s2, l2, "decoder inputs: encoding")?);
        let mut out = vec![0f32; n * d];
        for ((w, &at), r) in words.chunks_exact(d).zip(&self.at).zip(self.row_of()) {
            let e = &encoding[r * d..(r + 1) * d];
            let o = &mut out[at as usize * d..][..d];
            for ((o, &w), &e) in o.iter_mut().zip(w).zip(e) {
                *o = w + e;
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, d))))
    }

    fn bwd(
        &self,
        words: &Tensor,
        _encoding: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (n, d) = words.dims2()?;
        let rows = self.steps.len();
        let (mut d_words, mut d_encoding) = (vec![0f32; n * d], vec![0f32; rows * d]);
        with_values(&grad_res.contiguous()?, |g| {
            for ((dw, &at), r) in d_words.chunks_exact_mut(d).zip(&self.at).zip(self.row_of()) {
                let src = &g[at as usize * d..][..d];
                dw.copy_from_slice(src);
                for (a, &x) in d_encoding[r * d..(r + 1) * d].iter_mut().zip(src) {
                    *a += x;
                }
            }
            Ok(())
        })?;
        let device = words.device();
        Ok((
            Some(Tensor::from_vec(d_words, (n, d), device)?),
            Some(Tensor::from_vec(d_encoding, (rows, d), device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;
    use crate::nets::cpu::checks::{assert_close, ramp, value_and_gradients};

    /// Rows of 2, 4, 0 and 3 steps: run longest first (4, 3, 2), step 0 of every row, then
    /// step 1 of those still running, ….
    #[test]
    fn packs_step_by_step_longest_first() {
        let packing = Packing::longest_first(&[2, 4, 0, 3]);
        // Places: step 0 → 0 (row 1), 1 (row 3), 2 (row 0); step 1 → 3, 4, 5; step 2 → 6
        // (row 1), 7 (row 3); step 3 → 8 (row 1).
        assert_eq!(packing.at, [2, 5, 0, 3, 6, 8, 1, 4, 7]);
        assert_eq!(packing.sorted_steps(), [4, 3, 2, 0]);
    }

    /// The fused op equals the tensor ops (what other devices run), values and gradients,
    /// with an empty row and rows out of rank order.
    #[test]
    fn equals_the_unfused_ops_forward_and_backward() {
        let dev = Device::Cpu;
        let packing = Packing::longest_first(&[2, 4, 0, 3]);
        let (n, d) = (9, 3);
        let words = Var::from_vec(ramp(n * d, 0.2), (n, d), &dev).unwrap();
        let encoding = Var::from_vec(ramp(4 * d, 1.4), (4, d), &dev).unwrap();
        let (w, e) = (words.as_tensor(), encoding.as_tensor());
        let fused = value_and_gradients(&|| lay_out(w, e, &packing).unwrap(), &[&words, &encoding]);
        let plain = value_and_gradients(&|| unfused(w, e, &packing).unwrap(), &[&words, &encoding]);
        assert_close(&fused, &plain);
        // Row 0's second word (position 1) goes to place 5, plus row 0's encoding.
        let (w, e) = (ramp(n * d, 0.2), ramp(4 * d, 1.4));
        assert!((fused[0][5 * d] - (w[d] + e[0])).abs() < 1e-6);
    }
}
