//! The retrieve keys as one candle op on the CPU, forward and backward: `tanh(part[slot(r, c)]
//! + e[r])` for every decoded row r and candidate c. The keys are the largest tensor of a
//! COREQA batch (rows × candidates × hidden, ~2.5 M values), and built from tensor ops they
//! cost a gather, a broadcast add and a tanh forward and about eight passes backward; fused,
//! one pass each. Other devices use the same ops unfused (`Retrieve::keys`).

use candle_core::{CpuStorage, CustomOp2, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{values, with_values};

/// Keys of rows whose candidate parts are `parts[row_slot[r] · width + c]`.
pub struct FusedKeys {
    pub width: usize,
    /// The database slot of each decoded row.
    pub row_slot: Vec<usize>,
}

// One key vector, `o = tanh(p + e)`, with the vectorisable tanh of `nets::kernels` compiled
// for AVX2 + FMA where the CPU has them: the tanh is most of the keys' forward cost.
crate::avx2_dispatch!(fn key(o: &mut [f32], p: &[f32], e: &[f32]) => key_portable);

#[inline(always)]
fn key_portable(o: &mut [f32], p: &[f32], e: &[f32]) {
    for ((o, &p), &e) in o.iter_mut().zip(p).zip(e) {
        *o = crate::nets::kernels::tanh(p + e);
    }
}

impl CustomOp2 for FusedKeys {
    fn name(&self) -> &'static str {
        "coreqa-retrieve-keys"
    }

    /// `parts (slots × width, H)`, `e (rows, H)` → keys `(rows, width, H)`.
    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (slots_width, h) = l1.shape().dims2()?;
        let (rows, h2) = l2.shape().dims2()?;
        if h != h2 || rows != self.row_slot.len() {
            candle_core::bail!("retrieve keys: shapes do not fit");
        }
        if self.row_slot.iter().any(|&s| (s + 1) * self.width > slots_width) {
            candle_core::bail!("retrieve keys: a row's slot is past the candidate parts");
        }
        let parts = values(s1, l1, "retrieve keys: parts")?;
        let e = values(s2, l2, "retrieve keys: the encoding share")?;
        let w = self.width;
        let mut out = vec![0f32; rows * w * h];
        for (r, &slot) in self.row_slot.iter().enumerate() {
            let er = &e[r * h..(r + 1) * h];
            for c in 0..w {
                let p = &parts[(slot * w + c) * h..(slot * w + c + 1) * h];
                key(&mut out[(r * w + c) * h..(r * w + c + 1) * h], p, er);
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((rows, w, h))))
    }

    fn bwd(
        &self,
        parts: &Tensor,
        _e: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>)> {
        let (slots_width, h) = parts.dims2()?;
        let rows = self.row_slot.len();
        let w = self.width;
        let grad_res = grad_res.contiguous()?;
        let (d_parts, d_e) = with_values(res, |keys| {
            with_values(&grad_res, |grad| {
                let mut d_parts = vec![0f32; slots_width * h];
                let mut d_e = vec![0f32; rows * h];
                for (r, &slot) in self.row_slot.iter().enumerate() {
                    let de = &mut d_e[r * h..(r + 1) * h];
                    for c in 0..w {
                        let at = (r * w + c) * h;
                        let dp = &mut d_parts[(slot * w + c) * h..(slot * w + c + 1) * h];
                        for k in 0..h {
                            let y = keys[at + k];
                            let d = grad[at + k] * (1.0 - y * y);
                            dp[k] += d;
                            de[k] += d;
                        }
                    }
                }
                Ok((d_parts, d_e))
            })
        })?;
        let device = parts.device();
        Ok((
            Some(Tensor::from_vec(d_parts, (slots_width, h), device)?),
            Some(Tensor::from_vec(d_e, (rows, h), device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;

    fn ramp(n: usize, scale: f32, offset: f32) -> Vec<f32> {
        (0..n).map(|i| ((i as f32 * 0.37 + offset).sin()) * scale).collect()
    }

    /// The fused keys and their gradients equal the unfused tensor ops'.
    #[test]
    fn equals_the_unfused_ops_forward_and_backward() {
        let d = Device::Cpu;
        let (slots, width, h, rows) = (2, 3, 4, 5);
        let row_slot = vec![0, 1, 1, 0, 1];
        let parts = Var::from_vec(ramp(slots * width * h, 1.5, 0.2), (slots * width, h), &d);
        let e = Var::from_vec(ramp(rows * h, 1.0, 1.1), (rows, h), &d);
        let (parts, e) = (parts.unwrap(), e.unwrap());
        let weights = Tensor::from_vec(ramp(rows * width * h, 1.0, 2.3), (rows, width, h), &d);
        let weights = weights.unwrap();
        let fused = parts
            .as_tensor()
            .apply_op2_no_bwd(e.as_tensor(), &FusedKeys { width, row_slot: row_slot.clone() })
            .unwrap();
        let slot_rows: Vec<u32> = row_slot
            .iter()
            .flat_map(|&s| (0..width).map(move |c| (s * width + c) as u32))
            .collect();
        let slot_rows = Tensor::from_vec(slot_rows, rows * width, &d).unwrap();
        let unfused = |fused: bool| -> (Vec<f32>, Vec<f32>, Vec<f32>) {
            let keys = if fused {
                parts
                    .as_tensor()
                    .apply_op2(e.as_tensor(), FusedKeys { width, row_slot: row_slot.clone() })
                    .unwrap()
            } else {
                let p = parts.as_tensor().index_select(&slot_rows, 0).unwrap();
                let p = p.reshape((rows, width, h)).unwrap();
                p.broadcast_add(&e.as_tensor().unsqueeze(1).unwrap()).unwrap().tanh().unwrap()
            };
            let loss = (&keys * &weights).unwrap().sum_all().unwrap();
            let grads = loss.backward().unwrap();
            let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
            (
                flat(&keys),
                flat(grads.get(parts.as_tensor()).unwrap()),
                flat(grads.get(e.as_tensor()).unwrap()),
            )
        };
        let (a, b) = (unfused(true), unfused(false));
        let close = |x: &[f32], y: &[f32]| x.iter().zip(y).all(|(p, q)| (p - q).abs() < 1e-5);
        assert_eq!(fused.dims(), [rows, width, h]);
        assert!(close(&a.0, &b.0) && close(&a.0, &fused.flatten_all().unwrap().to_vec1().unwrap()));
        assert!(close(&a.1, &b.1), "parts gradient {:?} vs {:?}", a.1, b.1);
        assert!(close(&a.2, &b.2), "encoding gradient {:?} vs {:?}", a.2, b.2);
    }
}
