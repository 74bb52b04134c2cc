//! The bidirectional GRU that encodes the facts' token sequences (§5.1, "a bidirectional gated
//! recurrent unit network of size 100"): a forward and a backward [`Gru`] over word embeddings,
//! every sequence of a call in one fused pass per direction. It yields each token's state
//! (both directions at that token) and each sequence's encoding (both directions' final
//! states); an empty sequence encodes as zeros.

use candle_core::{Result, Tensor};
use candle_nn::VarBuilder;

use super::layout::Packing;
use crate::nets::gru::{Gru, GruCell, gru};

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
    pub fn new(in_dim: usize, hidden: usize, cell: GruCell, vb: VarBuilder) -> Result<BiGru> {
        Ok(BiGru {
            forward: gru(in_dim, hidden, 0, cell, vb.pp("forward"))?,
            backward: gru(in_dim, hidden, 0, cell, vb.pp("backward"))?,
            hidden,
        })
    }

    /// Width of a token state or a sequence encoding.
    pub fn dim(&self) -> usize {
        2 * self.hidden
    }

    /// Encodes `sequences` of ids into `embedding (words, in_dim)`. The input projection
    /// `W_ih x + b_ih` runs on the real tokens only (values are 3.6 tokens on average, the
    /// longest 12), and the recurrence runs packed (`Gru::recur_packed`, the sequences
    /// longest first), so no padding is stored or computed.
    pub fn encode(&self, sequences: &[Vec<u32>], embedding: &Tensor) -> Result<Encoded> {
        let lengths: Vec<usize> = sequences.iter().map(Vec::len).collect();
        let packing = Packing::longest_first(&lengths);
        let ids: Vec<u32> = sequences.iter().flatten().copied().collect();
        let total = ids.len();
        // Token j of a sequence of length len is its step j forward and step len − 1 − j
        // backward: `in_f[place]` / `in_b[place]` is the token each packed place reads, and
        // `packing.at` the place of each token's forward step. The final states sit at each
        // sequence's last step in both directions; row `total` of the states is a zero row,
        // for empty sequences.
        let (mut in_f, mut in_b) = (vec![0u32; total], vec![0u32; total]);
        let mut at_b = Vec::with_capacity(total);
        let mut last = Vec::with_capacity(sequences.len());
        let mut token = 0;
        for &len in &lengths {
            let places = &packing.at[token..token + len];
            for j in 0..len {
                in_f[places[j] as usize] = (token + j) as u32;
                in_b[places[len - 1 - j] as usize] = (token + j) as u32;
                at_b.push(places[len - 1 - j]);
            }
            last.push(places.last().copied().unwrap_or(total as u32));
            token += len;
        }
        let device = embedding.device();
        let index = |at: Vec<u32>| -> Result<Tensor> {
            let k = at.len();
            Tensor::from_vec(at, k, device)
        };
        let sorted = packing.sorted_steps();
        let xs = if total == 0 { None } else { Some(embedding.index_select(&index(ids)?, 0)?) };
        let run = |layer: &Gru, from: Vec<u32>| -> Result<Tensor> {
            let zero = Tensor::zeros((1, self.hidden), embedding.dtype(), device)?;
            let Some(xs) = &xs else { return Ok(zero) };
            let (w_ih, b_ih) = layer.input_weights()?;
            let gi = xs.matmul(&w_ih.t()?)?.broadcast_add(b_ih)?;
            let hs = layer.recur_packed(&gi.index_select(&index(from)?, 0)?, &sorted)?;
            Tensor::cat(&[hs, zero], 0)
        };
        let (hf, hb) = (run(&self.forward, in_f)?, run(&self.backward, in_b)?);
        let pick = |h: &Tensor, at: Vec<u32>| -> Result<Tensor> { h.index_select(&index(at)?, 0) };
        let tokens = if total == 0 {
            Tensor::zeros((0, self.dim()), hf.dtype(), device)?
        } else {
            Tensor::cat(&[pick(&hf, packing.at.clone())?, pick(&hb, at_b)?], 1)?
        };
        let sequences = Tensor::cat(&[pick(&hf, last.clone())?, pick(&hb, last)?], 1)?;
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
        let bigru = BiGru::new(4, 3, GruCell::Torch, vb.pp("facts")).unwrap();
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
