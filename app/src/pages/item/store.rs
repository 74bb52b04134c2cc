//! Storing labels (server only): checks who is asking and what they send, maps the on-screen
//! position to the stored output, and writes idempotently — a repeated client id is answered
//! from the stored row, an update only lands when its revision is newer than the stored label
//! and than the tombstone an undo leaves, and a change that loses is told so with what is kept.

use super::access::{self, LabelingTarget};
use super::labeling::{LabelState, SaveAnswer};
use crate::auth::{Viewer, ssr as auth};
use crate::error::AppError;
use crate::state::AppState;

/// The longest comment stored.
pub const MAX_COMMENT: usize = 2000;
/// Times on item above a day are clipped (a tab left open overnight).
pub const MAX_DURATION_MS: i64 = 24 * 3600 * 1000;

/// A label change as the browser sends it.
pub struct Change {
    pub client_id: String,
    pub revision: i64,
    pub label: String,
    pub category: Option<String>,
    pub comment: String,
    pub duration_ms: i64,
}

/// The signed-in evaluator assigned to `study`, after the CSRF check; with the item in their
/// queue, its outputs in their order and the study's error categories.
async fn labeler(
    csrf: &str,
    study: i64,
    position: i64,
) -> Result<(AppState, Viewer, LabelingTarget), AppError> {
    let state = leptos::prelude::expect_context::<AppState>();
    let session = auth::session_hash().ok_or(AppError::Unauthorized)?;
    let (viewer, target) =
        access::evaluator_target(&state.pool, &session, csrf, study, position).await?;
    Ok((state, viewer, target))
}

fn validate(change: &Change, categories: &[String]) -> Result<(), AppError> {
    if change.client_id.is_empty() || change.client_id.len() > 64 {
        return Err(AppError::BadRequest(
            "a label change needs a client id of 1–64 characters".into(),
        ));
    }
    if change.revision < 1 {
        return Err(AppError::BadRequest(format!("revision {} is not positive", change.revision)));
    }
    check_verdict(&change.label, change.category.as_ref(), &change.comment, categories)
}

/// What every stored verdict must be — an evaluator's label or a researcher's decision: a
/// known label, a comment of at most [`MAX_COMMENT`] characters, and an error category only
/// with "incorrect", one of the study's.
pub fn check_verdict(
    label: &str,
    category: Option<&String>,
    comment: &str,
    categories: &[String],
) -> Result<(), AppError> {
    if !super::labeling::LABELS.iter().any(|(code, _, _)| *code == label) {
        return Err(AppError::BadRequest(format!("unknown label {label:?}")));
    }
    if comment.chars().count() > MAX_COMMENT {
        return Err(AppError::BadRequest(format!(
            "a comment may have at most {MAX_COMMENT} characters"
        )));
    }
    match category {
        Some(_) if label != "incorrect" => {
            Err(AppError::BadRequest("an error category goes only with an incorrect label".into()))
        }
        Some(category) if !categories.contains(category) => Err(AppError::BadRequest(format!(
            "{category:?} is not an error category of this study"
        ))),
        _ => Ok(()),
    }
}

/// The study's error categories.
pub async fn categories(pool: &crate::store::Db, study: i64) -> Result<Vec<String>, AppError> {
    let json = crate::sql!(pool, one, "SELECT error_categories FROM studies WHERE id = $1", study)?;
    serde_json::from_str(&json).map_err(|e| AppError::internal("stored error categories", e))
}

