//! Why the proposed system's information answers fail (issue 18): each incorrect verdict on a
//! provides-information turn traced to the network output that produced it. The proposed
//! system's prediction rows carry the speech cluster's medoid (`template`), the arg-max camera
//! index and the copied cells, so the trace needs no model: which of the speech head, the
//! camera index, the has-information path, the medoid itself (a value the preprocessing left
//! literal) or the judge's reading of a right copy is where the answer went wrong.
//!
//! The causes, first match wins (the judge's rule and category, then the prediction row):
//! - `not_sure_for_filled_cell`: "I don't have that information" where the database holds it.
//! - `other_action`: not an information act at all (moves, greets, stays silent, repeats words).
//! - `repeats_a_feature`: an introduction of a feature already presented.
//! - `cluster_about_another_attribute`: the medoid's symbols (or its words, when it has none)
//!   are about another attribute than the one asked.
//! - `literal_value_in_medoid`: the medoid has no symbol yet states a value — a value some
//!   training camera had, said whatever the database now holds (the kinds (b), (c)).
//! - `camera_index`: the symbol is the asked attribute's, the camera index another camera.
//! - `copied_empty_cell`: right camera and attribute, but the cell is empty (the turn called
//!   for NOT SURE, or the speech head picked a symbol the database cannot fill).
//! - `right_cell_judged_wrong`: right camera, right attribute, a filled cell — the copy is the
//!   database's value and the verdict comes from the medoid's other words or from the judge's
//!   reading (the kind (a)); the examples show which.

use std::collections::{BTreeMap, HashMap};

use serde::{Deserialize, Serialize};

use crate::evalset::{EvalItem, EvalSet, Subset};
use crate::judge::camera_of_conversation;
use crate::nets::System;
use crate::nets::decode::symbols;
use crate::sim::action::Actor;
use crate::stats::Verdict;
use crate::train::Prediction;

/// Examples kept per cause.
const EXAMPLES: usize = 3;

/// The causes in the order they are tested.
pub const CAUSES: [&str; 8] = [
    "not_sure_for_filled_cell",
    "other_action",
    "repeats_a_feature",
    "cluster_about_another_attribute",
    "literal_value_in_medoid",
    "camera_index",
    "copied_empty_cell",
    "right_cell_judged_wrong",
];

/// One cause's share of a system's information errors.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CauseCount {
    pub cause: String,
    pub count: u64,
    /// The judge's categories of these errors.
    pub categories: BTreeMap<String, u64>,
    /// Of these, the turns whose attribute index (above 0.5) missed every asked attribute.
    pub attribute_index_missed: u64,
    /// Of these, the turns whose customer utterance has speech-recognition errors.
    #[serde(default)]
    pub customer_asr_noise: u64,
    pub examples: Vec<CauseExample>,
}

/// One traced error, for reading.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CauseExample {
    pub interaction_id: String,
    pub turn: u32,
    pub database_id: String,
    pub customer: String,
    pub template: String,
    pub utterance: String,
    pub camera: Option<usize>,
    pub camera_of_conversation: Option<usize>,
    pub asked: Vec<String>,
    pub category: String,
}

/// The traced information errors of one system.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct InformationErrors {
    pub system: String,
    /// Provides-information turns with a verdict of this system, and of those, the turns
    /// whose customer utterance has speech-recognition errors (the base rate of `ASR`).
    #[serde(default)]
    pub turns: u64,
    #[serde(default)]
    pub turns_asr_noise: u64,
    /// Incorrect verdicts on provides-information turns.
    pub incorrect: u64,
    pub causes: Vec<CauseCount>,
}

/// The cause of one incorrect information verdict.
fn cause(item: &EvalItem, rule: &str, category: &str, p: &Prediction) -> usize {
    let index = |name: &str| CAUSES.iter().position(|c| *c == name).expect("a listed cause");
    match rule {
        "not_sure" => return index("not_sure_for_filled_cell"),
        "information" => {}
        _ => return index("other_action"),
    }
    if category == "repeated_utterance" {
        return index("repeats_a_feature");
    }
    let asked = &item.truth.attributes;
    let symbols = symbols(&p.template);
    if symbols.is_empty() {
        return if category == "wrong_attribute" {
            index("cluster_about_another_attribute")
        } else {
            index("literal_value_in_medoid")
        };
    }
    if !asked.is_empty() && !symbols.iter().any(|a| asked.contains(a)) {
        return index("cluster_about_another_attribute");
    }
    let conversation = camera_of_conversation(item);
    if p.camera.is_some() && p.camera != conversation {
        return index("camera_index");
    }
    // The row's copy step ran on this item's database: its empty copies are the cells'.
    if !p.copied_empty.is_empty() || category == "copied_from_empty_database_cell" {
        return index("copied_empty_cell");
    }
    index("right_cell_judged_wrong")
}

