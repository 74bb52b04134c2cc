//! The two-layer GRU of §4.3.1, with PyTorch's (and candle-nn's) gate equations by default:
//!
//! ```text
//! r = σ(W_ir x + b_ir + W_hr h + b_hr)      z = σ(W_iz x + b_iz + W_hz h + b_hz)
//! n = tanh(W_in x + b_in + r ⊙ (W_hn h + b_hn))      h' = (1 − z) ⊙ n + z ⊙ h
//! ```
//!
//! or TensorFlow 1's `GRUCell`, which the authors' networks are built from ([`GruCell`]): the
//! reset gate applies to the state *before* its product, `n = tanh(W_in x + W_hn (r ⊙ h) + b_n)`,
//! one bias per gate, the gates' starting at 1.
//!
//! candle-nn's `GRU` is one layer stepped one time step at a time; this layer keeps its weight
//! layout and names (`weight_ih_l{k}` …, so a PyTorch `nn.GRU(num_layers=2)` state dict maps
//! onto [`GruStack`]) but projects the inputs of all time steps in one matrix product, leaving
//! only the recurrence, which on the CPU is one fused op (`fused.rs`). Tests check both forms
//! against candle-nn's GRU and each other's gradients, in both cells.

use candle_core::{Result, Tensor};
use candle_nn::{Init, VarBuilder};
use serde::{Deserialize, Serialize};

use super::affine::affine;
use super::cpu::fusable;
use super::fused::Recurrence;
use super::init::glorot_normal;

/// Which GRU equations and initialisation a network's recurrent layers use.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum GruCell {
    /// PyTorch's and candle's `GRU`: the reset gate scales `W_hn h + b_hn`; input and
    /// recurrent weights Glorot over their own shapes, `(in, 3H)` and `(H, 3H)`; zero biases.
    #[default]
    Torch,
    /// TensorFlow 1's `tf.nn.rnn_cell.GRUCell` as `learning4.py` builds it: the reset gate
    /// scales the state before `W_hn`; one bias per gate, 1 for the reset and update gates
    /// and 0 for the candidate; Glorot over TensorFlow's concatenated kernels, `[x; h]` to
    /// both gates (`(in + H, 2H)`) and to the candidate (`(in + H, H)`). Written
    /// `"tensorflow"`, as the CLI spells it (the first runs wrote `"tensor_flow"`).
    #[serde(rename = "tensorflow", alias = "tensor_flow")]
    TensorFlow,
}

impl GruCell {
    pub fn name(self) -> &'static str {
        match self {
            GruCell::Torch => "torch",
            GruCell::TensorFlow => "tensorflow",
        }
    }

    pub fn from_name(name: &str) -> Option<GruCell> {
        match name {
            "torch" | "pytorch" => Some(GruCell::Torch),
            "tensorflow" | "tf" => Some(GruCell::TensorFlow),
            _ => None,
        }
    }

    pub fn is_torch(&self) -> bool {
        *self == GruCell::Torch
    }
}

/// A weight matrix as one trained tensor, or as row blocks trained apart (TensorFlow's gate
/// and candidate kernels) and joined where they are used: joining once when the layer is
/// built would freeze a copy of their first values.
#[derive(Clone, Debug)]
struct Rows(Vec<Tensor>);

impl Rows {
    fn joined(&self) -> Result<Tensor> {
        match self.0.as_slice() {
            [one] => one.contiguous(),
            blocks => Tensor::cat(blocks, 0),
        }
    }
}

impl From<Tensor> for Rows {
    fn from(t: Tensor) -> Rows {
        Rows(vec![t])
    }
}

/// One GRU layer.
#[derive(Clone, Debug)]
pub struct Gru {
    w_ih: Rows,
    w_hh: Rows,
    b_ih: Tensor,
    /// Under [`GruCell::TensorFlow`] a constant, not trained: the gates' starting bias (1 for
    /// r and z, 0 for n), added to the trained, zero-started `b_ih` (the same sums and the
    /// same gradient steps as one bias starting there).
    b_hh: Tensor,
    hidden: usize,
    cell: GruCell,
}

