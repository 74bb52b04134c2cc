//! Dense layers as §5.2 initialises them (He normal weights, zero biases, TensorFlow's
//! defaults for the bias), and the first layer in its sparse form: the per-turn input is a set of
//! indices into the 2,226-wide layout, so `W x` is the sum of the rows of `W` at those indices
//! (an embedding bag: `index_select` and `index_add`, never a dense input vector).

use candle_core::{CpuStorage, CustomOp1, Layout, Result, Shape, Tensor};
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

/// Leaky ReLU, `max(x, 0) + slope · min(x, 0)`: on the CPU one op forward and one backward
/// (candle-nn's composes five, and their backward passes ten more).
pub fn leaky_relu(xs: &Tensor, slope: f64) -> Result<Tensor> {
    if super::cpu::fusable(xs) {
        xs.contiguous()?.apply_op1(LeakyRelu { slope: slope as f32 })
    } else {
        candle_nn::ops::leaky_relu(xs, slope)
    }
}

struct LeakyRelu {
    slope: f32,
}

impl CustomOp1 for LeakyRelu {
    fn name(&self) -> &'static str {
        "leaky-relu"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("leaky-relu: the input must be contiguous");
        };
        let xs = &storage.as_slice::<f32>()?[start..end];
        let out = xs.iter().map(|&x| if x > 0.0 { x } else { self.slope * x }).collect();
        Ok((CpuStorage::F32(out), layout.shape().clone()))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let xs = arg.flatten_all()?.to_vec1::<f32>()?;
        let gs = grad.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let out: Vec<f32> =
            xs.iter().zip(&gs).map(|(&x, &g)| if x > 0.0 { g } else { self.slope * g }).collect();
        Ok(Some(Tensor::from_vec(out, arg.shape(), arg.device())?))
    }
}

/// `leaky_relu(layer(xs))` (one fused op on the CPU, `nets::affine`).
pub fn dense_leaky(layer: &Linear, xs: &Tensor, slope: f64) -> Result<Tensor> {
    super::affine::linear_leaky(layer, xs, slope)
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;

    #[test]
    fn fused_leaky_relu_equals_candle_nn() {
        let values: Vec<f32> = (0..24).map(|i| ((i as f32) * 1.3).sin() * 2.0).collect();
        let x = Var::from_vec(values, (4, 6), &Device::Cpu).unwrap();
        let weights = Tensor::arange(0f32, 24.0, &Device::Cpu).unwrap().reshape((4, 6)).unwrap();
        let run = |fused: bool| {
            let y = if fused {
                leaky_relu(x.as_tensor(), 0.2).unwrap()
            } else {
                candle_nn::ops::leaky_relu(x.as_tensor(), 0.2).unwrap()
            };
            let g = (&y * &weights).unwrap().sum_all().unwrap().backward().unwrap();
            let g = g.get(x.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            (y.flatten_all().unwrap().to_vec1::<f32>().unwrap(), g)
        };
        let (a, b) = (run(true), run(false));
        for (p, q) in a.0.iter().chain(&a.1).zip(b.0.iter().chain(&b.1)) {
            assert!((p - q).abs() < 1e-6, "{a:?} vs {b:?}");
        }
    }
}
