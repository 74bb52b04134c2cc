//! The decoder's teacher-forced inputs laid out for the recurrence, one candle op on the CPU:
//! the word and selective-read share of every target position (packed, row by row) plus the
//! row's interaction share, placed at the row's rank in a time-major `(steps, rows, 3H)`
//! tensor padded with zeros, the recurrence's own layout (`nets::fused` runs the rows longest
//! first), so no transposed copy of the largest tensor of a batch (and its gradient) is made. Built from tensor ops this was a
//! zero tensor, a scatter, a reshape, a gather and a broadcast add — five full-size buffers
//! and gradients, and a strided column reduce backward; fused it is one pass each way.

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{fusable, values};

/// Where each decoded row goes: `rank[r]` is row r's place, `steps[r]` its positions, and
/// every row is padded to `width` steps.
#[derive(Clone, Debug)]
pub struct Layout3 {
    pub rank: Vec<usize>,
    pub steps: Vec<usize>,
    pub width: usize,
}

/// `out[t, rank[r]] = words[start(r) + t] + encoding[r]` for `t < steps[r]`, 0 past it.
/// `words (positions, 3H)`, `encoding (rows, 3H)` → `(width, rows, 3H)`.
pub fn lay_out(words: &Tensor, encoding: &Tensor, layout: &Layout3) -> Result<Tensor> {
    let rows = layout.rank.len();
    let positions: usize = layout.steps.iter().sum();
    if layout.steps.len() != rows
        || layout.steps.iter().any(|&t| t > layout.width)
        || words.dim(0)? != positions
        || encoding.dim(0)? != rows
    {
        candle_core::bail!("decoder inputs: the layout does not fit {positions} positions");
    }
    if fusable(words) {
        return words.contiguous()?.apply_op2(&encoding.contiguous()?, layout.clone());
    }
    unfused(words, encoding, layout)
}

/// Each row's first position and its length, for rows of `steps[r]` positions packed one after
/// another (the decoder inputs here, the retrieve scores in `scores.rs`).
pub(super) fn row_starts(steps: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    steps.iter().scan(0, |at, &t| {
        let start = *at;
        *at += t;
        Some((start, t))
    })
}

/// [`lay_out`] from tensor ops (other devices).
fn unfused(words: &Tensor, encoding: &Tensor, layout: &Layout3) -> Result<Tensor> {
    let (rows, positions) = (layout.rank.len(), words.dim(0)?);
    let (device, three_h) = (words.device(), words.dim(1)?);
    let mut at = Vec::with_capacity(positions);
    for (r, &t) in layout.steps.iter().enumerate() {
        at.extend((0..t).map(|step| (step * rows + layout.rank[r]) as u32));
    }
    let at = Tensor::from_vec(at, positions, device)?;
    let mut order = vec![0u32; rows];
    for (r, &place) in layout.rank.iter().enumerate() {
        order[place] = r as u32;
    }
    let order = Tensor::from_vec(order, rows, device)?;
    let encoding = encoding.index_select(&order, 0)?.unsqueeze(0)?;
    let padded = Tensor::zeros((layout.width * rows, three_h), words.dtype(), device)?
        .index_add(&at, words, 0)?
        .reshape((layout.width, rows, three_h))?;
    // Zero past each row's steps, as the fused op leaves them.
    let mut keep = vec![0f32; layout.width * rows];
    for (r, &t) in layout.steps.iter().enumerate() {
        (0..t).for_each(|step| keep[step * rows + layout.rank[r]] = 1.0);
    }
    let keep = Tensor::from_vec(keep, (layout.width, rows, 1), device)?;
    padded.broadcast_add(&encoding)?.broadcast_mul(&keep)
}

impl CustomOp2 for Layout3 {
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
        let (_, d) = l1.shape().dims2()?;
        let (words, encoding) =
            (values(s1, l1, "decoder inputs: words")?, values(s2, l2, "decoder inputs: encoding")?);
        let rows = self.rank.len();
        let mut out = vec![0f32; self.width * rows * d];
        for (r, (start, t)) in row_starts(&self.steps).enumerate() {
            let e = &encoding[r * d..(r + 1) * d];
            for (step, w) in words[start * d..(start + t) * d].chunks_exact(d).enumerate() {
                let o = &mut out[(step * rows + self.rank[r]) * d..][..d];
                for ((o, &w), &e) in o.iter_mut().zip(w).zip(e) {
                    *o = w + e;
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((self.width, rows, d))))
    }

    fn bwd(
        &self,
        words: &Tensor,
        _encoding: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (n, d) = words.dims2()?;
        let rows = self.rank.len();
        let g = grad_res.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let (mut d_words, mut d_encoding) = (vec![0f32; n * d], vec![0f32; rows * d]);
        for (r, (start, t)) in row_starts(&self.steps).enumerate() {
            let de = &mut d_encoding[r * d..(r + 1) * d];
            let dst = d_words[start * d..(start + t) * d].chunks_exact_mut(d);
            for (step, dw) in dst.enumerate() {
                let src = &g[(step * rows + self.rank[r]) * d..][..d];
                dw.copy_from_slice(src);
                for (a, &x) in de.iter_mut().zip(src) {
                    *a += x;
                }
            }
        }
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

    /// The fused op equals the tensor ops (what other devices run), values and gradients,
    /// with an empty row and rows out of rank order.
    #[test]
    fn equals_the_unfused_ops_forward_and_backward() {
        let dev = Device::Cpu;
        let layout = Layout3 { rank: vec![2, 0, 3, 1], steps: vec![2, 4, 0, 3], width: 4 };
        let (n, d) = (9, 3);
        let ramp = |len: usize, o: f32| -> Vec<f32> {
            (0..len).map(|i| (i as f32 * 0.37 + o).sin()).collect()
        };
        let words = Var::from_vec(ramp(n * d, 0.2), (n, d), &dev).unwrap();
        let encoding = Var::from_vec(ramp(4 * d, 1.4), (4, d), &dev).unwrap();
        let weights = Tensor::from_vec(ramp(4 * 4 * d, 2.6), (4, 4, d), &dev).unwrap();
        // (width 4 × rows 4: the weights' shape reads either way.)
        let run = |out: Tensor| -> Vec<Vec<f32>> {
            let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let grads = (&out * &weights).unwrap().sum_all().unwrap().backward().unwrap();
            vec![
                flat(&out),
                flat(grads.get(words.as_tensor()).unwrap()),
                flat(grads.get(encoding.as_tensor()).unwrap()),
            ]
        };
        let fused = run(lay_out(words.as_tensor(), encoding.as_tensor(), &layout).unwrap());
        let plain = run(unfused(words.as_tensor(), encoding.as_tensor(), &layout).unwrap());
        for (i, (x, y)) in fused.iter().zip(&plain).enumerate() {
            assert!(x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-6), "output {i}");
        }
        // Row 0 (rank 2), step 1: its second word plus its encoding; row 2 (rank 3) is empty.
        let (w, e) = (ramp(n * d, 0.2), ramp(4 * d, 1.4));
        let at = (4 + 2) * d;
        assert!((fused[0][at] - (w[d] + e[0])).abs() < 1e-6);
        assert!((0..4).all(|step| fused[0][(step * 4 + 3) * d..][..d].iter().all(|&x| x == 0.0)));
    }
}
