//! What the fused CPU ops share: whether a tensor can take the fused path ([`fusable`]), and
//! reading f32 values in place — a forward pass gets storages and layouts ([`values`]); a
//! backward pass gets tensors, where `to_vec1` would copy each (the COREQA keys alone are ~1 M
//! values per shard) and the storage guard lends the slice instead ([`with_values`]). Both
//! refuse non-contiguous data, naming it.

use candle_core::{CpuStorage, DType, Layout, Result, Storage, Tensor};

/// Whether `t` can go through the fused ops: f32 on the CPU (other devices and types use
/// candle's ops).
pub fn fusable(t: &Tensor) -> bool {
    t.device().is_cpu() && t.dtype() == DType::F32
}

/// The contiguous f32 values of a storage; `what` names the operand in the error (e.g. "dense
/// layer: the input").
pub fn values<'a>(storage: &'a CpuStorage, layout: &Layout, what: &str) -> Result<&'a [f32]> {
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&storage.as_slice::<f32>()?[start..end]),
        None => candle_core::bail!("{what} must be contiguous"),
    }
}

/// Runs `f` on the contiguous f32 values of `t` (a CPU tensor), without copying them.
pub fn with_values<R>(t: &Tensor, f: impl FnOnce(&[f32]) -> Result<R>) -> Result<R> {
    let (storage, layout) = t.storage_and_layout();
    let Storage::Cpu(cpu) = &*storage else {
        candle_core::bail!("fused op: a CPU tensor was expected");
    };
    match layout.contiguous_offsets() {
        Some((start, end)) => f(&cpu.as_slice::<f32>()?[start..end]),
        None => candle_core::bail!("fused op: a contiguous tensor was expected"),
    }
}

/// What the fused ops' tests share: smooth test values, an op's value with the gradients of a
/// weighted sum of it, and the tolerance the fused and unfused paths must agree within.
#[cfg(test)]
pub(crate) mod checks {
    use candle_core::{Tensor, Var};

    /// `n` smooth values in [−1.5, 1.5], different for each `offset`.
    pub fn ramp(n: usize, offset: f32) -> Vec<f32> {
        (0..n).map(|i| ((i as f32 * 0.43 + offset).sin()) * 1.5).collect()
    }

    /// The offset of the weights in [`value_and_gradients`]: `ramp(len, WEIGHT_OFFSET)`.
    pub const WEIGHT_OFFSET: f32 = 2.1;

    /// The value of `f` and the gradients of `Σ weight · value` with respect to `vars`.
    /// Masked entries are weighted too, so a gradient through one shows.
    pub fn value_and_gradients(f: &dyn Fn() -> Tensor, vars: &[&Var]) -> Vec<Vec<f32>> {
        let out = f();
        let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let weights = ramp(out.elem_count(), WEIGHT_OFFSET);
        let weights = Tensor::from_vec(weights, out.shape(), out.device()).unwrap();
        let grads = (&out * weights).unwrap().sum_all().unwrap().backward().unwrap();
        let mut values = vec![flat(&out)];
        values.extend(vars.iter().map(|v| flat(grads.get(v.as_tensor()).unwrap())));
        values
    }

    /// Each output of `a` equals `b`'s within 1e-4, relative beyond 1.
    pub fn assert_close(a: &[Vec<f32>], b: &[Vec<f32>]) {
        assert_eq!(a.len(), b.len());
        for (i, (x, y)) in a.iter().zip(b).enumerate() {
            assert_eq!(x.len(), y.len(), "output {i}");
            let close = x.iter().zip(y).all(|(p, q)| (p - q).abs() <= 1e-4 * q.abs().max(1.0));
            assert!(close, "output {i}: {x:?} vs {y:?}");
        }
    }
}