/// Stores a label change in one statement on the writer connection: the upsert, which answers
/// with the stored revision when it lands (a trigger carries its time into the item's visit,
/// migration 3). It lands only when its revision is newer than both the stored label's and the
/// tombstone a clear left (migration 4). When it does not land, a read says why: the same
/// client id stored it already (a retry: [`SaveAnswer::Stored`]) or another change holds this
/// revision or a newer one ([`SaveAnswer::Conflict`], with what is kept). A client id already
/// used for another label is refused by its uniqueness constraint.
pub async fn save(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    change: Change,
) -> Result<SaveAnswer, AppError> {
    let (state, viewer, target) = labeler(&csrf, study, position).await?;
    validate(&change, &target.categories)?;
    let output = target.output_at(display)?;
    let display = display as i64;
    let duration = change.duration_ms.clamp(0, MAX_DURATION_MS);
    let landed = crate::sql!(
        &state.writer,
        optional,
        {
            sqlite: r#"INSERT INTO labels (client_id, output_id, evaluator_id, display_position, label,
                               error_category, comment, duration_ms, revision)
           SELECT $1, $2, $3, $4, $5, $6, $7, $8, $9
           WHERE $9 > COALESCE((SELECT t.revision FROM label_tombstones t
                                WHERE t.output_id = $2 AND t.evaluator_id = $3), 0)
           ON CONFLICT (output_id, evaluator_id) DO UPDATE SET
               client_id = excluded.client_id, display_position = excluded.display_position,
               label = excluded.label, error_category = excluded.error_category,
               comment = excluded.comment, duration_ms = excluded.duration_ms,
               revision = excluded.revision,
               updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
           WHERE excluded.revision > labels.revision
           RETURNING revision AS "revision!: i64""#,
            // Time on item in the same statement (PostgreSQL migration 3 says why): the
            // visit grows only when the label landed.
            postgres: r#"WITH saved AS (
             INSERT INTO labels (client_id, output_id, evaluator_id, display_position, label,
                                 error_category, comment, duration_ms, revision)
             SELECT $1, $2, $3, $4, $5, $6, $7, $8, $9
             WHERE $9 > COALESCE((SELECT t.revision FROM label_tombstones t
                                  WHERE t.output_id = $2 AND t.evaluator_id = $3), 0)
             ON CONFLICT (output_id, evaluator_id) DO UPDATE SET
                 client_id = excluded.client_id, display_position = excluded.display_position,
                 label = excluded.label, error_category = excluded.error_category,
                 comment = excluded.comment, duration_ms = excluded.duration_ms,
                 revision = excluded.revision,
                 updated_at = shopkeeper_now()
             WHERE excluded.revision > labels.revision
             RETURNING revision),
           visit AS (
             INSERT INTO item_visits (item_id, evaluator_id, duration_ms)
             SELECT o.item_id, $3, $8 FROM outputs o
             WHERE o.id = $2 AND EXISTS (SELECT 1 FROM saved)
             ON CONFLICT (item_id, evaluator_id) DO UPDATE SET
                 duration_ms = GREATEST(item_visits.duration_ms, excluded.duration_ms),
                 updated_at = shopkeeper_now())
           SELECT revision AS "revision!: i64" FROM saved"#,
        },
        change.client_id,
        output,
        viewer.id,
        display,
        change.label,
        change.category,
        change.comment,
        duration,
        change.revision,
    )
    .map_err(|e| match &e {
        sqlx::Error::Database(db) if db.is_unique_violation() => {
            AppError::BadRequest("this client id belongs to another label".into())
        }
        _ => AppError::from(e),
    })?;
    if let Some(revision) = landed {
        return Ok(SaveAnswer::Stored(revision));
    }
    let (kept, client) = stored(&state.writer, output, viewer.id).await?;
    if client.as_deref() == Some(change.client_id.as_str()) {
        // A retry of a change the server already has.
        Ok(SaveAnswer::Stored(kept.revision))
    } else {
        Ok(SaveAnswer::Conflict(kept))
    }
}

struct StoredLabel {
    revision: i64,
    client_id: String,
    label: String,
    error_category: Option<String>,
    comment: String,
}

/// The label the server keeps for (output, evaluator) — unlabelled with the tombstone's
/// revision after a clear — and the client id that stored it.
async fn stored(
    writer: &crate::store::Db,
    output: i64,
    evaluator: i64,
) -> Result<(LabelState, Option<String>), AppError> {
    let row = crate::sql!(
        writer,
        optional as StoredLabel,
        r#"SELECT revision AS "revision!: i64", client_id, label, error_category, comment
           FROM labels WHERE output_id = $1 AND evaluator_id = $2"#,
        output,
        evaluator
    )?;
    if let Some(row) = row {
        let state = LabelState {
            label: Some(row.label),
            category: row.error_category,
            comment: row.comment,
            revision: row.revision,
        };
        return Ok((state, Some(row.client_id)));
    }
    let tombstone = crate::sql!(
        writer,
        optional,
        r#"SELECT revision AS "revision!: i64" FROM label_tombstones
           WHERE output_id = $1 AND evaluator_id = $2"#,
        output,
        evaluator
    )?;
    Ok((LabelState { revision: tombstone.unwrap_or(0), ..LabelState::default() }, None))
}

