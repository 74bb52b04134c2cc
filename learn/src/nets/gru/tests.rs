//! The GRU layer's tests: PyTorch's cell against candle-nn's GRU, TensorFlow's against values
//! from TensorFlow itself (`fixtures/nets/tensorflow-gru-cell.json`), and in both cells the
//! fused recurrence against the stepped tensor form — values, padding, packing, gradients.

use std::collections::HashMap;

use candle_core::{DType, Device, Var};
use candle_nn::rnn::{GRUConfig, RNN};

use super::*;
use crate::nets::cpu::checks::{assert_close, value_and_gradients};

const CELLS: [GruCell; 2] = [GruCell::Torch, GruCell::TensorFlow];

fn ramp(shape: (usize, usize), scale: f32, offset: f32) -> Tensor {
    let n = shape.0 * shape.1;
    let v: Vec<f32> = (0..n).map(|i| ((i as f32 * 0.37 + offset).sin()) * scale).collect();
    Tensor::from_vec(v, shape, &Device::Cpu).unwrap()
}

/// Layer 0's weights and biases as fixed ramps, under PyTorch's names.
fn fixed_weights(input: usize, hidden: usize) -> VarBuilder<'static> {
    let mut weights = HashMap::new();
    weights.insert("weight_ih_l0".to_owned(), ramp((3 * hidden, input), 0.5, 0.1));
    weights.insert("weight_hh_l0".to_owned(), ramp((3 * hidden, hidden), 0.5, 0.7));
    let bias = |offset| ramp((1, 3 * hidden), 0.2, offset).flatten_all().unwrap();
    weights.insert("bias_ih_l0".to_owned(), bias(1.3));
    weights.insert("bias_hh_l0".to_owned(), bias(2.9));
    VarBuilder::from_tensors(weights, DType::F32, &Device::Cpu)
}

/// A layer of either cell on fixed ramps: weights `w_ih`, `w_hh`, `b_ih`, `b_hh` (both biases
/// nonzero, so every bias path shows).
fn fixed_layer(input: usize, hidden: usize, cell: GruCell) -> (Gru, Vec<Var>) {
    let vars: Vec<Var> = [
        ramp((3 * hidden, input), 0.5, 0.1),
        ramp((3 * hidden, hidden), 0.5, 0.7),
        ramp((1, 3 * hidden), 0.2, 1.3).flatten_all().unwrap(),
        ramp((1, 3 * hidden), 0.2, 2.9).flatten_all().unwrap(),
    ]
    .iter()
    .map(|t| Var::from_tensor(t).unwrap())
    .collect();
    let layer = Gru {
        w_ih: vars[0].as_tensor().clone().into(),
        w_hh: vars[1].as_tensor().clone().into(),
        b_ih: vars[2].as_tensor().clone(),
        b_hh: vars[3].as_tensor().clone(),
        hidden,
        cell,
    };
    (layer, vars)
}

#[test]
fn the_cells_are_written_as_the_cli_names_them() {
    for cell in [GruCell::Torch, GruCell::TensorFlow] {
        let written = serde_json::to_string(&cell).unwrap();
        assert_eq!(written, format!("\"{}\"", cell.name()));
        assert_eq!(GruCell::from_name(cell.name()), Some(cell));
    }
    let early: GruCell = serde_json::from_str("\"tensor_flow\"").unwrap();
    assert_eq!(early, GruCell::TensorFlow);
}

#[test]
fn equals_candle_nn_gru_stepped() {
    let (input, hidden, batch, steps) = (5, 4, 3, 6);
    let vb = fixed_weights(input, hidden);
    let ours = gru(input, hidden, 0, GruCell::Torch, vb.clone()).unwrap();
    let theirs = candle_nn::rnn::gru(input, hidden, GRUConfig::default(), vb).unwrap();
    let xs = ramp((batch * steps, input), 1.0, 0.3).reshape((batch, steps, input)).unwrap();
    let expected = theirs.states_to_tensor(&theirs.seq(&xs).unwrap()).unwrap();
    let expected = expected.reshape((batch, steps, hidden)).unwrap();
    for got in [ours.forward(&xs, &[steps; 3]).unwrap(), ours.forward_stepped(&xs).unwrap()] {
        let diff = (got - &expected).unwrap().abs().unwrap().max_all().unwrap();
        assert!(diff.to_scalar::<f32>().unwrap() < 1e-6);
    }
}

