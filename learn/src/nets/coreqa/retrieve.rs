//! The retrieve mode's score (§5.1: "a single dense layer of size 100"; He et al. 2017,
//! eq. 6, `σ(f_kᵀ W_r) s_t`): a dense tanh layer over [token state; fact encoding;
//! interaction encoding] gives every candidate value token a key of the decoder's width, and
//! a candidate's score at a step is its key's dot product with the decoder state. Keys do
//! not depend on the step; the scores of every step are `scores.rs`'s op.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::keys::FusedKeys;
use crate::nets::cpu::fusable;
use crate::nets::dense::dense;

/// Weights under `weight` / `bias` (`(hidden, candidate + encoding)`).
#[derive(Clone, Debug)]
pub struct Retrieve {
    layer: Linear,
    candidate_dim: usize,
}

impl Retrieve {
    /// `candidate_dim`: width of [token state; fact encoding]; `hidden`: the decoder's.
    pub fn new(
        candidate_dim: usize,
        encoding_dim: usize,
        hidden: usize,
        vb: VarBuilder,
    ) -> Result<Retrieve> {
        Ok(Retrieve { layer: dense(candidate_dim + encoding_dim, hidden, vb)?, candidate_dim })
    }

    /// The candidates' share of the pre-activation, `(n, candidate_dim)` → `(n, hidden)`.
    pub fn candidate_part(&self, candidates: &Tensor) -> Result<Tensor> {
        let w = self.layer.weight().narrow(1, 0, self.candidate_dim)?;
        candidates.matmul(&w.t()?)
    }

    /// Keys `(rows, C, hidden)` from the candidate parts of every database slot
    /// `(slots × C, hidden)`, each row's slot and its interaction encoding `(rows, encoding)`:
    /// one fused op on the CPU (`keys.rs`), gather, add and tanh elsewhere.
    pub fn keys(
        &self,
        parts: &Tensor,
        width: usize,
        row_slot: &[usize],
        encoding: &Tensor,
    ) -> Result<Tensor> {
        let w = self.layer.weight();
        let enc_dim = w.dim(1)? - self.candidate_dim;
        let we = w.narrow(1, self.candidate_dim, enc_dim)?;
        let mut e = encoding.matmul(&we.t()?)?;
        if let Some(b) = self.layer.bias() {
            e = e.broadcast_add(b)?;
        }
        if fusable(parts) {
            let op = FusedKeys { width, row_slot: row_slot.to_vec() };
            return parts.contiguous()?.apply_op2(&e.contiguous()?, op);
        }
        let rows = row_slot.len();
        let h = parts.dim(1)?;
        let slots: Vec<u32> = row_slot
            .iter()
            .flat_map(|&s| (0..width).map(move |c| (s * width + c) as u32))
            .collect();
        let slots = Tensor::from_vec(slots, rows * width, parts.device())?;
        let parts = parts.index_select(&slots, 0)?.reshape((rows, width, h))?;
        parts.broadcast_add(&e.unsqueeze(1)?)?.tanh()
    }
}
