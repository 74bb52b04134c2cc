//! The training loss (paper §5.2, the authors' `learning4.py`): softmax cross-entropy on the
//! location, formation, target and speech heads (speech weighted per class), and for the
//! proposed network sigmoid cross-entropy on the camera indices (turns that mention a camera)
//! and, weighted per attribute and target value and by 2.5, on the attribute indices (turns that
//! mention an attribute). Each term is a sum over real turns divided by their number (times the
//! index width for the sigmoid terms), TensorFlow's `SUM_OVER_BATCH_SIZE`.
//!
//! Deviation: the authors passed the already-sigmoided indices to TensorFlow's sigmoid
//! cross-entropy, which applies the sigmoid again; we apply it once, on the logits, in the
//! numerically stable form `max(x, 0) − x y + log(1 + e^(−|x|))`.

use candle_core::{CpuStorage, CustomOp1, D, Layout, Result, Shape, Tensor};

use super::batch::TargetBatch;
use crate::nets::Outputs;
use crate::nets::kernels;

/// Every term of the loss of one batch, as tensors (the total is what is differentiated).
#[derive(Clone, Debug)]
pub struct Loss {
    pub total: Tensor,
    pub terms: LossTerms<Tensor>,
}

/// The loss terms, in any representation.
#[derive(Clone, Copy, Debug, Default, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct LossTerms<T> {
    pub speech: T,
    pub location: T,
    pub formation: T,
    pub target: T,
    /// Zero for the baseline.
    pub camera: T,
    /// Already multiplied by the attribute loss weight; zero for the baseline.
    pub attribute: T,
}

/// `Σ_r w_r · (−log softmax(x_r)[y_r]) / n`; on the CPU one op forward and one backward.
pub fn weighted_cross_entropy(
    logits: &Tensor,
    targets: &Tensor,
    weights: &Tensor,
    n: usize,
) -> Result<Tensor> {
    if crate::nets::cpu::fusable(logits) {
        let op = CrossEntropy {
            targets: targets.to_vec1::<u32>()?,
            weights: weights.to_vec1::<f32>()?,
            scale: 1.0 / n.max(1) as f32,
        };
        return logits.contiguous()?.apply_op1(op);
    }
    composed_cross_entropy(logits, targets, weights, n)
}

/// [`weighted_cross_entropy`] from candle ops (other devices, and the fused op's tests).
fn composed_cross_entropy(
    logits: &Tensor,
    targets: &Tensor,
    weights: &Tensor,
    n: usize,
) -> Result<Tensor> {
    let log_p = candle_nn::ops::log_softmax(logits, D::Minus1)?;
    let picked = log_p.gather(&targets.unsqueeze(1)?, 1)?.squeeze(1)?;
    ((picked * weights)?.sum_all()? * (-1.0 / n.max(1) as f64))?.reshape(())
}

/// The fused weighted softmax cross-entropy of [`weighted_cross_entropy`].
struct CrossEntropy {
    targets: Vec<u32>,
    weights: Vec<f32>,
    scale: f32,
}

impl CrossEntropy {
    /// `log Σ_c e^{x_c}` of a row, stably.
    fn log_sum_exp(row: &[f32]) -> f32 {
        let max = kernels::max(row);
        max + kernels::sum_exp(row, max).ln()
    }
}

