//! Reading f32 values in place inside the fused CPU ops: a forward pass gets storages and
//! layouts ([`values`]); a backward pass gets tensors, where `to_vec1` would copy each (the
//! COREQA keys alone are ~1 M values per shard) and the storage guard lends the slice instead
//! ([`with_values`]). Both refuse non-contiguous data, naming it.

use candle_core::{CpuStorage, Layout, Result, Storage, Tensor};

/// The contiguous f32 values of a storage; `what` names the operand in the error (e.g. "dense
/// layer: the input").
pub fn values<'a>(storage: &'a CpuStorage, layout: &Layout, what: &str) -> Result<&'a [f32]> {
    match layout.contiguous_offsets() {
        Some((start, end)) => Ok(&storage.as_slice::<f32>()?[start..end]),
        None => candle_core::bail!("{what} must be contiguous"),
    }
}

/// Each row's first position and its length, for rows of `steps[r]` positions packed one after
/// another.
pub fn row_starts(steps: &[usize]) -> impl Iterator<Item = (usize, usize)> + '_ {
    steps.iter().scan(0, |at, &t| {
        let start = *at;
        *at += t;
        Some((start, t))
    })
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
