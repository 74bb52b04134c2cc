//! The live shop's conversions (server only): the page's plain data (`model.rs`) to
//! `learn::converse` and back, each refusal one sentence naming the field.

use learn::converse::{Answer, Conversation, CustomerTurn, LiveTurn};
use learn::evalset::ActionOutput;
use learn::shop::{ATTRIBUTES, Attribute, Database};
use learn::sim::{
    AsrKind, CustomerAction, Location, ShopkeeperAction, SpatialFormation, StateTarget,
};

use super::api::ssr::{DATABASE_LIMIT, converse};
use super::model::*;
use crate::error::AppError;

pub fn bad(e: impl std::fmt::Display) -> AppError {
    AppError::BadRequest(e.to_string())
}

pub fn db_view(db: &Database) -> DbView {
    DbView { id: db.id.clone(), rows: db.rows.iter().map(|r| r.to_vec()).collect() }
}

pub fn database(v: &DbView) -> Result<Database, AppError> {
    let mut rows = Vec::with_capacity(v.rows.len());
    for row in &v.rows {
        let row: [Option<String>; ATTRIBUTES] = row.clone().try_into().map_err(|_| {
            bad(format!("database {}: every camera has {ATTRIBUTES} attributes", v.id))
        })?;
        rows.push(row);
    }
    Ok(Database { id: v.id.clone(), rows })
}

pub fn code<T>(what: &str, code: &str, parse: impl Fn(&str) -> Option<T>) -> Result<T, AppError> {
    parse(code).ok_or_else(|| bad(format!("unknown {what} {code:?}")))
}

pub fn attribute(column: &str) -> Result<Attribute, AppError> {
    code("attribute", column, Attribute::from_column)
}

pub fn output(v: &OutputView) -> Result<ActionOutput, AppError> {
    Ok(ActionOutput {
        utterance: v.utterance.clone(),
        location: code("location", &v.location, Location::from_code)?,
        spatial_formation: code("formation", &v.formation, SpatialFormation::from_code)?,
        state_target: code("state target", &v.target, StateTarget::from_code)?,
    })
}

pub fn output_view(o: &ActionOutput) -> OutputView {
    OutputView {
        utterance: o.utterance.clone(),
        location: o.location.code().to_owned(),
        formation: o.spatial_formation.code().to_owned(),
        target: o.state_target.code().to_owned(),
    }
}

pub fn customer(v: &CustomerView) -> Result<CustomerTurn, AppError> {
    Ok(CustomerTurn {
        action: code("customer action", &v.action, CustomerAction::from_code)?,
        location: code("location", &v.location, Location::from_code)?,
        said: v.said.clone(),
        heard: v.heard.clone(),
        asr: v.asr.as_deref().map(|k| code("ASR kind", k, AsrKind::from_code)).transpose()?,
        topic: v.topic.as_deref().map(attribute).transpose()?,
    })
}

pub fn customer_view(c: &CustomerTurn) -> CustomerView {
    CustomerView {
        action: c.action.code().to_owned(),
        location: c.location.code().to_owned(),
        said: c.said.clone(),
        heard: c.heard.clone(),
        asr: c.asr.map(|k| k.code().to_owned()),
        topic: c.topic.map(|a| a.column().to_owned()),
    }
}

/// The conversation the browser sent, checked.
pub fn conversation(v: &ConversationView) -> Result<Conversation, AppError> {
    if v.databases.len() > DATABASE_LIMIT {
        return Err(bad(format!(
            "a conversation holds at most {DATABASE_LIMIT} versions of the database; start a new one"
        )));
    }
    let databases = v.databases.iter().map(database).collect::<Result<_, _>>()?;
    let mut turns = Vec::with_capacity(v.turns.len());
    for t in &v.turns {
        turns.push(LiveTurn {
            customer: customer(&t.customer)?,
            database: t.database,
            shopkeeper: output(&t.shopkeeper)?,
            followed: t.followed.clone(),
        });
    }
    let conversation = Conversation { seed: v.seed, databases, turns };
    conversation.check().map_err(converse)?;
    Ok(conversation)
}

/// What a system is, beside its answer: the paper's description and its overall rate in the
/// paper's Table 4 (its human evaluator), so a visitor reads the answers against the claim.
pub fn about(system: &str) -> String {
    use learn::nets::System;
    let what = match system.parse::<System>() {
        Ok(System::Proposed) => "addresses the database and copies its facts into the answer",
        Ok(System::Baseline) => "the same network without the database mechanisms",
        Ok(System::Coreqa) => "the authors' COREQA: word by word, copying from the facts",
        Ok(System::CoreqaRetrieve) => "He et al.'s COREQA trained with teacher forcing",
        Err(_) => return String::new(),
    };
    match learn::reproduce::report::PAPER_TABLE_4.iter().find(|p| p.0 == system) {
        Some((_, overall, ..)) => format!("{what} · paper: {overall:.0} % correct"),
        None => format!("{what} · an extension, not in the paper"),
    }
}

pub fn answer_view(a: &Answer) -> AnswerView {
    let addressing = a.addressing.as_ref();
    AnswerView {
        system: a.system.clone(),
        about: about(&a.system),
        output: output_view(&a.output),
        template: a.template.clone(),
        cluster: a.speech_cluster,
        cameras: addressing.map(|x| x.cameras.to_vec()).unwrap_or_default(),
        attributes: addressing.map(|x| x.attributes.to_vec()).unwrap_or_default(),
        has_information: addressing.map(|x| x.has_information),
        addressed: addressing
            .map(|x| {
                let mut ranked: Vec<(Attribute, f32)> =
                    Attribute::ALL.iter().map(|&a| (a, x.attributes[a.index()])).collect();
                ranked.sort_by(|a, b| b.1.total_cmp(&a.1));
                let top: Vec<String> =
                    ranked.iter().take(3).map(|(a, v)| format!("{} {v:.2}", a.column())).collect();
                top.join(", ")
            })
            .unwrap_or_default(),
        copied_empty: a
            .copied_empty
            .iter()
            .map(|c| {
                format!("{}:{}", learn::sim::action::camera_code(c.camera), c.attribute.column())
            })
            .collect(),
    }
}

pub fn truth_view(s: &learn::sim::record::Step<ShopkeeperAction>) -> TruthView {
    TruthView {
        action: s.action.label().to_lowercase(),
        output: OutputView {
            utterance: s.utterance.clone(),
            location: s.location.code().to_owned(),
            formation: s.formation.code().to_owned(),
            target: s.target.code().to_owned(),
        },
    }
}

#[cfg(test)]
mod tests {
    #[test]
    fn every_system_says_what_it_is_and_where_the_paper_put_it() {
        let check = |system: &str, ends: &str| {
            let about = super::about(system);
            assert!(about.ends_with(ends), "{system}: {about}");
        };
        check("proposed", "paper: 90 % correct");
        check("baseline", "paper: 53 % correct");
        check("coreqa", "paper: 37 % correct");
        check("coreqa-retrieve", "an extension, not in the paper");
        assert_eq!(super::about("another"), "");
    }
}
