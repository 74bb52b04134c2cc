//! Labeling one item: a card per output with correct / incorrect / cannot judge, an error
//! category when incorrect and a comment; autosave on every change with a visible saving /
//! saved / failed state and retries; undo; keyboard shortcuts for everything.
//!
//! No label is lost or doubled: each change gets a fresh client id and the next revision of
//! that output's label; a card sends one request at a time and then its newest state, and the
//! server keeps a label only if its revision is newer than the stored one (see `store.rs`).

// `save_label` takes the label's fields as flat form fields (what a plain form post or a script
// sends), and the client function `#[server]` generates for it cannot carry an attribute.
#![allow(clippy::too_many_arguments)]

use std::time::Duration;

use leptos::prelude::*;
use serde::{Deserialize, Serialize};

use super::OutputView;
use crate::client;
use crate::error::AppError;

/// The three judgements of §5.3, in file codes.
pub const LABELS: [(&str, &str, &str); 3] = [
    ("correct", "Correct", "c"),
    ("incorrect", "Incorrect", "i"),
    ("cannot_judge", "Cannot judge", "u"),
];

/// One evaluator's label of one output as the browser holds it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct LabelState {
    /// `correct`, `incorrect`, `cannot_judge`, or `None` when unlabelled.
    pub label: Option<String>,
    pub category: Option<String>,
    pub comment: String,
    /// The revision the server holds (0 = never saved).
    pub revision: i64,
}

impl LabelState {
    /// Whether the label is finished: a verdict, and for "incorrect" its error category
    /// (an incorrect label without one is shown as incomplete and not counted as done).
    pub fn complete(&self) -> bool {
        match self.label.as_deref() {
            None => false,
            Some("incorrect") => self.category.is_some(),
            Some(_) => true,
        }
    }
}

/// What the server answers a label change.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum SaveAnswer {
    /// The change is stored (now, or already by an earlier copy of the same request); the
    /// revision the server holds.
    Stored(i64),
    /// Another change (another tab or device) holds this revision or a newer one, so this one
    /// was not stored; the label as the server keeps it, which the screen adopts.
    Conflict(LabelState),
}

/// Stores a label; answers whether it was stored or lost to another change.
#[server(endpoint = "save_label")]
pub async fn save_label(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    client_id: String,
    revision: i64,
    label: String,
    category: Option<String>,
    comment: String,
    duration_ms: i64,
) -> Result<SaveAnswer, AppError> {
    let change =
        super::store::Change { client_id, revision, label, category, comment, duration_ms };
    super::store::save(csrf, study, position, display, change).await
}

/// Removes a label (undo back to "unlabelled"), leaving a tombstone at `revision`.
#[server(endpoint = "clear_label")]
pub async fn clear_label(
    csrf: String,
    study: i64,
    position: i64,
    display: usize,
    revision: i64,
) -> Result<SaveAnswer, AppError> {
    super::store::clear(csrf, study, position, display, revision).await
}

/// Records the total time the evaluator has spent on an item.
#[server(endpoint = "record_time")]
pub async fn record_time(
    csrf: String,
    study: i64,
    position: i64,
    duration_ms: i64,
) -> Result<(), AppError> {
    super::store::record_time(csrf, study, position, duration_ms).await
}

#[derive(Clone, Debug, PartialEq)]
pub enum SaveStatus {
    Idle,
    Saving,
    Saved,
    /// The change lost to another tab's or device's; the card now shows what is stored.
    Conflict(String),
    /// The session ended (signed out elsewhere, expired): nothing is retried until the
    /// evaluator signs in again and asks for it.
    SignedOut,
    /// Not saved: one sentence saying why and whether it is retried ("Not saved — no
    /// connection; retrying in 4 s").
    Failed(String),
}

impl SaveStatus {
    /// Whether the server has answered the card's last change (stored it, or said what it
    /// keeps instead): nothing is in flight or waiting to be retried.
    pub fn acknowledged(&self) -> bool {
        matches!(self, SaveStatus::Idle | SaveStatus::Saved | SaveStatus::Conflict(_))
    }
}

/// The sentence a failed save shows: why, in words an evaluator can act on, and when it is
/// tried again (`None`: it is not, since retrying cannot help).
pub fn failure_sentence(error: &AppError, retry_in: Option<Duration>) -> String {
    let why = match error {
        AppError::ServerFn(_) => "no connection to the workbench".to_owned(),
        AppError::Internal => "the server had an error".to_owned(),
        AppError::Forbidden => "your account may not label this item".to_owned(),
        AppError::TooManyRequests(_) => "too many requests".to_owned(),
        AppError::NotFound => "this item is no longer in the study".to_owned(),
        AppError::BadRequest(message) => message.clone(),
        AppError::Unauthorized => "you are signed out".to_owned(),
    };
    match retry_in {
        Some(pause) => format!("Not saved — {why}; retrying in {} s", pause.as_secs()),
        None => format!("Not saved — {why}."),
    }
}

