//! The two-layer GRU of §4.3.1 with PyTorch's (and candle-nn's) gate equations:
//!
//! ```text
//! r = σ(W_ir x + b_ir + W_hr h + b_hr)      z = σ(W_iz x + b_iz + W_hz h + b_hz)
//! n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))      h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! candle-nn's `GRU` is one layer stepped one time step at a time; this layer keeps its weight
//! layout and names (`weight_ih_l{k}` …, so a PyTorch `nn.GRU(num_layers=2)` state dict maps
//! onto [`GruStack`]) but projects the inputs of all time steps in one matrix product, leaving
//! only the recurrence, which on the CPU is one fused op (`fused.rs`). Tests check both forms
//! against candle-nn's GRU and each other's gradients.

use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};

use super::affine::affine;
use super::cpu::fusable;
use super::fused::Recurrence;
use super::init::glorot_normal;

/// One GRU layer.
#[derive(Clone, Debug)]
pub struct Gru {
    w_ih: Tensor,
    w_hh: Tensor,
    b_ih: Tensor,
    b_hh: Tensor,
    hidden: usize,
}

/// Builds layer `layer` of a stack (`weight_ih_l{layer}` …), Glorot normal weights (§5.2),
/// zero biases.
pub fn gru(in_dim: usize, hidden: usize, layer: usize, vb: VarBuilder) -> Result<Gru> {
    let w_ih = vb.get_with_hints(
        (3 * hidden, in_dim),
        &format!("weight_ih_l{layer}"),
        glorot_normal(in_dim, 3 * hidden),
    )?;
    let w_hh = vb.get_with_hints(
        (3 * hidden, hidden),
        &format!("weight_hh_l{layer}"),
        glorot_normal(hidden, 3 * hidden),
    )?;
    let b_ih = vb.get_with_hints(3 * hidden, &format!("bias_ih_l{layer}"), Init::Const(0.0))?;
    let b_hh = vb.get_with_hints(3 * hidden, &format!("bias_hh_l{layer}"), Init::Const(0.0))?;
    Ok(Gru { w_ih, w_hh, b_ih, b_hh, hidden })
}

impl Gru {
    pub fn hidden(&self) -> usize {
        self.hidden
    }

    /// Runs the layer over `xs (batch, steps, in)` from a zero state; returns every step's
    /// hidden state, `(batch, steps, hidden)`. `lengths[b]`: the real steps of sequence b
    /// (the outputs after them are 0 on the CPU, unspecified elsewhere).
    pub fn forward(&self, xs: &Tensor, lengths: &[usize]) -> Result<Tensor> {
        if !fusable(xs) {
            return self.forward_stepped(xs);
        }
        let xs = xs.transpose(0, 1)?.contiguous()?;
        self.forward_time_major(&xs, lengths)?.transpose(0, 1)?.contiguous()
    }

    /// [`Gru::forward`] in the recurrence's own layout, `xs (steps, batch, in)` in and
    /// `(steps, batch, hidden)` out: a stack of layers runs on it without transposed copies
    /// between layers (the projections' `3H`-wide inputs to the recurrence are the largest).
    pub fn forward_time_major(&self, xs: &Tensor, lengths: &[usize]) -> Result<Tensor> {
        if !fusable(xs) {
            return self.forward_stepped(&xs.transpose(0, 1)?)?.transpose(0, 1)?.contiguous();
        }
        let (steps, batch, in_dim) = xs.dims3()?;
        let gi = affine(&xs.reshape((steps * batch, in_dim))?, &self.w_ih, &self.b_ih)?
            .reshape((steps, batch, 3 * self.hidden))?;
        self.recur_time_major(&gi, lengths)
    }

