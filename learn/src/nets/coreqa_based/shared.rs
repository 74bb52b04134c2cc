//! Products `x_t W` with one right-hand side `W` that every step of the authors' free-running
//! decoder multiplies by — the decoder's input and generate weights, a database's fact,
//! value-state and copy tables — whose gradient with respect to `W` is taken a few times per
//! batch instead of once per step. Through candle's ops each step's product is its own node:
//! backward, its `W`-sized gradient is a fresh buffer, added into `W`'s running sum (another
//! buffer) at every step — about 1.6 M values a step at the paper's sizes, where the step's
//! own activations are ~0.3 M. Measured, that was a third of the authors' COREQA epoch.
//!
//! Here a *gate* op, taken once on `W`, outputs a one-value token that every step's product op
//! reads beside a detached `W`. Backward, a step's op returns its input's gradient
//! (`dy Wᵀ`) and a zero for the token, and hands `(x_t, dy_t)` to the gate's collector, which
//! multiplies them into `W`'s gradient a block of rows at a time (one product over many steps'
//! rows instead of a thin one per step). Candle runs a node's backward only after every node
//! that reads it, so the gate's backward — which returns `Σ_t x_tᵀ dy_t` — runs after every
//! step's. Other devices run candle's product (`x.matmul(W)`).

use std::sync::{Arc, Mutex, MutexGuard};

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels::{View, product};

/// Rows of `(x, dy)` a collector holds before it multiplies them into the gradient.
const BLOCK_ROWS: usize = 256;

/// A right-hand side shared by the steps of a rollout ([`SharedRhs::product`]).
#[derive(Clone, Debug)]
pub struct SharedRhs {
    /// `W` itself off the CPU; the gate's detached copy of it on the CPU.
    rhs: Tensor,
    /// The gate's output (`None` off the CPU).
    token: Option<Tensor>,
    collector: Collector,
}

impl SharedRhs {
    /// Shares `rhs (k, m)` (made contiguous once) between the products of a rollout.
    pub fn new(rhs: &Tensor) -> Result<SharedRhs> {
        let (k, m) = rhs.dims2()?;
        let collector = Collector::new(k, m);
        if !fusable(rhs) {
            return Ok(SharedRhs { rhs: rhs.clone(), token: None, collector });
        }
        let rhs = rhs.contiguous()?;
        let token = rhs.apply_op1(Gate(collector.clone()))?;
        Ok(SharedRhs { rhs: rhs.detach(), token: Some(token), collector })
    }

    /// `x (n, k) · W`, `(n, m)`.
    pub fn product(&self, x: &Tensor) -> Result<Tensor> {
        match &self.token {
            Some(token) if fusable(x) => {
                x.contiguous()?.apply_op3(&self.rhs, token, Step(self.collector.clone()))
            }
            _ => x.matmul(&self.rhs),
        }
    }
}

/// The steps' `(x, dy)` rows not yet multiplied in, and `W`'s gradient so far.
#[derive(Debug, Default)]
struct Collected {
    xs: Vec<f32>,
    grads: Vec<f32>,
    rows: usize,
    /// `Σ xᵀ dy` over the rows multiplied in (empty until the first block).
    gradient: Vec<f32>,
}

#[derive(Clone, Debug)]
struct Collector {
    k: usize,
    m: usize,
    collected: Arc<Mutex<Collected>>,
}

impl Collector {
    fn new(k: usize, m: usize) -> Collector {
        Collector { k, m, collected: Arc::new(Mutex::new(Collected::default())) }
    }

    fn lock(&self) -> Result<MutexGuard<'_, Collected>> {
        self.collected
            .lock()
            .map_err(|_| candle_core::Error::Msg("shared product: a poisoned collector".into()))
    }

    /// Multiplies the held rows into the gradient.
    fn flush(&self, c: &mut Collected) {
        if c.rows == 0 {
            return;
        }
        let accumulate = !c.gradient.is_empty();
        if !accumulate {
            c.gradient = vec![0.0; self.k * self.m];
        }
        let xs = View::rows(&c.xs, c.rows, self.k).t();
        product(&mut c.gradient, xs, View::rows(&c.grads, c.rows, self.m), accumulate);
        c.xs.clear();
        c.grads.clear();
        c.rows = 0;
    }
}

/// The op on `W` whose one-value output every step reads, and whose backward returns `W`'s
/// gradient from the steps' rows.
struct Gate(Collector);

