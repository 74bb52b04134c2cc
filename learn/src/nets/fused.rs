//! The GRU recurrence as one candle op on the CPU, forward and backward (back-propagation
//! through time), so a whole sequence costs one graph node instead of ~15 per time step: with
//! candle's per-op overhead the stepped form spent most of an epoch building and walking the
//! graph. The input projections `W_i x + b_i` of every step come in precomputed (one matrix
//! product outside); this op runs `h_t = GRU(gi_t, h_{t−1})` with PyTorch's equations (or
//! TensorFlow's, see below) over `gi (steps, batch, 3H)`, `W_hh (3H, H)`, `b_hh (3H)` and returns `h (steps, batch, H)`.
//!
//! Rows past a sequence's length are skipped (left 0), and each step's product with `W_hh`
//! stops at the last row still running, so padding costs little (nothing for callers that
//! sort rows longest first); the gates of the forward pass are kept for the backward pass.
//! Tests check values and gradients against the stepped tensor implementation in `gru.rs`,
//! which is also what other devices use. TensorFlow's cell ([`GruCell::TensorFlow`]), whose
//! candidate needs a second product per step, has its own steps in `fused_tensorflow.rs`.

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};

use super::cpu::{values, with_values};
use super::fused_tensorflow as tensorflow;
use super::gru::GruCell;
use super::kernels::{self, View, product};

/// One application of the recurrence (a fresh op per forward pass holds its gates).
pub struct Recurrence {
    pub hidden: usize,
    /// Real steps of each sequence of the batch.
    pub lengths: Vec<usize>,
    /// Whether the input and output are packed (see [`Recurrence::packed`]) rather than
    /// padded `(steps, batch, ·)`.
    packed: bool,
    /// Which equations it runs.
    cell: GruCell,
    /// `r, z, n, W_hn h + b_hn` (TensorFlow's cell: `r, z, n, r ⊙ h`) of every running
    /// (step, row), `4H` each, from the forward pass, packed as [`Slots`] says.
    gates: Mutex<Vec<f32>>,
}

impl Recurrence {
    /// Over `gi (steps, batch, 3H)`, returning `(steps, batch, H)`.
    pub fn new(hidden: usize, lengths: Vec<usize>, cell: GruCell) -> Recurrence {
        Recurrence { hidden, lengths, packed: false, cell, gates: Mutex::new(Vec::new()) }
    }

    /// Over packed inputs, PyTorch's `PackedSequence` layout: the rows sorted longest first,
    /// `gi (positions, 3H)` holds step 0 of every row, then step 1 of the rows still running,
    /// and so on; the states `(positions, H)` come out in the same order. No padding is
    /// stored, computed or given a gradient.
    pub fn packed(hidden: usize, lengths: Vec<usize>, cell: GruCell) -> Result<Recurrence> {
        if lengths.windows(2).any(|w| w[0] < w[1]) {
            candle_core::bail!("gru recurrence: packed rows must be sorted longest first");
        }
        Ok(Recurrence { hidden, lengths, packed: true, cell, gates: Mutex::new(Vec::new()) })
    }
}

/// Where each (step, row) lives: rows past the last one still running at step t take no
/// place in the gates (callers that sort their rows longest first have no padding there at
/// all), and none in the input and output when packed.
pub(super) struct Slots {
    pub(super) batch: usize,
    packed: bool,
    /// Rows up to the last one still running, per step.
    pub(super) active: Vec<usize>,
    /// `starts[t]`: the running (step, row) places before step t; `starts[steps]` in all.
    pub(super) starts: Vec<usize>,
}

impl Slots {
    fn new(lengths: &[usize], steps: usize, packed: bool) -> Slots {
        let active: Vec<usize> =
            (0..steps).map(|t| lengths.iter().rposition(|&l| l > t).map_or(0, |i| i + 1)).collect();
        let mut starts = Vec::with_capacity(steps + 1);
        starts.push(0);
        for &a in &active {
            starts.push(starts.last().copied().unwrap_or(0) + a);
        }
        Slots { batch: lengths.len(), packed, active, starts }
    }

    /// Place of (t, row) among the gates (row below `active[t]`).
    pub(super) fn gate(&self, t: usize, row: usize) -> usize {
        self.starts[t] + row
    }

