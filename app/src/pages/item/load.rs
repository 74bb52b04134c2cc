//! Reading an item for the screen (server only): the stored context, database and truth turned
//! into display text, the outputs in the viewer's own order, and the viewer's own labels —
//! never anyone else's, and never a system name or an output id.

use learn::evalset::{ActionOutput, ContextTurn, Truth};
use learn::shop::{Attribute, Database};
use learn::sim::action::{Location, SpatialFormation, StateTarget};
use sqlx::SqlitePool;

use super::access::{self, Access};
use super::labeling::LabelState;
use super::{ItemView, OutputView, TurnView};
use crate::auth::Viewer;
use crate::error::AppError;

fn stance(location: Location, formation: SpatialFormation, target: StateTarget) -> [String; 3] {
    [location.label().to_owned(), formation.label().to_owned(), target.label().to_owned()]
}

fn turn_view(turn: ContextTurn) -> TurnView {
    let [location, formation, target] =
        stance(turn.location, turn.spatial_formation, turn.state_target);
    TurnView {
        actor: turn.actor.label().to_owned(),
        action: turn.action,
        utterance: turn.utterance,
        location,
        formation,
        target,
    }
}

/// How an output's utterance is shown: one sentence style for every system, so the proposed
/// system's tokenised, lower-case medoids cannot be told apart from generated text by their
/// look (a blinding cue). Tokeniser spacing before punctuation is removed and the first letter
/// capitalised; words are left as they are.
pub fn normalise_utterance(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for word in text.split_whitespace() {
        let glue = matches!(
            word,
            "." | ","
                | "?"
                | "!"
                | ":"
                | ";"
                | "%"
                | ")"
                | "'s"
                | "n't"
                | "'re"
                | "'m"
                | "'ll"
                | "'ve"
                | "'d"
        ) || out.ends_with('(')
            || out.ends_with('$');
        if !out.is_empty() && !glue {
            out.push(' ');
        }
        out.push_str(word);
    }
    let mut chars = out.chars();
    match chars.next() {
        Some(first) => first.to_uppercase().chain(chars).collect(),
        None => out,
    }
}

fn output_view(display: usize, output: ActionOutput) -> OutputView {
    let [location, formation, target] =
        stance(output.location, output.spatial_formation, output.state_target);
    OutputView {
        display,
        utterance: normalise_utterance(&output.utterance),
        location,
        formation,
        target,
    }
}

fn stored<T: serde::de::DeserializeOwned>(json: &str, what: &str) -> Result<T, AppError> {
    serde_json::from_str(json).map_err(|e| AppError::internal(what, e))
}

fn code<T>(parsed: Option<T>, code: &str) -> Result<T, AppError> {
    parsed.ok_or_else(|| AppError::internal("stored output code", code))
}

/// The item at `position` of `study` as `viewer` sees it.
pub async fn item(
    pool: &SqlitePool,
    viewer: &Viewer,
    study: i64,
    position: i64,
) -> Result<ItemView, AppError> {
    let access = access::access(pool, viewer, study).await?;
    let queued = access::queued_item(pool, study, position, access).await?;
    let row = sqlx::query!(
        r#"SELECT i.interaction_id, i.turn, i.subset, i.context_json, i.database_json,
                  i.truth_json, s.name AS study
           FROM items i JOIN studies s ON s.id = i.study_id WHERE i.id = ?"#,
        queued.id
    )
    .fetch_one(pool)
    .await?;
    // A preview is the same for every researcher (viewer 0); evaluators get their own order.
    let order_viewer = if access.labels() { viewer.id } else { 0 };
    let order = access::display_order(pool, &queued, order_viewer).await?;
    let stored_outputs = sqlx::query!(
        r#"SELECT id AS "id!: i64", utterance, location, spatial_formation, state_target
           FROM outputs WHERE item_id = ?"#,
        queued.id
    )
    .fetch_all(pool)
    .await?;
    let own_labels = sqlx::query!(
        r#"SELECT l.output_id, l.label, l.error_category, l.comment,
                  l.revision AS "revision!: i64"
           FROM labels l JOIN outputs o ON o.id = l.output_id
           WHERE o.item_id = ? AND l.evaluator_id = ?"#,
        queued.id,
        viewer.id
    )
    .fetch_all(pool)
    .await?;
    let mut outputs = Vec::with_capacity(order.len());
    let mut labels = Vec::with_capacity(order.len());
    for (i, id) in order.iter().enumerate() {
        let o = stored_outputs
            .iter()
            .find(|o| o.id == *id)
            .ok_or_else(|| AppError::internal("output order", id))?;
        let action = ActionOutput {
            utterance: o.utterance.clone(),
            location: code(Location::from_code(&o.location), &o.location)?,
            spatial_formation: code(
                SpatialFormation::from_code(&o.spatial_formation),
                &o.spatial_formation,
            )?,
            state_target: code(StateTarget::from_code(&o.state_target), &o.state_target)?,
        };
        outputs.push(output_view(i + 1, action));
        labels.push(
            own_labels
                .iter()
                .find(|l| l.output_id == *id && access.labels())
                .map(|l| LabelState {
                    label: Some(l.label.clone()),
                    category: l.error_category.clone(),
                    comment: l.comment.clone(),
                    revision: l.revision,
                })
                .unwrap_or_default(),
        );
    }
    let place = access::queue_place(pool, study, position, access, viewer.id).await?;
    let spent_ms = sqlx::query_scalar!(
        "SELECT duration_ms FROM item_visits WHERE item_id = ? AND evaluator_id = ?",
        queued.id,
        viewer.id
    )
    .fetch_optional(pool)
    .await?
    .unwrap_or(0);

    let context: Vec<ContextTurn> = stored(&row.context_json, "stored context")?;
    let database: Database = stored(&row.database_json, "stored database")?;
    let truth: Truth = stored(&row.truth_json, "stored truth")?;
    let [location, formation, target] =
        stance(truth.output.location, truth.output.spatial_formation, truth.output.state_target);
    Ok(ItemView {
        study_id: study,
        study: row.study,
        position,
        interaction_id: row.interaction_id,
        turn: row.turn,
        subset: row.subset,
        transcript: context.into_iter().map(turn_view).collect(),
        columns: Attribute::ALL.iter().map(|a| a.column().to_owned()).collect(),
        database: database.rows.into_iter().map(|r| r.into_iter().collect()).collect(),
        truth: TurnView {
            actor: "shopkeeper".to_owned(),
            action: truth.action.code().to_owned(),
            utterance: truth.output.utterance,
            location,
            formation,
            target,
        },
        outputs,
        can_label: access != Access::Preview,
        labels,
        categories: super::store::categories(pool, study).await?,
        queue_index: place.index,
        queue_length: place.length,
        queue_done: place.done,
        previous: place.previous,
        next: place.next,
        spent_ms,
        csrf: viewer.csrf.clone(),
    })
}

#[cfg(test)]
mod tests {
    use super::normalise_utterance;

    #[track_caller]
    fn check(raw: &str, shown: &str) {
        assert_eq!(normalise_utterance(raw), shown, "{raw:?}");
    }

    #[test]
    fn utterances_share_one_style() {
        check("this one is $ 500 .", "This one is $500.");
        check("it has 24 megapixels , and it 's light", "It has 24 megapixels, and it's light");
        check("  Hello!  ", "Hello!");
        check("", "");
        check("is n't it ?", "Isn't it?");
    }
}
