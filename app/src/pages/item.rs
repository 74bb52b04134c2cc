//! The item screen: one moment of an interaction — the transcript so far,
//! the product database of that interaction, the hidden ground truth — and
//! every system's candidate next action, labelled only "Output 1 / 2 / 3".
//!
//! Blinding: the server function returns no system name or output id; the
//! display order is a seeded shuffle of (study seed, item, viewer), so the
//! position carries no information about the system either.

use leptos::prelude::*;
use leptos_router::hooks::use_params_map;
use serde::{Deserialize, Serialize};

use crate::error::{AppError, ErrorTemplate};

/// A transcript line as shown.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TurnView {
    pub actor: String,
    pub action: String,
    pub utterance: String,
    pub location: String,
    pub formation: String,
    pub target: String,
}

/// One output to judge; `display` is its 1-based position on screen.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputView {
    pub display: usize,
    pub utterance: String,
    pub location: String,
    pub formation: String,
    pub target: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ItemView {
    pub study: String,
    pub position: i64,
    pub total: i64,
    pub interaction_id: String,
    pub turn: i64,
    pub subset: String,
    pub transcript: Vec<TurnView>,
    pub columns: Vec<String>,
    pub database: Vec<Vec<Option<String>>>,
    pub truth: TurnView,
    pub outputs: Vec<OutputView>,
}

#[server(endpoint = "item")]
pub async fn get_item(study: i64, position: i64) -> Result<ItemView, AppError> {
    let state = expect_context::<crate::state::AppState>();
    ssr::item(&state.pool, study, position, 0).await
}

#[cfg(feature = "ssr")]
mod ssr {
    use super::{ItemView, OutputView, TurnView};
    use crate::error::AppError;
    use learn::evalset::{ActionOutput, ContextTurn, Truth};
    use learn::shop::{Attribute, Database};
    use learn::sim::action::{Location, SpatialFormation, StateTarget};
    use rand::SeedableRng;
    use rand::seq::SliceRandom;
    use sqlx::SqlitePool;

    fn stance(location: Location, formation: SpatialFormation, target: StateTarget) -> [String; 3] {
        [location.label().to_owned(), formation.label().to_owned(), target.label().to_owned()]
    }

    fn turn_view(turn: ContextTurn) -> TurnView {
        let [location, formation, target] =
            stance(turn.location, turn.spatial_formation, turn.state_target);
        TurnView {
            actor: turn.actor.label().to_owned(),
            action: turn.action,
            utterance: turn.utterance,
            location,
            formation,
            target,
        }
    }

    fn output_view(display: usize, output: ActionOutput) -> OutputView {
        let [location, formation, target] =
            stance(output.location, output.spatial_formation, output.state_target);
        OutputView { display, utterance: output.utterance, location, formation, target }
    }

    fn stored<T: serde::de::DeserializeOwned>(json: &str, what: &str) -> Result<T, AppError> {
        serde_json::from_str(json).map_err(|e| AppError::internal(what, e))
    }

    /// The item at `position` of `study` as `viewer` (an evaluator id, 0 for
    /// a preview) sees it.
    pub async fn item(
        pool: &SqlitePool,
        study: i64,
        position: i64,
        viewer: i64,
    ) -> Result<ItemView, AppError> {
        let row = sqlx::query!(
            r#"SELECT i.id AS "id!: i64", i.interaction_id, i.turn, i.subset, i.context_json,
                      i.database_json, i.truth_json, s.name AS study, s.seed,
                      (SELECT COUNT(*) FROM items WHERE study_id = s.id) AS "total!: i64"
               FROM items i JOIN studies s ON s.id = i.study_id
               WHERE i.study_id = ? AND i.position = ?"#,
            study,
            position
        )
        .fetch_optional(pool)
        .await?
        .ok_or(AppError::NotFound)?;
        let outputs = sqlx::query!(
            r#"SELECT utterance, location, spatial_formation, state_target
               FROM outputs WHERE item_id = ? ORDER BY id"#,
            row.id
        )
        .fetch_all(pool)
        .await?;
        let mut outputs = outputs
            .into_iter()
            .map(|o| {
                let parse = |code: &str| AppError::internal("stored output", code);
                Ok(ActionOutput {
                    utterance: o.utterance,
                    location: Location::from_code(&o.location).ok_or_else(|| parse(&o.location))?,
                    spatial_formation: SpatialFormation::from_code(&o.spatial_formation)
                        .ok_or_else(|| parse(&o.spatial_formation))?,
                    state_target: StateTarget::from_code(&o.state_target)
                        .ok_or_else(|| parse(&o.state_target))?,
                })
            })
            .collect::<Result<Vec<_>, AppError>>()?;
        let seed =
            (row.seed as u64) ^ (row.id as u64).rotate_left(21) ^ (viewer as u64).rotate_left(42);
        outputs.shuffle(&mut rand_chacha::ChaCha8Rng::seed_from_u64(seed));

        let context: Vec<ContextTurn> = stored(&row.context_json, "stored context")?;
        let database: Database = stored(&row.database_json, "stored database")?;
        let truth: Truth = stored(&row.truth_json, "stored truth")?;
        let [location, formation, target] = stance(
            truth.output.location,
            truth.output.spatial_formation,
            truth.output.state_target,
        );
        Ok(ItemView {
            study: row.study,
            position,
            total: row.total,
            interaction_id: row.interaction_id,
            turn: row.turn,
            subset: row.subset,
            transcript: context.into_iter().map(turn_view).collect(),
            columns: Attribute::ALL.iter().map(|a| a.column().to_owned()).collect(),
            database: database.rows.into_iter().map(|r| r.into_iter().collect()).collect(),
            truth: TurnView {
                actor: "shopkeeper".to_owned(),
                action: truth.action.code().to_owned(),
                utterance: truth.output.utterance,
                location,
                formation,
                target,
            },
            outputs: outputs.into_iter().enumerate().map(|(i, o)| output_view(i + 1, o)).collect(),
        })
    }
}