    /// Row of (t, row) in the input and output.
    pub(super) fn io(&self, t: usize, row: usize) -> usize {
        if self.packed { self.starts[t] + row } else { t * self.batch + row }
    }

    /// Rows of the input and output.
    pub(super) fn io_rows(&self) -> usize {
        if self.packed { self.starts[self.active.len()] } else { self.active.len() * self.batch }
    }
}

/// One row's step of the forward pass: its input projection `x = W_i x_t + b_i`, `gh = W_hh h`
/// and the bias `b_hh`, `3H` each (gates r, z, n).
struct Cell<'a> {
    x: &'a [f32],
    gh: &'a [f32],
    b: &'a [f32],
}

impl Cell<'_> {
    /// `h_t` from `h_{t−1}` (zeros at the first step, where `gh` is 0 too) into `out`,
    /// with `r, z, n, W_hn h + b_hn` into `gates (4H)` for the backward pass. Written over
    /// equal-length slices so that it vectorises.
    #[inline(always)]
    fn forward(&self, prev: &[f32], out: &mut [f32], gates: &mut [f32]) {
        let h = out.len();
        let (xr, xz, xn) = (&self.x[..h], &self.x[h..2 * h], &self.x[2 * h..3 * h]);
        let (gr, gz, gn) = (&self.gh[..h], &self.gh[h..2 * h], &self.gh[2 * h..3 * h]);
        let (br, bz, bn) = (&self.b[..h], &self.b[h..2 * h], &self.b[2 * h..3 * h]);
        let (rs, rest) = gates.split_at_mut(h);
        let (zs, rest) = rest.split_at_mut(h);
        let (ns, ghns) = rest.split_at_mut(h);
        let ghns = &mut ghns[..h];
        for k in 0..h {
            let r = kernels::sigmoid(xr[k] + gr[k] + br[k]);
            let z = kernels::sigmoid(xz[k] + gz[k] + bz[k]);
            let ghn = gn[k] + bn[k];
            let n = kernels::tanh(xn[k] + r * ghn);
            rs[k] = r;
            zs[k] = z;
            ns[k] = n;
            ghns[k] = ghn;
        }
        let prev = &prev[..h];
        for k in 0..h {
            out[k] = ns[k] + zs[k] * (prev[k] - ns[k]);
        }
    }
}

