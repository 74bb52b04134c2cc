//! The retrieve mode's score (§5.1: "a single dense layer of size 100"; He et al. 2017,
//! eq. 6, `σ(f_kᵀ W_r) s_t`): a dense tanh layer over [token state; fact encoding;
//! interaction encoding] gives every candidate value token a key of the decoder's width, and
//! a candidate's score at a step is its key's dot product with the decoder state. Keys do
//! not depend on the step; teacher forcing scores every step with `keyed.rs`'s op, greedy
//! decoding with `scores.rs`'s on keys built once.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use crate::nets::dense::dense;

/// Weights under `weight` / `bias` (`(hidden, 4 × part + encoding)`).
#[derive(Clone, Debug)]
pub struct Retrieve {
    layer: Linear,
    part_dim: usize,
}

/// The four parts of a candidate, each `part` wide, in the layer's column order: the value
/// token's BiGRU state, then its fact's camera, attribute and value encodings.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub enum Part {
    Token = 0,
    Camera = 1,
    Attribute = 2,
    Value = 3,
}

impl Retrieve {
    /// `part_dim`: width of each of a candidate's four parts; `hidden`: the decoder's.
    pub fn new(
        part_dim: usize,
        encoding_dim: usize,
        hidden: usize,
        vb: VarBuilder,
    ) -> Result<Retrieve> {
        Ok(Retrieve { layer: dense(4 * part_dim + encoding_dim, hidden, vb)?, part_dim })
    }

    /// The whole dense layer, over [token; camera; attribute; value; encoding].
    pub fn layer(&self) -> &Linear {
        &self.layer
    }

    /// One part's share of the keys' pre-activation, `(n, part)` → `(n, hidden)`. The key of a
    /// candidate sums its four parts' shares and its row's [`Retrieve::encoding_part`]; the
    /// camera, attribute and value shares are computed once per distinct part and gathered,
    /// so the layer's product runs over far fewer rows than there are candidates.
    pub fn part(&self, part: Part, x: &Tensor) -> Result<Tensor> {
        let w = self.layer.weight().narrow(1, part as usize * self.part_dim, self.part_dim)?;
        x.matmul(&w.t()?)
    }

    /// Each decoded row's share of the pre-activation, bias included: `(rows, encoding)` →
    /// `(rows, hidden)`.
    pub fn encoding_part(&self, encoding: &Tensor) -> Result<Tensor> {
        let w = self.layer.weight();
        let candidate_dim = 4 * self.part_dim;
        let enc_dim = w.dim(1)? - candidate_dim;
        let e = encoding.matmul(&w.narrow(1, candidate_dim, enc_dim)?.t()?)?;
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