#[component]
pub fn ItemPage() -> impl IntoView {
    let params = use_params_map();
    let key = move || {
        let p = params.read();
        let number = |k: &str| p.get(k).and_then(|v| v.parse::<i64>().ok());
        (number("study"), number("position"))
    };
    let item = Resource::new(key, |(study, position)| async move {
        match (study, position) {
            (Some(study), Some(position)) => get_item(study, position).await,
            _ => Err(AppError::NotFound),
        }
    });
    view! {
        <Suspense fallback=|| view! { <p class="muted">"Loading the item…"</p> }>
            {move || {
                item.get()
                    .map(|result| match result {
                        Ok(view) => view! { <ItemScreen item=view/> }.into_any(),
                        Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                    })
            }}
        </Suspense>
    }
}

#[component]
fn ItemScreen(item: ItemView) -> impl IntoView {
    let base = format!("/studies/{}/items", study_id_of(&item));
    let prev = (item.position > 0).then(|| format!("{base}/{}", item.position - 1));
    let next = (item.position + 1 < item.total).then(|| format!("{base}/{}", item.position + 1));
    view! {
        <section class="panel item" data-position=item.position>
            <nav class="item-nav">
                <span>{format!("{} · item {} of {}", item.study, item.position + 1, item.total)}</span>
                {prev.map(|href| view! { <a href=href rel="prev">"← previous"</a> })}
                {next.map(|href| view! { <a href=href rel="next">"next →"</a> })}
            </nav>
            <h1>{format!("Interaction {}, turn {}", item.interaction_id, item.turn)}</h1>
            <h2>"The interaction so far"</h2>
            <ol class="transcript">
                {item
                    .transcript
                    .into_iter()
                    .map(|t| {
                        let class = format!("turn {}", t.actor);
                        view! {
                            <li class=class>
                                <span class="who">{t.actor}</span>
                                <span class="action">{t.action}</span>
                                <Speech text=t.utterance/>
                                <span class="stance muted">
                                    {format!("{} · {} · {}", t.location, t.formation, t.target)}
                                </span>
                            </li>
                        }
                    })
                    .collect_view()}
            </ol>
            <details class="truth">
                <summary>"Show what the shopkeeper really did"</summary>
                <p>
                    <span class="action">{item.truth.action}</span>
                    " "
                    <q>{item.truth.utterance}</q>
                </p>
            </details>
            <h2>"Product database of this interaction"</h2>
            <div class="scroll">
                <table class="database">
                    <thead>
                        <tr>
                            {item
                                .columns
                                .into_iter()
                                .map(|c| view! { <th scope="col">{c}</th> })
                                .collect_view()}
                        </tr>
                    </thead>
                    <tbody>
                        {item
                            .database
                            .into_iter()
                            .map(|row| {
                                view! {
                                    <tr>
                                        {row
                                            .into_iter()
                                            .map(|cell| match cell {
                                                Some(v) => view! { <td>{v}</td> }.into_any(),
                                                None => {
                                                    view! { <td class="empty">"(no information)"</td> }
                                                        .into_any()
                                                }
                                            })
                                            .collect_view()}
                                    </tr>
                                }
                            })
                            .collect_view()}
                    </tbody>
                </table>
            </div>
            <h2>"Candidate next shopkeeper actions"</h2>
            <div class="outputs">
                {item
                    .outputs
                    .into_iter()
                    .map(|o| {
                        view! {
                            <article class="output" data-display=o.display>
                                <h3>{format!("Output {}", o.display)}</h3>
                                <p class="utterance">
                                    <q>{o.utterance}</q>
                                </p>
                                <dl class="facts">
                                    <dt>"Location"</dt>
                                    <dd>{o.location}</dd>
                                    <dt>"Spatial formation"</dt>
                                    <dd>{o.formation}</dd>
                                    <dt>"Target"</dt>
                                    <dd>{o.target}</dd>
                                </dl>
                            </article>
                        }
                    })
                    .collect_view()}
            </div>
        </section>
    }
}

/// An utterance in quotes, or a visible note that nothing was said.
#[component]
fn Speech(text: String) -> impl IntoView {
    if text.trim().is_empty() {
        view! { <span class="muted">"(no speech)"</span> }.into_any()
    } else {
        view! { <q>{text}</q> }.into_any()
    }
}

/// The study id of the current route (the view carries the name only).
fn study_id_of(_item: &ItemView) -> String {
    use_params_map().read_untracked().get("study").unwrap_or_default()
}
