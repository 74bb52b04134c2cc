//! One study for researchers: its size and overlap subset, who labels it (primary and second
//! evaluators) with their progress and median time per item, and assigning evaluators.

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::use_params_map;
use serde::{Deserialize, Serialize};

use super::login::{FormError, error_text};
use crate::error::{AppError, ErrorTemplate};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Assignee {
    pub name: String,
    pub role: String,
    pub assigned: i64,
    pub labelled: i64,
    /// Median time on item over the items they finished, in seconds.
    pub median_seconds: Option<f64>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudyView {
    pub id: i64,
    pub name: String,
    pub source_format: String,
    pub items: i64,
    pub overlap: i64,
    pub overlap_fraction: f64,
    pub systems: Vec<String>,
    pub categories: Vec<String>,
    pub assignees: Vec<Assignee>,
    /// Evaluator accounts not yet assigned to this study.
    pub unassigned: Vec<String>,
    /// Every evaluator account (the assignment form changes assigned ones' roles too).
    #[serde(default)]
    pub evaluators: Vec<String>,
    /// Items evaluators flagged for the researcher, newest first.
    #[serde(default)]
    pub flags: Vec<FlagView>,
    /// The guidelines evaluators see (Markdown), whether they are the study's own (else the
    /// paper's), and as the evaluators' screen renders them.
    #[serde(default)]
    pub instructions: String,
    #[serde(default)]
    pub custom_instructions: bool,
    #[serde(default)]
    pub instructions_html: String,
    pub csrf: String,
}

/// An evaluator's flag on an item, as the study page lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct FlagView {
    pub position: i64,
    pub evaluator: String,
    pub note: String,
    pub updated_at: String,
}

#[server(endpoint = "study")]
pub async fn get_study(study: i64) -> Result<StudyView, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    ssr::study(&state.pool, study, viewer.csrf).await
}

#[server(endpoint = "assign")]
pub async fn assign(
    csrf: String,
    study: i64,
    evaluator: String,
    role: String,
) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    ssr::assign(&state.pool, study, evaluator.trim(), &role).await
}

/// The longest guidelines a study may have (characters).
pub const MAX_INSTRUCTIONS: usize = 20_000;

/// Sets the study's guidelines (Markdown); empty text goes back to the paper's.
#[server(endpoint = "set_instructions")]
pub async fn set_instructions(
    csrf: String,
    study: i64,
    instructions: String,
) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    if instructions.chars().count() > MAX_INSTRUCTIONS {
        return Err(AppError::BadRequest(format!(
            "guidelines may have at most {MAX_INSTRUCTIONS} characters"
        )));
    }
    if instructions.chars().any(|c| c.is_control() && !matches!(c, '\n' | '\r' | '\t')) {
        return Err(AppError::BadRequest("guidelines may not contain control characters".into()));
    }
    let text = instructions.trim();
    let stored = (!text.is_empty()).then_some(text);
    let changed = sqlx::query!("UPDATE studies SET instructions = ? WHERE id = ?", stored, study)
        .execute(&state.pool)
        .await?;
    if changed.rows_affected() == 0 {
        return Err(AppError::NotFound);
    }
    Ok(())
}

/// Takes an evaluator off a study: they no longer see or label it; their labels stay theirs
/// (in the results and exports under their name).
#[server(endpoint = "unassign")]
pub async fn unassign(csrf: String, study: i64, evaluator: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    ssr::unassign(&state.pool, study, evaluator.trim()).await
}

/// Assigns the evaluator `name` to `study` as `primary` or `second` (also `shopkeeper user
/// assign`). A new primary takes the place of the old one, who becomes a second evaluator
/// (their labels stay theirs); assigning an assigned evaluator changes their role.
#[cfg(feature = "ssr")]
pub async fn assign_evaluator(
    pool: &sqlx::SqlitePool,
    study: i64,
    name: &str,
    role: &str,
) -> Result<(), AppError> {
    ssr::assign(pool, study, name, role).await
}

