//! The study page's storage (server only): a study with its evaluators' progress, flags and
//! guidelines, and assigning or taking evaluators off it.

use super::{Assignee, FlagView, StudyView};
use crate::error::AppError;
use crate::pages::item::Access;

struct StudyRow {
    name: String,
    source_format: String,
    overlap_fraction: f64,
    error_categories: String,
    instructions: Option<String>,
    archived: bool,
    items: i64,
    overlap: i64,
    labelled: bool,
}

struct Person {
    id: i64,
    name: String,
    role: String,
}

pub async fn study(pool: &crate::store::Db, id: i64, csrf: String) -> Result<StudyView, AppError> {
    let row = crate::sql!(pool, optional as StudyRow, r#"SELECT name, source_format, overlap_fraction, error_categories, instructions,
                  archived_at IS NOT NULL AS "archived!: bool",
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id) AS "items!: i64",
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id AND overlap = 1) AS "overlap!: i64",
                  EXISTS (SELECT 1 FROM labels l JOIN outputs o ON o.id = l.output_id
                          JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id)
                    OR EXISTS (SELECT 1 FROM adjudications a JOIN outputs o ON o.id = a.output_id
                          JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id)
                    AS "labelled!: bool"
           FROM studies s WHERE id = $1"#,
        id)?
    .ok_or(AppError::NotFound)?;
    let systems = crate::sql!(
        pool,
        all,
        "SELECT DISTINCT o.system FROM outputs o JOIN items i ON i.id = o.item_id
         WHERE i.study_id = $1 ORDER BY o.system",
        id
    )?;
    let people = crate::sql!(
        pool,
        all as Person,
        r#"SELECT u.id AS "id!: i64", u.name, a.role FROM assignments a
           JOIN users u ON u.id = a.user_id WHERE a.study_id = $1 ORDER BY a.role, u.name"#,
        id
    )?;
    let mut assignees = Vec::with_capacity(people.len());
    for p in people {
        let access = if p.role == "primary" { Access::Primary } else { Access::Second };
        let assigned = if access == Access::Second { row.overlap } else { row.items };
        let labelled = crate::pages::item::done_items(pool, id, access, p.id).await?;
        let mut times = crate::sql!(
            pool,
            all,
            "SELECT v.duration_ms FROM item_visits v JOIN items i ON i.id = v.item_id
             WHERE i.study_id = $1 AND v.evaluator_id = $2 AND v.duration_ms > 0",
            id,
            p.id
        )?;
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
    let unassigned = crate::sql!(
        pool,
        all,
        "SELECT name FROM users WHERE role = 'evaluator'
           AND id NOT IN (SELECT user_id FROM assignments WHERE study_id = $1) ORDER BY name",
        id
    )?;
    let evaluators =
        crate::sql!(pool, all, "SELECT name FROM users WHERE role = 'evaluator' ORDER BY name")?;
    let flags = crate::sql!(
        pool,
        all as FlagView,
        r#"SELECT i.position, u.name AS evaluator, f.note, f.updated_at
           FROM item_flags f JOIN items i ON i.id = f.item_id
           JOIN users u ON u.id = f.evaluator_id
           WHERE i.study_id = $1 ORDER BY f.updated_at DESC, i.position"#,
        id
    )?;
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

pub async fn assign(
    pool: &crate::store::Db,
    study: i64,
    name: &str,
    role: &str,
) -> Result<(), AppError> {
    if !matches!(role, "primary" | "second") {
        return Err(AppError::BadRequest(format!(
            "unknown assignment {role:?} (primary or second)"
        )));
    }
    let mut tx = pool.begin().await?;
    let exists = crate::sql!(
        &mut tx,
        one,
        r#"SELECT COUNT(*) AS "count!: i64" FROM studies WHERE id = $1"#,
        study
    )?;
    if exists == 0 {
        return Err(AppError::NotFound);
    }
    let user = crate::sql!(
        &mut tx,
        optional,
        r#"SELECT id AS "id!: i64" FROM users WHERE name = $1 AND role = 'evaluator'"#,
        name
    )?
    .ok_or_else(|| AppError::BadRequest(format!("there is no evaluator named {name:?}")))?;
    if role == "primary" {
        // One primary per study: the one before becomes a second evaluator.
        crate::sql!(
            &mut tx,
            execute,
            "UPDATE assignments SET role = 'second'
             WHERE study_id = $1 AND role = 'primary' AND user_id != $2",
            study,
            user
        )?;
    }
    crate::sql!(
        &mut tx,
        execute,
        "INSERT INTO assignments (study_id, user_id, role) VALUES ($1, $2, $3)
         ON CONFLICT (study_id, user_id) DO UPDATE SET role = excluded.role",
        study,
        user,
        role
    )?;
    tx.commit().await?;
    Ok(())
}

pub async fn unassign(pool: &crate::store::Db, study: i64, name: &str) -> Result<(), AppError> {
    let removed = crate::sql!(
        pool,
        execute,
        "DELETE FROM assignments WHERE study_id = $1
           AND user_id = (SELECT id FROM users WHERE name = $2)",
        study,
        name
    )?;
    if removed == 0 {
        return Err(AppError::BadRequest(format!("{name:?} is not assigned to this study")));
    }
    Ok(())
}

pub async fn archive(pool: &crate::store::Db, study: i64, archived: bool) -> Result<(), AppError> {
    let changed = crate::sql!(
        pool,
        execute,
        {
            sqlite: "UPDATE studies SET archived_at = CASE WHEN $2
           THEN COALESCE(archived_at, strftime('%Y-%m-%dT%H:%M:%fZ', 'now')) END WHERE id = $1",
            postgres: "UPDATE studies SET archived_at = CASE WHEN $2
           THEN COALESCE(archived_at, shopkeeper_now()) END WHERE id = $1",
        },
        study,
        archived,
    )?;
    if changed == 0 {
        return Err(AppError::NotFound);
    }
    Ok(())
}

struct DeleteRow {
    name: String,
    labels_exported_at: Option<String>,
    labelled: Option<String>,
    decided: Option<String>,
}

/// Deletes the study (items, outputs, labels, flags, adjudications go with it) if `confirm` is
/// its name and every label and decision is in an export made after it last changed.
pub async fn delete(pool: &crate::store::Db, study: i64, confirm: &str) -> Result<(), AppError> {
    let mut tx = pool.begin().await?;
    let row = crate::sql!(&mut tx, optional as DeleteRow, r#"SELECT s.name, s.labels_exported_at,
                  (SELECT MAX(l.updated_at) FROM labels l JOIN outputs o ON o.id = l.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id) AS "labelled?: String",
                  (SELECT MAX(a.updated_at) FROM adjudications a JOIN outputs o ON o.id = a.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id) AS "decided?: String"
           FROM studies s WHERE s.id = $1"#,
        study)?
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
    crate::sql!(&mut tx, execute, "DELETE FROM studies WHERE id = $1", study)?;
    tx.commit().await?;
    Ok(())
}
