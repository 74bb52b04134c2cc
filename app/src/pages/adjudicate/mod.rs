//! The adjudication view (researchers only): one item with every output named by its system,
//! each evaluator's label, category and comment side by side, the automatic judge's verdict,
//! and the researcher's decision per output. Decisions are stored apart from the raters'
//! labels (`adjudications`, migration 7) and read by the results as the evaluator
//! "adjudicated" (`results::data::stored_labels`), never as a rater.

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::use_params_map;
use serde::{Deserialize, Serialize};

use crate::error::{AppError, ErrorTemplate};
use crate::pages::item::{DatabaseTable, Speech, Transcript, TurnView};
use crate::pages::login::{FormError, error_text};

/// One evaluator's label of one output.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RatingView {
    pub evaluator: String,
    /// "primary", "second" or "" (no longer assigned).
    pub role: String,
    pub label: String,
    pub category: Option<String>,
    pub comment: String,
}

/// One output with its system, as only researchers see it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct UnitView {
    pub system: String,
    pub utterance: String,
    pub stance: String,
    pub judge: Option<String>,
    pub ratings: Vec<RatingView>,
    /// The stored decision: label, category, comment.
    pub decision: Option<(String, Option<String>, String)>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AdjudicationView {
    pub study_id: i64,
    pub study: String,
    pub position: i64,
    pub interaction_id: String,
    pub turn: i64,
    pub subset: String,
    pub overlap: bool,
    pub transcript: Vec<TurnView>,
    pub columns: Vec<String>,
    pub database: Vec<Vec<Option<String>>>,
    pub asked: Vec<String>,
    pub truth: TurnView,
    pub units: Vec<UnitView>,
    pub categories: Vec<String>,
    /// The next and previous item with a disagreement, for going through them in turn.
    pub next_disagreement: Option<i64>,
    pub previous_disagreement: Option<i64>,
    /// Evaluators' flags on the item: (evaluator, note).
    pub flags: Vec<(String, String)>,
    pub csrf: String,
}

#[server(endpoint = "adjudication")]
pub async fn get_adjudication(study: i64, position: i64) -> Result<AdjudicationView, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    store::view(&state.pool, &viewer, study, position).await
}

/// Stores (or with `label = "clear"` removes) the researcher's decision on the output of
/// `system` for the item at `position`.
#[server(endpoint = "adjudicate")]
pub async fn adjudicate(
    csrf: String,
    study: i64,
    position: i64,
    system: String,
    label: String,
    category: Option<String>,
    comment: Option<String>,
) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let category = category.filter(|c| !c.trim().is_empty());
    let decision = store::Decision { label, category, comment: comment.unwrap_or_default() };
    store::decide(&state.pool, viewer.id, study, position, &system, decision).await
}

#[cfg(feature = "ssr")]
mod store;

fn words(label: &str) -> String {
    label.replace('_', " ")
}

