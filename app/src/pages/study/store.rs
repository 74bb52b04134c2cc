//! The study page's storage (server only): a study with its evaluators' progress, flags and
//! guidelines, and assigning or taking evaluators off it.

use super::{Assignee, FlagView, StudyView};
use crate::error::AppError;
use crate::pages::item::Access;
use sqlx::SqlitePool;

pub async fn study(pool: &SqlitePool, id: i64, csrf: String) -> Result<StudyView, AppError> {
    let row = sqlx::query!(
        r#"SELECT name, source_format, overlap_fraction, error_categories, instructions,
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id) AS "items!: i64",
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id AND overlap = 1) AS "overlap!: i64"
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