    /// `W_ih x + b_ih` of every step of `xs (batch, steps, in)`, time-major
    /// `(steps, batch, 3H)`.
    fn input_projection(
        &self,
        xs: &Tensor,
        batch: usize,
        steps: usize,
        in_dim: usize,
    ) -> Result<Tensor> {
        affine(&xs.reshape((batch * steps, in_dim))?, &self.w_ih, &self.b_ih)?
            .reshape((batch, steps, 3 * self.hidden))?
            .transpose(0, 1)?
            .contiguous()
    }

    /// `W_ih (3H, in)` and `b_ih (3H)`, for callers that project parts of the input
    /// separately (COREQA's decoder, whose inputs are mostly sparse or repeated).
    pub fn input_weights(&self) -> (&Tensor, &Tensor) {
        (&self.w_ih, &self.b_ih)
    }

    /// [`Gru::forward_time_major`] on inputs already projected, `gi = W_ih x + b_ih` of shape
    /// `(steps, batch, 3H)`: every step's state `(steps, batch, H)`.
    pub fn recur_time_major(&self, gi: &Tensor, lengths: &[usize]) -> Result<Tensor> {
        if fusable(gi) {
            let op = Recurrence::new(self.hidden, lengths.to_vec());
            return gi.contiguous()?.apply_op3(&self.w_hh.contiguous()?, &self.b_hh, op);
        }
        let (steps, batch, _) = gi.dims3()?;
        let mut h = Tensor::zeros((batch, self.hidden), gi.dtype(), gi.device())?;
        let mut outputs = Vec::with_capacity(steps);
        for t in 0..steps {
            h = self.step_projected(&gi.get(t)?, &h)?;
            outputs.push(h.clone());
        }
        Tensor::stack(&outputs, 0)
    }

    /// [`Gru::recur_time_major`] on packed inputs (`Recurrence::packed`): `lengths` sorted longest
    /// first, `gi (positions, 3H)` step 0 of every row, then step 1 of the rows still
    /// running, …; the states `(positions, H)` come out in the same order.
    pub fn recur_packed(&self, gi: &Tensor, lengths: &[usize]) -> Result<Tensor> {
        if fusable(gi) {
            let op = Recurrence::packed(self.hidden, lengths.to_vec())?;
            return gi.contiguous()?.apply_op3(&self.w_hh.contiguous()?, &self.b_hh, op);
        }
        // Elsewhere: padded time-major, stepped, and back.
        let (batch, steps) = (lengths.len(), lengths.first().copied().unwrap_or(0));
        let mut at = Vec::with_capacity(gi.dim(0)?);
        for t in 0..steps {
            at.extend(
                lengths
                    .iter()
                    .take_while(|&&l| l > t)
                    .enumerate()
                    .map(|(r, _)| (t * batch + r) as u32),
            );
        }
        if at.len() != gi.dim(0)? || lengths.windows(2).any(|w| w[0] < w[1]) {
            candle_core::bail!("gru recurrence: the packed input does not fit the lengths");
        }
        let at = Tensor::from_vec(at, gi.dim(0)?, gi.device())?;
        let padded = Tensor::zeros((steps * batch, gi.dim(1)?), gi.dtype(), gi.device())?
            .index_add(&at, gi, 0)?
            .reshape((steps, batch, gi.dim(1)?))?;
        let hs = self.recur_time_major(&padded, lengths)?;
        hs.reshape((steps * batch, self.hidden))?.index_select(&at, 0)
    }

    /// One step from state `h (rows, hidden)` on input `x (rows, in)`: the next state (used
    /// where the next input depends on the last output, as in greedy decoding).
    pub fn step(&self, x: &Tensor, h: &Tensor) -> Result<Tensor> {
        let gi = x.matmul(&self.w_ih.t()?)?.broadcast_add(&self.b_ih)?;
        self.step_projected(&gi, h)
    }

