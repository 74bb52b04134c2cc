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
    #[serde(default)]
    pub archived: bool,
    /// Whether anyone has labelled or adjudicated (the categories are fixed from then on).
    #[serde(default)]
    pub labelled: bool,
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
    store::study(&state.pool, study, viewer.csrf).await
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
    store::assign(&state.pool, study, evaluator.trim(), &role).await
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
    let changed = crate::sql!(
        &state.pool,
        execute,
        "UPDATE studies SET instructions = $1 WHERE id = $2",
        stored,
        study
    )?;
    if changed == 0 {
        return Err(AppError::NotFound);
    }
    Ok(())
}

/// Archives a study (off its evaluators' lists, no more labels) or, with `archived = false`,
/// brings it back.
#[server(endpoint = "archive_study")]
pub async fn archive_study(csrf: String, study: i64, archived: bool) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    store::archive(&state.pool, study, archived).await
}

/// Deletes a study and everything in it, once its name is typed as `confirm`; a study with
/// labels only when labels.csv was exported after the last label changed.
#[server(endpoint = "delete_study")]
pub async fn delete_study(csrf: String, study: i64, confirm: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    store::delete(&state.pool, study, confirm.trim()).await?;
    leptos_axum::redirect("/");
    Ok(())
}

/// Takes an evaluator off a study: they no longer see or label it; their labels stay theirs
/// (in the results and exports under their name).
#[server(endpoint = "unassign")]
pub async fn unassign(csrf: String, study: i64, evaluator: String) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    store::unassign(&state.pool, study, evaluator.trim()).await
}

/// Assigns the evaluator `name` to `study` as `primary` or `second` (also `shopkeeper user
/// assign`). A new primary takes the place of the old one, who becomes a second evaluator
/// (their labels stay theirs); assigning an assigned evaluator changes their role.
#[cfg(feature = "ssr")]
pub async fn assign_evaluator(
    pool: &crate::store::Db,
    study: i64,
    name: &str,
    role: &str,
) -> Result<(), AppError> {
    store::assign(pool, study, name, role).await
}

mod settings;
#[cfg(feature = "ssr")]
mod store;

#[component]
pub fn StudyPage() -> impl IntoView {
    let params = use_params_map();
    let id = move || params.read().get("study").and_then(|v| v.parse::<i64>().ok());
    let assign = ServerAction::<Assign>::new();
    let unassign = ServerAction::<Unassign>::new();
    let instruct = ServerAction::<SetInstructions>::new();
    let archive = ServerAction::<ArchiveStudy>::new();
    let rename = ServerAction::<settings::RenameStudy>::new();
    let recategorise = ServerAction::<settings::SetCategories>::new();
    let study = Resource::new(
        move || {
            let changes = assign.version().get()
                + unassign.version().get()
                + instruct.version().get()
                + archive.version().get()
                + rename.version().get()
                + recategorise.version().get();
            (id(), changes)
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
                    Ok(s) => view! { <StudyScreen study=s assign unassign instruct archive rename recategorise/> }.into_any(),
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
    archive: ServerAction<ArchiveStudy>,
    rename: ServerAction<settings::RenameStudy>,
    recategorise: ServerAction<settings::SetCategories>,
) -> impl IntoView {
    let remove = ServerAction::<DeleteStudy>::new();
    let archived = study.archived;
    let manage_csrf = (study.csrf.clone(), study.csrf.clone());
    let study_name = study.name.clone();
    let id = study.id;
    let csrf = study.csrf.clone();
    let instructions_csrf = study.csrf.clone();
    let settings_csrf = study.csrf.clone();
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
            {view! {
                <settings::StudySettings
                    id
                    name=study.name.clone()
                    categories=study.categories.clone()
                    labelled=study.labelled
                    csrf=settings_csrf
                    rename
                    recategorise
                />
            }.into_any()}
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
            <h2>"Archive or delete"</h2>
            {archived.then(|| view! {
                <p class="notice" id="archived-notice">"Archived: evaluators no longer see this study and it takes no more labels."</p>
            })}
            <ActionForm action=archive attr:id="archive-form">
                <input type="hidden" name="csrf" value=manage_csrf.0/>
                <input type="hidden" name="study" value=id/>
                <input type="hidden" name="archived" value=(!archived).to_string()/>
                <button type="submit" class="quiet">{if archived { "Bring back from the archive" } else { "Archive this study" }}</button>
            </ActionForm>
            <ActionForm action=remove attr:id="delete-form">
                <input type="hidden" name="csrf" value=manage_csrf.1/>
                <input type="hidden" name="study" value=id/>
                <label>
                    {format!("To delete the study and all its labels, type its name ({study_name}) ")}
                    <input type="text" name="confirm" autocomplete="off"/>
                </label>
                <button type="submit" class="danger">"Delete the study"</button>
            </ActionForm>
            <p class="muted">"A study with labels can be deleted once its labels.csv has been exported after the last label changed."</p>
            <FormError message=Signal::derive(move || error_text(&archive.value().get()))/>
            <FormError message=Signal::derive(move || error_text(&remove.value().get()))/>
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