/// What `fixtures/nets/tensorflow-gru-cell.json` holds: a `tf.compat.v1.nn.rnn_cell.GRUCell`'s
/// kernels and biases (TensorFlow's layout) and its states over a batch of sequences.
#[derive(serde::Deserialize)]
struct TensorFlowCase {
    input: usize,
    hidden: usize,
    /// `(input + hidden, 2 hidden)`: `[x; h]` to the reset and update gates.
    gate_kernel: Vec<Vec<f32>>,
    gate_bias: Vec<f32>,
    /// `(input + hidden, hidden)`: `[x; r ⊙ h]` to the candidate.
    candidate_kernel: Vec<Vec<f32>>,
    candidate_bias: Vec<f32>,
    /// `(batch, steps, input)`.
    inputs: Vec<Vec<Vec<f32>>>,
    /// `(batch, steps, hidden)`: every step's state from a zero state.
    outputs: Vec<Vec<Vec<f32>>>,
}

#[test]
fn the_tensorflow_cell_equals_tensorflow() {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../fixtures/nets/tensorflow-gru-cell.json");
    let case: TensorFlowCase =
        serde_json::from_str(&std::fs::read_to_string(path).unwrap()).unwrap();
    let (input, hidden) = (case.input, case.hidden);
    // TensorFlow's kernels hold `[x; h] → gates`; ours hold the input and recurrent row blocks,
    // transposed: `W_ih (3H, in)` and `W_hh (3H, H)`, gates in the same r, z(u), n order.
    let block = |rows: std::ops::Range<usize>| -> Vec<f32> {
        let mut out = Vec::new();
        for gate in 0..2 * hidden {
            out.extend(rows.clone().map(|r| case.gate_kernel[r][gate]));
        }
        for unit in 0..hidden {
            out.extend(rows.clone().map(|r| case.candidate_kernel[r][unit]));
        }
        out
    };
    let device = Device::Cpu;
    let w_ih = Tensor::from_vec(block(0..input), (3 * hidden, input), &device).unwrap();
    let w_hh = Tensor::from_vec(block(input..input + hidden), (3 * hidden, hidden), &device);
    let bias: Vec<f32> = case.gate_bias.iter().chain(&case.candidate_bias).copied().collect();
    let layer = Gru {
        w_ih: w_ih.into(),
        w_hh: w_hh.unwrap().into(),
        // The bias on the trained side this time; the constant side 0.
        b_ih: Tensor::from_vec(bias, 3 * hidden, &device).unwrap(),
        b_hh: Tensor::zeros(3 * hidden, DType::F32, &device).unwrap(),
        hidden,
        cell: GruCell::TensorFlow,
    };
    let (batch, steps) = (case.inputs.len(), case.inputs[0].len());
    let flat: Vec<f32> = case.inputs.iter().flatten().flatten().copied().collect();
    let xs = Tensor::from_vec(flat, (batch, steps, input), &device).unwrap();
    let expected: Vec<f32> = case.outputs.iter().flatten().flatten().copied().collect();
    for got in
        [layer.forward(&xs, &vec![steps; batch]).unwrap(), layer.forward_stepped(&xs).unwrap()]
    {
        let got = got.flatten_all().unwrap().to_vec1::<f32>().unwrap();
        assert_close(&[got], std::slice::from_ref(&expected));
    }
    // And PyTorch's equations on the same weights are another function.
    let torch = Gru { cell: GruCell::Torch, ..layer };
    let got = torch.forward(&xs, &vec![steps; batch]).unwrap();
    let got = got.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    assert!(got.iter().zip(&expected).any(|(a, b)| (a - b).abs() > 1e-3));
}

#[test]
fn the_tensorflow_cell_starts_as_tensorflow_does() {
    let (input, hidden) = (96, 64);
    let init = crate::nets::SeededInit::new(7);
    let layer = gru(input, hidden, 0, GruCell::TensorFlow, init.var_builder(&Device::Cpu)).unwrap();
    let data = init.varmap().data().lock().unwrap();
    let mut names: Vec<&str> = data.keys().map(String::as_str).collect();
    names.sort_unstable();
    assert_eq!(
        names,
        ["bias_ih_l0", "candidate_hh_l0", "candidate_ih_l0", "gates_hh_l0", "gates_ih_l0"],
        "one trained bias; the gates' starting 1 is a constant"
    );
    let b: Vec<f32> = layer.b_hh.to_vec1().unwrap();
    assert!(b[..2 * hidden].iter().all(|&v| v == 1.0) && b[2 * hidden..].iter().all(|&v| v == 0.0));
    assert!(data["bias_ih_l0"].as_tensor().to_vec1::<f32>().unwrap().iter().all(|&v| v == 0.0));
    // Glorot over TensorFlow's kernels: fan in `in + H`, fan out `2H` (gates) or `H`.
    let sd = |name: &str| {
        let v = data[name].as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
        let n = v.len() as f64;
        (v.iter().map(|&x| f64::from(x) * f64::from(x)).sum::<f64>() / n).sqrt()
    };
    let gates = (2.0 / (input + 3 * hidden) as f64).sqrt();
    let candidate = (2.0 / (input + 2 * hidden) as f64).sqrt();
    for (name, expected) in [
        ("gates_ih_l0", gates),
        ("gates_hh_l0", gates),
        ("candidate_ih_l0", candidate),
        ("candidate_hh_l0", candidate),
    ] {
        let got = sd(name);
        assert!((got / expected - 1.0).abs() < 0.05, "{name}: sd {got} vs {expected}");
    }
}

