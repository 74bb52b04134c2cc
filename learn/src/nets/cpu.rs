//! Zero-copy reads of a CPU tensor's values for the fused ops' backward passes: candle hands
//! `bwd` tensors, and `to_vec1` copies each (the keys alone are ~1 M values per shard); the
//! storage guard lends the slice instead.

use candle_core::{Result, Storage, Tensor};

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
