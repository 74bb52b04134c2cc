//! The study page's storage (server only): a study with its evaluators' progress, flags and
//! guidelines, and assigning or taking evaluators off it.

use super::{Assignee, FlagView, StudyView};
use crate::error::AppError;
use crate::pages::item::Access;
use sqlx::SqlitePool;

pub async fn study(pool: &SqlitePool, id: i64, csrf: String) -> Result<StudyView, AppError> {
    let row = sqlx::query!(
        r#"SELECT name, source_format, overlap_fraction, error_categories, instructions,
                  archived_at IS NOT NULL AS "archived!: bool",
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id) AS "items!: i64",
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id AND overlap = 1) AS "overlap!: i64",
                  EXISTS (SELECT 1 FROM labels l JOIN outputs o ON o.id = l.output_id
                          JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id)
                    OR EXISTS (SELECT 1 FROM adjudications a JOIN outputs o ON o.id = a.output_id
                          JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id)
                    AS "labelled!: bool"
           FROM studies s WHERE id = ?"#,
        id
    )
    .fetch_optional(pool)
    .await?
    .ok_or(AppError::NotFound)?;
    let systems = sqlx::query_scalar!(
        "SELECT DISTINCT o.system FROM outputs o JOIN items i ON i.id = o.item_id
         WHERE i.study_id = ? ORDER BY o.system",
        id
    )
    .fetch_all(pool)
    .await?;
    let people = sqlx::query!(
        r#"SELECT u.id AS "id!: i64", u.name, a.role FROM assignments a
           JOIN users u ON u.id = a.user_id WHERE a.study_id = ? ORDER BY a.role, u.name"#,
        id
    )
    .fetch_all(pool)
    .await?;
    let mut assignees = Vec::with_capacity(people.len());
    for p in people {
        let access = if p.role == "primary" { Access::Primary } else { Access::Second };
        let assigned = if access == Access::Second { row.overlap } else { row.items };
        let labelled = crate::pages::item::done_items(pool, id, access, p.id).await?;
        let mut times = sqlx::query_scalar!(
            "SELECT v.duration_ms FROM item_visits v JOIN items i ON i.id = v.item_id
             WHERE i.study_id = ? AND v.evaluator_id = ? AND v.duration_ms > 0",
            id,
            p.id
        )
        .fetch_all(pool)
        .await?;
        times.sort_unstable();
        let median_seconds = (!times.is_empty()).then(|| {
            let n = times.len();
            let mid = if n % 2 == 1 {
                times[n / 2] as f64
            } else {
                (times[n / 2 - 1] + times[n / 2]) as f64 / 2.0
            };
            mid / 1000.0
        });
        assignees.push(Assignee { name: p.name, role: p.role, assigned, labelled, median_seconds });
    }
    let unassigned = sqlx::query_scalar!(
        "SELECT name FROM users WHERE role = 'evaluator'
           AND id NOT IN (SELECT user_id FROM assignments WHERE study_id = ?) ORDER BY name",
        id
    )
    .fetch_all(pool)
    .await?;
    let evaluators =
        sqlx::query_scalar!("SELECT name FROM users WHERE role = 'evaluator' ORDER BY name")
            .fetch_all(pool)
            .await?;
    let flags = sqlx::query_as!(
        FlagView,
        r#"SELECT i.position, u.name AS evaluator, f.note, f.updated_at
           FROM item_flags f JOIN items i ON i.id = f.item_id
           JOIN users u ON u.id = f.evaluator_id
           WHERE i.study_id = ? ORDER BY f.updated_at DESC, i.position"#,
        id
    )
    .fetch_all(pool)
    .await?;
    let custom_instructions = row.instructions.is_some();
    let instructions =
        row.instructions.unwrap_or_else(|| learn::evalset::PAPER_GUIDELINES.to_owned());
    Ok(StudyView {
        id,
        flags,
        instructions_html: crate::markdown::to_html(&instructions),
        archived: row.archived,
        labelled: row.labelled,
        instructions,
        custom_instructions,
        name: row.name,
        source_format: row.source_format,
        items: row.items,
        overlap: row.overlap,
        overlap_fraction: row.overlap_fraction,
        systems,
        categories: serde_json::from_str(&row.error_categories)
            .map_err(|e| AppError::internal("stored categories", e))?,
        assignees,
        unassigned,
        evaluators,
        csrf,
    })
}