/// Builds layer `layer` of a stack (`weight_ih_l{layer}` …): Glorot normal weights (§5.2) and
/// biases as `cell` says.
pub fn gru(
    in_dim: usize,
    hidden: usize,
    layer: usize,
    cell: GruCell,
    vb: VarBuilder,
) -> Result<Gru> {
    let h = hidden;
    let (w_ih, w_hh, b_hh) = match cell {
        GruCell::Torch => (
            vb.get_with_hints(
                (3 * h, in_dim),
                &format!("weight_ih_l{layer}"),
                glorot_normal(in_dim, 3 * h),
            )?
            .into(),
            vb.get_with_hints((3 * h, h), &format!("weight_hh_l{layer}"), glorot_normal(h, 3 * h))?
                .into(),
            vb.get_with_hints(3 * h, &format!("bias_hh_l{layer}"), Init::Const(0.0))?,
        ),
        GruCell::TensorFlow => {
            // TensorFlow's gate kernel `[x; h] → 2H` and candidate kernel `[x; h] → H`, kept as
            // their input and recurrent row blocks (PyTorch's layout).
            let (gates, candidate) =
                (glorot_normal(in_dim + h, 2 * h), glorot_normal(in_dim + h, h));
            let block = |rows: usize, cols: usize, name: &str, init: Init| {
                vb.get_with_hints((rows, cols), &format!("{name}_l{layer}"), init)
            };
            let w_ih = Rows(vec![
                block(2 * h, in_dim, "gates_ih", gates)?,
                block(h, in_dim, "candidate_ih", candidate)?,
            ]);
            let w_hh = Rows(vec![
                block(2 * h, h, "gates_hh", gates)?,
                block(h, h, "candidate_hh", candidate)?,
            ]);
            let start: Vec<f32> = (0..3 * h).map(|k| if k < 2 * h { 1.0 } else { 0.0 }).collect();
            (w_ih, w_hh, Tensor::from_vec(start, 3 * h, vb.device())?.to_dtype(vb.dtype())?)
        }
    };
    let b_ih = vb.get_with_hints(3 * h, &format!("bias_ih_l{layer}"), Init::Const(0.0))?;
    Ok(Gru { w_ih, w_hh, b_ih, b_hh, hidden, cell })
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
        let gi = affine(&xs.reshape((steps * batch, in_dim))?, &self.w_ih.joined()?, &self.b_ih)?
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
        affine(&xs.reshape((batch * steps, in_dim))?, &self.w_ih.joined()?, &self.b_ih)?
            .reshape((batch, steps, 3 * self.hidden))?
            .transpose(0, 1)?
            .contiguous()
    }

    /// `W_ih (3H, in)` and `b_ih (3H)`, for callers that project parts of the input
    /// separately (COREQA's decoder, whose inputs are mostly sparse or repeated).
    pub fn input_weights(&self) -> Result<(Tensor, &Tensor)> {
        Ok((self.w_ih.joined()?, &self.b_ih))
    }

    /// [`Gru::forward_time_major`] on inputs already projected, `gi = W_ih x + b_ih` of shape
    /// `(steps, batch, 3H)`: every step's state `(steps, batch, H)`.
    pub fn recur_time_major(&self, gi: &Tensor, lengths: &[usize]) -> Result<Tensor> {
        if fusable(gi) {
            let op = Recurrence::new(self.hidden, lengths.to_vec(), self.cell);
            return gi.contiguous()?.apply_op3(&self.w_hh.joined()?, &self.b_hh, op);
        }
        let (steps, batch, _) = gi.dims3()?;
        let mut h = Tensor::zeros((batch, self.hidden), gi.dtype(), gi.device())?;
        let (layer, mut outputs) = (self.steps()?, Vec::with_capacity(steps));
        for t in 0..steps {
            h = layer.step_projected(&gi.get(t)?, &h)?;
            outputs.push(h.clone());
        }
        Tensor::stack(&outputs, 0)
    }

    /// [`Gru::recur_time_major`] on packed inputs (`Recurrence::packed`): `lengths` sorted longest
    /// first, `gi (positions, 3H)` step 0 of every row, then step 1 of the rows still
    /// running, …; the states `(positions, H)` come out in the same order.
    pub fn recur_packed(&self, gi: &Tensor, lengths: &[usize]) -> Result<Tensor> {
        if fusable(gi) {
            let op = Recurrence::packed(self.hidden, lengths.to_vec(), self.cell)?;
            return gi.contiguous()?.apply_op3(&self.w_hh.joined()?, &self.b_hh, op);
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
        self.steps()?.step(x, h)
    }

    /// [`Gru::step`] on an input already projected, `gi = W_ih x + b_ih (rows, 3H)`.
    pub fn step_projected(&self, gi: &Tensor, h: &Tensor) -> Result<Tensor> {
        step_with(self, &self.w_hh.joined()?, gi, h)
    }

    /// The layer's weights joined once for a loop of single steps (COREQA's decoders):
    /// under [`GruCell::TensorFlow`] each join is a copy of the blocks and a node of the
    /// graph, so a loop that joined them at every step paid that per step, forward and
    /// backward.
    pub fn steps(&self) -> Result<GruSteps<'_>> {
        Ok(GruSteps { layer: self, w_ih: self.w_ih.joined()?, w_hh: self.w_hh.joined()? })
    }

    /// The same as [`Gru::forward`] built from candle tensor ops, one time step at a time
    /// (any device; padded steps are computed like real ones).
    pub fn forward_stepped(&self, xs: &Tensor) -> Result<Tensor> {
        let (batch, steps, in_dim) = xs.dims3()?;
        // Input projections of every step at once, time-major so each step is contiguous.
        let gi = self.input_projection(xs, batch, steps, in_dim)?;
        let mut h = Tensor::zeros((batch, self.hidden), xs.dtype(), xs.device())?;
        let (layer, mut outputs) = (self.steps()?, Vec::with_capacity(steps));
        for t in 0..steps {
            h = layer.step_projected(&gi.get(t)?, &h)?;
            outputs.push(h.clone());
        }
        Tensor::stack(&outputs, 1)
    }
}

