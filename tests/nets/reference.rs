//! Forward passes, losses and gradients of both networks on fixed weights, against the numpy
//! reference `fixtures/nets/reference.json` (made by `python3 fixtures/nets/make_reference.py >
//! fixtures/nets/reference.json`) and against finite differences.

use std::collections::HashMap;

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use learn::nets::{Encoder, NetConfig, Network, Outputs, System};
use learn::train::loss::loss;
use learn::train::{ActionTarget, Batch, ClassWeights, SequenceExample, TurnExample};
use serde_json::Value;

use crate::root;

/// `fixtures/nets/reference.json`, made by
/// `python3 fixtures/nets/make_reference.py > fixtures/nets/reference.json` (numpy).
fn reference() -> Value {
    let text = std::fs::read_to_string(root().join("fixtures/nets/reference.json")).unwrap();
    serde_json::from_str(&text).unwrap()
}

fn floats(v: &Value) -> Vec<f32> {
    v.as_array().unwrap().iter().map(|x| x.as_f64().unwrap() as f32).collect()
}

fn weights(system: &Value) -> HashMap<String, Tensor> {
    let w = system["weights"].as_object().unwrap();
    w.iter()
        .map(|(name, t)| {
            let shape: Vec<usize> = t["shape"]
                .as_array()
                .unwrap()
                .iter()
                .map(|d| d.as_u64().unwrap() as usize)
                .collect();
            (name.clone(), Tensor::from_vec(floats(&t["values"]), shape, &Device::Cpu).unwrap())
        })
        .collect()
}

fn config(r: &Value) -> NetConfig {
    NetConfig {
        input_dim: r["input_dim"].as_u64().unwrap() as usize,
        hidden: r["hidden"].as_u64().unwrap() as usize,
        speech_classes: r["speech_classes"].as_u64().unwrap() as usize,
        leaky_slope: r["leaky_slope"].as_f64().unwrap(),
        encoding: learn::nets::Encoding::Concatenate,
        has_information: learn::nets::HasInformation::Equation1,
        window: None,
        gru: learn::nets::GruCell::Torch,
    }
}

/// The reference batch as training examples (targets included).
fn examples(r: &Value) -> (Vec<SequenceExample>, ClassWeights) {
    let t = &r["targets"];
    let steps = r["steps"].as_u64().unwrap() as usize;
    let column = |name: &str| -> Vec<u32> {
        t[name].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() as u32).collect()
    };
    let flags = |name: &str, row: usize| -> Vec<bool> {
        t[name][row].as_array().unwrap().iter().map(|x| x.as_u64().unwrap() == 1).collect()
    };
    let (speech, location, formation, target) =
        (column("speech"), column("location"), column("formation"), column("target"));
    let sequences = r["sequences"]
        .as_array()
        .unwrap()
        .iter()
        .enumerate()
        .map(|(b, turns)| SequenceExample {
            interaction: b,
            database: 0,
            words: vec![],
            counted_from: 0,
            has: r["has"][b]
                .as_array()
                .unwrap()
                .iter()
                .map(|row| {
                    let v = floats(row);
                    std::array::from_fn(|j| v[j])
                })
                .collect(),
            turns: turns
                .as_array()
                .unwrap()
                .iter()
                .enumerate()
                .map(|(s, input)| {
                    let row = b * steps + s;
                    let (cameras, attributes) = (flags("cameras", row), flags("attributes", row));
                    TurnExample {
                        input: input
                            .as_array()
                            .unwrap()
                            .iter()
                            .map(|i| i.as_u64().unwrap() as u32)
                            .collect(),
                        target: ActionTarget {
                            speech: speech[row],
                            location: location[row],
                            formation: formation[row],
                            target: target[row],
                            cameras: std::array::from_fn(|i| cameras[i]),
                            attributes: std::array::from_fn(|i| attributes[i]),
                        },
                    }
                })
                .collect(),
        })
        .collect();
    let attribute_weights = &t["attribute_class_weights"];
    let weights = ClassWeights {
        speech: floats(&t["speech_class_weights"]),
        attributes: std::array::from_fn(|v| {
            let row = floats(&attribute_weights[v]);
            std::array::from_fn(|a| row[a])
        }),
    };
    (sequences, weights)
}

/// Compares the rows of real turns (`real[row]`); padding rows are left out (on the CPU the
/// GRU skips them, numpy runs them on).
#[track_caller]
fn check(name: &str, got: &Tensor, expect: &Value, real: &[bool]) {
    let got = got.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let expect = floats(expect);
    assert_eq!(got.len(), expect.len(), "{name}: length");
    let width = got.len() / real.len();
    for (i, (g, e)) in got.iter().zip(&expect).enumerate() {
        if real[i / width] {
            assert!((g - e).abs() <= 1e-4 * (1.0 + e.abs()), "{name}[{i}]: {g} vs numpy {e}");
        }
    }
}

fn outputs_of(system: System, r: &Value, vb: VarBuilder) -> (Outputs, Batch, Tensor) {
    let net = config(r);
    let network = Network::new(system, &net, vb.clone()).unwrap();
    let (sequences, weights) = examples(r);
    let refs: Vec<&SequenceExample> = sequences.iter().collect();
    let batch = Batch::new(&refs, &weights, net.input_dim, &Device::Cpu).unwrap();
    let encoder = Encoder::new(&net, vb.pp("encoder")).unwrap();
    let encoding = encoder.forward(&batch.input).unwrap();
    (network.forward(&batch.input).unwrap(), batch, encoding)
}