/// What every card shares: where the item is and the session's token.
#[derive(Clone, Copy)]
pub struct Context {
    pub study: i64,
    pub position: i64,
    pub csrf: StoredValue<String>,
    /// Time spent on the item before this visit.
    pub spent_ms: i64,
    /// When this visit started, on the page clock.
    pub started: StoredValue<f64>,
}

impl Context {
    pub fn duration_ms(&self) -> i64 {
        let started = self.started.get_value();
        let now = client::now_ms();
        self.spent_ms + if now > started { (now - started) as i64 } else { 0 }
    }

    /// Sends the time on item (fire and forget; the next visit sends it again).
    pub fn send_time(&self) {
        let (csrf, study, position, duration) =
            (self.csrf.get_value(), self.study, self.position, self.duration_ms());
        // The time is taken now; sending it waits until the next item is on screen.
        crate::client::after_paint(move || {
            leptos::task::spawn_local(async move {
                let _ = record_time(csrf, study, position, duration).await;
            });
        });
    }
}

#[derive(Clone, Default)]
struct Sync {
    in_flight: bool,
    dirty: bool,
    failures: u32,
    client_id: String,
}

/// One output's label, its save state and its request queue.
#[derive(Clone, Copy)]
pub struct Card {
    pub display: usize,
    pub state: RwSignal<LabelState>,
    pub status: RwSignal<SaveStatus>,
    sync: StoredValue<Sync>,
    /// A comment typed but not yet handed to [`Card::change`] (the pause after the last key).
    typing: StoredValue<Option<TimeoutHandle>>,
}

/// How long the comment box waits after the last key before saving what was typed.
pub const COMMENT_PAUSE: Duration = Duration::from_millis(400);

impl Card {
    pub fn new(display: usize, initial: LabelState) -> Card {
        Card {
            display,
            state: RwSignal::new(initial),
            status: RwSignal::new(SaveStatus::Idle),
            sync: StoredValue::new(Sync::default()),
            typing: StoredValue::new(None),
        }
    }

    /// The comment box's text as it is typed: saved once typing pauses, so a reload or a
    /// closed tab does not lose a comment whose box was never left. `saved` gets the state
    /// before the change (for undo).
    pub fn type_comment(
        &self,
        ctx: Context,
        text: String,
        saved: impl Fn(LabelState) + Send + std::marker::Sync + 'static,
    ) {
        self.stop_typing();
        let card = *self;
        let handle = set_timeout_with_handle(
            move || {
                card.typing.set_value(None);
                let before = card.change(ctx, |s| s.comment = text);
                saved(before);
            },
            COMMENT_PAUSE,
        );
        self.typing.set_value(handle.ok());
    }

    /// Drops a pending comment save (its text is saved at once by the caller instead).
    pub fn stop_typing(&self) {
        if let Some(handle) = self.typing.try_update_value(Option::take).flatten() {
            handle.clear();
        }
    }

    /// Whether leaving the page now would lose something: a comment still being typed, a
    /// save under way or one that failed.
    pub fn unsaved(&self) -> bool {
        self.typing.with_value(Option::is_some)
            || self.status.with_untracked(|s| {
                matches!(s, SaveStatus::Saving | SaveStatus::Failed(_) | SaveStatus::SignedOut)
            })
    }

    /// Applies a change locally and schedules its save; returns the state before it.
    pub fn change(&self, ctx: Context, edit: impl FnOnce(&mut LabelState)) -> LabelState {
        let before = self.state.get_untracked();
        let mut next = before.clone();
        edit(&mut next);
        if next.label.as_deref() != Some("incorrect") {
            next.category = None;
        }
        if next == before {
            return before;
        }
        next.revision = before.revision + 1;
        self.state.set(next);
        self.sync.update_value(|s| s.client_id = client::random_id());
        self.push(ctx);
        before
    }

