//! The authors' COREQA against a plain transcription of `CopyNetWrapper4`: one row at a time,
//! the blended value's one-hots as a dense tensor, every step to the batch's longest target
//! with the finished rows masked, no product taken ahead — what the fast path must equal in
//! loss and in every gradient.

use candle_core::{D, Device, Module, Tensor};

use super::facts::{EncodedFacts, FactIds};
use super::{CoreqaBased, GO};
use crate::nets::coreqa::words::Words;
use crate::nets::coreqa::{CoreqaBatch, CoreqaConfig, DatabaseFacts, FACTS};
use crate::nets::{Encoding, GruCell, InputBatch, NetConfig, SeededInit, Sequence};
use crate::shop::{ATTRIBUTES, Attribute, CAMERAS};

use crate::shop::first_camera_database as database;

/// `CopyNetWrapper4` for one row, as written in `copynet.py`.
fn reference_row(
    net: &CoreqaBased,
    encoding: &Tensor,
    ids: &FactIds,
    target: &[u32],
    steps: usize,
) -> Tensor {
    let device = encoding.device();
    let (v, len) = (net.config.words, ids.value_len);
    let EncodedFacts { facts, value_states } = net.facts.encode(ids, device).unwrap();
    let mut one_hot = vec![0f32; FACTS * len * v];
    for (k, id) in ids.values.iter().enumerate() {
        if let Some(id) = id {
            one_hot[k * v + *id as usize] = 1.0;
        }
    }
    let one_hot = Tensor::from_vec(one_hot, (FACTS, len, v), device).unwrap();
    let go = net_words_go(net);
    let mut x = vec![0f32; v];
    x[go] = 1.0;
    let mut x = Tensor::from_vec(x, (1, v), device).unwrap();
    let mut h = encoding.clone();
    let mut history = Tensor::zeros((1, facts.dim(1).unwrap()), x.dtype(), device).unwrap();
    let mut prob_c = Tensor::zeros((1, len), x.dtype(), device).unwrap();
    let mut last: Option<u32> = None;
    let mut loss = Tensor::zeros((), x.dtype(), device).unwrap();
    for t in 0..steps {
        let repeat = |m: &Tensor| m.broadcast_as((FACTS, m.dim(1).unwrap())).unwrap();
        let inputs = Tensor::cat(&[&facts, &repeat(encoding), &repeat(&h)], 1).unwrap();
        let a = net.score.forward(&inputs).unwrap().tanh().unwrap(); // (45, 1)
        let kb = (facts.broadcast_mul(&a).unwrap()).sum_keepdim(0).unwrap();
        history = (history + &kb).unwrap();
        let a3 = a.unsqueeze(2).unwrap();
        let blend_states = value_states.broadcast_mul(&a3).unwrap().sum(0).unwrap(); // (L, 2H)
        let blend_ids = one_hot.broadcast_mul(&a3).unwrap().sum(0).unwrap(); // (L, V)
        let holds = match last {
            Some(id) => (blend_ids.narrow(1, id as usize, 1).unwrap() / v as f64).unwrap(),
            None => Tensor::zeros((len, 1), x.dtype(), device).unwrap(),
        };
        let rou = (holds.t().unwrap() * &prob_c).unwrap();
        let read = rou.matmul(&blend_states).unwrap();
        h = net.decoder.step(&Tensor::cat(&[&x, &read], 1).unwrap(), &h).unwrap();
        let generate = Tensor::cat(&[&h, &kb], 1).unwrap().matmul(&net.projection).unwrap();
        let keys = blend_states.matmul(&net.copy).unwrap().tanh().unwrap();
        let query = Tensor::cat(&[&h, &history], 1).unwrap();
        let copy = keys.matmul(&query.t().unwrap()).unwrap().t().unwrap(); // (1, L)
        let out = (copy.matmul(&blend_ids).unwrap() + generate).unwrap();
        if t < target.len() {
            let nll = candle_nn::ops::log_softmax(&out, D::Minus1).unwrap();
            let nll = nll.narrow(1, target[t] as usize, 1).unwrap().sum_all().unwrap();
            loss = (loss - nll).unwrap();
        }
        last = Some(out.argmax(D::Minus1).unwrap().to_vec1::<u32>().unwrap()[0]);
        prob_c = copy;
        x = out;
    }
    loss
}

fn net_words_go(net: &CoreqaBased) -> usize {
    net.config.words - 1
}

/// Under both GRU cells: TensorFlow's joins its weight blocks once per batch
/// (`Gru::steps`), the reference at every step.
#[test]
fn the_fast_rollout_is_the_authors_cell_in_loss_and_gradients() {
    for cell in [GruCell::Torch, GruCell::TensorFlow] {
        check_rollout(cell);
    }
}

