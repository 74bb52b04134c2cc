//! The bidirectional GRU that encodes the facts' token sequences (§5.1, "a bidirectional gated
//! recurrent unit network of size 100"): a forward and a backward [`Gru`] over word embeddings,
//! every sequence of a call in one fused pass per direction. It yields each token's state
//! (both directions at that token) and each sequence's encoding (both directions' final
//! states); an empty sequence encodes as zeros.

use candle_core::{Result, Tensor};
use candle_nn::VarBuilder;

use crate::nets::gru::{Gru, gru};

/// Weights under `forward.*` and `backward.*` (PyTorch names, `…_l0`).
#[derive(Clone, Debug)]
pub struct BiGru {
    forward: Gru,
    backward: Gru,
    hidden: usize,
}

/// What [`BiGru::encode`] returns.
pub struct Encoded {
    /// `(tokens, 2 × hidden)`: every token of every sequence, in order.
    pub tokens: Tensor,
    /// `(sequences, 2 × hidden)`.
    pub sequences: Tensor,
}

impl BiGru {
    pub fn new(in_dim: usize, hidden: usize, vb: VarBuilder) -> Result<BiGru> {
        Ok(BiGru {
            forward: gru(in_dim, hidden, 0, vb.pp("forward"))?,
            backward: gru(in_dim, hidden, 0, vb.pp("backward"))?,
            hidden,
        })
    }

    /// Width of a token state or a sequence encoding.
    pub fn dim(&self) -> usize {
        2 * self.hidden
    }

    /// Encodes `sequences` of ids into `embedding (words, in_dim)`. The input projection
    /// `W_ih x + b_ih` runs on the real tokens only (values are 3.6 tokens on average, the
    /// longest 12), and is then laid out padded for the recurrence, whose padded steps are
    /// never read.
    pub fn encode(&self, sequences: &[Vec<u32>], embedding: &Tensor) -> Result<Encoded> {
        let n = sequences.len();
        let steps = sequences.iter().map(Vec::len).max().unwrap_or(0).max(1);
        // Padded rows hold the sequences longest first, so the recurrence's products skip
        // the rows that have ended (`nets::fused`); `rank[i]` is sequence i's row.
        let mut order: Vec<usize> = (0..n).collect();
        order.sort_by_key(|&i| std::cmp::Reverse(sequences[i].len()));
        let mut rank = vec![0; n];
        for (row, &i) in order.iter().enumerate() {
            rank[i] = row;
        }
        let lengths: Vec<usize> = order.iter().map(|&i| sequences[i].len()).collect();
        let ids: Vec<u32> = sequences.iter().flatten().copied().collect();
        let total = ids.len();
        // Which projected token feeds each padded step, in each direction; the row `total`
        // is a zero row, for padding. Where each token's state is, and each sequence's finals;
        // the row `n · steps` of the states is a zero row, for empty sequences.
        let zero_in = total as u32;
        let mut in_f = vec![zero_in; n * steps];
        let mut in_b = vec![zero_in; n * steps];
        let zero = (n * steps) as u32;
        let (mut at_f, mut at_b) = (Vec::with_capacity(total), Vec::with_capacity(total));
        let (mut last_f, mut last_b) = (Vec::with_capacity(n), Vec::with_capacity(n));
        let mut offset = 0;
        for (i, s) in sequences.iter().enumerate() {
            let (len, i) = (s.len(), rank[i]);
            for j in 0..len {
                in_f[i * steps + j] = (offset + j) as u32;
                in_b[i * steps + (len - 1 - j)] = (offset + j) as u32;
                at_f.push((i * steps + j) as u32);
                at_b.push((i * steps + len - 1 - j) as u32);
            }
            let last = if len == 0 { zero } else { (i * steps + len - 1) as u32 };
            last_f.push(last);
            last_b.push(last);
            offset += len;
        }
        let device = embedding.device();
        let index = |at: Vec<u32>| -> Result<Tensor> {
            let k = at.len();
            Tensor::from_vec(at, k, device)
        };
        let xs = if total == 0 { None } else { Some(embedding.index_select(&index(ids)?, 0)?) };
        let run = |layer: &Gru, at: Vec<u32>| -> Result<Tensor> {
            let h3 = 3 * self.hidden;
            let zero_row = Tensor::zeros((1, h3), embedding.dtype(), device)?;
            let projected = match &xs {
                Some(xs) => {
                    let (w_ih, b_ih) = layer.input_weights();
                    let gi = xs.matmul(&w_ih.t()?)?.broadcast_add(b_ih)?;
                    Tensor::cat(&[gi, zero_row], 0)?
                }
                None => zero_row,
            };
            let gi = projected.index_select(&index(at)?, 0)?.reshape((n, steps, h3))?;
            let hs = layer.recur(&gi, &lengths)?.reshape((n * steps, self.hidden))?;
            let zero = Tensor::zeros((1, self.hidden), hs.dtype(), device)?;
            Tensor::cat(&[hs, zero], 0)
        };
        let (hf, hb) = (run(&self.forward, in_f)?, run(&self.backward, in_b)?);
        let pick = |h: &Tensor, at: Vec<u32>| -> Result<Tensor> { h.index_select(&index(at)?, 0) };
        let tokens = if at_f.is_empty() {
            Tensor::zeros((0, self.dim()), hf.dtype(), device)?
        } else {
            Tensor::cat(&[pick(&hf, at_f)?, pick(&hb, at_b)?], 1)?
        };
        let sequences = Tensor::cat(&[pick(&hf, last_f)?, pick(&hb, last_b)?], 1)?;
        Ok(Encoded { tokens, sequences })
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{DType, Device};

    use super::*;
    use crate::nets::SeededInit;

    /// Each sequence's encoding is what the layers give it alone, reversed for the backward
    /// direction, whatever else is in the call (padding never leaks in).
    #[test]
    fn encodes_each_sequence_as_if_alone() {
        let init = SeededInit::new(3);
        let vb = init.var_builder(&Device::Cpu);
        let bigru = BiGru::new(4, 3, vb.pp("facts")).unwrap();
        let embedding = Tensor::randn(0f32, 1.0, (6, 4), &Device::Cpu).unwrap();
        let all = bigru.encode(&[vec![1, 2, 3], vec![], vec![5, 4]], &embedding).unwrap();
        assert_eq!(all.tokens.dims(), [5, 6]);
        assert_eq!(all.sequences.dims(), [3, 6]);
        let alone = bigru.encode(&[vec![5, 4]], &embedding).unwrap();
        let diff = |a: &Tensor, b: &Tensor| {
            (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap()
        };
        assert!(diff(&all.sequences.get(2).unwrap(), &alone.sequences.get(0).unwrap()) < 1e-6);
        assert!(diff(&all.tokens.narrow(0, 3, 2).unwrap(), &alone.tokens) < 1e-6);
        let empty = all.sequences.get(1).unwrap().abs().unwrap().sum_all().unwrap();
        assert_eq!(empty.to_dtype(DType::F32).unwrap().to_scalar::<f32>().unwrap(), 0.0);
        // The backward final state of [5, 4] is the backward layer's state after 4 then 5,
        // which is the backward half of the first token's state.
        let first = alone.tokens.get(0).unwrap().narrow(0, 3, 3).unwrap();
        assert!(diff(&first, &alone.sequences.get(0).unwrap().narrow(0, 3, 3).unwrap()) < 1e-6);
    }
}