    /// Sends the newest state unless a request is already under way.
    fn push(self, ctx: Context) {
        let busy = self.sync.with_value(|s| s.in_flight);
        if busy {
            self.sync.update_value(|s| s.dirty = true);
            return;
        }
        self.sync.update_value(|s| {
            s.in_flight = true;
            s.dirty = false;
        });
        self.status.set(SaveStatus::Saving);
        let state = self.state.get_untracked();
        let client_id = self.sync.with_value(|s| s.client_id.clone());
        let (csrf, display) = (ctx.csrf.get_value(), self.display);
        let duration = ctx.duration_ms();
        leptos::task::spawn_local(async move {
            let result = match state.label.clone() {
                Some(label) => {
                    save_label(
                        csrf,
                        ctx.study,
                        ctx.position,
                        display,
                        client_id,
                        state.revision,
                        label,
                        state.category.clone(),
                        state.comment.clone(),
                        duration,
                    )
                    .await
                }
                None => clear_label(csrf, ctx.study, ctx.position, display, state.revision).await,
            };
            self.sync.update_value(|s| s.in_flight = false);
            match result {
                Ok(SaveAnswer::Stored(revision)) => {
                    self.sync.update_value(|s| s.failures = 0);
                    // A clear may find a newer tombstone: the next change must outbid it.
                    self.state.update(|s| s.revision = s.revision.max(revision));
                    if self.sync.with_value(|s| s.dirty) {
                        self.push(ctx);
                    } else {
                        self.status.set(SaveStatus::Saved);
                    }
                }
                Ok(SaveAnswer::Conflict(kept)) => {
                    // Never a silent "saved": adopt what the server keeps and say so. A change
                    // made meanwhile was made on a stale view, so it is dropped with this one.
                    self.sync.update_value(|s| {
                        s.failures = 0;
                        s.dirty = false;
                    });
                    let now = kept.label.as_deref().map_or("unlabelled", label_text);
                    self.status.set(SaveStatus::Conflict(format!(
                        "changed in another tab — now: {}",
                        now.to_lowercase()
                    )));
                    self.state.set(kept);
                }
                Err(AppError::Unauthorized) => {
                    // Signed out elsewhere: retrying cannot succeed, so the loop stops and the
                    // card offers a sign-in (in another tab, keeping this page and its
                    // unsaved state) and a retry that picks up the new session.
                    self.status.set(SaveStatus::SignedOut);
                }
                Err(error) => {
                    let failures = self.sync.with_value(|s| s.failures) + 1;
                    self.sync.update_value(|s| s.failures = failures);
                    // Bad requests will not succeed by retrying; everything else is retried
                    // with a growing pause (2 s, 4 s, 8 s … at most 30 s).
                    let retry = !matches!(error, AppError::BadRequest(_) | AppError::Forbidden);
                    let pause = Duration::from_secs((1_u64 << failures.min(5)).min(30));
                    let sentence = failure_sentence(&error, retry.then_some(pause));
                    self.status.set(SaveStatus::Failed(sentence));
                    if retry {
                        set_timeout(move || self.push(ctx), pause);
                    }
                }
            }
        });
    }

    /// Labelled, and the label is the server's: loaded from it, acknowledged by it, or adopted
    /// from it after a conflict. A label still saving or failing to save (offline) does not
    /// count, so the progress bar never counts what the server may not have.
    /// After a sign-in in another tab: takes the new session's CSRF token and sends the
    /// card's newest state again.
    pub fn resume(self, ctx: Context) {
        leptos::task::spawn_local(async move {
            match crate::auth::current_viewer().await {
                Ok(Some(viewer)) => {
                    ctx.csrf.set_value(viewer.csrf);
                    self.push(ctx);
                }
                _ => self.status.set(SaveStatus::SignedOut),
            }
        });
    }

    pub fn complete(&self) -> bool {
        self.status.with(SaveStatus::acknowledged) && self.state.with(LabelState::complete)
    }
}