/// The blocks TensorFlow's cell trains apart are read as they are now, not as they started:
/// an optimiser's step on one changes the next forward pass.
#[test]
fn the_tensorflow_cell_reads_its_trained_blocks() {
    let (input, hidden, steps) = (3, 2, 4);
    let init = crate::nets::SeededInit::new(1);
    let layer = gru(input, hidden, 0, GruCell::TensorFlow, init.var_builder(&Device::Cpu)).unwrap();
    let xs = ramp((steps, input), 1.0, 0.3).reshape((1, steps, input)).unwrap();
    let mut before = layer.forward(&xs, &[steps]).unwrap().flatten_all().unwrap();
    for name in ["gates_ih_l0", "candidate_ih_l0", "gates_hh_l0", "candidate_hh_l0", "bias_ih_l0"] {
        let var = init.varmap().data().lock().unwrap()[name].clone();
        var.set(&var.as_tensor().affine(2.0, 0.5).unwrap()).unwrap();
        let after = layer.forward(&xs, &[steps]).unwrap().flatten_all().unwrap();
        let moved = (&after - &before).unwrap().abs().unwrap().max_all().unwrap();
        assert!(moved.to_scalar::<f32>().unwrap() > 1e-4, "{name} is read");
        before = after;
    }
}

#[test]
fn fused_equals_stepped_on_batches_wider_than_the_axpy_path() {
    // 20 rows: the per-step products go through gemm instead of the few-rows loop.
    let (input, hidden, batch, steps) = (5, 4, 20, 6);
    for cell in CELLS {
        let (layer, _) = fixed_layer(input, hidden, cell);
        let xs = ramp((batch * steps, input), 1.0, 0.3).reshape((batch, steps, input)).unwrap();
        // Unsorted, as training's shortest-first batches are: stopped rows among running ones.
        let lengths: Vec<usize> = (0..batch).map(|b| 1 + (b * 7) % steps).collect();
        let fused = layer.forward(&xs, &lengths).unwrap().to_vec3::<f32>().unwrap();
        let stepped = layer.forward_stepped(&xs).unwrap().to_vec3::<f32>().unwrap();
        for (b, &len) in lengths.iter().enumerate() {
            for t in 0..steps {
                for k in 0..hidden {
                    let expected = if t < len { stepped[b][t][k] } else { 0.0 };
                    let got = fused[b][t][k];
                    assert!((got - expected).abs() < 1e-6, "{cell:?}: row {b} step {t}");
                }
            }
        }
    }
}

