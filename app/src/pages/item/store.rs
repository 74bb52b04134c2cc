//! Storing labels (server only): checks who is asking and what they send, maps the on-screen
//! position to the stored output, and writes idempotently — a repeated client id is answered
//! from the stored row, and an update only lands when its revision is newer.

use sqlx::SqlitePool;

use super::access::{self, LabelingTarget};
use crate::auth::{Role, Viewer, ssr as auth};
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
    let viewer = auth::require(Some(Role::Evaluator)).await?;
    auth::check_csrf(&viewer, csrf)?;
    let target = access::labeling_target(&state.pool, &viewer, study, position).await?;
    Ok((state, viewer, target))
}

fn validate(change: &Change, categories: &[String]) -> Result<(), AppError> {
    if !super::labeling::LABELS.iter().any(|(code, _, _)| *code == change.label) {
        return Err(AppError::BadRequest(format!("unknown label {:?}", change.label)));
    }
    if change.client_id.is_empty() || change.client_id.len() > 64 {
        return Err(AppError::BadRequest(
            "a label change needs a client id of 1–64 characters".into(),
        ));
    }
    if change.revision < 1 {
        return Err(AppError::BadRequest(format!("revision {} is not positive", change.revision)));
    }
    if change.comment.chars().count() > MAX_COMMENT {
        return Err(AppError::BadRequest(format!(
            "a comment may have at most {MAX_COMMENT} characters"
        )));
    }
    match &change.category {
        Some(_) if change.label != "incorrect" => {
            Err(AppError::BadRequest("an error category goes only with an incorrect label".into()))
        }
        Some(category) if !categories.contains(category) => Err(AppError::BadRequest(format!(
            "{category:?} is not an error category of this study"
        ))),
        _ => Ok(()),
    }
}

/// The study's error categories.
pub async fn categories(pool: &SqlitePool, study: i64) -> Result<Vec<String>, AppError> {
    let json = sqlx::query_scalar!("SELECT error_categories FROM studies WHERE id = ?", study)
        .fetch_one(pool)
        .await?;
    serde_json::from_str(&json).map_err(|e| AppError::internal("stored error categories", e))
}

/// Stores a label change in one statement on the writer connection: the upsert, which answers
/// with the stored revision when it lands (a trigger carries its time into the item's visit,
/// migration 3); when it was a retry or an outdated revision, a read answers with what is
/// stored. A client id already used for another label is refused by its uniqueness constraint.
pub async fn save(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    change: Change,
) -> Result<i64, AppError> {
    let (state, viewer, target) = labeler(&csrf, study, position).await?;
    validate(&change, &target.categories)?;
    let output = target.output_at(display)?;
    let display = display as i64;
    let duration = change.duration_ms.clamp(0, MAX_DURATION_MS);
    let landed = sqlx::query_scalar!(
        r#"INSERT INTO labels (client_id, output_id, evaluator_id, display_position, label,
                               error_category, comment, duration_ms, revision)
           VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)
           ON CONFLICT (output_id, evaluator_id) DO UPDATE SET
               client_id = excluded.client_id, display_position = excluded.display_position,
               label = excluded.label, error_category = excluded.error_category,
               comment = excluded.comment, duration_ms = excluded.duration_ms,
               revision = excluded.revision,
               updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
           WHERE excluded.revision > labels.revision
           RETURNING revision AS "revision!: i64""#,
        change.client_id,
        output,
        viewer.id,
        display,
        change.label,
        change.category,
        change.comment,
        duration,
        change.revision
    )
    .fetch_optional(&state.writer)
    .await
    .map_err(|e| match &e {
        sqlx::Error::Database(db) if db.is_unique_violation() => {
            AppError::BadRequest("this client id belongs to another label".into())
        }
        _ => AppError::from(e),
    })?;
    if let Some(revision) = landed {
        return Ok(revision);
    }
    // A retry of a change the server already has, or one overtaken by a newer revision:
    // answer with what is stored.
    Ok(sqlx::query_scalar!(
        r#"SELECT revision AS "revision!: i64" FROM labels WHERE output_id = ? AND evaluator_id = ?"#,
        output,
        viewer.id
    )
    .fetch_one(&state.pool)
    .await?)
}

pub async fn clear(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    revision: i64,
) -> Result<(), AppError> {
    let (state, viewer, target) = labeler(&csrf, study, position).await?;
    let output = target.output_at(display)?;
    sqlx::query!(
        "DELETE FROM labels WHERE output_id = ? AND evaluator_id = ? AND revision < ?",
        output,
        viewer.id,
        revision
    )
    .execute(&state.writer)
    .await?;
    Ok(())
}

pub async fn record_time(
    csrf: String,
    study: i64,
    position: i64,
    duration_ms: i64,
) -> Result<(), AppError> {
    let (state, viewer, target) = labeler(&csrf, study, position).await?;
    let mut conn = state.writer.acquire().await?;
    upsert_time(&mut conn, target.item.id, viewer.id, duration_ms.clamp(0, MAX_DURATION_MS)).await
}

/// Time on item only grows: a late or repeated report never lowers it.
async fn upsert_time(
    conn: &mut sqlx::SqliteConnection,
    item: i64,
    evaluator: i64,
    duration_ms: i64,
) -> Result<(), AppError> {
    sqlx::query!(
        "INSERT INTO item_visits (item_id, evaluator_id, duration_ms) VALUES (?, ?, ?)
         ON CONFLICT (item_id, evaluator_id) DO UPDATE SET
             duration_ms = MAX(item_visits.duration_ms, excluded.duration_ms),
             updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
        item,
        evaluator,
        duration_ms
    )
    .execute(&mut *conn)
    .await?;
    Ok(())
}
