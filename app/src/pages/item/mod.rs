//! The item screen: one moment of an interaction — the transcript so far,
//! the product database of that interaction, the hidden ground truth — and
//! every system's candidate next action, labelled only "Output 1 / 2 / 3".
//!
//! Blinding: the server function returns no system name or output id; the
//! display order is a seeded shuffle of (study seed, item, viewer), so the
//! position carries no information about the system either.

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::use_params_map;
use serde::{Deserialize, Serialize};

use crate::client;
use crate::error::{AppError, ErrorTemplate};
use labeling::LabelState;

#[cfg(feature = "ssr")]
mod access;
mod context;
mod flag;
mod guidelines;
mod keyboard;
pub mod keymap;
mod labeling;
#[cfg(feature = "ssr")]
mod load;
mod prefetch;
mod queue;
#[cfg(feature = "ssr")]
mod store;

#[cfg(feature = "ssr")]
pub use access::{Access, access as study_access, done_items, resume_position};
pub(crate) use context::{DatabaseTable, Speech, Transcript};
#[cfg(feature = "ssr")]
pub use load::{item as load_item, normalise_utterance};
pub use queue::QueuePage;
#[cfg(feature = "ssr")]
pub use store::{categories, check_verdict};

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
    pub study_id: i64,
    pub study: String,
    pub position: i64,
    pub interaction_id: String,
    pub turn: i64,
    pub subset: String,
    pub transcript: Vec<TurnView>,
    pub columns: Vec<String>,
    pub database: Vec<Vec<Option<String>>>,
    /// The attribute columns the customer's last utterance names, by the project's own
    /// reading of it (`learn::judge::speech`) — what the evaluator reads too, never the
    /// ground truth or a system output. Their rows are highlighted.
    #[serde(default)]
    pub asked: Vec<String>,
    pub truth: TurnView,
    pub outputs: Vec<OutputView>,
    /// Whether the viewer labels this item (evaluators) or previews it (researchers).
    pub can_label: bool,
    /// The viewer's own labels, one per output in display order.
    pub labels: Vec<LabelState>,
    pub categories: Vec<String>,
    /// Where the item sits in the viewer's queue.
    pub queue_index: i64,
    pub queue_length: i64,
    pub queue_done: i64,
    /// The viewer's time on this study's items so far (milliseconds), for the summary shown
    /// when the queue is finished.
    #[serde(default)]
    pub queue_ms: i64,
    pub previous: Option<i64>,
    pub next: Option<i64>,
    /// Time the viewer has already spent on the item.
    pub spent_ms: i64,
    pub csrf: String,
    /// The viewer's flag for the researcher: `None`, or its note (possibly empty).
    #[serde(default)]
    pub flag: Option<String>,
    /// The study's guidelines as sanitised HTML (`crate::markdown`).
    #[serde(default)]
    pub guidelines_html: String,
    /// Whether the evaluator has not started on the study yet: the guidelines open by themselves.
    #[serde(default)]
    pub first_entry: bool,
    /// The next item of the viewer's queue that is not done (after this one, wrapping round).
    #[serde(default)]
    pub next_open: Option<i64>,
    /// The viewer's own keyboard shortcuts.
    #[serde(default)]
    pub keys: keymap::KeyMap,
}

