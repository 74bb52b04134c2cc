//! The fused recurrence's steps under TensorFlow 1's `GRUCell` (`GruCell::TensorFlow`), the
//! cell the authors' networks are built from:
//!
//! ```text
//! r = σ(gi_r + W_hr h + b_r)      z = σ(gi_z + W_hz h + b_z)
//! s = r ⊙ h      n = tanh(gi_n + W_hn s + b_n)      h' = n + z ⊙ (h − n)
//! ```
//!
//! The reset gate scales the state before its product, so each step needs two products with
//! the running rows — `W_h{r,z}` first, then `W_hn` on `s` — where PyTorch's cell needs one.
//! Backward, per step: `∂n` and `∂z` from `∂h'`; `∂s = ∂n W_hn` (a product); `∂r = ∂s ⊙ h ⊙
//! r(1 − r)`; `∂h = ∂h' ⊙ z + ∂s ⊙ r + (∂r, ∂z) W_h{r,z}` (another); and afterwards `∂W_h{r,z}
//! = Σ (∂r, ∂z)ᵀ h`, `∂W_hn = Σ ∂nᵀ s`. Layouts and slots are the op's (`fused.rs`); the gates
//! kept per (step, row) are `r, z, n, s`. Tests in `gru/tests.rs` check values and gradients against
//! the stepped tensor form.

use super::fused::Slots;
use super::kernels::{self, View, product};

/// The recurrence's shape: where each (step, row) lives and which rows run.
pub(super) struct Step<'a> {
    pub slots: &'a Slots,
    pub lengths: &'a [usize],
    pub hidden: usize,
}

/// `W` (or `Wᵀ`) columns `from..from + cols` of a row-major matrix `rows × width`.
fn columns(data: &[f32], rows: usize, width: usize, from: usize, cols: usize) -> View<'_> {
    View { data: &data[from..], rows, cols, row_stride: width, col_stride: 1 }
}

/// One row's gates: `r, z` from the input's and the state's projections and the bias (`2H`
/// each), then `s = r ⊙ h` into `s` and the gates' slots `r, z, ·, s`.
#[inline(always)]
fn gates_forward(x: &[f32], gh: &[f32], b: &[f32], prev: &[f32], gates: &mut [f32], s: &mut [f32]) {
    let h = s.len();
    let prev = &prev[..h];
    let (rs, rest) = gates.split_at_mut(h);
    let (zs, rest) = rest.split_at_mut(h);
    let ss = &mut rest[h..2 * h];
    for k in 0..h {
        let r = kernels::sigmoid(x[k] + gh[k] + b[k]);
        rs[k] = r;
        zs[k] = kernels::sigmoid(x[h + k] + gh[h + k] + b[h + k]);
        ss[k] = r * prev[k];
        s[k] = ss[k];
    }
}

/// One row's candidate and next state: `n = tanh(x_n + W_hn s + b_n)` into the gates' third
/// slot, `h' = n + z (h − n)` into `out`.
#[inline(always)]
fn candidate_forward(
    x: &[f32],
    gh: &[f32],
    b: &[f32],
    prev: &[f32],
    gates: &mut [f32],
    out: &mut [f32],
) {
    let h = out.len();
    let (head, ns) = gates.split_at_mut(2 * h);
    let (zs, ns) = (&head[h..2 * h], &mut ns[..h]);
    let prev = &prev[..h];
    for k in 0..h {
        let n = kernels::tanh(x[k] + gh[k] + b[k]);
        ns[k] = n;
        out[k] = n + zs[k] * (prev[k] - n);
    }
}

crate::simd_dispatch!(fn gates_step(x: &[f32], gh: &[f32], b: &[f32], prev: &[f32], gates: &mut [f32], s: &mut [f32]) => gates_forward);
crate::simd_dispatch!(fn candidate_step(x: &[f32], gh: &[f32], b: &[f32], prev: &[f32], gates: &mut [f32], out: &mut [f32]) => candidate_forward);

