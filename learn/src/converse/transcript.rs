//! Keeping a live conversation: its transcript (every turn's customer action, the database in
//! the shop then, every system's answer and the simulator's) as an evaluation set — the JSON
//! that `shopkeeper import --format json` and the workbench's import take, so hand-made hard
//! cases become a study through the same code path as any other — or as CSV, one row per
//! turn and system.

use serde::{Deserialize, Serialize};

use super::{Answer, Conversation, CustomerTurn, SIMULATOR};
use crate::evalset::{ActionOutput, ContextTurn, EvalItem, EvalSet, Subset, SystemOutput, Truth};
use crate::sim::record::Step;
use crate::sim::{Actor, AsrKind, ShopkeeperAction};

/// One turn of a transcript: what the customer did, the database then (an index into the
/// conversation's databases), every system's answer, the simulator's, and which was followed.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TranscriptTurn {
    pub customer: CustomerTurn,
    pub database: usize,
    pub answers: Vec<Answer>,
    pub truth: Step<ShopkeeperAction>,
    pub followed: String,
}

fn customer_row(c: &CustomerTurn, stance: &ActionOutput) -> ContextTurn {
    ContextTurn {
        actor: Actor::Customer,
        action: c.action.code().to_owned(),
        utterance: c.heard.clone(),
        location: c.location,
        spatial_formation: stance.spatial_formation,
        state_target: stance.state_target,
        asr_noise: c.asr.map(|k| k != AsrKind::Correct),
    }
}

fn shopkeeper_row(s: &ActionOutput) -> ContextTurn {
    ContextTurn {
        actor: Actor::Shopkeeper,
        // A live answer has no ground-truth action code; the transcript shows its words.
        action: String::new(),
        utterance: s.utterance.clone(),
        location: s.location,
        spatial_formation: s.spatial_formation,
        state_target: s.state_target,
        asr_noise: None,
    }
}

/// The transcript as an evaluation set: one item per turn, its context the conversation up to
/// that customer turn, its outputs the trained systems' answers, its truth the simulator's.
pub fn to_eval_set(
    conversation: &Conversation,
    transcript: &[TranscriptTurn],
    interaction_id: &str,
    fold: Option<u32>,
) -> EvalSet {
    let mut items = Vec::with_capacity(transcript.len());
    let mut context: Vec<ContextTurn> = Vec::new();
    let none = ActionOutput {
        utterance: String::new(),
        location: crate::sim::Location::ServiceCounter,
        spatial_formation: crate::sim::SpatialFormation::None,
        state_target: crate::sim::StateTarget::None,
    };
    let mut stance = none.clone();
    for (k, t) in transcript.iter().enumerate() {
        context.push(customer_row(&t.customer, &stance));
        let s = &t.truth;
        let truth = Truth {
            action: s.action,
            output: ActionOutput {
                utterance: s.utterance.clone(),
                location: s.location,
                spatial_formation: s.formation,
                state_target: s.target,
            },
            camera: s.camera,
            attributes: s.attributes.clone(),
            database_has_info: s.has_information,
        };
        let outputs = t
            .answers
            .iter()
            .filter(|a| a.system != SIMULATOR)
            .map(|a| SystemOutput {
                system: a.system.clone(),
                output: a.output.clone(),
                judgement: None,
            })
            .collect();
        items.push(EvalItem {
            interaction_id: interaction_id.to_owned(),
            turn: k as u32 + 1,
            database_id: conversation.databases[t.database].id.clone(),
            fold,
            subset: Subset::of(s.action),
            context: context.clone(),
            truth,
            outputs,
        });
        let followed = conversation.turns.get(k).map_or(none.clone(), |l| l.shopkeeper.clone());
        context.push(shopkeeper_row(&followed));
        stance = followed;
    }
    let used: Vec<usize> = {
        let mut used: Vec<usize> = transcript.iter().map(|t| t.database).collect();
        used.sort_unstable();
        used.dedup();
        used
    };
    EvalSet {
        items,
        databases: used.into_iter().map(|d| conversation.databases[d].clone()).collect(),
    }
}

/// The CSV columns of [`to_csv`].
pub const CSV_COLUMNS: [&str; 15] = [
    "turn",
    "customer_action",
    "customer_location",
    "customer_said",
    "customer_heard",
    "asr",
    "database_id",
    "system",
    "followed",
    "utterance",
    "location",
    "spatial_formation",
    "state_target",
    "template",
    "database_csv",
];

/// The transcript as CSV: one row per turn and answering system (the simulator's answer
/// included, as `simulator`), each row with the database in the shop then, in its own CSV form.
pub fn to_csv(conversation: &Conversation, transcript: &[TranscriptTurn]) -> String {
    let mut writer =
        csv::WriterBuilder::new().terminator(csv::Terminator::Any(b'\n')).from_writer(Vec::new());
    writer.write_record(CSV_COLUMNS).expect("writing to memory cannot fail");
    for (k, t) in transcript.iter().enumerate() {
        let db = &conversation.databases[t.database];
        let c = &t.customer;
        let simulator = Answer {
            system: SIMULATOR.to_owned(),
            output: ActionOutput {
                utterance: t.truth.utterance.clone(),
                location: t.truth.location,
                spatial_formation: t.truth.formation,
                state_target: t.truth.target,
            },
            template: String::new(),
            speech_cluster: None,
            addressing: None,
            copied_empty: Vec::new(),
        };
        for a in t.answers.iter().chain([&simulator]) {
            let o = &a.output;
            writer
                .write_record([
                    (k + 1).to_string(),
                    c.action.code().to_owned(),
                    c.location.code().to_owned(),
                    c.said.clone(),
                    c.heard.clone(),
                    c.asr.map(|k| k.code().to_owned()).unwrap_or_default(),
                    db.id.clone(),
                    a.system.clone(),
                    (a.system == t.followed).to_string(),
                    o.utterance.clone(),
                    o.location.code().to_owned(),
                    o.spatial_formation.code().to_owned(),
                    o.state_target.code().to_owned(),
                    a.template.clone(),
                    db.to_csv_string(),
                ])
                .expect("writing to memory cannot fail");
        }
    }
    String::from_utf8(writer.into_inner().expect("in memory")).expect("CSV of UTF-8 strings")
}