    /// [`Gru::step`] on an input already projected, `gi = W_ih x + b_ih (rows, 3H)`.
    pub fn step_projected(&self, gi: &Tensor, h: &Tensor) -> Result<Tensor> {
        let h2 = 2 * self.hidden;
        let gh = h.matmul(&self.w_hh.t()?)?.broadcast_add(&self.b_hh)?;
        let rz = candle_nn::ops::sigmoid(&(gi.narrow(1, 0, h2)? + gh.narrow(1, 0, h2)?)?)?;
        let r = rz.narrow(1, 0, self.hidden)?;
        let z = rz.narrow(1, self.hidden, self.hidden)?;
        let n = (gi.narrow(1, h2, self.hidden)? + (r * gh.narrow(1, h2, self.hidden)?)?)?.tanh()?;
        &n + (z * (h - &n)?)?
    }

    /// The same as [`Gru::forward`] built from candle tensor ops, one time step at a time
    /// (any device; padded steps are computed like real ones).
    pub fn forward_stepped(&self, xs: &Tensor) -> Result<Tensor> {
        let (batch, steps, in_dim) = xs.dims3()?;
        let h2 = 2 * self.hidden;
        // Input projections of every step at once, time-major so each step is contiguous.
        let gi = self.input_projection(xs, batch, steps, in_dim)?;
        let w_hh = self.w_hh.t()?;
        let mut h = Tensor::zeros((batch, self.hidden), xs.dtype(), xs.device())?;
        let mut outputs = Vec::with_capacity(steps);
        for t in 0..steps {
            let gi = gi.get(t)?;
            let gh = h.matmul(&w_hh)?.broadcast_add(&self.b_hh)?;
            let rz = candle_nn::ops::sigmoid(&(gi.narrow(1, 0, h2)? + gh.narrow(1, 0, h2)?)?)?;
            let r = rz.narrow(1, 0, self.hidden)?;
            let z = rz.narrow(1, self.hidden, self.hidden)?;
            let n =
                (gi.narrow(1, h2, self.hidden)? + (r * gh.narrow(1, h2, self.hidden)?)?)?.tanh()?;
            // (1 − z) n + z h = n + z (h − n)
            h = (&n + (z * (&h - &n)?)?)?;
            outputs.push(h.clone());
        }
        Tensor::stack(&outputs, 1)
    }
}

/// Two stacked GRU layers; the second reads the first's outputs.
#[derive(Clone, Debug)]
pub struct GruStack {
    pub first: Gru,
    pub second: Gru,
}

impl GruStack {
    /// Builds both layers from one prefix, PyTorch-style names `…_l0` and `…_l1`.
    pub fn new(in_dim: usize, hidden: usize, vb: VarBuilder) -> Result<GruStack> {
        Ok(GruStack {
            first: gru(in_dim, hidden, 0, vb.clone())?,
            second: gru(hidden, hidden, 1, vb)?,
        })
    }

    /// Both layers' outputs at every step of `xs (batch, steps, in)`, time-major
    /// `(steps, batch, hidden)` each (the layers run in that layout; callers transpose once).
    pub fn forward(&self, xs: &Tensor, lengths: &[usize]) -> Result<(Tensor, Tensor)> {
        let xs = xs.transpose(0, 1)?.contiguous()?;
        let first = self.first.forward_time_major(&xs, lengths)?;
        let second = self.second.forward_time_major(&first, lengths)?;
        Ok((first, second))
    }
}

#[cfg(test)]
mod tests {
    use std::collections::HashMap;

    use candle_core::{DType, Device};
    use candle_nn::rnn::{GRUConfig, RNN};

    use super::*;

    fn ramp(shape: (usize, usize), scale: f32, offset: f32) -> Tensor {
        let n = shape.0 * shape.1;
        let v: Vec<f32> = (0..n).map(|i| ((i as f32 * 0.37 + offset).sin()) * scale).collect();
        Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
    }

