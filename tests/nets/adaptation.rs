//! The paper's claim (§4.3.3): the proposed system copies database contents at prediction
//! time, so its speech follows a changed database without retraining; the baseline's cannot.

use candle_core::Device;
use learn::nets::{System, fill_symbols};
use learn::shop::{Attribute, Cell, Database};
use learn::sim::Interaction;
use learn::train::predict;

use super::{scratch, tiny, train};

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
    let test: Vec<&Interaction> =
        dataset.interactions.iter().filter(|i| i.database == test_db).collect();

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
        assert_eq!(
            (&b.template, b.camera, b.speech_class),
            (&a.template, a.camera, a.speech_class)
        );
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
    assert!(
        after.iter().all(|p| !p.utterance.contains("$2,222") && !p.utterance.contains("Zorki"))
    );
    assert!(after.iter().all(|p| p.camera.is_none() && p.has_information.is_none()));
}