#[test]
fn forward_passes_and_losses_match_numpy() {
    let r = reference();
    for system in System::CLUSTERING {
        let s = &r["systems"][system.name()];
        let vb = VarBuilder::from_tensors(weights(s), DType::F32, &Device::Cpu);
        let (outputs, batch, encoding) = outputs_of(system, &r, vb);
        let expect = &s["outputs"];
        let real: Vec<bool> = (0..batch.input.rows()).map(|row| batch.input.is_real(row)).collect();
        assert_eq!(real, [true, true, true, true, true, false]);
        // The GRU stack: both layers' outputs at every step.
        check("encoding", &encoding, &expect["encoding"], &real);
        check("location", &outputs.location, &expect["location"], &real);
        check("formation", &outputs.formation, &expect["formation"], &real);
        check("target", &outputs.target, &expect["target"], &real);
        check("speech", &outputs.speech, &expect["speech"], &real);
        match (&outputs.addressing, system) {
            (Some(a), System::Proposed) => {
                check("camera_logits", &a.camera_logits, &expect["camera_logits"], &real);
                check("attribute_logits", &a.attribute_logits, &expect["attribute_logits"], &real);
                check("has_information", &a.has_information, &expect["has_information"], &real);
            }
            (None, System::Baseline) => {}
            _ => panic!("{system}: wrong addressing"),
        }
        let terms = loss(&outputs, &batch.targets, r["attribute_loss_weight"].as_f64().unwrap())
            .unwrap()
            .values()
            .unwrap();
        let l = &s["losses"];
        for (name, got) in [
            ("speech", terms.speech),
            ("location", terms.location),
            ("formation", terms.formation),
            ("target", terms.target),
            ("camera", terms.camera),
            ("attribute", terms.attribute),
        ] {
            let e = l[name].as_f64().unwrap();
            assert!(
                (got - e).abs() <= 1e-4 * (1.0 + e.abs()),
                "{system} {name} loss: {got} vs {e}"
            );
        }
    }
}

/// Central differences of the loss in each of a few weights of every variable, against
/// candle's gradients, for both systems on the reference batch. The leaky ReLUs get slope 1
/// here: with slope 0.2 a finite step that crosses a kink (many pre-activations sit within
/// 0.003 of 0) measures a mixture of slopes — numpy in f64 agrees with our gradient only for
/// steps below 1e-4, which f32 cannot resolve. Their own gradient is checked beside this.
#[test]
fn gradients_match_finite_differences() {
    let r = reference();
    for system in System::CLUSTERING {
        let s = &r["systems"][system.name()];
        let varmap = VarMap::new();
        {
            let mut data = varmap.data().lock().unwrap();
            for (name, tensor) in weights(s) {
                // Halved: keeps the proposed speech head's inputs moderate.
                let tensor = (tensor * 0.5).unwrap();
                data.insert(name, Var::from_tensor(&tensor).unwrap());
            }
        }
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let mut linear = r.clone();
        linear["leaky_slope"] = 1.0.into();
        let loss_now = || -> (Tensor, f64) {
            let (outputs, batch, _) = outputs_of(system, &linear, vb.clone());
            let l = loss(&outputs, &batch.targets, 2.5).unwrap();
            let v = l.total.to_scalar::<f32>().unwrap() as f64;
            (l.total, v)
        };
        let (total, _) = loss_now();
        let grads = total.backward().unwrap();
        let vars: Vec<(String, Var)> =
            varmap.data().lock().unwrap().iter().map(|(k, v)| (k.clone(), v.clone())).collect();
        let mut checked = 0;
        for (name, var) in &vars {
            let grad = grads
                .get(var.as_tensor())
                .unwrap()
                .flatten_all()
                .unwrap()
                .to_vec1::<f32>()
                .unwrap();
            let values = var.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let n = values.len();
            for k in [0, n / 2, n - 1] {
                let eps = 3e-3f32;
                let set = |delta: f32| {
                    let mut v = values.clone();
                    v[k] += delta;
                    var.set(&Tensor::from_vec(v, var.shape(), &Device::Cpu).unwrap()).unwrap();
                    loss_now().1
                };
                let (up, down) = (set(eps), set(-eps));
                set(0.0);
                let numeric = (up - down) / (2.0 * eps as f64);
                let analytic = grad[k] as f64;
                assert!(
                    (numeric - analytic).abs() <= 2e-3 + 2e-2 * analytic.abs(),
                    "{system} {name}[{k}]: finite difference {numeric}, gradient {analytic}"
                );
                checked += 1;
            }
        }
        assert!(checked >= 3 * 20, "{system}: only {checked} weights checked");
    }
}

#[test]
fn leaky_relu_gradients() {
    let x = Var::from_slice(&[-2.0f32, -0.5, 0.5, 3.0], 4, &Device::Cpu).unwrap();
    let y = learn::nets::dense::leaky_relu(x.as_tensor(), 0.2).unwrap();
    assert_eq!(y.to_vec1::<f32>().unwrap(), [-0.4, -0.1, 0.5, 3.0]);
    let grads = y.sum_all().unwrap().backward().unwrap();
    let g = grads.get(x.as_tensor()).unwrap().to_vec1::<f32>().unwrap();
    for (got, expect) in g.iter().zip([0.2f32, 0.2, 1.0, 1.0]) {
        assert!((got - expect).abs() < 1e-6, "{g:?}");
    }
}
