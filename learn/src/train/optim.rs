//! The update rule: Adam with weight decay 0 (β = 0.9, 0.999, ε = 1e-8, TensorFlow's
//! defaults) on gradients clipped element-wise to ±1, as the authors trained
//! (`tf.clip_by_value`, then `AdamOptimizer`). candle has no clipping.
//!
//! A key design decision: on the CPU the update is one pass over each variable's values in plain
//! Rust, with the equations of candle-nn's `AdamW` (a test checks they agree step for step).
//! candle's `AdamW` spends ~13 tensor operations per variable and step, each a full pass over
//! memory, which on the paper's network was a third of the training time. On other devices
//! candle-nn's `AdamW` (weight decay 0) runs, after clipping the gradient store.

use candle_core::backprop::GradStore;
use std::collections::HashMap;

use candle_core::{DType, Result, Tensor, TensorId, Var};
use candle_nn::optim::{AdamW, Optimizer, ParamsAdamW};

/// Adam over a fixed set of variables, with element-wise gradient clipping.
pub struct ClippedAdam {
    /// candle-nn's Adam, for variables off the CPU.
    device_adam: Option<AdamW>,
    vars: Vec<Var>,
    first: Vec<Vec<f32>>,
    second: Vec<Vec<f32>>,
    steps: i32,
    learning_rate: f64,
    clip: f32,
}

/// Every variable's first and second moments by tensor id, as a checkpoint holds them.
pub type Moments = HashMap<TensorId, (Vec<f32>, Vec<f32>)>;

/// One variable's first and second moments, borrowed.
pub type MomentsOf<'a> = (&'a [f32], &'a [f32]);

const BETA1: f64 = 0.9;
const BETA2: f64 = 0.999;
const EPSILON: f64 = 1e-8;

/// Clamps the gradient of every variable in `vars` to `[−clip, clip]`, element by element.
pub fn clip_gradients(grads: &mut GradStore, vars: &[Var], clip: f64) -> Result<()> {
    for var in vars {
        if let Some(g) = grads.remove(var.as_tensor()) {
            grads.insert(var.as_tensor(), g.clamp(-clip, clip)?);
        }
    }
    Ok(())
}

impl ClippedAdam {
    pub fn new(vars: Vec<Var>, learning_rate: f64, clip: f64) -> Result<ClippedAdam> {
        let on_cpu = vars.iter().all(|v| v.device().is_cpu() && v.dtype() == DType::F32);
        let device_adam = if on_cpu {
            None
        } else {
            let params = ParamsAdamW {
                lr: learning_rate,
                beta1: BETA1,
                beta2: BETA2,
                eps: EPSILON,
                weight_decay: 0.0,
            };
            Some(AdamW::new(vars.clone(), params)?)
        };
        let sizes = |v: &Var| if on_cpu { v.elem_count() } else { 0 };
        let first = vars.iter().map(|v| vec![0f32; sizes(v)]).collect();
        let second = vars.iter().map(|v| vec![0f32; sizes(v)]).collect();
        Ok(ClippedAdam {
            device_adam,
            vars,
            first,
            second,
            steps: 0,
            learning_rate,
            clip: clip as f32,
        })
    }

    /// Back-propagates `loss` and takes one step.
    pub fn backward_step(&mut self, loss: &Tensor) -> Result<()> {
        let grads = loss.backward()?;
        self.step(&grads)
    }

    /// One step on `grads`, each clipped to `[−clip, clip]` first.
    pub fn step(&mut self, grads: &GradStore) -> Result<()> {
        if let Some(adam) = &mut self.device_adam {
            let mut clipped = GradStore::default();
            let clip = f64::from(self.clip);
            for var in &self.vars {
                if let Some(g) = grads.get(var.as_tensor()) {
                    clipped.insert(var.as_tensor(), g.clamp(-clip, clip)?);
                }
            }
            return adam.step(&clipped);
        }
        self.steps += 1;
        let scale_m = 1.0 / (1.0 - BETA1.powi(self.steps));
        let scale_v = 1.0 / (1.0 - BETA2.powi(self.steps));
        let (b1, b2) = (BETA1 as f32, BETA2 as f32);
        let (scale_m, scale_v) = (scale_m as f32, scale_v as f32);
        let (lr, eps, clip) = (self.learning_rate as f32, EPSILON as f32, self.clip);
        for ((var, m), v) in self.vars.iter().zip(&mut self.first).zip(&mut self.second) {
            let Some(g) = grads.get(var.as_tensor()) else { continue };
            let g = g.flatten_all()?.to_vec1::<f32>()?;
            let mut theta = var.as_tensor().flatten_all()?.to_vec1::<f32>()?;
            for (((t, &g), m), v) in theta.iter_mut().zip(&g).zip(m.iter_mut()).zip(v.iter_mut()) {
                let g = g.clamp(-clip, clip);
                *m = *m * b1 + g * (1.0 - b1);
                *v = *v * b2 + g * g * (1.0 - b2);
                *t -= lr * (*m * scale_m) / ((*v * scale_v).sqrt() + eps);
            }
            var.set(&Tensor::from_vec(theta, var.shape(), var.device())?)?;
        }
        Ok(())
    }

