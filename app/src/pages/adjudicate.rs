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
    ssr::view(&state.pool, &viewer, study, position).await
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
    let decision = ssr::Decision { label, category, comment: comment.unwrap_or_default() };
    ssr::decide(&state.pool, viewer.id, study, position, &system, decision).await
}

#[cfg(feature = "ssr")]
mod ssr {
    use std::collections::BTreeMap;

    use sqlx::SqlitePool;

    use super::{AdjudicationView, RatingView, UnitView};
    use crate::auth::Viewer;
    use crate::error::AppError;
    use crate::pages::item::normalise_utterance;

    pub struct Decision {
        pub label: String,
        pub category: Option<String>,
        pub comment: String,
    }

    pub async fn view(
        pool: &SqlitePool,
        viewer: &Viewer,
        study: i64,
        position: i64,
    ) -> Result<AdjudicationView, AppError> {
        let item = crate::pages::item::load_item(pool, viewer, study, position).await?;
        let item_id = sqlx::query_scalar!(
            r#"SELECT id AS "id!: i64" FROM items WHERE study_id = ? AND position = ?"#,
            study,
            position
        )
        .fetch_one(pool)
        .await?;
        let outputs = sqlx::query!(
            r#"SELECT o.id AS "id!: i64", o.system, o.utterance, o.location, o.spatial_formation,
                      o.state_target, o.judge_label, o.judge_category,
                      a.label AS "decision?: String", a.error_category AS decided_category,
                      a.comment AS "decided_comment?: String"
               FROM outputs o LEFT JOIN adjudications a ON a.output_id = o.id
               WHERE o.item_id = ?"#,
            item_id
        )
        .fetch_all(pool)
        .await?;
        let ratings = sqlx::query!(
            r#"SELECT l.output_id, u.name, COALESCE(s.role, '') AS "role!: String", l.label,
                      l.error_category, l.comment
               FROM labels l JOIN outputs o ON o.id = l.output_id
               JOIN users u ON u.id = l.evaluator_id
               LEFT JOIN assignments s ON s.user_id = u.id AND s.study_id = ?
               WHERE o.item_id = ?
               ORDER BY s.role IS NULL, s.role, u.name"#,
            study,
            item_id
        )
        .fetch_all(pool)
        .await?;
        let mut by_output: BTreeMap<i64, Vec<RatingView>> = BTreeMap::new();
        for r in ratings {
            by_output.entry(r.output_id).or_default().push(RatingView {
                evaluator: r.name,
                role: r.role,
                label: r.label,
                category: r.error_category,
                comment: r.comment,
            });
        }
        let systems =
            learn::stats::analysis::order_systems(outputs.iter().map(|o| o.system.as_str()));
        let mut units: Vec<UnitView> = outputs
            .into_iter()
            .map(|o| UnitView {
                judge: o.judge_label.map(|l| match o.judge_category {
                    Some(c) => format!("{l} ({})", c.replace('_', " ")),
                    None => l,
                }),
                ratings: by_output.remove(&o.id).unwrap_or_default(),
                decision: o
                    .decision
                    .map(|l| (l, o.decided_category, o.decided_comment.unwrap_or_default())),
                utterance: normalise_utterance(&o.utterance),
                stance: format!("{} · {} · {}", o.location, o.spatial_formation, o.state_target)
                    .replace('_', " ")
                    .to_lowercase(),
                system: o.system,
            })
            .collect();
        units.sort_by_key(|u| systems.iter().position(|s| s == &u.system));
        let disagreeing = disagreeing_positions(pool, study).await?;
        let overlap = sqlx::query_scalar!(
            r#"SELECT overlap AS "overlap!: i64" FROM items WHERE id = ?"#,
            item_id
        )
        .fetch_one(pool)
        .await?;
        let flags = sqlx::query!(
            "SELECT u.name, f.note FROM item_flags f JOIN users u ON u.id = f.evaluator_id
             WHERE f.item_id = ? ORDER BY u.name",
            item_id
        )
        .fetch_all(pool)
        .await?
        .into_iter()
        .map(|f| (f.name, f.note))
        .collect();
        Ok(AdjudicationView {
            flags,
            study_id: study,
            study: item.study,
            position,
            interaction_id: item.interaction_id,
            turn: item.turn,
            subset: item.subset,
            overlap: overlap == 1,
            transcript: item.transcript,
            columns: item.columns,
            database: item.database,
            asked: item.asked,
            truth: item.truth,
            units,
            categories: item.categories,
            next_disagreement: disagreeing.iter().copied().find(|&p| p > position),
            previous_disagreement: disagreeing.iter().copied().rev().find(|&p| p < position),
            csrf: viewer.csrf.clone(),
        })
    }

    /// Positions of the items with a unit two evaluators labelled differently.
    async fn disagreeing_positions(pool: &SqlitePool, study: i64) -> Result<Vec<i64>, AppError> {
        Ok(sqlx::query_scalar!(
            r#"SELECT DISTINCT i.position AS "position!: i64"
               FROM items i JOIN outputs o ON o.item_id = i.id JOIN labels l ON l.output_id = o.id
               WHERE i.study_id = ?
               GROUP BY o.id HAVING COUNT(DISTINCT l.label) > 1
               ORDER BY i.position"#,
            study
        )
        .fetch_all(pool)
        .await?)
    }

    pub async fn decide(
        pool: &SqlitePool,
        researcher: i64,
        study: i64,
        position: i64,
        system: &str,
        decision: Decision,
    ) -> Result<(), AppError> {
        let output = sqlx::query_scalar!(
            r#"SELECT o.id AS "id!: i64" FROM outputs o JOIN items i ON i.id = o.item_id
               WHERE i.study_id = ? AND i.position = ? AND o.system = ?"#,
            study,
            position,
            system
        )
        .fetch_optional(pool)
        .await?
        .ok_or(AppError::NotFound)?;
        if decision.label == "clear" {
            sqlx::query!("DELETE FROM adjudications WHERE output_id = ?", output)
                .execute(pool)
                .await?;
            return Ok(());
        }
        if !matches!(decision.label.as_str(), "correct" | "incorrect" | "cannot_judge") {
            return Err(AppError::BadRequest(format!(
                "unknown decision {:?} (correct, incorrect, cannot_judge or clear)",
                decision.label
            )));
        }
        let categories = crate::pages::item::categories(pool, study).await?;
        match (&decision.label[..], &decision.category) {
            ("incorrect", None) => {
                return Err(AppError::BadRequest(
                    "an incorrect decision needs its error category".into(),
                ));
            }
            ("incorrect", Some(c)) if !categories.contains(c) => {
                return Err(AppError::BadRequest(format!(
                    "{c:?} is not an error category of this study"
                )));
            }
            (label, Some(_)) if label != "incorrect" => {
                return Err(AppError::BadRequest(
                    "an error category goes only with an incorrect decision".into(),
                ));
            }
            _ => {}
        }
        if decision.comment.chars().count() > crate::pages::item::MAX_COMMENT {
            return Err(AppError::BadRequest(format!(
                "a comment may have at most {} characters",
                crate::pages::item::MAX_COMMENT
            )));
        }
        sqlx::query!(
            "INSERT INTO adjudications (output_id, researcher_id, label, error_category, comment)
             VALUES (?, ?, ?, ?, ?)
             ON CONFLICT (output_id) DO UPDATE SET researcher_id = excluded.researcher_id,
               label = excluded.label, error_category = excluded.error_category,
               comment = excluded.comment,
               updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')",
            output,
            researcher,
            decision.label,
            decision.category,
            decision.comment
        )
        .execute(pool)
        .await?;
        Ok(())
    }
}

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
