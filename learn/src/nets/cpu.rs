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