#[server(endpoint = "item")]
pub async fn get_item(study: i64, position: i64) -> Result<ItemView, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(None).await?;
    load::item(&state.pool, &viewer, study, position).await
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
            (Some(study), Some(position)) => match prefetch::take(study, position) {
                Some(view) => Ok(view),
                None => get_item(study, position).await,
            },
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
    let base = format!("/studies/{}/items", item.study_id);
    let prev = item.previous.map(|p| format!("{base}/{p}"));
    let next = item.next.map(|p| format!("{base}/{p}"));
    let next_open = item.next_open.map(|p| format!("{base}/{p}"));
    let queue_list = format!("/studies/{}/queue", item.study_id);
    let ctx = labeling::Context {
        study: item.study_id,
        position: item.position,
        csrf: StoredValue::new(item.csrf.clone()),
        spent_ms: item.spent_ms,
        started: StoredValue::new(0.0),
    };
    // The visit starts when the page is live in the browser (effects run only there).
    let hydrated = RwSignal::new(false);
    Effect::new(move |_| {
        ctx.started.set_value(crate::client::now_ms());
        hydrated.set(true);
    });
    let cards: Vec<labeling::Card> = item
        .labels
        .iter()
        .enumerate()
        .map(|(i, state)| labeling::Card::new(i + 1, state.clone()))
        .collect();
    let selected = RwSignal::new(1_usize);
    let picking = RwSignal::new(false);
    let guidelines_open = RwSignal::new(item.first_entry);
    let undo = StoredValue::new(Vec::<(usize, LabelState)>::new());
    let was_complete =
        !cards.is_empty() && cards.iter().all(|c| c.state.get_untracked().complete());
    let done_elsewhere = item.queue_done - i64::from(was_complete);
    let live_cards = cards.clone();
    let done = Signal::derive(move || {
        done_elsewhere
            + i64::from(!live_cards.is_empty() && live_cards.iter().all(|c| c.complete()))
    });
    let length = item.queue_length;
    let can_label = item.can_label;

    if can_label {
        keyboard::install(keyboard::Shortcuts {
            ctx,
            cards: cards.clone(),
            categories: item.categories.clone(),
            selected,
            picking,
            undo,
            previous: prev.clone(),
            next: next.clone(),
            guidelines: guidelines_open,
            next_open: next_open.clone(),
            queue: queue_list,
            map: item.keys.clone(),
        });
        // Keyboard focus follows the selected output, so the focus ring and the output the
        // keys act on are one (focus moving into a card selects it: `OutputCard`'s focusin).
        Effect::new(move |_| {
            let display = selected.get();
            if hydrated.get() {
                client::focus_unless_within(&format!("output-{display}"));
            }
        });
        // The next items are fetched ahead, again after every acknowledged change of this one
        // (their "items done" and "next not done" depend on it): `prefetch` says why.
        let (study_id, position) = (item.study_id, item.position);
        let ahead: Vec<i64> = item.next.into_iter().chain(item.next_open).collect();
        let watched = cards.clone();
        Effect::new(move |_| {
            if !hydrated.get() {
                return;
            }
            prefetch::shown(study_id, position);
            let settled = watched.iter().all(|c| c.status.with(labeling::SaveStatus::acknowledged));
            prefetch::refresh(study_id, ahead.clone(), settled);
        });
        // Leaving with a comment still being typed or a save not yet acknowledged asks first.
        let watched = cards.clone();
        let handle = window_event_listener(leptos::ev::beforeunload, move |event| {
            if watched.iter().any(labeling::Card::unsaved) {
                event.prevent_default();
                event.set_return_value("");
            }
        });
        on_cleanup(move || handle.remove());
    }
    let leave = move |_| {
        if can_label {
            ctx.send_time();
        }
    };
    let outputs = item.outputs.clone();
    let categories = item.categories.clone();
    let title = format!("Item {} · {} · Shopkeeper workbench", item.queue_index + 1, item.study);
    view! {
        <Title text=title/>
        <section
            class="panel item"
            data-position=item.position
            data-hydrated=move || hydrated.get().to_string()
        >
            <header class="item-head">
            <nav class="item-nav" aria-label="Items">
                <span>
                    {format!("{} · item {} of {}", item.study, item.queue_index + 1, item.queue_length)}
                </span>
                {prev.clone().map(|href| view! { <a href=href rel="prev" on:click=leave>"← previous " <kbd>"p"</kbd></a> })}
                {next.clone().map(|href| view! { <a href=href rel="next" on:click=leave>"next " <kbd>"n"</kbd> " →"</a> })}
                {can_label.then(|| view! {
                    <a href=format!("/studies/{}/queue", item.study_id) id="queue-link" on:click=leave>"all items " <kbd>"l"</kbd></a>
                })}
                {next_open.clone().map(|href| view! { <a href=href id="next-open" on:click=leave>"next not done " <kbd>"N"</kbd></a> })}
            </nav>
            <guidelines::Guidelines
                html=item.guidelines_html.clone()
                open=guidelines_open
                return_to=Signal::derive(move || format!("output-{}", selected.get()))
            />
            {can_label.then(|| view! {
                <flag::FlagBox
                    study=item.study_id
                    position=item.position
                    csrf=item.csrf.clone()
                    flag=item.flag.clone()
                />
            })}
            {can_label.then(|| view! {
                <div class="progress">
                    <progress id="progress" max=length value=move || done.get()></progress>
                    <span id="progress-text">
                        {move || format!("{} of {} items labelled", done.get(), length)}
                    </span>
                    <span class="getting-ready" id="getting-ready" role="status" hidden=move || hydrated.get()>
                        "Getting ready… the label buttons work in a moment."
                    </span>
                </div>
            })}
            {can_label.then(|| {
                let minutes = (item.queue_ms + 30_000) / 60_000;
                view! {
                    <p class="notice finished" id="queue-finished" hidden=move || done.get() < length>
                        {format!("Queue finished: all {length} items labelled, about {minutes} min on them. ")}
                        "Labels can still be changed here. "
                        <a href="/">"Back to your studies"</a>
                    </p>
                }
            })}
            {(!can_label).then(|| view! {
                <p class="notice">"Preview: researchers see items as evaluators do, without labeling."</p>
            })}
            <h1>{format!("Interaction {}, turn {}", item.interaction_id, item.turn)}</h1>
            </header>
            <div class="item-columns">
                <div class="context">
                    <h2>"The interaction so far"</h2>
                    // Scrolls on its own, starting at the latest turn (column-reverse).
                    <div class="transcript-pane" tabindex="0" aria-label="The interaction so far, latest turn last">
                        {view! { <Transcript turns=item.transcript.clone()/> }.into_any()}
                    </div>
                    <details class="truth">
                        <summary>"Show what the shopkeeper really did"</summary>
                        <p>
                            <span class="action">{item.truth.action.clone()}</span>
                            " "
                            <Speech text=item.truth.utterance.clone()/>
                        </p>
                    </details>
                </div>
                <div class="shop">
                    <h2>"Product database"</h2>
                    {view! {
                        <DatabaseTable
                            columns=item.columns.clone()
                            rows=item.database.clone()
                            asked=item.asked.clone()
                        />
                    }.into_any()}
                </div>
                <div class="candidates">
                    <h2>"Candidate next shopkeeper actions"</h2>
                    <div class="outputs">
                        {outputs
                            .into_iter()
                            .zip(cards)
                            .map(|(output, card)| {
                                view! {
                                    <labeling::OutputCard
                                        output
                                        card
                                        ctx
                                        categories=categories.clone()
                                        selected
                                        picking
                                        undo
                                        can_label
                                        ready=hydrated.into()
                                    />
                                }
                            })
                            .collect_view()}
                    </div>
                    {can_label.then(|| view! { <keyboard::Help map=item.keys.clone()/> }.into_any())}
                </div>
            </div>
        </section>
    }
    .into_any()
}
