//! A dense layer's `x Wᵀ + b`, optionally followed by the leaky ReLU, as one candle op on the
//! CPU, forward and backward. Every layer of the three networks is one: composed from tensor
//! ops, each costs a product, a broadcast bias add (two gradient accumulations and a strided
//! column reduce backward — the reduce alone was ~8 % of a proposed epoch) and the activation;
//! fused, the products run on slices (`kernels::product`) and the bias gradient is a row-wise
//! sum. Other devices, and inputs of other ranks, use candle's ops.

use candle_core::{CpuStorage, CustomOp3, Layout, Module, Result, Shape, Tensor};
use candle_nn::Linear;

use super::cpu::{fusable, values, with_values};
use super::kernels::{View, product};

/// `layer(xs)`, through the fused op where it applies.
pub fn linear(layer: &Linear, xs: &Tensor) -> Result<Tensor> {
    apply(layer, xs, None)
}

/// `leaky_relu(layer(xs))`, through the fused op where it applies.
pub fn linear_leaky(layer: &Linear, xs: &Tensor, slope: f64) -> Result<Tensor> {
    apply(layer, xs, Some(slope as f32))
}

/// `xs (n, in) · weightᵀ + bias` for weights held outside a `Linear` (the GRU's input
/// projection).
pub fn affine(xs: &Tensor, weight: &Tensor, bias: &Tensor) -> Result<Tensor> {
    if fits(xs, None) {
        return xs.contiguous()?.apply_op3(
            &weight.contiguous()?,
            &bias.contiguous()?,
            Affine { slope: None },
        );
    }
    xs.broadcast_matmul(&weight.t()?)?.broadcast_add(bias)
}

/// The fused op takes CPU f32 matrices, and a positive slope (backward reads the
/// pre-activation's sign from the output).
fn fits(xs: &Tensor, slope: Option<f32>) -> bool {
    fusable(xs) && xs.rank() == 2 && slope.is_none_or(|s| s > 0.0)
}

fn apply(layer: &Linear, xs: &Tensor, slope: Option<f32>) -> Result<Tensor> {
    match (layer.bias(), fits(xs, slope), slope) {
        (Some(b), true, _) => xs.contiguous()?.apply_op3(
            &layer.weight().contiguous()?,
            &b.contiguous()?,
            Affine { slope },
        ),
        (_, _, Some(s)) => super::dense::leaky_relu(&layer.forward(xs)?, f64::from(s)),
        (_, _, None) => layer.forward(xs),
    }
}

/// `x (n, in)`, `weight (out, in)`, `bias (out)` → `(n, out)`, leaky-ReLU'd with `slope` when
/// given (positive: the output's sign is the pre-activation's, which backward reads).
struct Affine {
    slope: Option<f32>,
}