/// Traces the incorrect information verdicts of every system whose predictions carry a
/// template and a camera index (the proposed system) in the judged `set`.
pub fn information_errors(set: &EvalSet, predictions: &[&Prediction]) -> Vec<InformationErrors> {
    let by_turn: HashMap<(String, u32), &Prediction> = predictions
        .iter()
        .filter(|p| p.system == System::Proposed)
        .map(|p| ((p.interaction_id.to_string(), p.turn as u32 + 1), *p))
        .collect();
    let system = System::Proposed.name().to_owned();
    let mut causes: Vec<CauseCount> = CAUSES
        .iter()
        .map(|c| CauseCount {
            cause: (*c).to_owned(),
            count: 0,
            categories: BTreeMap::new(),
            attribute_index_missed: 0,
            customer_asr_noise: 0,
            examples: Vec::new(),
        })
        .collect();
    let (mut incorrect, mut turns, mut turns_asr_noise) = (0, 0, 0);
    for item in set.items.iter().filter(|i| i.subset == Subset::ProvidesInformation) {
        let Some(output) = item.outputs.iter().find(|o| o.system == system) else { continue };
        let customer = item.context.iter().rev().find(|t| t.actor == Actor::Customer);
        let noisy = customer.and_then(|t| t.asr_noise) == Some(true);
        if output.judgement.as_ref().is_some_and(|j| j.verdict.judged().is_some()) {
            turns += 1;
            turns_asr_noise += u64::from(noisy);
        }
        let Some(j) = output.judgement.as_ref().filter(|j| j.verdict == Verdict::Incorrect) else {
            continue;
        };
        let key = (item.interaction_id.clone(), item.turn);
        let Some(p) = by_turn.get(&key) else { continue };
        incorrect += 1;
        let category = j.category.clone().unwrap_or_default();
        let row = &mut causes[cause(item, &j.rule, &category, p)];
        row.count += 1;
        *row.categories.entry(category.clone()).or_default() += 1;
        let asked = &item.truth.attributes;
        row.attribute_index_missed +=
            u64::from(!asked.is_empty() && !p.attributes.iter().any(|a| asked.contains(a)));
        row.customer_asr_noise += u64::from(noisy);
        if row.examples.len() < EXAMPLES {
            let customer = customer.map(|t| t.utterance.clone()).unwrap_or_default();
            row.examples.push(CauseExample {
                interaction_id: item.interaction_id.clone(),
                turn: item.turn,
                database_id: item.database_id.clone(),
                customer,
                template: p.template.clone(),
                utterance: p.utterance.clone(),
                camera: p.camera,
                camera_of_conversation: camera_of_conversation(item),
                asked: asked.iter().map(|a| a.column().to_owned()).collect(),
                category,
            });
        }
    }
    if incorrect == 0 {
        return Vec::new();
    }
    vec![InformationErrors { system, turns, turns_asr_noise, incorrect, causes }]
}