impl CustomOp1 for Gate {
    fn name(&self) -> &'static str {
        "coreqa-based-shared-product-gate"
    }

    fn cpu_fwd(&self, _: &CpuStorage, _: &Layout) -> Result<(CpuStorage, Shape)> {
        Ok((CpuStorage::F32(vec![0.0]), Shape::from(1)))
    }

    fn bwd(&self, rhs: &Tensor, _res: &Tensor, _grad: &Tensor) -> Result<Option<Tensor>> {
        let mut c = self.0.lock()?;
        self.0.flush(&mut c);
        let gradient = std::mem::take(&mut c.gradient);
        if gradient.is_empty() {
            return Ok(Some(rhs.zeros_like()?));
        }
        Ok(Some(Tensor::from_vec(gradient, (self.0.k, self.0.m), rhs.device())?))
    }
}

/// One step's product `x · W`.
struct Step(Collector);

impl CustomOp3 for Step {
    fn name(&self) -> &'static str {
        "coreqa-based-shared-product"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        _: &CpuStorage,
        _: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let ((n, k), (k2, m)) = (l1.shape().dims2()?, l2.shape().dims2()?);
        if k != k2 {
            candle_core::bail!("shared product: ({n}, {k}) times ({k2}, {m})");
        }
        let x = values(s1, l1, "shared product: the input")?;
        let w = values(s2, l2, "shared product: the shared side")?;
        let mut out = vec![0f32; n * m];
        product(&mut out, View::rows(x, n, k), View::rows(w, k, m), false);
        Ok((CpuStorage::F32(out), Shape::from((n, m))))
    }

    fn bwd(
        &self,
        x: &Tensor,
        w: &Tensor,
        token: &Tensor,
        _res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let ((n, k), m) = (x.dims2()?, self.0.m);
        let grad_res = grad_res.contiguous()?;
        let mut d_x = vec![0f32; n * k];
        with_values(&grad_res, |g| {
            with_values(w, |wv| {
                product(&mut d_x, View::rows(g, n, m), View::rows(wv, k, m).t(), false);
                Ok(())
            })?;
            with_values(x, |xv| {
                let mut c = self.0.lock()?;
                c.xs.extend_from_slice(xv);
                c.grads.extend_from_slice(g);
                c.rows += n;
                if c.rows >= BLOCK_ROWS {
                    self.0.flush(&mut c);
                }
                Ok(())
            })
        })?;
        Ok((Some(Tensor::from_vec(d_x, (n, k), x.device())?), None, Some(token.zeros_like()?)))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;
    use crate::nets::cpu::checks::{assert_close, ramp, value_and_gradients as run};

    /// A rollout of shrinking rows, each step's input made from the last step's output (as the
    /// decoder's is), through the shared products and through candle's: the same values and
    /// the same gradients for `W` and for the first input — with more rows than a block, so
    /// the collector multiplies in several blocks, and a second product on the same `W`.
    #[test]
    fn equals_candles_products_forward_and_backward() {
        let d = Device::Cpu;
        let (k, m) = (6, 6);
        let w =
            Var::from_vec(ramp(k * m, 0.4).iter().map(|x| x * 0.4).collect(), (k, m), &d).unwrap();
        let x0 = Var::from_vec(ramp(120 * k, 1.3), (120, k), &d).unwrap();
        let rollout = |shared: bool| {
            let w = w.as_tensor();
            let rhs = SharedRhs::new(w).unwrap();
            let step = |x: &Tensor| if shared { rhs.product(x) } else { x.matmul(w) };
            let mut x = x0.as_tensor().clone();
            let mut outs = Vec::new();
            for rows in [120, 100, 100, 60, 7, 1] {
                let y = step(&x.narrow(0, 0, rows).unwrap()).unwrap().tanh().unwrap();
                // A second product on the same side within the step.
                let z = step(&y).unwrap();
                outs.push(z.sum_all().unwrap().unsqueeze(0).unwrap());
                x = y;
            }
            Tensor::cat(&outs, 0).unwrap()
        };
        let vars = [&w, &x0];
        assert_close(&run(&|| rollout(true), &vars), &run(&|| rollout(false), &vars));
    }

    #[test]
    fn refuses_an_input_of_another_width() {
        let d = Device::Cpu;
        let w = Tensor::zeros((3, 2), candle_core::DType::F32, &d).unwrap();
        let x = Tensor::zeros((4, 5), candle_core::DType::F32, &d).unwrap();
        let err = SharedRhs::new(&w).unwrap().product(&x).unwrap_err().to_string();
        assert!(err.contains("(4, 5) times (3, 2)"), "{err}");
    }
}