/// One row's first backward phase, from `∂h' = d_out + carry`: `∂n` and `∂z` into `d_gi` and
/// `d_gh` (their `z` and `n` thirds) and `d_b`, and `∂h' ⊙ z` left in `carry`.
#[inline(always)]
fn update_backward(
    d_out: &[f32],
    gates: &[f32],
    prev: &[f32],
    carry: &mut [f32],
    d_gi: &mut [f32],
    d_gh: &mut [f32],
    d_b: &mut [f32],
) {
    let h = d_out.len();
    let (zs, ns) = (&gates[h..2 * h], &gates[2 * h..3 * h]);
    let (carry, prev) = (&mut carry[..h], &prev[..h]);
    for k in 0..h {
        let dh = d_out[k] + carry[k];
        let (z, n) = (zs[k], ns[k]);
        let dn = dh * (1.0 - z) * (1.0 - n * n);
        let dz = dh * (prev[k] - n) * z * (1.0 - z);
        d_gi[h + k] = dz;
        d_gi[2 * h + k] = dn;
        d_gh[h + k] = dz;
        d_gh[2 * h + k] = dn;
        d_b[h + k] += dz;
        d_b[2 * h + k] += dn;
        carry[k] = dh * z;
    }
}

/// One row's second phase, from `∂s`: `∂r = ∂s ⊙ h ⊙ r(1 − r)` into the `r` thirds, and
/// `∂s ⊙ r` added to `carry`.
#[inline(always)]
fn reset_backward(
    ds: &[f32],
    gates: &[f32],
    prev: &[f32],
    carry: &mut [f32],
    d_gi: &mut [f32],
    d_gh: &mut [f32],
    d_b: &mut [f32],
) {
    let h = ds.len();
    let (rs, carry, prev) = (&gates[..h], &mut carry[..h], &prev[..h]);
    for k in 0..h {
        let r = rs[k];
        let dr = ds[k] * prev[k] * r * (1.0 - r);
        d_gi[k] = dr;
        d_gh[k] = dr;
        d_b[k] += dr;
        carry[k] += ds[k] * r;
    }
}

crate::simd_dispatch!(fn update_step(d_out: &[f32], gates: &[f32], prev: &[f32], carry: &mut [f32], d_gi: &mut [f32], d_gh: &mut [f32], d_b: &mut [f32]) => update_backward);
crate::simd_dispatch!(fn reset_step(ds: &[f32], gates: &[f32], prev: &[f32], carry: &mut [f32], d_gi: &mut [f32], d_gh: &mut [f32], d_b: &mut [f32]) => reset_backward);

/// What the backward pass returns: `∂gi` (the input's layout), `∂W_hh (3H, H)` and `∂b_hh`.
pub(super) struct Gradients {
    pub d_gi: Vec<f32>,
    pub d_w: Vec<f32>,
    pub d_b: Vec<f32>,
}