/// The report's section: causes with counts, categories and examples.
pub fn markdown(md: &mut String, errors: &[InformationErrors]) {
    use std::fmt::Write as _;
    for e in errors {
        let _ = writeln!(md, "\n## Why {}'s information answers fail\n", e.system);
        let _ = writeln!(
            md,
            "Its {} incorrect verdicts on {} judged provides-information turns ({} of them, {:.0} %, \
             with speech-recognition errors in the customer's utterance), each traced to the output \
             that produced it (`learn::reproduce::causes`; first cause that applies). \
             \"attribute index missed\": of these, the turns whose attribute index (above 0.5) \
             held none of the asked attributes; \"ASR\": the turns whose customer utterance has \
             speech-recognition errors.\n",
            e.incorrect,
            e.turns,
            e.turns_asr_noise,
            100.0 * e.turns_asr_noise as f64 / e.turns.max(1) as f64
        );
        let noisy_wrong: u64 = e.causes.iter().map(|c| c.customer_asr_noise).sum();
        let rate = |wrong: u64, turns: u64| {
            if turns == 0 {
                "-".to_owned()
            } else {
                format!("{:.1} %", 100.0 * (turns - wrong.min(turns)) as f64 / turns as f64)
            }
        };
        let _ = writeln!(
            md,
            "Correct on provides-information turns whose customer utterance was recognised \
             correctly: {}; with speech-recognition errors: {} (the paper's test set: 20 % of \
             customer utterances with ASR errors, §5.6).\n",
            rate(e.incorrect - noisy_wrong, e.turns - e.turns_asr_noise),
            rate(noisy_wrong, e.turns_asr_noise),
        );
        let _ = writeln!(
            md,
            "| cause | errors | share | judge's categories | attribute index missed | ASR |"
        );
        let _ = writeln!(md, "|---|---:|---:|---|---:|---:|");
        for c in e.causes.iter().filter(|c| c.count > 0) {
            let categories: Vec<String> =
                c.categories.iter().map(|(k, n)| format!("{k} {n}")).collect();
            let _ = writeln!(
                md,
                "| {} | {} | {:.0} % | {} | {} | {} |",
                c.cause,
                c.count,
                100.0 * c.count as f64 / e.incorrect.max(1) as f64,
                categories.join(", "),
                c.attribute_index_missed,
                c.customer_asr_noise
            );
        }
        let _ = writeln!(md, "\nExamples (customer's last utterance → medoid → output):\n");
        for c in e.causes.iter().filter(|c| c.count > 0) {
            for x in &c.examples {
                let camera =
                    |c: Option<usize>| c.map_or("-".to_owned(), |c| format!("CAMERA_{}", c + 1));
                let _ = writeln!(
                    md,
                    "- **{}** ({}, {} turn {}; asked {}; camera index {} / of conversation {}): \
                     \"{}\" → `{}` → \"{}\"",
                    c.cause,
                    x.category,
                    x.database_id,
                    x.turn,
                    x.asked.join(", "),
                    camera(x.camera),
                    camera(x.camera_of_conversation),
                    x.customer,
                    x.template,
                    x.utterance
                );
            }
        }
    }
}

#[cfg(test)]
mod tests {
    use std::path::Path;

    use super::*;
    use crate::evalset::{ActionOutput, ContextTurn, Truth};
    use crate::nets::decode::fill_symbols;
    use crate::shop::Attribute;
    use crate::shop::Database;
    use crate::sim::action::{Location, ShopkeeperAction, SpatialFormation, StateTarget};

    const DB: &str = "camera_ID,camera_name,camera_type,color,weight,preset_modes,effects,price,resolution,optical_zoom,settings,autofocus_points,sensor_size,ISO,long_exposure\n\
        CAMERA_1,Sony Alpha 5100,mirrorless camera,black,283 grams,,,$350,24.3 megapixels,,manual and automatic settings,179 autofocus points,APS-C CMOS sensor,100 to 25600 ISO,up to 30 seconds\n\
        CAMERA_2,Canon G7,compact digital camera,black,304 grams,,12 effects,$700,20 megapixels,4.2x optical zoom,manual and automatic settings,31 autofocus points,1 inch CMOS sensor,125 to 12800 ISO,up to 30 seconds\n\
        CAMERA_3,Nikon Z6,mirrorless camera,black,675 grams,,,$1800,24.5 megapixels,,manual and automatic settings,273 autofocus points,full frame CMOS sensor,100 to 51200 ISO,up to 900 seconds\n";

