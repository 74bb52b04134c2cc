//! The GRU recurrence as one candle op on the CPU, forward and backward (back-propagation
//! through time), so a whole sequence costs one graph node instead of ~15 per time step: with
//! candle's per-op overhead the stepped form spent most of an epoch building and walking the
//! graph. The input projections `W_i x + b_i` of every step come in precomputed (one matrix
//! product outside); this op runs `h_t = GRU(gi_t, h_{t−1})` with PyTorch's equations over
//! `gi (steps, batch, 3H)`, `W_hh (3H, H)`, `b_hh (3H)` and returns `h (steps, batch, H)`.
//!
//! Rows past a sequence's length are skipped (left 0), and each step's product with `W_hh`
//! stops at the last row still running, so padding costs little (nothing for callers that
//! sort rows longest first); the gates of the forward pass are kept for the backward pass.
//! Tests check values and gradients against the stepped tensor implementation in `gru.rs`,
//! which is also what other devices use.

use std::sync::Mutex;

use candle_core::{CpuStorage, CustomOp3, Device, Layout, Result, Shape, Tensor};

/// One application of the recurrence (a fresh op per forward pass holds its gates).
pub struct Recurrence {
    pub hidden: usize,
    /// Real steps of each sequence of the batch.
    pub lengths: Vec<usize>,
    /// `r, z, n, W_hn h + b_hn` of every (step, row), `4H` each, from the forward pass.
    gates: Mutex<Vec<f32>>,
}

impl Recurrence {
    pub fn new(hidden: usize, lengths: Vec<usize>) -> Recurrence {
        Recurrence { hidden, lengths, gates: Mutex::new(Vec::new()) }
    }
}

fn slice<'a>(storage: &'a CpuStorage, layout: &Layout, what: &str) -> Result<&'a [f32]> {
    let data = storage.as_slice::<f32>()?;
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&data[start..end]),
        None => candle_core::bail!("gru recurrence: {what} must be contiguous"),
    }
}

fn sigmoid(x: f32) -> f32 {
    1.0 / (1.0 + (-x).exp())
}

