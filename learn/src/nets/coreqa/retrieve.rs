//! The retrieve mode's score (§5.1: "a single dense layer of size 100"; He et al. 2017,
//! eq. 6, `σ(f_kᵀ W_r) s_t`): a dense tanh layer over [token state; fact encoding;
//! interaction encoding] gives every candidate value token a key of the decoder's width, and
//! a candidate's score at a step is its key's dot product with the decoder state. Keys do
//! not depend on the step; teacher forcing scores every step with `keyed.rs`'s op, greedy
//! decoding with `scores.rs`'s on keys built once.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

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

    /// Each decoded row's share of the pre-activation, bias included: `(rows, encoding)` →
    /// `(rows, hidden)`.
    pub fn encoding_part(&self, encoding: &Tensor) -> Result<Tensor> {
        let w = self.layer.weight();
        let enc_dim = w.dim(1)? - self.candidate_dim;
        let e = encoding.matmul(&w.narrow(1, self.candidate_dim, enc_dim)?.t()?)?;
        match self.layer.bias() {
            Some(b) => e.broadcast_add(b),
            None => Ok(e),
        }
    }
}

/// Keys `(rows, C, hidden)` from the candidate parts of every database slot
/// `(slots × C, hidden)`, each row's slot and its encoding share `e (rows, hidden)`:
/// `tanh(part + e)`. Greedy decoding builds them once per batch; teacher forcing never does
/// (`keyed.rs` keys one row at a time inside its scores).
pub fn keys(parts: &Tensor, e: &Tensor, width: usize, row_slot: &[usize]) -> Result<Tensor> {
    let rows = row_slot.len();
    let h = parts.dim(1)?;
    let slots: Vec<u32> =
        row_slot.iter().flat_map(|&s| (0..width).map(move |c| (s * width + c) as u32)).collect();
    let slots = Tensor::from_vec(slots, rows * width, parts.device())?;
    let parts = parts.index_select(&slots, 0)?.reshape((rows, width, h))?;
    parts.broadcast_add(&e.unsqueeze(1)?)?.tanh()
}