impl CustomOp1 for CrossEntropy {
    fn name(&self) -> &'static str {
        "weighted-cross-entropy"
    }

    fn cpu_fwd(&self, storage: &CpuStorage, layout: &Layout) -> Result<(CpuStorage, Shape)> {
        let (rows, classes) = layout.shape().dims2()?;
        let Some((start, end)) = layout.contiguous_offsets() else {
            candle_core::bail!("cross-entropy: the logits must be contiguous");
        };
        if self.targets.len() != rows || self.weights.len() != rows {
            candle_core::bail!("cross-entropy: {rows} rows, {} targets", self.targets.len());
        }
        let xs = &storage.as_slice::<f32>()?[start..end];
        let mut total = 0f64;
        for (r, row) in xs.chunks_exact(classes).enumerate() {
            let w = self.weights[r];
            if w != 0.0 {
                let y = self.targets[r] as usize;
                total += f64::from(w * (CrossEntropy::log_sum_exp(row) - row[y]));
            }
        }
        Ok((CpuStorage::F32(vec![total as f32 * self.scale]), Shape::from(())))
    }

    fn bwd(&self, arg: &Tensor, _res: &Tensor, grad: &Tensor) -> Result<Option<Tensor>> {
        let (_, classes) = arg.dims2()?;
        let g = grad.to_scalar::<f32>()? * self.scale;
        let xs = arg.flatten_all()?.to_vec1::<f32>()?;
        let mut out = vec![0f32; xs.len()];
        for (r, (row, d)) in xs.chunks_exact(classes).zip(out.chunks_exact_mut(classes)).enumerate()
        {
            let w = self.weights[r] * g;
            if w == 0.0 {
                continue;
            }
            let lse = CrossEntropy::log_sum_exp(row);
            kernels::scaled_exp(d, row, lse, w);
            d[self.targets[r] as usize] -= w;
        }
        Ok(Some(Tensor::from_vec(out, arg.shape(), arg.device())?))
    }
}

/// `Σ w · BCE(σ(x), y) / n`, `weights` broadcast to `logits`' shape.
pub fn weighted_sigmoid_cross_entropy(
    logits: &Tensor,
    targets: &Tensor,
    weights: &Tensor,
    n: usize,
) -> Result<Tensor> {
    let softplus = logits.abs()?.neg()?.exp()?.affine(1.0, 1.0)?.log()?;
    let bce = ((logits.relu()? - (logits * targets)?)? + softplus)?;
    (bce.broadcast_mul(weights)?.sum_all()? * (1.0 / n.max(1) as f64))?.reshape(())
}

/// The loss of `outputs` against `targets`.
pub fn loss(outputs: &Outputs, targets: &TargetBatch, attribute_weight: f64) -> Result<Loss> {
    let n = targets.denominator;
    let mask = &targets.mask;
    let speech =
        weighted_cross_entropy(&outputs.speech, &targets.speech, &targets.speech_weight, n)?;
    let location = weighted_cross_entropy(&outputs.location, &targets.location, mask, n)?;
    let formation = weighted_cross_entropy(&outputs.formation, &targets.formation, mask, n)?;
    let target = weighted_cross_entropy(&outputs.target, &targets.target, mask, n)?;
    let mut total = (((&speech + &location)? + &formation)? + &target)?;
    let (camera, attribute) = match &outputs.addressing {
        Some(a) => {
            let cameras = targets.cameras.dim(1)?;
            let attributes = targets.attributes.dim(1)?;
            let camera = weighted_sigmoid_cross_entropy(
                &a.camera_logits,
                &targets.cameras,
                &targets.camera_weight,
                n * cameras,
            )?;
            let attribute = (weighted_sigmoid_cross_entropy(
                &a.attribute_logits,
                &targets.attributes,
                &targets.attribute_weight,
                n * attributes,
            )? * attribute_weight)?;
            total = ((total + &camera)? + &attribute)?;
            (camera, attribute)
        }
        None => {
            let zero = Tensor::zeros((), total.dtype(), total.device())?;
            (zero.clone(), zero)
        }
    };
    Ok(Loss { total, terms: LossTerms { speech, location, formation, target, camera, attribute } })
}

impl Loss {
    /// The terms as numbers.
    pub fn values(&self) -> Result<LossTerms<f64>> {
        let v = |t: &Tensor| -> Result<f64> { Ok(f64::from(t.to_scalar::<f32>()?)) };
        let t = &self.terms;
        Ok(LossTerms {
            speech: v(&t.speech)?,
            location: v(&t.location)?,
            formation: v(&t.formation)?,
            target: v(&t.target)?,
            camera: v(&t.camera)?,
            attribute: v(&t.attribute)?,
        })
    }
}

impl LossTerms<f64> {
    pub fn total(&self) -> f64 {
        self.speech + self.location + self.formation + self.target + self.camera + self.attribute
    }

