//! Storing labels (server only): checks who is asking and what they send, maps the on-screen
//! position to the stored output, and writes idempotently — a repeated client id is answered
//! from the stored row, and an update only lands when its revision is newer.

use sqlx::SqlitePool;

use super::access::{self, QueuedItem};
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
/// queue and the study's error categories.
async fn labeler(
    csrf: &str,
    study: i64,
    position: i64,
) -> Result<(AppState, Viewer, QueuedItem, Vec<String>), AppError> {
    let state = leptos::prelude::expect_context::<AppState>();
    let viewer = auth::require(Some(Role::Evaluator)).await?;
    auth::check_csrf(&viewer, csrf)?;
    let (item, categories) = access::labeling_target(&state.pool, &viewer, study, position).await?;
    Ok((state, viewer, item, categories))
}

async fn output_at(
    pool: &SqlitePool,
    item: &QueuedItem,
    viewer: &Viewer,
    display: usize,
) -> Result<i64, AppError> {
    let order = access::display_order(pool, item, viewer.id).await?;
    display
        .checked_sub(1)
        .and_then(|i| order.get(i).copied())
        .ok_or_else(|| AppError::BadRequest(format!("there is no output {display} on this item")))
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

pub async fn save(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    change: Change,
) -> Result<i64, AppError> {
    let (state, viewer, item, categories) = labeler(&csrf, study, position).await?;
    validate(&change, &categories)?;
    let output = output_at(&state.pool, &item, &viewer, display).await?;
    let display = display as i64;
    let duration = change.duration_ms.clamp(0, MAX_DURATION_MS);
    let mut tx = state.writer.begin_with("BEGIN IMMEDIATE").await?;
    let seen = sqlx::query!(
        r#"SELECT output_id, evaluator_id, revision AS "revision!: i64" FROM labels
           WHERE client_id = ?"#,
        change.client_id
    )
    .fetch_optional(&mut *tx)
    .await?;
    if let Some(seen) = seen {
        // A retry of a change the server already has: answer, write nothing.
        return if seen.output_id == output && seen.evaluator_id == viewer.id {
            Ok(seen.revision)
        } else {
            Err(AppError::BadRequest("this client id belongs to another label".into()))
        };
    }
    sqlx::query!(
        "INSERT INTO labels (client_id, output_id, evaluator_id, display_position, label,
                             error_category, comment, duration_ms, revision)
         VALUES (?, ?, ?, ?, ?, ?, ?, ?, ?)
         ON CONFLICT (output_id, evaluator_id) DO UPDATE SET
             client_id = excluded.client_id, display_position = excluded.display_position,
             label = excluded.label, error_category = excluded.error_category,
             comment = excluded.comment, duration_ms = excluded.duration_ms,
             revision = excluded.revision,
             updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE excluded.revision > labels.revision",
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
    .execute(&mut *tx)
    .await?;
    upsert_time(&mut tx, item.id, viewer.id, duration).await?;
    let stored = sqlx::query_scalar!(
        r#"SELECT revision AS "revision!: i64" FROM labels WHERE output_id = ? AND evaluator_id = ?"#,
        output,
        viewer.id
    )
    .fetch_one(&mut *tx)
    .await?;
    tx.commit().await?;
    Ok(stored)
}

pub async fn clear(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    revision: i64,
) -> Result<(), AppError> {
    let (state, viewer, item, _) = labeler(&csrf, study, position).await?;
    let output = output_at(&state.pool, &item, &viewer, display).await?;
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
    let (state, viewer, item, _) = labeler(&csrf, study, position).await?;
    let mut conn = state.writer.acquire().await?;
    upsert_time(&mut conn, item.id, viewer.id, duration_ms.clamp(0, MAX_DURATION_MS)).await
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