/// One output with its label controls.
#[component]
pub fn OutputCard(
    output: OutputView,
    card: Card,
    ctx: Context,
    categories: Vec<String>,
    selected: RwSignal<usize>,
    picking: RwSignal<bool>,
    undo: StoredValue<Vec<(usize, LabelState)>>,
    can_label: bool,
    /// Whether the page is live (hydrated): until then the controls are disabled, so nothing
    /// is pressed or typed that the page cannot yet save.
    ready: Signal<bool>,
) -> impl IntoView {
    let display = output.display;
    let waiting = move || !ready.get();
    let is_selected = move || selected.get() == display;
    let set_label = move |code: &'static str| {
        let before = card.change(ctx, |s| s.label = Some(code.to_owned()));
        undo.update_value(|u| u.push((display, before)));
        selected.set(display);
        picking.set(code == "incorrect");
    };
    let comment_id = format!("comment-{display}");
    let category_name = format!("category-{display}");
    view! {
        <article
            class="output"
            id=format!("output-{display}")
            tabindex="-1"
            class:selected=is_selected
            data-display=display
            aria-current=move || is_selected().then_some("true")
            on:click=move |_| selected.set(display)
            on:focusin=move |_| selected.set(display)
        >
            <h3>{format!("Output {display}")} <kbd>{display}</kbd></h3>
            <p class="utterance">
                <super::Speech text=output.utterance/>
            </p>
            <dl class="facts">
                <dt>"Location"</dt>
                <dd>{output.location}</dd>
                <dt>"Spatial formation"</dt>
                <dd>{output.formation}</dd>
                <dt>"Target"</dt>
                <dd>{output.target}</dd>
            </dl>
            {can_label
                .then(|| {
                    view! {
                        <div class="judge" role="group" aria-label=format!("Label output {display}")>
                            {LABELS
                                .iter()
                                .map(|&(code, text, key)| {
                                    view! {
                                        <button
                                            type="button"
                                            class=format!("label {code}")
                                            data-label=code
                                            disabled=waiting
                                            aria-pressed=move || {
                                                (card.state.with(|s| s.label.as_deref() == Some(code)))
                                                    .to_string()
                                            }
                                            on:click=move |_| set_label(code)
                                        >
                                            {text}
                                            " "
                                            <kbd>{key}</kbd>
                                        </button>
                                    }
                                })
                                .collect_view()}
                        </div>
                        <fieldset
                            class="categories"
                            class:picking=move || picking.get() && is_selected()
                            hidden=move || card.state.with(|s| s.label.as_deref() != Some("incorrect"))
                        >
                            <legend>"Error category"</legend>
                            <p
                                class="incomplete"
                                hidden=move || card.state.with(|s| s.complete() || s.label.is_none())
                            >
                                "incomplete: choose the error category (1 – 9)"
                            </p>
                            {categories
                                .iter()
                                .enumerate()
                                .map(|(i, category)| {
                                    let code = category.clone();
                                    let checked_code = category.clone();
                                    let name = category_name.clone();
                                    view! {
                                        <label>
                                            <input
                                                type="radio"
                                                disabled=waiting
                                                name=name
                                                value=category.clone()
                                                prop:checked=move || {
                                                    card.state.with(|s| s.category.as_deref() == Some(&checked_code))
                                                }
                                                on:change=move |_| {
                                                    let code = code.clone();
                                                    let before = card.change(ctx, |s| s.category = Some(code));
                                                    undo.update_value(|u| u.push((display, before)));
                                                    picking.set(false);
                                                }
                                            />
                                            <kbd>{i + 1}</kbd>
                                            " "
                                            {category.replace('_', " ")}
                                        </label>
                                    }
                                })
                                .collect_view()}
                        </fieldset>
                        <label class="comment" for=comment_id.clone()>
                            "Comment " <kbd>"m"</kbd>
                        </label>
                        <textarea
                            id=comment_id
                            rows="2"
                            maxlength="2000"
                            disabled=waiting
                            prop:value=move || card.state.with(|s| s.comment.clone())
                            on:input=move |ev| {
                                let text = event_target_value(&ev);
                                card.type_comment(ctx, text, move |before| {
                                    undo.update_value(|u| u.push((display, before)));
                                });
                            }
                            on:change=move |ev| {
                                card.stop_typing();
                                let text = event_target_value(&ev);
                                let before = card.change(ctx, |s| s.comment = text);
                                undo.update_value(|u| u.push((display, before)));
                            }
                        ></textarea>
                        <p class="save" aria-live="polite" data-status=move || status_code(&card.status.get())>
                            {move || status_text(&card.status.get())}
                            {move || (card.status.get() == SaveStatus::SignedOut).then(|| {
                                let here = format!("/studies/{}/items/{}", ctx.study, ctx.position);
                                view! {
                                    " "
                                    <a class="sign-in" href=format!("/login?next={here}") target="_blank" rel="noopener">
                                        "sign in (new tab)"
                                    </a>
                                    " then "
                                    <button type="button" class="retry" on:click=move |_| card.resume(ctx)>
                                        "retry"
                                    </button>
                                }
                            })}
                        </p>
                    }
                    .into_any()
                })}
        </article>
    }
    .into_any()
}

/// The on-screen name of a label code.
fn label_text(code: &str) -> &str {
    LABELS.iter().find(|(c, _, _)| *c == code).map_or(code, |(_, text, _)| text)
}

fn status_code(status: &SaveStatus) -> &'static str {
    match status {
        SaveStatus::Idle => "idle",
        SaveStatus::Saving => "saving",
        SaveStatus::Saved => "saved",
        SaveStatus::Conflict(_) => "conflict",
        SaveStatus::SignedOut => "signed-out",
        SaveStatus::Failed(_) => "failed",
    }
}

fn status_text(status: &SaveStatus) -> String {
    match status {
        SaveStatus::Idle => String::new(),
        SaveStatus::Saving => "saving…".into(),
        SaveStatus::Saved => "saved".into(),
        SaveStatus::Conflict(what) => what.clone(),
        SaveStatus::SignedOut => "not saved: you are signed out".into(),
        SaveStatus::Failed(sentence) => sentence.clone(),
    }
}