#[cfg(feature = "ssr")]
mod ssr {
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
            assignees.push(Assignee {
                name: p.name,
                role: p.role,
                assigned,
                labelled,
                median_seconds,
            });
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

    pub async fn assign(
        pool: &SqlitePool,
        study: i64,
        name: &str,
        role: &str,
    ) -> Result<(), AppError> {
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
}

#[component]
pub fn StudyPage() -> impl IntoView {
    let params = use_params_map();
    let id = move || params.read().get("study").and_then(|v| v.parse::<i64>().ok());
    let assign = ServerAction::<Assign>::new();
    let unassign = ServerAction::<Unassign>::new();
    let instruct = ServerAction::<SetInstructions>::new();
    let study = Resource::new(
        move || {
            (id(), assign.version().get() + unassign.version().get() + instruct.version().get())
        },
        |(id, _)| async move {
            match id {
                Some(id) => get_study(id).await,
                None => Err(AppError::NotFound),
            }
        },
    );
    view! {
        <Suspense fallback=|| view! { <p class="muted">"Loading the study…"</p> }>
            {move || {
                study.get().map(|s| match s {
                    Ok(s) => view! { <StudyScreen study=s assign unassign instruct/> }.into_any(),
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}

#[component]
fn StudyScreen(
    study: StudyView,
    assign: ServerAction<Assign>,
    unassign: ServerAction<Unassign>,
    instruct: ServerAction<SetInstructions>,
) -> impl IntoView {
    let id = study.id;
    let csrf = study.csrf.clone();
    let instructions_csrf = study.csrf.clone();
    let assignee_rows = study
        .assignees
        .clone()
        .into_iter()
        .map(|a| {
            let csrf = csrf.clone();
            let evaluator = a.name.clone();
            let remove = format!("Remove {}", a.name);
            view! {
                <tr data-evaluator=a.name.clone()>
                    <td>{a.name.clone()}</td>
                    <td>{if a.role == "primary" { "every item (primary)" } else { "overlap subset (second)" }}</td>
                    <td class="num">{a.labelled}</td>
                    <td class="num">{a.assigned}</td>
                    <td class="num">{a.median_seconds.map(|s| format!("{s:.1}")).unwrap_or_else(|| "–".into())}</td>
                    <td>
                        <ActionForm action=unassign attr:class="unassign">
                            <input type="hidden" name="csrf" value=csrf/>
                            <input type="hidden" name="study" value=id/>
                            <input type="hidden" name="evaluator" value=evaluator.clone()/>
                            <button type="submit" class="quiet" title="Their labels stay theirs">
                                {remove.clone()}
                            </button>
                        </ActionForm>
                    </td>
                </tr>
            }
        })
        .collect_view();
    let options = study
        .evaluators
        .iter()
        .map(|n| {
            let now = study.assignees.iter().find(|a| &a.name == n).map(|a| a.role.clone());
            let text = match now {
                Some(role) => format!("{n} (now {role})"),
                None => n.clone(),
            };
            view! { <option value=n.clone()>{text}</option> }
        })
        .collect_view();
    view! {
        <Title text=format!("{} · Shopkeeper workbench", study.name)/>
        <section class="panel">
            <h1>{study.name.clone()}</h1>
            <dl class="facts">
                <dt>"Source"</dt><dd>{study.source_format.clone()}</dd>
                <dt>"Items"</dt><dd id="study-items">{study.items}</dd>
                <dt>"Overlap subset"</dt>
                <dd id="study-overlap">{format!("{} items ({:.0} % target)", study.overlap, study.overlap_fraction * 100.0)}</dd>
                <dt>"Systems"</dt><dd>{study.systems.join(", ")}</dd>
                <dt>"Error categories"</dt><dd>{study.categories.join(", ").replace('_', " ")}</dd>
            </dl>
            <p class="actions">
                <a href=format!("/studies/{id}/items/0")>"Preview items"</a>
                " · "
                <a href=format!("/studies/{id}/results")>"Results"</a>
            </p>
            <h2>"Evaluators"</h2>
            <table id="assignees">
                <thead>
                    <tr>
                        <th scope="col">"Evaluator"</th>
                        <th scope="col">"Queue"</th>
                        <th scope="col" class="num">"Items done"</th>
                        <th scope="col" class="num">"Assigned"</th>
                        <th scope="col" class="num">"Median s / item"</th>
                        <th scope="col"><span class="visually-hidden">"Remove"</span></th>
                    </tr>
                </thead>
                <tbody>
                    {assignee_rows}
                </tbody>
            </table>
            {if study.evaluators.is_empty() {
                view! { <p class="muted" id="no-evaluators">"There are no evaluator accounts yet. "<a href="/people">"Create them on People"</a>", then assign them here."</p> }.into_any()
            } else {
                view! {
                    <ActionForm action=assign attr:id="assign-form">
                        <input type="hidden" name="csrf" value=study.csrf.clone()/>
                        <input type="hidden" name="study" value=id/>
                        <label>
                            "Evaluator "
                            <select name="evaluator">
                                {options}
                            </select>
                        </label>
                        <label>
                            " labels "
                            <select name="role">
                                <option value="primary">"every item (primary)"</option>
                                <option value="second" selected>"the overlap subset (second)"</option>
                            </select>
                        </label>
                        <button type="submit">"Assign"</button>
                    </ActionForm>
                    <p class="muted">"A new primary evaluator takes over the queue; the one before becomes a second evaluator. Labels always stay with the evaluator who gave them."</p>
                }.into_any()
            }}
            <FormError message=Signal::derive(move || error_text(&assign.value().get()))/>
            <FormError message=Signal::derive(move || error_text(&unassign.value().get()))/>
            <h2>"Guidelines for evaluators"</h2>
            <p class="muted" id="guidelines-source">
                {if study.custom_instructions {
                    "This study's own guidelines. Evaluators see them on their first item and on ? at any time."
                } else {
                    "The paper's guidelines (§5.3, Table 5). Evaluators see them on their first item and on ? at any time."
                }}
            </p>
            <details id="guidelines-preview">
                <summary>"As evaluators see them"</summary>
                <div class="guidelines-text" inner_html=study.instructions_html.clone()></div>
            </details>
            <ActionForm action=instruct attr:id="instructions-form">
                <input type="hidden" name="csrf" value=instructions_csrf/>
                <input type="hidden" name="study" value=id/>
                <label for="instructions">"Guidelines (Markdown; empty = the paper's)"</label>
                <textarea id="instructions" name="instructions" rows="12" maxlength="20000">{study.instructions.clone()}</textarea>
                <button type="submit">"Save guidelines"</button>
            </ActionForm>
            <FormError message=Signal::derive(move || error_text(&instruct.value().get()))/>
            <h2>"Flagged items"</h2>
            {if study.flags.is_empty() {
                view! { <p class="muted" id="no-flags">"No evaluator has flagged an item."</p> }.into_any()
            } else {
                view! {
                    <table id="flags">
                        <thead>
                            <tr>
                                <th scope="col">"Item"</th>
                                <th scope="col">"Evaluator"</th>
                                <th scope="col">"Note"</th>
                                <th scope="col">"When"</th>
                            </tr>
                        </thead>
                        <tbody>
                            {study.flags.iter().map(|f| view! {
                                <tr>
                                    <td><a href=format!("/studies/{id}/adjudicate/{}", f.position)>{format!("item {}", f.position + 1)}</a></td>
                                    <td>{f.evaluator.clone()}</td>
                                    <td class="note">{if f.note.is_empty() { "(no note)".to_owned() } else { f.note.clone() }}</td>
                                    <td>{crate::when::readable(&f.updated_at)}</td>
                                </tr>
                            }).collect_view()}
                        </tbody>
                    </table>
                }.into_any()
            }}
        </section>
    }
}