/// A layer's weights joined for a rollout ([`Gru::steps`]): the same steps as the layer's
/// own, each reading these tensors.
pub struct GruSteps<'a> {
    layer: &'a Gru,
    w_ih: Tensor,
    w_hh: Tensor,
}

impl GruSteps<'_> {
    /// `W_ih (3H, in)` and `b_ih (3H)`, for callers that project parts of the input
    /// separately (COREQA's decoders, whose inputs are mostly sparse or repeated).
    pub fn input_weights(&self) -> (&Tensor, &Tensor) {
        (&self.w_ih, &self.layer.b_ih)
    }

    /// [`Gru::step`].
    pub fn step(&self, x: &Tensor, h: &Tensor) -> Result<Tensor> {
        let gi = x.matmul(&self.w_ih.t()?)?.broadcast_add(&self.layer.b_ih)?;
        self.step_projected(&gi, h)
    }

    /// [`Gru::step_projected`].
    pub fn step_projected(&self, gi: &Tensor, h: &Tensor) -> Result<Tensor> {
        step_with(self.layer, &self.w_hh, gi, h)
    }
}

/// One step of `layer` on `gi = W_ih x + b_ih` from state `h`, with its `W_hh` joined.
fn step_with(layer: &Gru, w_hh: &Tensor, gi: &Tensor, h: &Tensor) -> Result<Tensor> {
    let Gru { hidden, cell, ref b_hh, .. } = *layer;
    let h2 = 2 * hidden;
    // PyTorch's cell takes all three state products at once; TensorFlow's candidate
    // product needs the reset gate first.
    let (gh_rz, gh_n) = match cell {
        GruCell::Torch => {
            let gh = h.matmul(&w_hh.t()?)?.broadcast_add(b_hh)?;
            (gh.narrow(1, 0, h2)?, Some(gh.narrow(1, h2, hidden)?))
        }
        GruCell::TensorFlow => {
            let w_rz = w_hh.narrow(0, 0, h2)?;
            (h.matmul(&w_rz.t()?)?.broadcast_add(&b_hh.narrow(0, 0, h2)?)?, None)
        }
    };
    let rz = candle_nn::ops::sigmoid(&(gi.narrow(1, 0, h2)? + gh_rz)?)?;
    let r = rz.narrow(1, 0, hidden)?;
    let z = rz.narrow(1, hidden, hidden)?;
    let candidate = match gh_n {
        // r ⊙ (W_hn h + b_hn)
        Some(gh_n) => (r * gh_n)?,
        // W_hn (r ⊙ h) + b_n
        None => (r * h)?
            .matmul(&w_hh.narrow(0, h2, hidden)?.t()?)?
            .broadcast_add(&b_hh.narrow(0, h2, hidden)?)?,
    };
    let n = (gi.narrow(1, h2, hidden)? + candidate)?.tanh()?;
    // (1 − z) n + z h = n + z (h − n)
    &n + (z * (h - &n)?)?
}

/// Two stacked GRU layers; the second reads the first's outputs.
#[derive(Clone, Debug)]
pub struct GruStack {
    pub first: Gru,
    pub second: Gru,
}

impl GruStack {
    /// Builds both layers from one prefix, PyTorch-style names `…_l0` and `…_l1`.
    pub fn new(in_dim: usize, hidden: usize, cell: GruCell, vb: VarBuilder) -> Result<GruStack> {
        Ok(GruStack {
            first: gru(in_dim, hidden, 0, cell, vb.clone())?,
            second: gru(hidden, hidden, 1, cell, vb)?,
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
mod tests;
