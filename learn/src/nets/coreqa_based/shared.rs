//! Products `x_t W` with one right-hand side `W` that every step of the authors' free-running
//! decoder multiplies by — the decoder's input and generate weights, a database's fact,
//! value-state and copy tables — whose gradient with respect to `W` is taken a few times per
//! batch instead of once per step. Through candle's ops each step's product is its own node:
//! backward, its `W`-sized gradient is a fresh buffer, added into `W`'s running sum (another
//! buffer) at every step — about 1.6 M values a step at the default sizes (D = 200; 1.2 M
//! under `--encoding sum`), where the step's own activations are ~0.3 M. Measured, taking
//! them once saved 17–27 % of the epoch (README, *Benchmarks*).
//!
//! Here a *gate* op, taken once on `W`, outputs a one-value token that every step's product op
//! reads beside a detached `W`. Backward, a step's op returns its input's gradient
//! (`dy Wᵀ`) and a zero for the token, and hands `(x_t, dy_t)` to the gate's collector, which
//! multiplies them into `W`'s gradient a block of rows at a time (one product over many steps'
//! rows instead of a thin one per step). Within one `backward()`, candle 0.11.1 runs the nodes
//! the loss reaches in reverse topological order (`Tensor::sorted_nodes`: every node before its
//! inputs), and the token is an input of every step's op, so the gate's backward — which
//! returns `Σ_t x_tᵀ dy_t` — runs after every step's (the tests would fail were it otherwise).
//! A `W` that tracks no gradient, and other devices, take candle's product (`x.matmul(W)`).

use std::sync::{Arc, Mutex, MutexGuard};

use candle_core::{CpuStorage, CustomOp1, CustomOp3, Layout, Result, Shape, Tensor};

use crate::nets::cpu::{fusable, values, with_values};
use crate::nets::kernels::{View, product};

/// Rows of `(x, dy)` a collector holds before it multiplies them into the gradient.
const BLOCK_ROWS: usize = 256;

/// A right-hand side shared by the steps of a rollout ([`SharedRhs::product`]).
#[derive(Clone, Debug)]
pub struct SharedRhs {
    /// `W` itself, for candle's product.
    rhs: Tensor,
    /// The steps' ops' operands (`None` off the CPU, or when `W` tracks no gradient).
    gated: Option<Gated>,
}

/// What the steps' product ops read: the gate's output, the detached `W`, and the collector
/// their backward passes hand their rows to.
#[derive(Clone, Debug)]
struct Gated {
    token: Tensor,
    detached: Tensor,
    collector: Collector,
}

impl SharedRhs {
    /// Shares `rhs (k, m)` (made contiguous once) between the products of a rollout.
    pub fn new(rhs: &Tensor) -> Result<SharedRhs> {
        let (k, m) = rhs.dims2()?;
        if !fusable(rhs) || !rhs.track_op() {
            return Ok(SharedRhs { rhs: rhs.clone(), gated: None });
        }
        let (rhs, collector) = (rhs.contiguous()?, Collector::new(k, m));
        let token = rhs.apply_op1(Gate(collector.clone()))?;
        Ok(SharedRhs { gated: Some(Gated { token, detached: rhs.detach(), collector }), rhs })
    }

    /// `x (n, k) · W`, `(n, m)`.
    pub fn product(&self, x: &Tensor) -> Result<Tensor> {
        match &self.gated {
            Some(g) if fusable(x) => {
                x.contiguous()?.apply_op3(&g.detached, &g.token, Step(g.collector.clone()))
            }
            _ => x.matmul(&self.rhs),
        }
    }
}