crate::simd_dispatch!(fn cell_forward(cell: &Cell<'_>, prev: &[f32], out: &mut [f32], gates: &mut [f32]) => Cell::forward);

crate::simd_dispatch!(fn backward_step(
    d_out: &[f32],
    gates: &[f32],
    prev: &[f32],
    carry: &mut [f32],
    d_gi: &mut [f32],
    d_gh: &mut [f32],
    d_b: &mut [f32],
) => backward_cell);

/// One row's step of the backward pass: from `∂h_t = d_out + carry` and the step's gates,
/// `∂(W_i x + b_i)` into `d_gi`, `∂(W_hh h + b_hh)` into `d_gh` (both `3H`), the bias
/// gradient added into `d_b`, and `z ⊙ ∂h_t` — the part of `∂h_{t−1}` that skips the gates —
/// left in `carry`.
#[inline(always)]
fn backward_cell(
    d_out: &[f32],
    gates: &[f32],
    prev: &[f32],
    carry: &mut [f32],
    d_gi: &mut [f32],
    d_gh: &mut [f32],
    d_b: &mut [f32],
) {
    let h = d_out.len();
    let (rs, zs, ns, ghns) =
        (&gates[..h], &gates[h..2 * h], &gates[2 * h..3 * h], &gates[3 * h..4 * h]);
    let carry = &mut carry[..h];
    let (gi_r, rest) = d_gi.split_at_mut(h);
    let (gi_z, gi_n) = rest.split_at_mut(h);
    let gi_n = &mut gi_n[..h];
    let (gh_r, rest) = d_gh.split_at_mut(h);
    let (gh_z, gh_n) = rest.split_at_mut(h);
    let gh_n = &mut gh_n[..h];
    let (b_r, rest) = d_b.split_at_mut(h);
    let (b_z, b_n) = rest.split_at_mut(h);
    let b_n = &mut b_n[..h];
    let prev = &prev[..h];
    for k in 0..h {
        let dh = d_out[k] + carry[k];
        let (r, z, n, ghn) = (rs[k], zs[k], ns[k], ghns[k]);
        let hp = prev[k];
        let dn = dh * (1.0 - z) * (1.0 - n * n);
        let dz = dh * (hp - n) * z * (1.0 - z);
        let dr = dn * ghn * r * (1.0 - r);
        gi_r[k] = dr;
        gi_z[k] = dz;
        gi_n[k] = dn;
        gh_r[k] = dr;
        gh_z[k] = dz;
        gh_n[k] = dn * r;
        b_r[k] += dr;
        b_z[k] += dz;
        b_n[k] += dn * r;
        carry[k] = dh * z;
    }
}

impl Recurrence {
    /// The steps of an input of the given shape (its first dimension when padded; the
    /// longest row when packed), checking it fits the lengths and hidden size.
    fn steps_of(&self, dims: &[usize]) -> Result<usize> {
        let h = self.hidden;
        let steps = match (self.packed, dims) {
            (false, &[steps, batch, width]) if width == 3 * h && batch == self.lengths.len() => {
                steps
            }
            (true, &[rows, width])
                if width == 3 * h && rows == self.lengths.iter().sum::<usize>() =>
            {
                self.lengths.first().copied().unwrap_or(0)
            }
            _ => candle_core::bail!(
                "gru recurrence: input {dims:?} does not fit hidden size {h} and {} rows",
                self.lengths.len()
            ),
        };
        Ok(steps)
    }

    fn out_shape(&self, slots: &Slots) -> Shape {
        let h = self.hidden;
        if self.packed {
            Shape::from((slots.io_rows(), h))
        } else {
            Shape::from((slots.active.len(), slots.batch, h))
        }
    }
}

impl CustomOp3 for Recurrence {
    fn name(&self) -> &'static str {
        "gru-recurrence"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let h = self.hidden;
        let steps = self.steps_of(l1.shape().dims())?;
        if l2.shape().dims() != [3 * h, h] || l3.shape().dims() != [3 * h] {
            candle_core::bail!("gru recurrence: shapes do not fit hidden size {h}");
        }
        let slots = Slots::new(&self.lengths, steps, self.packed);
        let gi = values(s1, l1, "gru recurrence: gi")?;
        let w = values(s2, l2, "gru recurrence: w_hh")?;
        let b = values(s3, l3, "gru recurrence: b_hh")?;
        // W_hh transposed, (H, 3H) row-major, for the per-step products h_{t−1} W_hhᵀ.
        let mut w_t = vec![0f32; 3 * h * h];
        for (j, row) in w.chunks_exact(h).enumerate() {
            for (k, &v) in row.iter().enumerate() {
                w_t[k * 3 * h + j] = v;
            }
        }
        let mut out = vec![0f32; slots.io_rows() * h];
        let mut gates = vec![0f32; slots.starts[steps] * 4 * h];
        if self.cell == GruCell::TensorFlow {
            let step = tensorflow::Step { slots: &slots, lengths: &self.lengths, hidden: h };
            step.forward(gi, &w_t, b, &mut out, &mut gates);
            *self.gates.lock().expect("the gates lock is never poisoned") = gates;
            return Ok((CpuStorage::F32(out), self.out_shape(&slots)));
        }
        let w_t = View::rows(&w_t, h, 3 * h);
        let mut gh = vec![0f32; slots.batch * 3 * h];
        let zeros = vec![0f32; h];
        for t in 0..steps {
            // Rows past the last one still running at step t need no product; rows 0..active
            // of step t − 1 are contiguous in either layout.
            let active = slots.active[t];
            if t > 0 && active > 0 {
                let prev = &out[slots.io(t - 1, 0) * h..][..active * h];
                product(&mut gh, View::rows(prev, active, h), w_t, false);
            }
            for (row, &len) in self.lengths[..active].iter().enumerate() {
                if t >= len {
                    continue;
                }
                let at = slots.io(t, row) * h;
                let (before, now) = out.split_at_mut(at);
                let prev =
                    if t == 0 { &zeros[..] } else { &before[slots.io(t - 1, row) * h..][..h] };
                let cell = Cell { x: &gi[at * 3..][..3 * h], gh: &gh[row * 3 * h..][..3 * h], b };
                let g = &mut gates[slots.gate(t, row) * 4 * h..][..4 * h];
                cell_forward(&cell, prev, &mut now[..h], g);
            }
        }
        *self.gates.lock().expect("the gates lock is never poisoned") = gates;
        Ok((CpuStorage::F32(out), self.out_shape(&slots)))
    }

    fn bwd(
        &self,
        gi: &Tensor,
        w_hh: &Tensor,
        _b_hh: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let h = self.hidden;
        let steps = self.steps_of(gi.dims())?;
        let slots = Slots::new(&self.lengths, steps, self.packed);
        let gates = std::mem::take(&mut *self.gates.lock().expect("never poisoned"));
        if gates.len() != slots.starts[steps] * 4 * h {
            candle_core::bail!("gru recurrence: backward without a forward pass");
        }
        let w = w_hh.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let d_out = grad_res.contiguous()?;
        let device = gi.device();
        if self.cell == GruCell::TensorFlow {
            let step = tensorflow::Step { slots: &slots, lengths: &self.lengths, hidden: h };
            let grads = with_values(res, |hs| {
                with_values(&d_out, |d_out| Ok(step.backward(&gates, hs, d_out, &w)))
            })?;
            return Ok((
                Some(Tensor::from_vec(grads.d_gi, gi.shape(), device)?),
                Some(Tensor::from_vec(grads.d_w, (3 * h, h), device)?),
                Some(Tensor::from_vec(grads.d_b, 3 * h, device)?),
            ));
        }
        let w = View::rows(&w, 3 * h, h);
        let mut d_gi = vec![0f32; slots.io_rows() * 3 * h];
        // ∂/∂(W_hh h + b_hh) of every running (step, row), packed like the gates: the weight
        // gradient is one product afterwards.
        let mut d_gh = vec![0f32; slots.starts[steps] * 3 * h];
        // h_{t−1} of the same places, for that product (h_{−1} = 0: step 0 is left out).
        let mut prev_h = vec![0f32; slots.starts[steps] * h];
        let mut d_b = vec![0f32; 3 * h];
        // ∂/∂h_t flowing back from step t + 1.
        let mut carry = vec![0f32; slots.batch * h];
        let zeros = vec![0f32; h];
        with_values(res, |hs| {
            with_values(&d_out, |d_out| {
                for t in (0..steps).rev() {
                    let active = slots.active[t];
                    for (row, &len) in self.lengths[..active].iter().enumerate() {
                        if t >= len {
                            continue;
                        }
                        let at = slots.io(t, row);
                        let g = slots.gate(t, row);
                        let prev =
                            if t == 0 { &zeros[..] } else { &hs[slots.io(t - 1, row) * h..][..h] };
                        prev_h[g * h..][..h].copy_from_slice(prev);
                        backward_step(
                            &d_out[at * h..][..h],
                            &gates[g * 4 * h..][..4 * h],
                            prev,
                            &mut carry[row * h..][..h],
                            &mut d_gi[at * 3 * h..][..3 * h],
                            &mut d_gh[g * 3 * h..][..3 * h],
                            &mut d_b,
                        );
                    }
                    // ∂/∂h_{t−1} += (∂ gh_t) W_hh; rows past the last running one have
                    // ∂ gh_t = 0 (and a carry of 0: their ∂h_t is 0).
                    if t > 0 && active > 0 {
                        let step = &d_gh[slots.gate(t, 0) * 3 * h..][..active * 3 * h];
                        product(&mut carry[..active * h], View::rows(step, active, 3 * h), w, true);
                    }
                }
                Ok(())
            })
        })?;
        // ∂W_hh = Σ_t (∂ gh_t)ᵀ h_{t−1} over the running places from step 1 on.
        let (from, rows) =
            (slots.starts[1.min(steps)], slots.starts[steps] - slots.starts[1.min(steps)]);
        let mut d_w = vec![0f32; 3 * h * h];
        product(
            &mut d_w,
            View::rows(&d_gh[from * 3 * h..], rows, 3 * h).t(),
            View::rows(&prev_h[from * h..], rows, h),
            false,
        );
        let d_w = Tensor::from_vec(d_w, (3 * h, h), device)?;
        let d_b = Tensor::from_vec(d_b, 3 * h, device)?;
        let d_gi = Tensor::from_vec(d_gi, gi.shape(), device)?;
        Ok((Some(d_gi), Some(d_w), Some(d_b)))
    }
}