/// `tanh x = 2σ(2x) − 1`: within 2e-7 of `f32::tanh` and five times faster (one `expf`), which
/// matters because the gates' transcendentals are most of the recurrence's time.
fn tanh(x: f32) -> f32 {
    2.0 * sigmoid(2.0 * x) - 1.0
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
        let (steps, batch, width) = l1.shape().dims3()?;
        if width != 3 * h || l2.shape().dims() != [3 * h, h] || l3.shape().dims() != [3 * h] {
            candle_core::bail!("gru recurrence: shapes do not fit hidden size {h}");
        }
        if self.lengths.len() != batch {
            candle_core::bail!("gru recurrence: {} lengths for {batch} rows", self.lengths.len());
        }
        let gi = slice(s1, l1, "gi")?;
        let w = slice(s2, l2, "w_hh")?;
        let b = slice(s3, l3, "b_hh")?;
        // W_hh transposed, (H, 3H), for the per-step products h_{t−1} W_hhᵀ. These run on
        // fresh tensors, outside the autograd graph.
        let device = Device::Cpu;
        let wt = Tensor::from_slice(w, (3 * h, h), &device)?.t()?.contiguous()?;
        let mut out = vec![0f32; steps * batch * h];
        let mut gates = vec![0f32; steps * batch * 4 * h];
        for t in 0..steps {
            // Rows past the last one still running at step t need no product (callers that
            // sort their rows by length, longest first, skip most padding this way).
            let active = self.lengths.iter().rposition(|&l| l > t).map_or(0, |i| i + 1);
            let gh: Vec<f32> = if t == 0 || active == 0 {
                vec![0f32; batch * 3 * h]
            } else {
                let prev = &out[(t - 1) * batch * h..((t - 1) * batch + active) * h];
                Tensor::from_slice(prev, (active, h), &device)?
                    .matmul(&wt)?
                    .flatten_all()?
                    .to_vec1()?
            };
            for (row, &len) in self.lengths.iter().enumerate() {
                if t >= len {
                    continue;
                }
                let x = &gi[(t * batch + row) * 3 * h..(t * batch + row + 1) * 3 * h];
                let g = &gh[row * 3 * h..(row + 1) * 3 * h];
                let at = (t * batch + row) * h;
                let prev_at = if t == 0 { 0 } else { ((t - 1) * batch + row) * h };
                let g_at = (t * batch + row) * 4 * h;
                for k in 0..h {
                    let r = sigmoid(x[k] + g[k] + b[k]);
                    let z = sigmoid(x[h + k] + g[h + k] + b[h + k]);
                    let ghn = g[2 * h + k] + b[2 * h + k];
                    let n = tanh(x[2 * h + k] + r * ghn);
                    let hp = if t == 0 { 0.0 } else { out[prev_at + k] };
                    out[at + k] = n + z * (hp - n);
                    gates[g_at + k] = r;
                    gates[g_at + h + k] = z;
                    gates[g_at + 2 * h + k] = n;
                    gates[g_at + 3 * h + k] = ghn;
                }
            }
        }
        *self.gates.lock().expect("the gates lock is never poisoned") = gates;
        Ok((CpuStorage::F32(out), Shape::from((steps, batch, h))))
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
        let (steps, batch, _) = gi.dims3()?;
        let gates = std::mem::take(&mut *self.gates.lock().expect("never poisoned"));
        if gates.len() != steps * batch * 4 * h {
            candle_core::bail!("gru recurrence: backward without a forward pass");
        }
        let w = w_hh.contiguous()?;
        let hs = res.flatten_all()?.to_vec1::<f32>()?;
        let d_out = grad_res.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let mut d_gi = vec![0f32; steps * batch * 3 * h];
        // ∂/∂(W_hh h + b_hh) of every step: the weight gradients are one product afterwards.
        let mut d_gh = vec![0f32; steps * batch * 3 * h];
        // ∂/∂h_t flowing back from step t + 1.
        let mut carry = vec![0f32; batch * h];
        for t in (0..steps).rev() {
            let mut direct = vec![0f32; batch * h];
            for (row, &len) in self.lengths.iter().enumerate() {
                if t >= len {
                    continue;
                }
                let at = (t * batch + row) * h;
                let g_at = (t * batch + row) * 4 * h;
                let x_at = (t * batch + row) * 3 * h;
                let prev_at = if t == 0 { 0 } else { ((t - 1) * batch + row) * h };
                for k in 0..h {
                    let dh = d_out[at + k] + carry[row * h + k];
                    let (r, z, n, ghn) = (
                        gates[g_at + k],
                        gates[g_at + h + k],
                        gates[g_at + 2 * h + k],
                        gates[g_at + 3 * h + k],
                    );
                    let hp = if t == 0 { 0.0 } else { hs[prev_at + k] };
                    let dn = dh * (1.0 - z) * (1.0 - n * n);
                    let dz = dh * (hp - n) * z * (1.0 - z);
                    let dr = dn * ghn * r * (1.0 - r);
                    d_gi[x_at + k] = dr;
                    d_gi[x_at + h + k] = dz;
                    d_gi[x_at + 2 * h + k] = dn;
                    d_gh[x_at + k] = dr;
                    d_gh[x_at + h + k] = dz;
                    d_gh[x_at + 2 * h + k] = dn * r;
                    direct[row * h + k] = dh * z;
                }
            }
            if t == 0 {
                break;
            }
            // ∂/∂h_{t−1} = z ⊙ ∂h_t + (∂ gh_t) W_hh; rows past the last running one have
            // ∂ gh_t = 0.
            let active = self.lengths.iter().rposition(|&l| l > t).map_or(0, |i| i + 1);
            carry.copy_from_slice(&direct);
            if active > 0 {
                let step = &d_gh[t * batch * 3 * h..(t * batch + active) * 3 * h];
                let through =
                    Tensor::from_slice(step, (active, 3 * h), &Device::Cpu)?.matmul(&w)?;
                for (c, v) in carry.iter_mut().zip(through.flatten_all()?.to_vec1::<f32>()?) {
                    *c += v;
                }
            }
        }
        let device = gi.device();
        // h_{t−1} of every (step, row): the outputs shifted one step, zeros first.
        let mut previous = vec![0f32; steps * batch * h];
        previous[batch * h..].copy_from_slice(&hs[..(steps - 1) * batch * h]);
        let rows = steps * batch;
        let d_gh = Tensor::from_vec(d_gh, (rows, 3 * h), device)?;
        let previous = Tensor::from_vec(previous, (rows, h), device)?;
        let d_w = d_gh.t()?.matmul(&previous)?;
        let d_b = d_gh.sum(0)?;
        let d_gi = Tensor::from_vec(d_gi, (steps, batch, 3 * h), device)?;
        Ok((Some(d_gi), Some(d_w), Some(d_b)))
    }
}
