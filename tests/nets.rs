//! The action predictors (learn::nets, learn::train) end to end: forward passes and losses
//! against the numpy reference in fixtures/nets/, gradients against finite differences, the
//! adaptation claim (the proposed system's speech follows the database given at prediction
//! time, the baseline's does not), and `shopkeeper train` / `shopkeeper predict` with their bad
//! inputs. Training itself (loss falls, accuracy reached, seeded reproducibility) is tested
//! next to it in `learn::train::pipeline`.

use std::collections::HashMap;
use std::path::{Path, PathBuf};

use candle_core::{DType, Device, Tensor, Var};
use candle_nn::{VarBuilder, VarMap};
use learn::nets::{Encoder, InputBatch, NetConfig, Network, Outputs, Sequence, System, fill_symbols};
use learn::shop::{Attribute, Cell, Database};
use learn::sim::{Dataset, Interaction, SimConfig, fixtures, simulate};
use learn::train::loss::loss;
use learn::train::{
    ActionTarget, Batch, ClassWeights, FoldRequest, Prediction, Run, SequenceExample, TrainConfig,
    TurnExample, predict, read_predictions, train_fold, write_predictions,
};
use serde_json::Value;

fn root() -> PathBuf {
    Path::new(env!("CARGO_MANIFEST_DIR")).join("..")
}