    /// `self + other · scale`, for averaging over batches.
    pub fn add_scaled(&mut self, other: &LossTerms<f64>, scale: f64) {
        self.speech += other.speech * scale;
        self.location += other.location * scale;
        self.formation += other.formation * scale;
        self.target += other.target * scale;
        self.camera += other.camera * scale;
        self.attribute += other.attribute * scale;
    }
}

/// Correct arg-max predictions of a batch, counted over real turns (speech: over turns whose
/// class is not junk).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct Hits {
    pub speech: usize,
    pub speech_counted: usize,
    pub location: usize,
    pub formation: usize,
    pub target: usize,
    /// All four heads right on a counted turn.
    pub action: usize,
    pub turns: usize,
}

impl Hits {
    pub fn of(outputs: &Outputs, targets: &TargetBatch) -> Result<Hits> {
        let right = |logits: &Tensor, y: &Tensor| -> Result<Vec<f32>> {
            logits.argmax(D::Minus1)?.eq(y)?.to_dtype(candle_core::DType::F32)?.to_vec1::<f32>()
        };
        let mask = targets.mask.to_vec1::<f32>()?;
        let counted = targets.speech_counted.to_vec1::<f32>()?;
        let s = right(&outputs.speech, &targets.speech)?;
        let l = right(&outputs.location, &targets.location)?;
        let f = right(&outputs.formation, &targets.formation)?;
        let t = right(&outputs.target, &targets.target)?;
        let mut hits = Hits::default();
        for r in 0..mask.len() {
            if mask[r] == 0.0 {
                continue;
            }
            hits.turns += 1;
            hits.location += usize::from(l[r] > 0.0);
            hits.formation += usize::from(f[r] > 0.0);
            hits.target += usize::from(t[r] > 0.0);
            if counted[r] > 0.0 {
                hits.speech_counted += 1;
                hits.speech += usize::from(s[r] > 0.0);
                hits.action += usize::from(s[r] > 0.0 && l[r] > 0.0 && f[r] > 0.0 && t[r] > 0.0);
            }
        }
        Ok(hits)
    }

    pub fn add(&mut self, other: &Hits) {
        self.speech += other.speech;
        self.speech_counted += other.speech_counted;
        self.location += other.location;
        self.formation += other.formation;
        self.target += other.target;
        self.action += other.action;
        self.turns += other.turns;
    }

    /// Speech-cluster accuracy over counted turns (0 when there are none).
    pub fn speech_accuracy(&self) -> f64 {
        ratio(self.speech, self.speech_counted)
    }

    /// Whole-action accuracy (speech, location, formation and target right).
    pub fn action_accuracy(&self) -> f64 {
        ratio(self.action, self.speech_counted)
    }
}

fn ratio(a: usize, b: usize) -> f64 {
    if b == 0 { 0.0 } else { a as f64 / b as f64 }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;

    #[test]
    fn fused_cross_entropy_equals_the_composed_one() {
        let d = Device::Cpu;
        let values: Vec<f32> = (0..5 * 7).map(|i| ((i as f32) * 0.71).sin() * 3.0).collect();
        let x = Var::from_vec(values, (5, 7), &d).unwrap();
        let y = Tensor::from_vec(vec![0u32, 6, 3, 3, 1], 5, &d).unwrap();
        let w = Tensor::from_vec(vec![1.0f32, 0.0, 2.5, 0.5, 1.0], 5, &d).unwrap();
        let run = |fused: bool| {
            let l = if fused {
                weighted_cross_entropy(x.as_tensor(), &y, &w, 4).unwrap()
            } else {
                composed_cross_entropy(x.as_tensor(), &y, &w, 4).unwrap()
            };
            let g = l.backward().unwrap().get(x.as_tensor()).unwrap().flatten_all().unwrap();
            (l.to_scalar::<f32>().unwrap(), g.to_vec1::<f32>().unwrap())
        };
        let ((a, ga), (b, gb)) = (run(true), run(false));
        assert!((a - b).abs() < 1e-5, "{a} vs {b}");
        for (p, q) in ga.iter().zip(&gb) {
            assert!((p - q).abs() < 1e-6, "{ga:?} vs {gb:?}");
        }
        assert!(ga[7..14].iter().all(|&g| g == 0.0), "a row of weight 0 has no gradient");
    }
}
