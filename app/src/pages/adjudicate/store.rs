//! The adjudication view's storage (server only): reading an item with every output's system,
//! the evaluators' labels and the item's flags, and storing a researcher's decision.

use std::collections::BTreeMap;

use super::{AdjudicationView, RatingView, UnitView};
use crate::auth::Viewer;
use crate::error::AppError;
use crate::pages::item::normalise_utterance;

pub struct Decision {
    pub label: String,
    pub category: Option<String>,
    pub comment: String,
}

struct StoredItem {
    id: i64,
    overlap: i64,
}

struct StoredOutput {
    id: i64,
    system: String,
    utterance: String,
    location: String,
    spatial_formation: String,
    state_target: String,
    judge_label: Option<String>,
    judge_category: Option<String>,
    decision: Option<String>,
    decided_category: Option<String>,
    decided_comment: Option<String>,
}

struct StoredRating {
    output_id: i64,
    name: String,
    role: String,
    label: String,
    error_category: Option<String>,
    comment: String,
}

pub async fn view(
    pool: &crate::store::Db,
    viewer: &Viewer,
    study: i64,
    position: i64,
) -> Result<AdjudicationView, AppError> {
    let item = crate::pages::item::load_item(pool, viewer, study, position).await?;
    let stored = crate::sql!(
        pool,
        one as StoredItem,
        r#"SELECT id AS "id!: i64", overlap AS "overlap!: i64" FROM items
           WHERE study_id = $1 AND position = $2"#,
        study,
        position
    )?;
    let item_id = stored.id;
    let outputs = crate::sql!(
        pool,
        all as StoredOutput,
        r#"SELECT o.id AS "id!: i64", o.system, o.utterance, o.location, o.spatial_formation,
                  o.state_target, o.judge_label, o.judge_category,
                  a.label AS "decision?: String", a.error_category AS decided_category,
                  a.comment AS "decided_comment?: String"
           FROM outputs o LEFT JOIN adjudications a ON a.output_id = o.id
           WHERE o.item_id = $1"#,
        item_id
    )?;
    let ratings = crate::sql!(
        pool,
        all as StoredRating,
        r#"SELECT l.output_id, u.name, COALESCE(s.role, '') AS "role!: String", l.label,
                  l.error_category, l.comment
           FROM labels l JOIN outputs o ON o.id = l.output_id
           JOIN users u ON u.id = l.evaluator_id
           LEFT JOIN assignments s ON s.user_id = u.id AND s.study_id = $1
           WHERE o.item_id = $2
           ORDER BY s.role IS NULL, s.role, u.name"#,
        study,
        item_id
    )?;
    let mut by_output: BTreeMap<i64, Vec<RatingView>> = BTreeMap::new();
    for r in ratings {
        by_output.entry(r.output_id).or_default().push(RatingView {
            evaluator: r.name,
            role: r.role,
            label: r.label,
            category: r.error_category,
            comment: r.comment,
        });
    }
    let systems = learn::stats::analysis::order_systems(outputs.iter().map(|o| o.system.as_str()));
    let mut units: Vec<UnitView> = outputs
        .into_iter()
        .map(|o| UnitView {
            judge: o.judge_label.map(|l| match o.judge_category {
                Some(c) => format!("{l} ({})", c.replace('_', " ")),
                None => l,
            }),
            ratings: by_output.remove(&o.id).unwrap_or_default(),
            decision: o
                .decision
                .map(|l| (l, o.decided_category, o.decided_comment.unwrap_or_default())),
            utterance: normalise_utterance(&o.utterance),
            stance: format!("{} · {} · {}", o.location, o.spatial_formation, o.state_target)
                .replace('_', " ")
                .to_lowercase(),
            system: o.system,
        })
        .collect();
    units.sort_by_key(|u| systems.iter().position(|s| s == &u.system));
    let disagreeing = disagreeing_positions(pool, study).await?;
    let flags = crate::sql!(
        pool,
        all,
        "SELECT u.name, f.note FROM item_flags f JOIN users u ON u.id = f.evaluator_id
         WHERE f.item_id = $1 ORDER BY u.name",
        item_id
        => |f| (f.name, f.note)
    )?;
    Ok(AdjudicationView {
        flags,
        study_id: study,
        study: item.study,
        position,
        interaction_id: item.interaction_id,
        turn: item.turn,
        subset: item.subset,
        overlap: stored.overlap == 1,
        transcript: item.transcript,
        columns: item.columns,
        database: item.database,
        asked: item.asked,
        truth: item.truth,
        units,
        categories: item.categories,
        next_disagreement: disagreeing.iter().copied().find(|&p| p > position),
        previous_disagreement: disagreeing.iter().copied().rev().find(|&p| p < position),
        csrf: viewer.csrf.clone(),
    })
}

/// Positions of the items with a unit two evaluators labelled differently.
async fn disagreeing_positions(pool: &crate::store::Db, study: i64) -> Result<Vec<i64>, AppError> {
    Ok(crate::sql!(
        pool,
        all,
        r#"SELECT DISTINCT i.position AS "position!: i64"
           FROM items i JOIN outputs o ON o.item_id = i.id JOIN labels l ON l.output_id = o.id
           WHERE i.study_id = $1
           GROUP BY o.id, i.position HAVING COUNT(DISTINCT l.label) > 1
           ORDER BY i.position"#,
        study
    )?)
}

pub async fn decide(
    pool: &crate::store::Db,
    researcher: i64,
    study: i64,
    position: i64,
    system: &str,
    decision: Decision,
) -> Result<(), AppError> {
    let output = crate::sql!(
        pool,
        optional,
        r#"SELECT o.id AS "id!: i64" FROM outputs o JOIN items i ON i.id = o.item_id
           WHERE i.study_id = $1 AND i.position = $2 AND o.system = $3"#,
        study,
        position,
        system
    )?
    .ok_or(AppError::NotFound)?;
    if decision.label == "clear" {
        crate::sql!(pool, execute, "DELETE FROM adjudications WHERE output_id = $1", output)?;
        return Ok(());
    }
    // A decision is a complete label: incorrect names its category.
    if decision.label == "incorrect" && decision.category.is_none() {
        return Err(AppError::BadRequest("an incorrect decision needs its error category".into()));
    }
    let categories = crate::pages::item::categories(pool, study).await?;
    crate::pages::item::check_verdict(
        &decision.label,
        decision.category.as_ref(),
        &decision.comment,
        &categories,
    )?;
    crate::sql!(
        pool,
        execute,
        [
            r#"INSERT INTO adjudications (output_id, researcher_id, label, error_category, comment)
         VALUES ($1, $2, $3, $4, $5)
         ON CONFLICT (output_id) DO UPDATE SET researcher_id = excluded.researcher_id,
           label = excluded.label, error_category = excluded.error_category,
           comment = excluded.comment,"#,
            {
                sqlite: r#"
           updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"#,
                postgres: r#"
           updated_at = shopkeeper_now()"#,
            },
        ],
        output,
        researcher,
        decision.label,
        decision.category,
        decision.comment,
    )?;
    Ok(())
}