fn check_rollout(cell: GruCell) {
    let device = Device::Cpu;
    let utterances = ["it costs $ 350 .", "it is black", "hello"];
    let price = Attribute::Price.index();
    let a = DatabaseFacts::new(&database(&[(price, "$350"), (1, "Alpha One"), (3, "black")]));
    let b = DatabaseFacts::new(&database(&[(price, "$99"), (3, "red and black")]));
    let words = Words::build(utterances)
        .with_tokens(a.values.iter().chain(&b.values).flatten().cloned())
        .with_tokens((0..CAMERAS).map(super::facts::camera_token))
        .with_tokens(Attribute::ALL.iter().map(|&x| super::facts::attribute_token(x)))
        .with_tokens([GO.to_owned()]);
    assert_eq!(words.id(GO), Some(words.len() as u32 - 1));
    let value_len = 5;
    let net =
        NetConfig { hidden: 4, encoding: Encoding::Sum, gru: cell, ..NetConfig::paper(10, 1) };
    let config =
        CoreqaConfig { words: words.len(), embedding: 4, fact_hidden: 3, max_len: 83, value_len };
    let init = SeededInit::new(5);
    let model = CoreqaBased::new(&net, &config, init.var_builder(&device)).unwrap();
    let has = vec![[1.0; ATTRIBUTES]; CAMERAS];
    let (first, second): (Vec<&[u32]>, Vec<&[u32]>) = (vec![&[0, 3], &[1], &[2, 9]], vec![&[4]]);
    let input = InputBatch::new(
        &[Sequence { turns: &first, has: &has }, Sequence { turns: &second, has: &has }],
        10,
        &device,
    )
    .unwrap();
    // Rows 0, 1, 2 of interaction 0 (database a), row 3 of interaction 1 (b); steps = 3.
    let targets: Vec<Vec<String>> =
        [vec!["it", "costs", "$", "350", "."], vec!["hello"], vec!["it", "is", "red"]]
            .into_iter()
            .chain([vec!["it", "costs", "$", "99"]])
            .map(|t| t.into_iter().map(str::to_owned).collect())
            .collect();
    let batch = CoreqaBatch {
        input: &input,
        databases: vec![&a, &b],
        rows: vec![0, 1, 2, 3],
        row_database: vec![0, 0, 0, 1],
    };
    let denominator = 4;
    let fast = model.loss(&batch, &targets, &words, denominator).unwrap();

    let (encoding, _) = model.encode(&input).unwrap();
    let ids: Vec<Vec<u32>> = targets
        .iter()
        .map(|t| t.iter().map(|w| words.id_or_unk(w)).chain([Words::END]).collect())
        .collect();
    let steps = ids.iter().map(Vec::len).max().unwrap();
    let mut reference = Tensor::zeros((), candle_core::DType::F32, &device).unwrap();
    for (i, &row) in batch.rows.iter().enumerate() {
        let facts = FactIds::new(batch.databases[batch.row_database[i]], &words, value_len);
        let e = encoding.narrow(0, row, 1).unwrap();
        reference = (reference + reference_row(&model, &e, &facts, &ids[i], steps)).unwrap();
    }
    let reference = (reference / denominator as f64).unwrap();

    let (x, y) = (fast.loss.to_scalar::<f32>().unwrap(), reference.to_scalar::<f32>().unwrap());
    assert!(x > 0.0 && (x - y).abs() < 1e-4 * y, "{cell:?}: loss {x} vs reference {y}");
    let (gx, gy) = (fast.loss.backward().unwrap(), reference.backward().unwrap());
    let vars = init.varmap().all_vars();
    assert!(vars.len() > 20);
    for var in &vars {
        let (Some(a), Some(b)) = (gx.get(var.as_tensor()), gy.get(var.as_tensor())) else {
            // The heads are not in the word loss.
            assert!(gx.get(var.as_tensor()).is_none() && gy.get(var.as_tensor()).is_none());
            continue;
        };
        let scale = b.abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap().max(1e-3);
        let diff = (a - b).unwrap().abs().unwrap().max_all().unwrap().to_scalar::<f32>().unwrap();
        assert!(diff < 1e-3 * scale, "{cell:?}: gradient differs by {diff} (scale {scale})");
    }
    assert_eq!(fast.right.len(), 4);
    // Every weight in the word loss is read where it is trained: moving any of them moves the
    // loss (a join or slice kept from when the model was built would not follow the change).
    let named = init.varmap().data().lock().unwrap().clone();
    for (name, var) in &named {
        if gx.get(var.as_tensor()).is_none() {
            continue;
        }
        let before = var.as_tensor().copy().unwrap();
        var.set(&(&before + 0.25).unwrap()).unwrap();
        let moved = model.loss(&batch, &targets, &words, denominator).unwrap();
        let moved = moved.loss.to_scalar::<f32>().unwrap();
        var.set(&before).unwrap();
        assert!((moved - x).abs() > 1e-6, "{cell:?}: moving {name} leaves the loss at {x}");
    }
    // The words read the facts: the same targets cost otherwise against the other database.
    let swapped = CoreqaBatch { row_database: vec![1, 1, 1, 0], ..batch };
    let other = model.loss(&swapped, &targets, &words, denominator).unwrap();
    let other = other.loss.to_scalar::<f32>().unwrap();
    assert!((other - x).abs() > 1e-4, "loss {x} does not depend on the database");
}

#[test]
fn facts_are_laid_out_as_the_authors_preprocessing_writes_them() {
    let price = Attribute::Price.index();
    let facts = DatabaseFacts::new(&database(&[(price, "$350 or so really")]));
    let words = Words::build(["$ 350"]).with_tokens(["camera_1".to_owned(), "price".to_owned()]);
    let ids = FactIds::new(&facts, &words, 4);
    let k = price; // camera 0 is camera-major fact `price`
    assert_eq!(ids.cameras[..2], [words.id("camera_1"), Some(Words::END)]);
    assert_eq!(ids.attributes[2 * k..2 * k + 2], [words.id("price"), Some(Words::END)]);
    // Cut to three tokens, then the end; an unknown token is <unk>.
    let value = &ids.values[4 * k..4 * k + 4];
    assert_eq!(value, [words.id("$"), words.id("350"), Some(Words::UNK), Some(Words::END)]);
    // An empty cell is the end token, then padding.
    let empty = &ids.values[4 * (k + 1)..4 * (k + 2)];
    assert_eq!(empty, [Some(Words::END), None, None, None]);
    assert_eq!(ids.values.len(), 4 * FACTS);
}