fn scratch(name: &str) -> PathBuf {
    let dir = std::env::temp_dir().join(format!("shopkeeper-nets-{name}-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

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
            let shape: Vec<usize> =
                t["shape"].as_array().unwrap().iter().map(|d| d.as_u64().unwrap() as usize).collect();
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
                        input: input.as_array().unwrap().iter().map(|i| i.as_u64().unwrap() as u32).collect(),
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

#[track_caller]
fn check(name: &str, got: &Tensor, expect: &Value) {
    let got = got.flatten_all().unwrap().to_vec1::<f32>().unwrap();
    let expect = floats(expect);
    assert_eq!(got.len(), expect.len(), "{name}: length");
    for (i, (g, e)) in got.iter().zip(&expect).enumerate() {
        assert!((g - e).abs() <= 1e-4 * (1.0 + e.abs()), "{name}[{i}]: {g} vs numpy {e}");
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
    for system in System::ALL {
        let s = &r["systems"][system.name()];
        let vb = VarBuilder::from_tensors(weights(s), DType::F32, &Device::Cpu);
        let (outputs, batch, encoding) = outputs_of(system, &r, vb);
        let expect = &s["outputs"];
        // The GRU stack: both layers' outputs at every step, padded row included.
        check("encoding", &encoding, &expect["encoding"]);
        check("location", &outputs.location, &expect["location"]);
        check("formation", &outputs.formation, &expect["formation"]);
        check("target", &outputs.target, &expect["target"]);
        check("speech", &outputs.speech, &expect["speech"]);
        match (&outputs.addressing, system) {
            (Some(a), System::Proposed) => {
                check("camera_logits", &a.camera_logits, &expect["camera_logits"]);
                check("attribute_logits", &a.attribute_logits, &expect["attribute_logits"]);
                check("has_information", &a.has_information, &expect["has_information"]);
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
            assert!((got - e).abs() <= 1e-4 * (1.0 + e.abs()), "{system} {name} loss: {got} vs {e}");
        }
    }
}

/// Central differences of the loss in each of a few weights of every variable, against
/// candle's gradients, for both systems on the reference batch.
#[test]
fn gradients_match_finite_differences() {
    let r = reference();
    for system in System::ALL {
        let s = &r["systems"][system.name()];
        let varmap = VarMap::new();
        {
            let mut data = varmap.data().lock().unwrap();
            for (name, tensor) in weights(s) {
                // Smaller weights keep the leaky ReLUs away from their kink at ±ε.
                let tensor = (tensor * 0.5).unwrap();
                data.insert(name, Var::from_tensor(&tensor).unwrap());
            }
        }
        let vb = VarBuilder::from_varmap(&varmap, DType::F32, &Device::Cpu);
        let loss_now = || -> (Tensor, f64) {
            let (outputs, batch, _) = outputs_of(system, &r, vb.clone());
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
            let grad = grads.get(var.as_tensor()).unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let values = var.as_tensor().flatten_all().unwrap().to_vec1::<f32>().unwrap();
            let n = values.len();
            for k in [0, n / 2, n - 1] {
                let eps = 1e-2f32;
                let mut set = |delta: f32| {
                    let mut v = values.clone();
                    v[k] += delta;
                    var.set(&Tensor::from_vec(v, var.shape(), &Device::Cpu).unwrap()).unwrap();
                    loss_now().1
                };
                let numeric = (set(eps) - set(-eps)) / (2.0 * eps as f64);
                set(0.0);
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

/// Four of the project's databases, `per` interactions each.
fn tiny(per: usize) -> Dataset {
    let databases: Vec<Database> = fixtures::databases().unwrap().into_iter().take(4).collect();
    let bank = fixtures::utterances().unwrap();
    let config = SimConfig { interactions_per_database: per, ..SimConfig::default() };
    let interactions = simulate(&databases, &bank, &config, |_, _| {}).unwrap();
    Dataset::new(databases, interactions, config, "test", "test")
}

fn train(dataset: &Dataset, system: System, epochs: usize, out: &Path) -> Run {
    let config = TrainConfig { epochs, learning_rate: 3e-3, seed: 3, ..TrainConfig::default() };
    let request = FoldRequest { dataset, data_dir: None, system, fold: 0, config, hidden: 32, out };
    train_fold(&request, &Device::Cpu, &(), |_| {}).unwrap();
    Run::load(out, &Device::Cpu).unwrap()
}

/// Changes a cell that holds information (so `H`, the network's only view of the database,
/// stays the same) and records it.
fn set(db: &mut Database, changed: &mut Vec<Cell>, cell: Cell, value: &str) {
    let slot = &mut db.rows[cell.camera][cell.attribute.index()];
    if slot.is_some() {
        *slot = Some(value.to_owned());
        changed.push(cell);
    }
}

/// The claim of the paper in one test: without retraining, a price change and a replaced
/// camera in the database given at prediction time change what the proposed system says —
/// to the new values of the camera it addresses — and nothing else; the baseline says the same.
#[test]
fn the_proposed_system_follows_the_database_and_the_baseline_does_not() {
    let dataset = tiny(25);
    let dir = scratch("adaptation");
    let proposed = train(&dataset, System::Proposed, 40, &dir.join("proposed"));
    let baseline = train(&dataset, System::Baseline, 40, &dir.join("baseline"));
    let test_db = proposed.config.test_database.clone();
    let test: Vec<&Interaction> = dataset.interactions.iter().filter(|i| i.database == test_db).collect();

    let mut changed = dataset.databases.clone();
    let db = changed.iter_mut().find(|d| d.id == test_db).unwrap();
    let mut cells = Vec::new();
    // A new price for every camera, and camera 2 replaced by another model.
    for (camera, price) in ["$1,111", "$2,222", "$3,333"].iter().enumerate() {
        set(db, &mut cells, Cell { camera, attribute: Attribute::Price }, price);
    }
    let replacement = [
        (Attribute::CameraName, "Zorki Z-99"),
        (Attribute::CameraType, "rangefinder"),
        (Attribute::Color, "olive green"),
        (Attribute::Weight, "987 grams"),
        (Attribute::Resolution, "99 megapixels"),
        (Attribute::OpticalZoom, "77x optical zoom"),
    ];
    for (attribute, value) in replacement {
        set(db, &mut cells, Cell { camera: 1, attribute }, value);
    }
    assert!(cells.len() >= 5, "the test database has the cells to change: {cells:?}");
    let changed_db = db.clone();

    let before = predict(&proposed, &test, &dataset.databases, &Device::Cpu).unwrap();
    let after = predict(&proposed, &test, &changed, &Device::Cpu).unwrap();
    assert_eq!(before.len(), after.len());
    let mut adapted = 0;
    for (b, a) in before.iter().zip(&after) {
        // The network is the same and no cell was emptied: the same action and addressing.
        assert_eq!((&b.template, b.camera, b.speech_class), (&a.template, a.camera, a.speech_class));
        let camera = a.camera.unwrap();
        assert_eq!(a.utterance, fill_symbols(&a.template, camera, &changed_db).text);
        let mentions = |attribute: Attribute| a.template.contains(&attribute.symbol());
        let touched = cells.iter().any(|c| c.camera == camera && mentions(c.attribute));
        if touched {
            assert_ne!(a.utterance, b.utterance, "{:?}", a.template);
            adapted += 1;
        } else {
            assert_eq!(a.utterance, b.utterance);
        }
        for cell in cells.iter().filter(|c| c.camera == camera && mentions(c.attribute)) {
            let value = changed_db.value(*cell).unwrap();
            assert!(a.utterance.contains(value), "{:?} lacks {value}", a.utterance);
        }
    }
    assert!(adapted > 0, "the proposed system never spoke of a changed value");

    let before = predict(&baseline, &test, &dataset.databases, &Device::Cpu).unwrap();
    let after = predict(&baseline, &test, &changed, &Device::Cpu).unwrap();
    assert_eq!(before, after, "the baseline never reads the database");
    assert!(after.iter().all(|p| !p.utterance.contains("$2,222") && !p.utterance.contains("Zorki")));
    assert!(after.iter().all(|p| p.camera.is_none() && p.has_information.is_none()));
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn predictions_round_trip_through_csv() {
    let dir = scratch("csv");
    let rows = vec![
        Prediction {
            interaction_id: 7,
            database_id: "database-03".into(),
            turn: 2,
            system: System::Proposed,
            fold: 0,
            speech_class: 5,
            speech_cluster: Some(12),
            utterance: "it costs $350, \"really\".".into(),
            template: "it costs <price>, \"really\".".into(),
            location: learn::sim::Location::Camera2,
            spatial_formation: learn::sim::SpatialFormation::PresentObject,
            state_target: learn::sim::StateTarget::Camera2,
            camera: Some(1),
            attributes: vec![Attribute::Price, Attribute::Iso],
            has_information: Some(0.75),
            copied_empty: vec![Cell { camera: 1, attribute: Attribute::Effects }],
        },
        Prediction {
            interaction_id: 8,
            database_id: "database-03".into(),
            turn: 0,
            system: System::Baseline,
            fold: 0,
            speech_class: 0,
            speech_cluster: None,
            utterance: String::new(),
            template: String::new(),
            location: learn::sim::Location::ServiceCounter,
            spatial_formation: learn::sim::SpatialFormation::Waiting,
            state_target: learn::sim::StateTarget::None,
            camera: None,
            attributes: vec![],
            has_information: None,
            copied_empty: vec![],
        },
    ];
    let path = dir.join("predictions.csv");
    write_predictions(&path, &rows).unwrap();
    let text = std::fs::read_to_string(&path).unwrap();
    assert!(text.starts_with("interaction_id,database_id,turn,system,fold,speech_class,"));
    assert!(text.contains("CAMERA_2,price;ISO,0.750000,CAMERA_2:effects\n"), "{text}");
    assert_eq!(read_predictions(&path).unwrap(), rows);
    std::fs::write(&path, text.replace("CAMERA_2:effects", "CAMERA_7:effects")).unwrap();
    let err = read_predictions(&path).unwrap_err().to_string();
    assert!(err.contains("predictions.csv:2: column copied_empty"), "{err}");
    std::fs::remove_dir_all(&dir).unwrap();
}

mod cli {
    use server::cli::predict::{PredictArgs, write as predict_cli};
    use server::cli::train::{TrainArgs, write as train_cli};

    use super::*;

    fn train_args(data: &Path, system: &str, fold: usize, out: &Path) -> TrainArgs {
        TrainArgs {
            data: data.to_owned(),
            system: system.to_owned(),
            fold,
            epochs: Some(2),
            quick: false,
            seed: 0,
            out: out.to_owned(),
            json: true,
        }
    }

    fn predict_args(data: &Path, models: &Path, fold: usize, out: &Path) -> PredictArgs {
        PredictArgs {
            data: data.to_owned(),
            models: models.to_owned(),
            fold,
            out: out.to_owned(),
            json: true,
        }
    }

    #[track_caller]
    fn fails_with(result: anyhow::Result<()>, expect: &str) {
        let err = format!("{:#}", result.unwrap_err());
        assert!(err.contains(expect), "expected {expect:?} in {err:?}");
    }

    /// `train` both systems for two epochs and `predict` the fold; then the bad inputs.
    #[test]
    fn train_and_predict_a_fold_and_refuse_bad_input() {
        let dir = scratch("cli");
        let data = dir.join("data");
        tiny(6).write(&data).unwrap();
        let models = dir.join("models");
        for system in ["proposed", "baseline"] {
            let out = models.join(format!("{system}-fold-1"));
            let mut printed = Vec::new();
            train_cli(&train_args(&data, system, 1, &out), &mut printed).unwrap();
            let config: Value = serde_json::from_slice(&printed).unwrap();
            assert_eq!(config["system"], system);
            assert_eq!(config["fold"]["index"], 1);
            assert_eq!(config["epochs_run"], 2);
            let curve = std::fs::read_to_string(out.join("curve.csv")).unwrap();
            assert_eq!(curve.lines().count(), 3, "{curve}");
            assert!(curve.starts_with("epoch,seconds,train_loss,"));
        }
        // The clustering is kept beside the data for the next run.
        assert!(data.join("speech_clusters_symbols.csv").is_file());
        assert!(data.join("speech_clusters_no_symbols.csv").is_file());

        let csv = dir.join("predictions.csv");
        let mut printed = Vec::new();
        predict_cli(&predict_args(&data, &models, 1, &csv), &mut printed).unwrap();
        let summary: Value = serde_json::from_slice(&printed).unwrap();
        let rows = read_predictions(&csv).unwrap();
        let dataset = Dataset::load(&data).unwrap();
        // Fold 1 of 4 databases tests on database 0 (1 + 4 − 1 mod 4).
        let test_db = &dataset.databases[0].id;
        let turns: usize =
            dataset.interactions.iter().filter(|i| &i.database == test_db).map(|i| i.turns.len()).sum();
        assert_eq!(summary["rows"]["proposed"], turns);
        assert_eq!(summary["rows"]["baseline"], turns);
        assert_eq!(rows.len(), 2 * turns);
        assert!(rows.iter().all(|p| &p.database_id == test_db && p.fold == 1));

        // Bad input: a fold outside 0–3, a model directory missing a file, a database with
        // another attribute set, no model of the fold.
        let bad = dir.join("bad.csv");
        fails_with(
            train_cli(&train_args(&data, "proposed", 4, &dir.join("x")), &mut Vec::new()),
            "fold 4 is outside 0–3 (the data has 4 databases)",
        );
        fails_with(
            predict_cli(&predict_args(&data, &models, 7, &bad), &mut Vec::new()),
            "fold 7 is outside 0–3",
        );
        fails_with(
            predict_cli(&predict_args(&data, &models, 2, &bad), &mut Vec::new()),
            "no model directory of fold 2",
        );
        std::fs::remove_file(models.join("baseline-fold-1/vocabularies.json")).unwrap();
        fails_with(
            predict_cli(&predict_args(&data, &models, 1, &bad), &mut Vec::new()),
            "baseline-fold-1: missing vocabularies.json",
        );
        let db_path = data.join("databases").join(format!("{test_db}.csv"));
        let db_text = std::fs::read_to_string(&db_path).unwrap();
        std::fs::write(&db_path, db_text.replacen("long_exposure", "shutter_speed", 1)).unwrap();
        fails_with(
            predict_cli(&predict_args(&data, &models.join("proposed-fold-1"), 1, &bad), &mut Vec::new()),
            "unknown attribute column \"shutter_speed\"",
        );
        assert!(!bad.exists(), "no predictions file after an error");
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