pub async fn assign(pool: &SqlitePool, study: i64, name: &str, role: &str) -> Result<(), AppError> {
    if !matches!(role, "primary" | "second") {
        return Err(AppError::BadRequest(format!(
            "unknown assignment {role:?} (primary or second)"
        )));
    }
    let mut tx = pool.begin_with("BEGIN IMMEDIATE").await?;
    let exists = sqlx::query_scalar!("SELECT COUNT(*) FROM studies WHERE id = ?", study)
        .fetch_one(&mut *tx)
        .await?;
    if exists == 0 {
        return Err(AppError::NotFound);
    }
    let user = sqlx::query_scalar!(
        r#"SELECT id AS "id!: i64" FROM users WHERE name = ? AND role = 'evaluator'"#,
        name
    )
    .fetch_optional(&mut *tx)
    .await?
    .ok_or_else(|| AppError::BadRequest(format!("there is no evaluator named {name:?}")))?;
    if role == "primary" {
        // One primary per study: the one before becomes a second evaluator.
        sqlx::query!(
            "UPDATE assignments SET role = 'second'
             WHERE study_id = ? AND role = 'primary' AND user_id != ?",
            study,
            user
        )
        .execute(&mut *tx)
        .await?;
    }
    sqlx::query!(
        "INSERT INTO assignments (study_id, user_id, role) VALUES (?, ?, ?)
         ON CONFLICT (study_id, user_id) DO UPDATE SET role = excluded.role",
        study,
        user,
        role
    )
    .execute(&mut *tx)
    .await?;
    tx.commit().await?;
    Ok(())
}

pub async fn unassign(pool: &SqlitePool, study: i64, name: &str) -> Result<(), AppError> {
    let removed = sqlx::query!(
        "DELETE FROM assignments WHERE study_id = ?
           AND user_id = (SELECT id FROM users WHERE name = ?)",
        study,
        name
    )
    .execute(pool)
    .await?;
    if removed.rows_affected() == 0 {
        return Err(AppError::BadRequest(format!("{name:?} is not assigned to this study")));
    }
    Ok(())
}

pub async fn archive(pool: &SqlitePool, study: i64, archived: bool) -> Result<(), AppError> {
    let changed = sqlx::query!(
        "UPDATE studies SET archived_at = CASE WHEN ?2
           THEN COALESCE(archived_at, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')) END WHERE id = ?1",
        study,
        archived
    )
    .execute(pool)
    .await?;
    if changed.rows_affected() == 0 {
        return Err(AppError::NotFound);
    }
    Ok(())
}

/// Deletes the study (items, outputs, labels, flags, adjudications go with it) if `confirm` is
/// its name and every label and decision is in an export made after it last changed.
pub async fn delete(pool: &SqlitePool, study: i64, confirm: &str) -> Result<(), AppError> {
    let mut tx = pool.begin_with("BEGIN IMMEDIATE").await?;
    let row = sqlx::query!(
        r#"SELECT s.name, s.labels_exported_at,
                  (SELECT MAX(l.updated_at) FROM labels l JOIN outputs o ON o.id = l.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id) AS "labelled: String",
                  (SELECT MAX(a.updated_at) FROM adjudications a JOIN outputs o ON o.id = a.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id) AS "decided: String"
           FROM studies s WHERE s.id = ?"#,
        study
    )
    .fetch_optional(&mut *tx)
    .await?
    .ok_or(AppError::NotFound)?;
    if confirm != row.name {
        return Err(AppError::BadRequest(format!(
            "type the study's name, {:?}, to delete it",
            row.name
        )));
    }
    let last_change = row.labelled.max(row.decided);
    if let Some(changed) = last_change
        && row.labels_exported_at.as_deref().is_none_or(|exported| exported < changed.as_str())
    {
        return Err(AppError::BadRequest(
            "the study has labels that are in no export yet: download labels.csv first".into(),
        ));
    }
    sqlx::query!("DELETE FROM studies WHERE id = ?", study).execute(&mut *tx).await?;
    tx.commit().await?;
    Ok(())
}
