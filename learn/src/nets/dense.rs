//! Dense layers as §5.2 initialises them (He normal weights, zero biases, TensorFlow's
//! defaults for the bias), and the first layer in its sparse form: the per-turn input is a set of
//! indices into the 2,226-wide layout, so `W x` is the sum of the rows of `W` at those indices
//! (an embedding bag: `index_select` and `index_add`, never a dense input vector).

use candle_core::{Module, Result, Tensor};
use candle_nn::{Init, Linear, VarBuilder};

use super::init::he_normal;
use super::input::InputBatch;

/// A dense layer `in_dim → out_dim` with weights `weight (out, in)` and `bias (out)`.
pub fn dense(in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<Linear> {
    let weight = vb.get_with_hints((out_dim, in_dim), "weight", he_normal(in_dim))?;
    let bias = vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?;
    Ok(Linear::new(weight, Some(bias)))
}

/// The first dense layer on sparse binary inputs. Its weight is stored `(in_dim, out_dim)`,
/// one row per input index, so a turn's pre-activation is a sum of rows.
#[derive(Clone, Debug)]
pub struct SparseDense {
    weight: Tensor,
    bias: Tensor,
}

/// Builds the sparse layer, He normal over its `in_dim` inputs.
pub fn sparse_dense(in_dim: usize, out_dim: usize, vb: VarBuilder) -> Result<SparseDense> {
    let weight = vb.get_with_hints((in_dim, out_dim), "weight", he_normal(in_dim))?;
    let bias = vb.get_with_hints(out_dim, "bias", Init::Const(0.0))?;
    Ok(SparseDense { weight, bias })
}

impl SparseDense {
    pub fn new(weight: Tensor, bias: Tensor) -> SparseDense {
        SparseDense { weight, bias }
    }

    /// `(rows, out_dim)`: for every turn row, the sum of the weight rows of its indices plus
    /// the bias (no activation).
    pub fn forward(&self, batch: &InputBatch) -> Result<Tensor> {
        let out_dim = self.weight.dim(1)?;
        let sums =
            Tensor::zeros((batch.rows(), out_dim), self.weight.dtype(), self.weight.device())?;
        let sums = match (&batch.indices, &batch.index_rows) {
            (Some(indices), Some(rows)) => {
                let picked = self.weight.index_select(indices, 0)?;
                sums.index_add(rows, &picked, 0)?
            }
            _ => sums,
        };
        sums.broadcast_add(&self.bias)
    }
}

/// Leaky ReLU, `max(x, 0) + slope · min(x, 0)`.
pub fn leaky_relu(xs: &Tensor, slope: f64) -> Result<Tensor> {
    candle_nn::ops::leaky_relu(xs, slope)
}

/// `leaky_relu(layer(xs))`.
pub fn dense_leaky(layer: &Linear, xs: &Tensor, slope: f64) -> Result<Tensor> {
    leaky_relu(&layer.forward(xs)?, slope)
}
