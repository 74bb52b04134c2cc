//! The input interaction context encoder of §4.3.1: each turn's sparse input through two dense
//! leaky-ReLU layers, the sequence through a two-layer GRU, and the outputs of both layers at a
//! step concatenated into that turn's *input encoding* (`2 × hidden` wide) as the paper says,
//! or summed (`hidden` wide) as the authors' code does ([`Encoding`]).

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::dense::{SparseDense, dense, dense_leaky, leaky_relu, sparse_dense};
use super::gru::GruStack;
use super::input::InputBatch;
use super::{Encoding, NetConfig};

/// Weights under `input.*`, `dense.*` and `gru.*`.
#[derive(Clone, Debug)]
pub struct Encoder {
    input: SparseDense,
    dense: Linear,
    gru: GruStack,
    hidden: usize,
    slope: f64,
    encoding: Encoding,
}

impl Encoder {
    pub fn new(config: &NetConfig, vb: VarBuilder) -> Result<Encoder> {
        let hidden = config.hidden;
        Ok(Encoder {
            input: sparse_dense(config.input_dim, hidden, vb.pp("input"))?,
            dense: dense(hidden, hidden, vb.pp("dense"))?,
            gru: GruStack::new(hidden, hidden, config.gru, vb.pp("gru"))?,
            hidden,
            slope: config.leaky_slope,
            encoding: config.encoding,
        })
    }

    /// The input encoding of every row, `(batch × steps, encoding width)`.
    pub fn forward(&self, batch: &InputBatch) -> Result<Tensor> {
        let x = leaky_relu(&self.input.forward(batch)?, self.slope)?;
        let x = dense_leaky(&self.dense, &x, self.slope)?;
        let x = x.reshape((batch.batch, batch.steps, self.hidden))?;
        let (first, second) = self.gru.forward(&x, &batch.lengths)?;
        // Time-major out of the stack; rows are batch-major (`b · steps + t`).
        let (joined, width) = match self.encoding {
            Encoding::Concatenate => (Tensor::cat(&[first, second], 2)?, 2 * self.hidden),
            Encoding::Sum => ((first + second)?, self.hidden),
        };
        joined.transpose(0, 1)?.contiguous()?.reshape((batch.rows(), width))
    }
}
