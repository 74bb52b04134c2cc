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

use candle_core::{CpuStorage, CustomOp3, Layout, Result, Shape, Tensor};

use super::cpu::values;
use super::kernels::{self, View, product};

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
        let w_t = View::rows(&w_t, h, 3 * h);
        let mut out = vec![0f32; steps * batch * h];
        let mut gates = vec![0f32; steps * batch * 4 * h];
        let mut gh = vec![0f32; batch * 3 * h];
        let zeros = vec![0f32; h];
        for t in 0..steps {
            // Rows past the last one still running at step t need no product (callers that
            // sort their rows by length, longest first, skip most padding this way).
            let active = self.lengths.iter().rposition(|&l| l > t).map_or(0, |i| i + 1);
            if t > 0 && active > 0 {
                let prev = &out[(t - 1) * batch * h..((t - 1) * batch + active) * h];
                product(&mut gh, View::rows(prev, active, h), w_t, false);
            }
            for (row, &len) in self.lengths.iter().enumerate() {
                if t >= len {
                    continue;
                }
                let at = (t * batch + row) * h;
                let (before, now) = out.split_at_mut(at);
                let prev = if t == 0 { &zeros[..] } else { &before[at - batch * h..][..h] };
                let cell = Cell {
                    x: &gi[(t * batch + row) * 3 * h..][..3 * h],
                    gh: &gh[row * 3 * h..][..3 * h],
                    b,
                };
                let g = &mut gates[(t * batch + row) * 4 * h..][..4 * h];
                cell_forward(&cell, prev, &mut now[..h], g);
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
        let w = w_hh.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let w = View::rows(&w, 3 * h, h);
        let hs = res.flatten_all()?.to_vec1::<f32>()?;
        let d_out = grad_res.contiguous()?.flatten_all()?.to_vec1::<f32>()?;
        let mut d_gi = vec![0f32; steps * batch * 3 * h];
        // ∂/∂(W_hh h + b_hh) of every step: the weight gradients are one product afterwards.
        let mut d_gh = vec![0f32; steps * batch * 3 * h];
        let mut d_b = vec![0f32; 3 * h];
        // ∂/∂h_t flowing back from step t + 1.
        let mut carry = vec![0f32; batch * h];
        let zeros = vec![0f32; h];
        for t in (0..steps).rev() {
            for (row, &len) in self.lengths.iter().enumerate() {
                if t >= len {
                    continue;
                }
                let at = (t * batch + row) * h;
                let x_at = (t * batch + row) * 3 * h;
                let prev = if t == 0 { &zeros[..] } else { &hs[at - batch * h..][..h] };
                backward_step(
                    &d_out[at..][..h],
                    &gates[(t * batch + row) * 4 * h..][..4 * h],
                    prev,
                    &mut carry[row * h..][..h],
                    &mut d_gi[x_at..][..3 * h],
                    &mut d_gh[x_at..][..3 * h],
                    &mut d_b,
                );
            }
            if t == 0 {
                break;
            }
            // ∂/∂h_{t−1} += (∂ gh_t) W_hh; rows past the last running one have ∂ gh_t = 0
            // (and a carry of 0: their ∂h_t is 0).
            let active = self.lengths.iter().rposition(|&l| l > t).map_or(0, |i| i + 1);
            if active > 0 {
                let step = &d_gh[t * batch * 3 * h..(t * batch + active) * 3 * h];
                product(&mut carry[..active * h], View::rows(step, active, 3 * h), w, true);
            }
        }
        let device = gi.device();
        // ∂W_hh = Σ_t (∂ gh_t)ᵀ h_{t−1}; h_{−1} = 0, so the sum starts at t = 1, whose rows
        // are `batch` rows into `d_gh` and whose h_{t−1} are the outputs from row 0.
        let rows = (steps - 1) * batch;
        let mut d_w = vec![0f32; 3 * h * h];
        product(
            &mut d_w,
            View::rows(&d_gh[batch * 3 * h..], rows, 3 * h).t(),
            View::rows(&hs, rows, h),
            false,
        );
        let d_w = Tensor::from_vec(d_w, (3 * h, h), device)?;
        let d_b = Tensor::from_vec(d_b, 3 * h, device)?;
        let d_gi = Tensor::from_vec(d_gi, (steps, batch, 3 * h), device)?;
        Ok((Some(d_gi), Some(d_w), Some(d_b)))
    }
}