/// The steps' `(x, dy)` rows not yet multiplied in, and `W`'s gradient so far.
#[derive(Debug, Default)]
struct Collected {
    /// `rows × k` and `rows × m`, row-major.
    xs: Vec<f32>,
    grads: Vec<f32>,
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
        // (A side of no rows, `k = 0`, has an empty gradient: nothing to multiply.)
        let rows = c.xs.len().checked_div(self.k).unwrap_or(0);
        if rows == 0 {
            return;
        }
        let accumulate = !c.gradient.is_empty();
        if !accumulate {
            c.gradient = vec![0.0; self.k * self.m];
        }
        let xs = View::rows(&c.xs, rows, self.k).t();
        product(&mut c.gradient, xs, View::rows(&c.grads, rows, self.m), accumulate);
        c.xs.clear();
        c.grads.clear();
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
                if c.xs.len() >= BLOCK_ROWS * self.0.k {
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
    /// decoder's is) through two shared sides of other shapes, `(6, 4)` and `(4, 6)`, once
    /// through the shared products and once through candle's: the same values and the same
    /// gradients for both sides and the first input — with more rows than a block, so each
    /// collector multiplies in several blocks, some during the backward pass.
    #[test]
    fn equals_candles_products_forward_and_backward() {
        let d = Device::Cpu;
        let side = |k: usize, m: usize, offset: f32| {
            let values = ramp(k * m, offset).iter().map(|x| x * 0.4).collect();
            Var::from_vec(values, (k, m), &d).unwrap()
        };
        let (w1, w2) = (side(6, 4, 0.4), side(4, 6, 2.9));
        let x0 = Var::from_vec(ramp(120 * 6, 1.3), (120, 6), &d).unwrap();
        let rollout = |shared: bool| {
            let (a, b) = (w1.as_tensor(), w2.as_tensor());
            let (sa, sb) = (SharedRhs::new(a).unwrap(), SharedRhs::new(b).unwrap());
            let mut x = x0.as_tensor().clone();
            let mut outs = Vec::new();
            for rows in [120, 100, 100, 60, 7, 1] {
                let x_t = x.narrow(0, 0, rows).unwrap();
                let y = if shared { sa.product(&x_t) } else { x_t.matmul(a) };
                let y = y.unwrap().tanh().unwrap();
                let z = if shared { sb.product(&y) } else { y.matmul(b) };
                let z = z.unwrap().tanh().unwrap();
                outs.push(z.sum_all().unwrap().unsqueeze(0).unwrap());
                x = z;
            }
            Tensor::cat(&outs, 0).unwrap()
        };
        let vars = [&w1, &w2, &x0];
        assert_close(&run(&|| rollout(true), &vars), &run(&|| rollout(false), &vars));
    }

    /// A second `backward()` over the same graph gives the same gradients: the first took the
    /// collected rows and left nothing behind.
    #[test]
    fn a_second_backward_pass_gives_the_same_gradients() {
        let d = Device::Cpu;
        let w = Var::from_vec(ramp(12, 0.7), (4, 3), &d).unwrap();
        let x = Var::from_vec(ramp(20, 1.9), (5, 4), &d).unwrap();
        let shared = SharedRhs::new(w.as_tensor()).unwrap();
        let y = shared.product(x.as_tensor()).unwrap().tanh().unwrap();
        let loss = (shared.product(&y.pad_with_zeros(1, 0, 1).unwrap()).unwrap() + y)
            .unwrap()
            .sqr()
            .unwrap()
            .sum_all()
            .unwrap();
        let gradient = |grads: &candle_core::backprop::GradStore| {
            grads.get(w.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap()
        };
        let (first, second) = (loss.backward().unwrap(), loss.backward().unwrap());
        assert_eq!(gradient(&first), gradient(&second));
    }

    /// A side that tracks no gradient takes candle's product: no gate, no rows collected.
    #[test]
    fn a_constant_side_takes_candles_product() {
        let d = Device::Cpu;
        let w = Tensor::from_vec(ramp(12, 0.7), (4, 3), &d).unwrap();
        let x = Var::from_vec(ramp(20, 1.9), (5, 4), &d).unwrap();
        let shared = SharedRhs::new(&w).unwrap();
        assert!(shared.gated.is_none());
        let vars = [&x];
        let fused = run(&|| shared.product(x.as_tensor()).unwrap(), &vars);
        assert_close(&fused, &run(&|| x.as_tensor().matmul(&w).unwrap(), &vars));
    }

    #[test]
    fn refuses_an_input_of_another_width() {
        let d = Device::Cpu;
        let w = Var::zeros((3, 2), candle_core::DType::F32, &d).unwrap();
        let x = Tensor::zeros((4, 5), candle_core::DType::F32, &d).unwrap();
        let err = SharedRhs::new(w.as_tensor()).unwrap().product(&x).unwrap_err().to_string();
        assert!(err.contains("(4, 5) times (3, 2)"), "{err}");
    }
}