impl CustomOp3 for Affine {
    fn name(&self) -> &'static str {
        "dense-affine"
    }

    fn cpu_fwd(
        &self,
        s1: &CpuStorage,
        l1: &Layout,
        s2: &CpuStorage,
        l2: &Layout,
        s3: &CpuStorage,
        l3: &Layout,
    ) -> Result<(CpuStorage, Shape)> {
        let (n, k) = l1.shape().dims2()?;
        let (m, k2) = l2.shape().dims2()?;
        if k != k2 || l3.shape().dims1()? != m {
            candle_core::bail!("dense layer: a {n}×{k} input for a {m}×{k2} weight");
        }
        let (x, w, b) = (
            values(s1, l1, "dense layer: the input")?,
            values(s2, l2, "dense layer: the weight")?,
            values(s3, l3, "dense layer: the bias")?,
        );
        let mut out = Vec::with_capacity(n * m);
        for _ in 0..n {
            out.extend_from_slice(b);
        }
        product(&mut out, View::rows(x, n, k), View::rows(w, m, k).t(), true);
        if let Some(slope) = self.slope {
            for y in &mut out {
                if *y <= 0.0 {
                    *y *= slope;
                }
            }
        }
        Ok((CpuStorage::F32(out), Shape::from((n, m))))
    }

    fn bwd(
        &self,
        xs: &Tensor,
        weight: &Tensor,
        _bias: &Tensor,
        res: &Tensor,
        grad_res: &Tensor,
    ) -> Result<(Option<Tensor>, Option<Tensor>, Option<Tensor>)> {
        let ((n, k), m) = (xs.dims2()?, weight.dim(0)?);
        let grad_res = grad_res.contiguous()?;
        // Through the leaky ReLU the gradient is scaled where the output is negative (a copy);
        // without one it is read in place.
        let scaled = match self.slope {
            Some(slope) => Some(with_values(&grad_res, |g| {
                with_values(res, |y| {
                    let scale = |(&g, &y): (&f32, &f32)| if y <= 0.0 { g * slope } else { g };
                    Ok(g.iter().zip(y).map(scale).collect::<Vec<f32>>())
                })
            })?),
            None => None,
        };
        let backward = |g: &[f32]| -> Result<(Vec<f32>, Vec<f32>, Vec<f32>)> {
            let (mut d_x, mut d_w) = (vec![0f32; n * k], vec![0f32; m * k]);
            with_values(xs, |x| {
                with_values(weight, |w| {
                    product(&mut d_x, View::rows(g, n, m), View::rows(w, m, k), false);
                    product(&mut d_w, View::rows(g, n, m).t(), View::rows(x, n, k), false);
                    Ok(())
                })
            })?;
            let mut d_b = vec![0f32; m];
            for row in g.chunks_exact(m) {
                for (d, &v) in d_b.iter_mut().zip(row) {
                    *d += v;
                }
            }
            Ok((d_x, d_w, d_b))
        };
        let (d_x, d_w, d_b) = match &scaled {
            Some(g) => backward(g)?,
            None => with_values(&grad_res, backward)?,
        };
        let device = xs.device();
        Ok((
            Some(Tensor::from_vec(d_x, (n, k), device)?),
            Some(Tensor::from_vec(d_w, (m, k), device)?),
            Some(Tensor::from_vec(d_b, m, device)?),
        ))
    }
}

#[cfg(test)]
mod tests {
    use candle_core::{Device, Var};

    use super::*;

    /// The fused layer equals candle's ops, forward and backward, with and without the leaky
    /// ReLU, for a few rows (the products' AXPY loop) and many (gemm).
    #[test]
    fn equals_candle_ops_forward_and_backward() {
        let d = Device::Cpu;
        let ramp = |len: usize, o: f32| -> Vec<f32> {
            (0..len).map(|i| ((i as f32 * 0.53 + o).sin()) * 1.7).collect()
        };
        for (n, k, m) in [(3, 5, 4), (40, 7, 9)] {
            let x = Var::from_vec(ramp(n * k, 0.1), (n, k), &d).unwrap();
            let w = Var::from_vec(ramp(m * k, 0.8), (m, k), &d).unwrap();
            let b = Var::from_vec(ramp(m, 2.0), m, &d).unwrap();
            let layer = Linear::new(w.as_tensor().clone(), Some(b.as_tensor().clone()));
            let weights = Tensor::from_vec(ramp(n * m, 1.1), (n, m), &d).unwrap();
            for slope in [None, Some(0.2)] {
                let run = |out: Tensor| -> Vec<Vec<f32>> {
                    let flat = |t: &Tensor| t.flatten_all().unwrap().to_vec1::<f32>().unwrap();
                    let grads = (&out * &weights).unwrap().sum_all().unwrap().backward().unwrap();
                    let mut all = vec![flat(&out)];
                    for v in [&x, &w, &b] {
                        all.push(flat(grads.get(v.as_tensor()).unwrap()));
                    }
                    all
                };
                let fused = run(apply(&layer, x.as_tensor(), slope).unwrap());
                let plain = layer.forward(x.as_tensor()).unwrap();
                let plain = match slope {
                    Some(s) => candle_nn::ops::leaky_relu(&plain, f64::from(s)).unwrap(),
                    None => plain,
                };
                let plain = run(plain);
                for (i, (p, q)) in fused.iter().zip(&plain).enumerate() {
                    let close = p.iter().zip(q).all(|(a, b)| (a - b).abs() < 1e-4);
                    assert!(close, "{n}×{k}→{m}, slope {slope:?}, output {i}: {p:?} vs {q:?}");
                }
            }
        }
    }
}