/// Values and gradients of a loss through the fused or the stepped layer of `hidden` units, on
/// sequences of the given `lengths` (the loss ignores padded steps, as the training loss does):
/// the loss, then the gradients of `w_ih`, `w_hh`, `b_ih`, `b_hh` and the input.
fn loss_and_grads(
    fused: bool,
    cell: GruCell,
    hidden: usize,
    lengths: &[usize],
) -> (f32, Vec<Vec<f32>>) {
    let (input, batch) = (5, lengths.len());
    let steps = lengths.iter().copied().max().unwrap_or(0);
    let (layer, mut vars) = fixed_layer(input, hidden, cell);
    let xs = ramp((batch * steps, input), 1.0, 0.3).reshape((batch, steps, input)).unwrap();
    vars.push(Var::from_tensor(&xs).unwrap());
    let xs = vars[4].as_tensor();
    let hs = if fused {
        layer.forward(xs, lengths).unwrap()
    } else {
        layer.forward_stepped(xs).unwrap()
    };
    let mask: Vec<f32> = (0..batch * steps * hidden)
        .map(|i| f32::from((i / hidden) % steps < lengths[i / (hidden * steps)]))
        .collect();
    let mask = Tensor::from_vec(mask, (batch, steps, hidden), &Device::Cpu).unwrap();
    let weights = ramp((batch * steps, hidden), 1.0, 0.9).reshape((batch, steps, hidden)).unwrap();
    let loss = ((hs * weights).unwrap() * mask).unwrap().sqr().unwrap().sum_all().unwrap();
    let grads = loss.backward().unwrap();
    let grads = vars
        .iter()
        .map(|v| grads.get(v.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap())
        .collect();
    (loss.to_scalar::<f32>().unwrap(), grads)
}

#[test]
fn fused_gradients_equal_the_stepped_ones() {
    let longest_first = [6, 4, 1];
    // Training's batches are sorted shortest first: rows that stopped lie below rows still
    // running.
    let shortest_first = [2, 6, 1, 4, 3];
    let twenty: Vec<usize> = (0..20).map(|b| 6 - b * 5 / 19).collect();
    // 4 units: every product takes the few-rows loop; 12 (and 20 rows): the weight
    // gradients' strided products and the per-step products go through gemm.
    let cases: [(GruCell, usize, &[usize]); 6] = [
        (GruCell::Torch, 4, &longest_first),
        (GruCell::Torch, 12, &shortest_first),
        (GruCell::TensorFlow, 4, &longest_first),
        (GruCell::TensorFlow, 4, &shortest_first),
        (GruCell::TensorFlow, 12, &shortest_first),
        (GruCell::TensorFlow, 4, &twenty),
    ];
    for (cell, hidden, lengths) in cases {
        let (fused_loss, fused) = loss_and_grads(true, cell, hidden, lengths);
        let (stepped_loss, stepped) = loss_and_grads(false, cell, hidden, lengths);
        let tolerance = 1e-5 * stepped_loss.abs().max(1.0);
        assert!((fused_loss - stepped_loss).abs() < tolerance, "{fused_loss} vs {stepped_loss}");
        for (k, (a, b)) in fused.iter().zip(&stepped).enumerate() {
            assert_eq!(a.len(), b.len());
            for (x, y) in a.iter().zip(b) {
                assert!(
                    (x - y).abs() < 1e-4 * y.abs().max(1.0),
                    "{cell:?} {hidden} units {lengths:?}, variable {k}: {x} vs {y}"
                );
            }
        }
    }
}

/// The packed recurrence (no padding) equals the padded one at every running place,
/// values and gradients of the input and weights.
#[test]
fn packed_equals_padded() {
    use crate::nets::cpu::checks::ramp;
    let (hidden, lengths) = (4, [5, 3, 3, 1]);
    let (steps, batch) = (5, lengths.len());
    let mut at = Vec::new();
    for t in 0..steps {
        at.extend((0..batch).filter(|&r| lengths[r] > t).map(|r| (t * batch + r) as u32));
    }
    let n = at.len();
    let at = Tensor::from_vec(at, n, &Device::Cpu).unwrap();
    let var = |len: usize, shape: &[usize], offset| {
        Var::from_vec(ramp(len, offset), shape, &Device::Cpu).unwrap()
    };
    for cell in CELLS {
        let gi = var(n * 3 * hidden, &[n, 3 * hidden], 0.3);
        let w_hh = var(3 * hidden * hidden, &[3 * hidden, hidden], 0.7);
        let b_hh = var(3 * hidden, &[3 * hidden], 2.9);
        let layer = Gru {
            w_ih: Tensor::zeros((3 * hidden, 1), DType::F32, &Device::Cpu).unwrap().into(),
            w_hh: w_hh.as_tensor().clone().into(),
            b_ih: Tensor::zeros(3 * hidden, DType::F32, &Device::Cpu).unwrap(),
            b_hh: b_hh.as_tensor().clone(),
            hidden,
            cell,
        };
        let vars = [&gi, &w_hh, &b_hh];
        let packed = value_and_gradients(
            &|| (layer.recur_packed(gi.as_tensor(), &lengths).unwrap() * 0.5).unwrap(),
            &vars,
        );
        let padded = value_and_gradients(
            &|| {
                let padded = Tensor::zeros((steps * batch, 3 * hidden), DType::F32, &Device::Cpu)
                    .unwrap()
                    .index_add(&at, gi.as_tensor(), 0)
                    .unwrap()
                    .reshape((steps, batch, 3 * hidden))
                    .unwrap();
                let hs = layer.recur_time_major(&padded, &lengths).unwrap();
                (hs.reshape((steps * batch, hidden)).unwrap().index_select(&at, 0).unwrap() * 0.5)
                    .unwrap()
            },
            &vars,
        );
        assert_close(&packed, &padded);
    }
    assert!(Recurrence::packed(hidden, vec![1, 3], GruCell::Torch).is_err(), "unsorted refused");
}