    /// Layer 0's weights and biases as fixed ramps, under PyTorch's names.
    fn fixed_weights(input: usize, hidden: usize) -> VarBuilder<'static> {
        let mut weights = HashMap::new();
        weights.insert("weight_ih_l0".to_owned(), ramp((3 * hidden, input), 0.5, 0.1));
        weights.insert("weight_hh_l0".to_owned(), ramp((3 * hidden, hidden), 0.5, 0.7));
        let bias = |offset| ramp((1, 3 * hidden), 0.2, offset).flatten_all().unwrap();
        weights.insert("bias_ih_l0".to_owned(), bias(1.3));
        weights.insert("bias_hh_l0".to_owned(), bias(2.9));
        VarBuilder::from_tensors(weights, DType::F32, &Device::Cpu)
    }

    #[test]
    fn equals_candle_nn_gru_stepped() {
        let (input, hidden, batch, steps) = (5, 4, 3, 6);
        let vb = fixed_weights(input, hidden);
        let ours = gru(input, hidden, 0, vb.clone()).unwrap();
        let theirs = candle_nn::rnn::gru(input, hidden, GRUConfig::default(), vb).unwrap();
        let xs = ramp((batch * steps, input), 1.0, 0.3).reshape((batch, steps, input)).unwrap();
        let expected = theirs.states_to_tensor(&theirs.seq(&xs).unwrap()).unwrap();
        let expected = expected.reshape((batch, steps, hidden)).unwrap();
        for got in [ours.forward(&xs, &[steps; 3]).unwrap(), ours.forward_stepped(&xs).unwrap()] {
            let diff = (got - &expected).unwrap().abs().unwrap().max_all().unwrap();
            assert!(diff.to_scalar::<f32>().unwrap() < 1e-6);
        }
    }

    #[test]
    fn fused_equals_stepped_on_batches_wider_than_the_axpy_path() {
        // 20 rows: the per-step products go through gemm instead of the few-rows loop.
        let (input, hidden, batch, steps) = (5, 4, 20, 6);
        let layer = gru(input, hidden, 0, fixed_weights(input, hidden)).unwrap();
        let xs = ramp((batch * steps, input), 1.0, 0.3).reshape((batch, steps, input)).unwrap();
        let lengths: Vec<usize> = (0..batch).map(|b| steps - b * steps / batch).collect();
        let fused = layer.forward(&xs, &lengths).unwrap().to_vec3::<f32>().unwrap();
        let stepped = layer.forward_stepped(&xs).unwrap().to_vec3::<f32>().unwrap();
        for (b, &len) in lengths.iter().enumerate() {
            for t in 0..steps {
                for k in 0..hidden {
                    let expected = if t < len { stepped[b][t][k] } else { 0.0 };
                    assert!((fused[b][t][k] - expected).abs() < 1e-6, "row {b} step {t}");
                }
            }
        }
    }

    /// Values and gradients of a loss through the fused and the stepped layer, on sequences
    /// of lengths 6, 4 and 1 (the loss ignores padded steps, as the training loss does).
    fn loss_and_grads(fused: bool) -> (f32, Vec<Vec<f32>>) {
        let (input, hidden, batch, steps) = (5, 4, 3, 6);
        let lengths = [6, 4, 1];
        let vars: Vec<candle_core::Var> = [
            ramp((3 * hidden, input), 0.5, 0.1),
            ramp((3 * hidden, hidden), 0.5, 0.7),
            ramp((1, 3 * hidden), 0.2, 1.3).flatten_all().unwrap(),
            ramp((1, 3 * hidden), 0.2, 2.9).flatten_all().unwrap(),
            ramp((batch * steps, input), 1.0, 0.3).reshape((batch, steps, input)).unwrap(),
        ]
        .iter()
        .map(|t| candle_core::Var::from_tensor(t).unwrap())
        .collect();
        let layer = Gru {
            w_ih: vars[0].as_tensor().clone(),
            w_hh: vars[1].as_tensor().clone(),
            b_ih: vars[2].as_tensor().clone(),
            b_hh: vars[3].as_tensor().clone(),
            hidden,
        };
        let xs = vars[4].as_tensor();
        let hs = if fused {
            layer.forward(xs, &lengths).unwrap()
        } else {
            layer.forward_stepped(xs).unwrap()
        };
        let mask: Vec<f32> = (0..batch * steps * hidden)
            .map(|i| f32::from((i / hidden) % steps < lengths[i / (hidden * steps)]))
            .collect();
        let mask = Tensor::from_vec(mask, (batch, steps, hidden), &Device::Cpu).unwrap();
        let weights =
            ramp((batch * steps, hidden), 1.0, 0.9).reshape((batch, steps, hidden)).unwrap();
        let loss = ((hs * weights).unwrap() * mask).unwrap().sqr().unwrap().sum_all().unwrap();
        let grads = loss.backward().unwrap();
        let grads = vars
            .iter()
            .map(|v| {
                grads.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap()
            })
            .collect();
        (loss.to_scalar::<f32>().unwrap(), grads)
    }

    /// The packed recurrence (no padding) equals the padded one at every running place,
    /// values and gradients of the input and weights.
    #[test]
    fn packed_equals_padded() {
        use crate::nets::cpu::checks::{assert_close, ramp, value_and_gradients};
        let (hidden, lengths) = (4, [5, 3, 3, 1]);
        let (steps, batch) = (5, lengths.len());
        let mut at = Vec::new();
        for t in 0..steps {
            at.extend((0..batch).filter(|&r| lengths[r] > t).map(|r| (t * batch + r) as u32));
        }
        let n = at.len();
        let var = |len: usize, shape: &[usize], offset| {
            candle_core::Var::from_vec(ramp(len, offset), shape, &Device::Cpu).unwrap()
        };
        let gi = var(n * 3 * hidden, &[n, 3 * hidden], 0.3);
        let w_hh = var(3 * hidden * hidden, &[3 * hidden, hidden], 0.7);
        let b_hh = var(3 * hidden, &[3 * hidden], 2.9);
        let layer = Gru {
            w_ih: Tensor::zeros((3 * hidden, 1), DType::F32, &Device::Cpu).unwrap(),
            w_hh: w_hh.as_tensor().clone(),
            b_ih: Tensor::zeros(3 * hidden, DType::F32, &Device::Cpu).unwrap(),
            b_hh: b_hh.as_tensor().clone(),
            hidden,
        };
        let at = Tensor::from_vec(at, n, &Device::Cpu).unwrap();
        let vars = [&gi, &w_hh, &b_hh];
        let packed = value_and_gradients(
            &|| (layer.recur_packed(gi.as_tensor(), &lengths).unwrap() * 0.5).unwrap(),
            &vars,
        );
        let padded = value_and_gradients(
            &|| {
                let padded = Tensor::zeros((steps * batch, 3 * hidden), DType::F32, &Device::Cpu)
                    .unwrap()
                    .index_add(&at, gi.as_tensor(), 0)
                    .unwrap()
                    .reshape((steps, batch, 3 * hidden))
                    .unwrap();
                let hs = layer.recur_time_major(&padded, &lengths).unwrap();
                (hs.reshape((steps * batch, hidden)).unwrap().index_select(&at, 0).unwrap() * 0.5)
                    .unwrap()
            },
            &vars,
        );
        assert_close(&packed, &padded);
        assert!(Recurrence::packed(hidden, vec![1, 3]).is_err(), "unsorted rows refused");
    }

    #[test]
    fn fused_gradients_equal_the_stepped_ones() {
        let (fused_loss, fused) = loss_and_grads(true);
        let (stepped_loss, stepped) = loss_and_grads(false);
        assert!((fused_loss - stepped_loss).abs() < 1e-5, "{fused_loss} vs {stepped_loss}");
        for (k, (a, b)) in fused.iter().zip(&stepped).enumerate() {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!((x - y).abs() < 1e-5, "variable {k}: {x} vs {y}");
            }
        }
    }
}