    fn set() -> EvalSet {
        let mut db = Database::from_csv_str(DB, Path::new("causes-test.csv")).unwrap();
        db.id = "db".to_owned();
        let output = |u: &str| ActionOutput {
            utterance: u.to_owned(),
            location: Location::Camera1,
            spatial_formation: SpatialFormation::PresentObject,
            state_target: StateTarget::Camera1,
        };
        let item = EvalItem {
            interaction_id: "7".to_owned(),
            turn: 3,
            database_id: "db".to_owned(),
            fold: Some(0),
            subset: Subset::ProvidesInformation,
            context: vec![ContextTurn {
                actor: Actor::Customer,
                action: "C_QUESTION_ABOUT_FEATURE".to_owned(),
                utterance: "how much is it".to_owned(),
                location: Location::Camera1,
                spatial_formation: SpatialFormation::PresentObject,
                state_target: StateTarget::Camera1,
                asr_noise: Some(false),
            }],
            truth: Truth {
                action: ShopkeeperAction::AnswersQuestionAboutFeature,
                output: output("it costs $350"),
                camera: Some(0),
                attributes: vec![Attribute::Price],
                database_has_info: Some(true),
            },
            outputs: Vec::new(),
        };
        EvalSet { items: vec![item], databases: vec![db] }
    }

    /// A proposed prediction row as `train::predict` writes it: the template filled from
    /// camera `camera` of the test database.
    fn prediction(template: &str, camera: usize) -> Prediction {
        let filled = fill_symbols(template, camera, &set().databases[0]);
        Prediction {
            interaction_id: 7,
            database_id: "db".to_owned(),
            turn: 2,
            system: System::Proposed,
            fold: 0,
            speech_class: 1,
            speech_cluster: Some(1),
            utterance: filled.text,
            template: template.to_owned(),
            location: Location::Camera1,
            spatial_formation: SpatialFormation::PresentObject,
            state_target: StateTarget::Camera1,
            camera: Some(camera),
            attributes: vec![Attribute::Price],
            has_information: Some(0.9),
            copied_empty: filled.copied_empty,
        }
    }

    /// The cause an incorrect verdict (rule, category) of `template` at `camera` is traced to.
    #[track_caller]
    fn check(rule: &str, category: &str, template: &str, camera: usize, expect: &str) {
        let set = set();
        let p = prediction(template, camera);
        let got = CAUSES[cause(&set.items[0], rule, category, &p)];
        assert_eq!(got, expect, "{rule} {category} {template:?} at camera {camera}");
    }

    #[test]
    fn each_error_is_traced_to_its_cause() {
        check(
            "not_sure",
            "incorrect_information",
            "sorry i don't know",
            0,
            "not_sure_for_filled_cell",
        );
        check("moves_elsewhere", "other", "it costs <price>", 0, "other_action");
        check("information", "repeated_utterance", "it weighs <weight>", 0, "repeats_a_feature");
        check(
            "information",
            "wrong_attribute",
            "it weighs <weight>",
            0,
            "cluster_about_another_attribute",
        );
        check(
            "information",
            "wrong_attribute",
            "it weighs 300 grams",
            0,
            "cluster_about_another_attribute",
        );
        check(
            "information",
            "incorrect_information",
            "it costs $500",
            0,
            "literal_value_in_medoid",
        );
        check("information", "incorrect_information", "it costs <price>", 2, "camera_index");
        check(
            "information",
            "incorrect_information",
            "it costs <price>",
            0,
            "right_cell_judged_wrong",
        );
        // Camera 1 has no effects: the symbol cannot be filled.
        let set = set();
        let mut p = prediction("it has <effects> and costs <price>", 0);
        p.attributes = vec![Attribute::Effects];
        let got = CAUSES[cause(&set.items[0], "information", "incorrect_information", &p)];
        assert_eq!(got, "copied_empty_cell");
    }

    #[test]
    fn the_counts_cover_every_incorrect_information_verdict() {
        let mut set = set();
        let output = set.items[0].truth.output.clone();
        set.items[0].outputs.push(crate::evalset::SystemOutput {
            system: "proposed".to_owned(),
            output,
            judgement: Some(crate::evalset::Judgement {
                verdict: Verdict::Incorrect,
                category: Some("incorrect_information".to_owned()),
                rule: "information".to_owned(),
            }),
        });
        let p = prediction("it costs <price>", 2);
        let errors = information_errors(&set, &[&p]);
        assert_eq!(errors.len(), 1);
        let e = &errors[0];
        assert_eq!((e.turns, e.incorrect, e.turns_asr_noise), (1, 1, 0));
        let camera = e.causes.iter().find(|c| c.cause == "camera_index").unwrap();
        assert_eq!((camera.count, camera.examples.len()), (1, 1));
        assert_eq!(camera.examples[0].customer, "how much is it");
        assert_eq!(e.causes.iter().map(|c| c.count).sum::<u64>(), 1);
    }
}