/// Undoes a label back to "unlabelled" at `revision`, leaving a tombstone with that revision
/// so that no older save can bring the label back. In one transaction on the writer: a label
/// with this revision or a newer one (another tab's) is kept and answered as a conflict.
pub async fn clear(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    revision: i64,
) -> Result<SaveAnswer, AppError> {
    let (state, viewer, target) = labeler(&csrf, study, position).await?;
    if revision < 1 {
        return Err(AppError::BadRequest(format!("revision {revision} is not positive")));
    }
    let output = target.output_at(display)?;
    let mut tx = state.writer.begin_label().await?;
    // PostgreSQL: the label's lock, which every insert of this label takes in its trigger
    // (`labels_respect_tombstones`), so no save can slip between this delete and the
    // tombstone. SQLite's writer is one connection: nothing can.
    crate::sql!(
        &mut tx,
        one,
        {
            sqlite: r#"SELECT CAST($1 AS INTEGER) + CAST($2 AS INTEGER) AS "locked!: i64""#,
            postgres: r#"SELECT shopkeeper_lock_label($1, $2) AS "locked!: i64""#,
        },
        output,
        viewer.id,
    )?;
    crate::sql!(
        &mut tx,
        execute,
        "DELETE FROM labels WHERE output_id = $1 AND evaluator_id = $2 AND revision < $3",
        output,
        viewer.id,
        revision
    )?;
    let newer = crate::sql!(
        &mut tx,
        one,
        r#"SELECT COUNT(*) AS "count!: i64" FROM labels WHERE output_id = $1 AND evaluator_id = $2"#,
        output,
        viewer.id
    )?;
    if newer == 0 {
        crate::sql!(
            &mut tx,
            execute,
            "INSERT INTO label_tombstones (output_id, evaluator_id, revision) VALUES ($1, $2, $3)
             ON CONFLICT (output_id, evaluator_id) DO UPDATE SET revision = excluded.revision
             WHERE excluded.revision > label_tombstones.revision",
            output,
            viewer.id,
            revision
        )?;
    }
    tx.commit().await?;
    let (kept, _) = stored(&state.writer, output, viewer.id).await?;
    match kept.label {
        // Unlabelled is what this clear asked for, whichever revision holds it.
        None => Ok(SaveAnswer::Stored(kept.revision)),
        Some(_) => Ok(SaveAnswer::Conflict(kept)),
    }
}

pub async fn record_time(
    csrf: String,
    study: i64,
    position: i64,
    duration_ms: i64,
) -> Result<(), AppError> {
    let (state, viewer, target) = labeler(&csrf, study, position).await?;
    upsert_time(&state.writer, target.item.id, viewer.id, duration_ms.clamp(0, MAX_DURATION_MS))
        .await
}

/// Time on item only grows: a late or repeated report never lowers it.
async fn upsert_time(
    writer: &crate::store::Db,
    item: i64,
    evaluator: i64,
    duration_ms: i64,
) -> Result<(), AppError> {
    crate::sql!(
        writer,
        execute,
        [
            r#"INSERT INTO item_visits (item_id, evaluator_id, duration_ms) VALUES ($1, $2, $3)
         ON CONFLICT (item_id, evaluator_id) DO UPDATE SET"#,
            {
                sqlite: r#"
             duration_ms = MAX(item_visits.duration_ms, excluded.duration_ms),
             updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"#,
                postgres: r#"
             duration_ms = GREATEST(item_visits.duration_ms, excluded.duration_ms),
             updated_at = shopkeeper_now()"#,
            },
        ],
        item,
        evaluator,
        duration_ms,
    )?;
    Ok(())
}
