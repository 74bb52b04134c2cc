//! Seeded weight initialisation (paper §5.2: He normal for dense layers, Glorot normal for
//! recurrent ones). candle's CPU backend draws from an unseedable thread RNG, so training would
//! not be reproducible; [`SeededInit`] is a `VarBuilder` backend that creates every variable
//! from its own ChaCha stream, keyed by the seed and the variable's name, so the initial weights
//! depend on nothing else (not even the order the layers are built in).

use candle_core::{DType, Device, Result, Shape, Tensor, Var};
use candle_nn::var_builder::SimpleBackend;
use candle_nn::{Init, VarBuilder, VarMap};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, Normal, Uniform};

/// He normal for a weight with `fan_in` inputs: N(0, 2 / fan_in) (§5.2). TensorFlow truncates
/// at two standard deviations; we do not.
pub fn he_normal(fan_in: usize) -> Init {
    Init::Randn { mean: 0.0, stdev: (2.0 / fan_in.max(1) as f64).sqrt() }
}

/// Glorot (Xavier) normal: N(0, 2 / (fan_in + fan_out)) (§5.2).
pub fn glorot_normal(fan_in: usize, fan_out: usize) -> Init {
    Init::Randn { mean: 0.0, stdev: (2.0 / (fan_in + fan_out).max(1) as f64).sqrt() }
}

/// FNV-1a (64-bit) of a variable name: a stream id that no Rust release can change.
fn fnv1a(name: &str) -> u64 {
    name.bytes()
        .fold(0xcbf2_9ce4_8422_2325, |h, b| (h ^ u64::from(b)).wrapping_mul(0x100_0000_01b3))
}

/// A `VarMap` whose new variables are drawn reproducibly.
#[derive(Clone)]
pub struct SeededInit {
    varmap: VarMap,
    seed: u64,
}

impl SeededInit {
    pub fn new(seed: u64) -> SeededInit {
        SeededInit { varmap: VarMap::new(), seed }
    }

    /// The variables created so far (what the optimiser trains and a checkpoint saves).
    pub fn varmap(&self) -> &VarMap {
        &self.varmap
    }

    /// A builder that creates missing variables from this seed.
    pub fn var_builder(&self, device: &Device) -> VarBuilder<'static> {
        VarBuilder::from_backend(Box::new(self.clone()), DType::F32, device.clone())
    }

    fn draw(&self, shape: &Shape, name: &str, init: Init) -> Result<Vec<f32>> {
        let n = shape.elem_count();
        let mut rng = ChaCha8Rng::seed_from_u64(self.seed);
        rng.set_stream(fnv1a(name));
        let normal = |mean: f64, stdev: f64| -> Result<Normal<f64>> {
            Normal::new(mean, stdev).map_err(|e| candle_core::Error::Msg(format!("{name}: {e}")))
        };
        let uniform = |lo: f64, up: f64| -> Result<Uniform<f64>> {
            Uniform::new(lo, up).map_err(|e| candle_core::Error::Msg(format!("{name}: {e}")))
        };
        let values: Vec<f64> = match init {
            Init::Const(c) => vec![c; n],
            Init::Randn { mean, stdev } => {
                let d = normal(mean, stdev)?;
                (0..n).map(|_| d.sample(&mut rng)).collect()
            }
            Init::Uniform { lo, up } => {
                let d = uniform(lo, up)?;
                (0..n).map(|_| d.sample(&mut rng)).collect()
            }
            Init::Kaiming { dist, fan, non_linearity } => {
                let std = non_linearity.gain() / (fan.for_shape(shape).max(1) as f64).sqrt();
                match dist {
                    candle_nn::init::NormalOrUniform::Normal => {
                        let d = normal(0.0, std)?;
                        (0..n).map(|_| d.sample(&mut rng)).collect()
                    }
                    candle_nn::init::NormalOrUniform::Uniform => {
                        let bound = 3f64.sqrt() * std;
                        let d = uniform(-bound, bound)?;
                        (0..n).map(|_| d.sample(&mut rng)).collect()
                    }
                }
            }
        };
        Ok(values.into_iter().map(|v| v as f32).collect())
    }
}

impl SimpleBackend for SeededInit {
    fn get(&self, s: Shape, name: &str, h: Init, dtype: DType, dev: &Device) -> Result<Tensor> {
        let mut data = self.varmap.data().lock().expect("the var map lock is never poisoned");
        if let Some(var) = data.get(name) {
            if var.shape() != &s {
                candle_core::bail!("shape mismatch on {name}: {s:?} <> {:?}", var.shape());
            }
            return Ok(var.as_tensor().clone());
        }
        let values = self.draw(&s, name, h)?;
        let tensor = Tensor::from_vec(values, s, dev)?.to_dtype(dtype)?;
        let var = Var::from_tensor(&tensor)?;
        let out = var.as_tensor().clone();
        data.insert(name.to_owned(), var);
        Ok(out)
    }

    fn get_unchecked(&self, name: &str, _dtype: DType, _dev: &Device) -> Result<Tensor> {
        let data = self.varmap.data().lock().expect("the var map lock is never poisoned");
        match data.get(name) {
            Some(var) => Ok(var.as_tensor().clone()),
            None => candle_core::bail!("no variable {name}"),
        }
    }

    fn contains_tensor(&self, name: &str) -> bool {
        self.varmap.data().lock().is_ok_and(|d| d.contains_key(name))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn weights(seed: u64, names: &[&str]) -> Vec<Vec<f32>> {
        let init = SeededInit::new(seed);
        let vb = init.var_builder(&Device::Cpu);
        names
            .iter()
            .map(|n| {
                let t = vb.get_with_hints((50, 40), n, he_normal(40)).unwrap();
                t.flatten_all().unwrap().to_vec1::<f32>().unwrap()
            })
            .collect()
    }

    #[test]
    fn the_seed_and_name_decide_the_weights() {
        let a = weights(7, &["x.weight", "y.weight"]);
        let b = weights(7, &["y.weight", "x.weight"]);
        assert_eq!(a[0], b[1], "building order does not matter");
        assert_ne!(a[0], a[1], "each name has its own stream");
        assert_ne!(a, weights(8, &["x.weight", "y.weight"]));
        // He normal with fan-in 40: standard deviation √(2/40) ≈ 0.224.
        let n = a[0].len() as f32;
        let mean = a[0].iter().sum::<f32>() / n;
        let sd = (a[0].iter().map(|v| (v - mean).powi(2)).sum::<f32>() / n).sqrt();
        assert!(mean.abs() < 0.03 && (sd - 0.2236).abs() < 0.02, "mean {mean} sd {sd}");
    }

    #[test]
    fn variables_are_shared_and_shape_checked() {
        let init = SeededInit::new(1);
        let vb = init.var_builder(&Device::Cpu);
        let a = vb.get_with_hints(3, "b", Init::Const(0.5)).unwrap();
        let again = vb.get_with_hints(3, "b", Init::Const(0.0)).unwrap();
        assert_eq!(again.to_vec1::<f32>().unwrap(), a.to_vec1::<f32>().unwrap());
        assert!(vb.get_with_hints(4, "b", Init::Const(0.0)).is_err());
        assert_eq!(init.varmap().all_vars().len(), 1);
    }
}