#[component]
pub fn AdjudicatePage() -> impl IntoView {
    let params = use_params_map();
    let key = move || {
        let p = params.read();
        let number = |k: &str| p.get(k).and_then(|v| v.parse::<i64>().ok());
        (number("study"), number("position"))
    };
    let decide = ServerAction::<Adjudicate>::new();
    let view_data = Resource::new(
        move || (key(), decide.version().get()),
        |((study, position), _)| async move {
            match (study, position) {
                (Some(study), Some(position)) => get_adjudication(study, position).await,
                _ => Err(AppError::NotFound),
            }
        },
    );
    view! {
        <Suspense fallback=|| view! { <p class="muted">"Loading the item…"</p> }>
            {move || {
                view_data.get().map(|v| match v {
                    Ok(v) => view! { <AdjudicationScreen item=v decide/> }.into_any(),
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}

#[component]
fn AdjudicationScreen(item: AdjudicationView, decide: ServerAction<Adjudicate>) -> impl IntoView {
    let id = item.study_id;
    let base = format!("/studies/{id}/adjudicate");
    let csrf = item.csrf.clone();
    let units = item
        .units
        .iter()
        .map(|unit| {
            let ratings = unit
                .ratings
                .iter()
                .map(|r| {
                    let who = if r.role.is_empty() {
                        r.evaluator.clone()
                    } else {
                        format!("{} ({})", r.evaluator, r.role)
                    };
                    view! {
                        <li data-evaluator=r.evaluator.clone()>
                            <span class="who">{who}</span> ": "
                            <strong>{words(&r.label)}</strong>
                            {r.category.clone().map(|c| format!(" — {}", words(&c)))}
                            {(!r.comment.is_empty()).then(|| view! { <q class="comment">{r.comment.clone()}</q> })}
                        </li>
                    }
                })
                .collect_view();
            let decided = unit.decision.clone();
            let current = decided.as_ref().map(|d| d.0.clone()).unwrap_or_default();
            let decided_category = decided.as_ref().and_then(|d| d.1.clone()).unwrap_or_default();
            let decided_comment = decided.as_ref().map(|d| d.2.clone()).unwrap_or_default();
            let choices = [("correct", "Correct"), ("incorrect", "Incorrect"), ("cannot_judge", "Cannot judge")]
                .into_iter()
                .map(|(code, text)| {
                    let checked = current == code;
                    view! {
                        <label class="choice">
                            <input type="radio" name="label" value=code checked=checked required/>
                            {text}
                        </label>
                    }
                })
                .collect_view();
            let categories = item
                .categories
                .iter()
                .map(|c| {
                    let selected = &decided_category == c;
                    view! { <option value=c.clone() selected=selected>{words(c)}</option> }
                })
                .collect_view();
            let csrf = csrf.clone();
            let system = unit.system.clone();
            let field = unit.system.clone();
            let data = unit.system.clone();
            let legend = format!("Adjudicated label for {system}");
            view! {
                <article class="unit" data-system=data>
                    <h2>{system}</h2>
                    <p class="output-text"><Speech text=unit.utterance.clone()/></p>
                    <p class="muted">{unit.stance.clone()}</p>
                    <p class="judge">"Automatic judge: " {unit.judge.clone().unwrap_or_else(|| "no verdict".into())}</p>
                    {if unit.ratings.is_empty() {
                        view! { <p class="muted">"No evaluator has labelled this output."</p> }.into_any()
                    } else {
                        view! { <ul class="ratings">{ratings}</ul> }.into_any()
                    }}
                    <ActionForm action=decide attr:class="decision">
                        <input type="hidden" name="csrf" value=csrf.clone()/>
                        <input type="hidden" name="study" value=id/>
                        <input type="hidden" name="position" value=item.position/>
                        <input type="hidden" name="system" value=field/>
                        <fieldset>
                            <legend>{legend}</legend>
                            <div class="choices">{choices}</div>
                            <label>
                                " Error category (if incorrect) "
                                <select name="category">
                                    <option value="">"—"</option>
                                    {categories}
                                </select>
                            </label>
                            <label class="comment-box">
                                " Note "
                                <input type="text" name="comment" maxlength="2000" value=decided_comment/>
                            </label>
                            <button type="submit">"Save decision"</button>
                        </fieldset>
                        <p class="decided" aria-live="polite">
                            {decided.map(|d| format!("Adjudicated: {}{}", words(&d.0), d.1.map(|c| format!(" — {}", words(&c))).unwrap_or_default()))}
                        </p>
                    </ActionForm>
                </article>
            }
        })
        .collect_view();
    let previous = item.previous_disagreement.map(|p| format!("{base}/{p}"));
    let next = item.next_disagreement.map(|p| format!("{base}/{p}"));
    view! {
        <Title text=format!("Adjudicate item {} · {} · Shopkeeper workbench", item.position + 1, item.study)/>
        <section class="panel adjudication">
            <nav class="actions">
                <a href=format!("/studies/{id}/results")>"← Results"</a>
                {previous.map(|href| view! { " · " <a href=href rel="prev">"Previous disagreement"</a> })}
                {next.map(|href| view! { " · " <a href=href rel="next">"Next disagreement"</a> })}
            </nav>
            <h1>{format!("Adjudicate: interaction {}, turn {}", item.interaction_id, item.turn)}</h1>
            <p class="muted">
                {format!(
                    "Item {} · {} · {}. Systems are named here: this page is for researchers only.",
                    item.position + 1,
                    words(&item.subset),
                    if item.overlap { "overlap subset" } else { "not in the overlap subset" },
                )}
            </p>
            {(!item.flags.is_empty()).then(|| view! {
                <ul class="notice flags" id="item-flags">
                    {item.flags.iter().map(|(who, note)| view! {
                        <li>{format!("Flagged by {who}: ")}{if note.is_empty() { "(no note)".to_owned() } else { note.clone() }}</li>
                    }).collect_view()}
                </ul>
            })}
            <FormError message=Signal::derive(move || error_text(&decide.value().get()))/>
            <div class="adjudication-units">{units}</div>
            <details class="truth" open>
                <summary>"What the shopkeeper really did"</summary>
                <p>
                    <span class="action">{item.truth.action.clone()}</span>
                    " "
                    <Speech text=item.truth.utterance.clone()/>
                </p>
            </details>
            <h2>"The interaction so far"</h2>
            <Transcript turns=item.transcript.clone()/>
            <h2>"Product database"</h2>
            <DatabaseTable columns=item.columns.clone() rows=item.database.clone() asked=item.asked.clone()/>
        </section>
    }
}