impl Step<'_> {
    /// The rows of step `t` that run, with their row index.
    fn running(&self, t: usize) -> impl Iterator<Item = usize> + '_ {
        let active = self.slots.active[t];
        (0..active).filter(move |&row| t < self.lengths[row])
    }

    /// `out` (zeros in) gets every running (step, row)'s state from `gi`, `W_hhᵀ (H, 3H)`
    /// row-major and `b`; `gates` its `r, z, n, s`.
    pub fn forward(&self, gi: &[f32], w_t: &[f32], b: &[f32], out: &mut [f32], gates: &mut [f32]) {
        let (h, slots) = (self.hidden, self.slots);
        let w_rz = columns(w_t, h, 3 * h, 0, 2 * h);
        let w_n = columns(w_t, h, 3 * h, 2 * h, h);
        let mut gh_rz = vec![0f32; slots.batch * 2 * h];
        let mut gh_n = vec![0f32; slots.batch * h];
        let mut s = vec![0f32; slots.batch * h];
        let zeros = vec![0f32; h];
        for t in 0..slots.active.len() {
            // At step 0 the state is 0, and so are both products (the buffers start at 0).
            let active = slots.active[t];
            if t > 0 && active > 0 {
                let prev = &out[slots.io(t - 1, 0) * h..][..active * h];
                product(&mut gh_rz, View::rows(prev, active, h), w_rz, false);
            }
            for row in self.running(t) {
                let at = slots.io(t, row);
                let prev = if t == 0 { &zeros[..] } else { &out[slots.io(t - 1, row) * h..][..h] };
                let g = &mut gates[slots.gate(t, row) * 4 * h..][..4 * h];
                let (x, gh) = (&gi[at * 3 * h..][..2 * h], &gh_rz[row * 2 * h..][..2 * h]);
                gates_step(x, gh, &b[..2 * h], prev, g, &mut s[row * h..][..h]);
            }
            // Rows of `s` that stopped running hold stale values; their products go unused.
            if t > 0 && active > 0 {
                product(&mut gh_n, View::rows(&s, active, h), w_n, false);
            }
            for row in self.running(t) {
                let at = slots.io(t, row);
                let (before, now) = out.split_at_mut(at * h);
                let prev =
                    if t == 0 { &zeros[..] } else { &before[slots.io(t - 1, row) * h..][..h] };
                let g = &mut gates[slots.gate(t, row) * 4 * h..][..4 * h];
                let (x, gh) = (&gi[at * 3 * h + 2 * h..][..h], &gh_n[row * h..][..h]);
                candidate_step(x, gh, &b[2 * h..3 * h], prev, g, &mut now[..h]);
            }
        }
    }

    /// Back-propagation through time from the forward pass's `gates` and states `hs`, the
    /// output's gradient `d_out` and `W_hh (3H, H)` row-major.
    pub fn backward(&self, gates: &[f32], hs: &[f32], d_out: &[f32], w: &[f32]) -> Gradients {
        let (h, slots) = (self.hidden, self.slots);
        let steps = slots.active.len();
        let places = slots.starts[steps];
        let mut d_gi = vec![0f32; slots.io_rows() * 3 * h];
        // ∂/∂(W_hh h + b) of every running place (r, z, n thirds), packed like the gates, and
        // the h_{t−1} and s_t there: the weight gradients are two products afterwards.
        let mut d_gh = vec![0f32; places * 3 * h];
        let mut prev_h = vec![0f32; places * h];
        let mut s_h = vec![0f32; places * h];
        let mut d_b = vec![0f32; 3 * h];
        let mut carry = vec![0f32; slots.batch * h];
        let mut ds = vec![0f32; slots.batch * h];
        let zeros = vec![0f32; h];
        let w_rz = View::rows(w, 2 * h, h);
        let w_n = View::rows(&w[2 * h * h..], h, h);
        for t in (0..steps).rev() {
            let active = slots.active[t];
            let prev_of = |row: usize| {
                if t == 0 { &zeros[..] } else { &hs[slots.io(t - 1, row) * h..][..h] }
            };
            for row in self.running(t) {
                let (at, g) = (slots.io(t, row), slots.gate(t, row));
                prev_h[g * h..][..h].copy_from_slice(prev_of(row));
                s_h[g * h..][..h].copy_from_slice(&gates[g * 4 * h + 3 * h..][..h]);
                update_step(
                    &d_out[at * h..][..h],
                    &gates[g * 4 * h..][..4 * h],
                    prev_of(row),
                    &mut carry[row * h..][..h],
                    &mut d_gi[at * 3 * h..][..3 * h],
                    &mut d_gh[g * 3 * h..][..3 * h],
                    &mut d_b,
                );
            }
            if active == 0 {
                continue;
            }
            // ∂s = ∂n W_hn over the running rows (rows that stopped have ∂n = 0 here).
            let step = &d_gh[slots.gate(t, 0) * 3 * h..][..active * 3 * h];
            product(&mut ds, columns(step, active, 3 * h, 2 * h, h), w_n, false);
            for row in self.running(t) {
                let (at, g) = (slots.io(t, row), slots.gate(t, row));
                reset_step(
                    &ds[row * h..][..h],
                    &gates[g * 4 * h..][..4 * h],
                    prev_of(row),
                    &mut carry[row * h..][..h],
                    &mut d_gi[at * 3 * h..][..3 * h],
                    &mut d_gh[g * 3 * h..][..3 * h],
                    &mut d_b,
                );
            }
            // ∂h_{t−1} += (∂r, ∂z) W_h{r,z} (h_{−1} = 0 is a constant: nothing at step 0).
            if t > 0 {
                let step = &d_gh[slots.gate(t, 0) * 3 * h..][..active * 3 * h];
                let d_rz = columns(step, active, 3 * h, 0, 2 * h);
                product(&mut carry[..active * h], d_rz, w_rz, true);
            }
        }
        // ∂W_h{r,z} = Σ (∂r, ∂z)ᵀ h_{t−1}, ∂W_hn = Σ ∂nᵀ s_t, over the places from step 1 on.
        let from = slots.starts[1.min(steps)];
        let rows = places - from;
        let mut d_w = vec![0f32; 3 * h * h];
        if rows == 0 {
            return Gradients { d_gi, d_w, d_b };
        }
        let (d_w_rz, d_w_n) = d_w.split_at_mut(2 * h * h);
        let d_gh = &d_gh[from * 3 * h..];
        product(
            d_w_rz,
            columns(d_gh, rows, 3 * h, 0, 2 * h).t(),
            View::rows(&prev_h[from * h..], rows, h),
            false,
        );
        product(
            d_w_n,
            columns(d_gh, rows, 3 * h, 2 * h, h).t(),
            View::rows(&s_h[from * h..], rows, h),
            false,
        );
        Gradients { d_gi, d_w, d_b }
    }
}