    pub fn learning_rate(&self) -> f64 {
        self.learning_rate
    }

    /// Steps taken so far.
    pub fn steps(&self) -> i32 {
        self.steps
    }

    /// Each variable's first and second moments, by tensor id (for checkpoints; the CPU
    /// update only: candle-nn's `AdamW` keeps its moments to itself).
    pub fn moments(&self) -> Result<HashMap<TensorId, MomentsOf<'_>>> {
        if self.device_adam.is_some() {
            candle_core::bail!("checkpoints need the CPU optimiser (variables off the CPU)");
        }
        Ok(self
            .vars
            .iter()
            .zip(self.first.iter().zip(&self.second))
            .map(|(var, (m, v))| (var.as_tensor().id(), (m.as_slice(), v.as_slice())))
            .collect())
    }

    /// Resumes from a checkpoint: the steps taken and every variable's moments by tensor id.
    pub fn restore(&mut self, steps: i32, mut moments: Moments) -> Result<()> {
        if self.device_adam.is_some() {
            candle_core::bail!("checkpoints need the CPU optimiser (variables off the CPU)");
        }
        for (i, var) in self.vars.iter().enumerate() {
            let Some((m, v)) = moments.remove(&var.as_tensor().id()) else {
                candle_core::bail!("no optimiser moments for a variable of {:?}", var.dims());
            };
            if m.len() != var.elem_count() || v.len() != var.elem_count() {
                candle_core::bail!("optimiser moments of the wrong size for {:?}", var.dims());
            }
            self.first[i] = m;
            self.second[i] = v;
        }
        self.steps = steps;
        Ok(())
    }
}

#[cfg(test)]
mod tests {
    use candle_core::Device;

    use super::*;

    fn loss(x: &Var) -> Tensor {
        // Large gradients at first, so clipping matters for the clipped variant.
        let t = x.as_tensor();
        ((t.sqr().unwrap() * 3.0).unwrap() + (t * 0.5).unwrap().sin().unwrap())
            .unwrap()
            .sum_all()
            .unwrap()
    }

    #[test]
    fn equals_candle_adamw_without_weight_decay() {
        let start = [0.3f32, -2.0, 0.01, 1.5];
        let ours = Var::from_slice(&start, 4, &Device::Cpu).unwrap();
        let theirs = Var::from_slice(&start, 4, &Device::Cpu).unwrap();
        // A clip that never binds: then ours is exactly Adam.
        let mut a = ClippedAdam::new(vec![ours.clone()], 0.05, 1e6).unwrap();
        let params = ParamsAdamW { lr: 0.05, weight_decay: 0.0, ..ParamsAdamW::default() };
        let mut b = AdamW::new(vec![theirs.clone()], params).unwrap();
        for _ in 0..20 {
            a.backward_step(&loss(&ours)).unwrap();
            b.backward_step(&loss(&theirs)).unwrap();
        }
        let x = ours.as_tensor().to_vec1::<f32>().unwrap();
        let y = theirs.as_tensor().to_vec1::<f32>().unwrap();
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).abs() < 1e-5, "{x:?} vs {y:?}");
        }
        assert_ne!(x, start);
    }

    #[test]
    fn clipped_adam_is_adam_on_clipped_gradients() {
        let start = [0.3f32, -2.0, 0.01, 1.5];
        let ours = Var::from_slice(&start, 4, &Device::Cpu).unwrap();
        let theirs = Var::from_slice(&start, 4, &Device::Cpu).unwrap();
        let mut a = ClippedAdam::new(vec![ours.clone()], 0.05, 1.0).unwrap();
        let params = ParamsAdamW { lr: 0.05, weight_decay: 0.0, ..ParamsAdamW::default() };
        let mut b = AdamW::new(vec![theirs.clone()], params).unwrap();
        for _ in 0..20 {
            a.backward_step(&loss(&ours)).unwrap();
            let mut grads = loss(&theirs).backward().unwrap();
            clip_gradients(&mut grads, std::slice::from_ref(&theirs), 1.0).unwrap();
            b.step(&grads).unwrap();
        }
        let x = ours.as_tensor().to_vec1::<f32>().unwrap();
        let y = theirs.as_tensor().to_vec1::<f32>().unwrap();
        for (p, q) in x.iter().zip(&y) {
            assert!((p - q).abs() < 1e-5, "{x:?} vs {y:?}");
        }
    }

    #[test]
    fn gradients_are_clamped_element_wise() {
        let x = Var::from_vec(vec![0.001f32, -2.0, 3.0], 3, &Device::Cpu).unwrap();
        let loss = (x.as_tensor().sqr().unwrap() * 100.0).unwrap().sum_all().unwrap();
        let mut grads = loss.backward().unwrap();
        clip_gradients(&mut grads, std::slice::from_ref(&x), 1.0).unwrap();
        let g = grads.get(x.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
        assert!((g[0] - 0.2).abs() < 1e-6 && g[1] == -1.0 && g[2] == 1.0, "{g:?}");
    }
}
