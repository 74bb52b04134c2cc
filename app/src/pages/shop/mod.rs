//! `/shop`, the live shop (issue 22): the signed-in person is the customer in the camera shop,
//! the trained systems answer side by side, and the product database is a table on the same
//! page whose edits the next answer already reads — the paper's claim, tried in a minute. No
//! system identity is hidden here: this is not a study. The conversation lives in the page
//! (`model.rs`); `api.rs` answers each request from what it carries.

pub mod api;
#[cfg(feature = "ssr")]
mod convert;
pub mod model;
mod view;

use leptos::prelude::*;
use leptos_meta::Title;

use self::api::{EditView, open_shop, shop_edit, shop_export, shop_replay, shop_study, shop_turn};
use self::model::*;
use self::view::{Answers, DatabaseTable, Replay, Transcript};
use crate::auth::{Role, Viewer, current_viewer};
use crate::error::{AppError, ErrorTemplate};

#[component]
pub fn ShopPage() -> impl IntoView {
    let viewer = Resource::new(|| (), |_| current_viewer());
    let info = Resource::new(|| (), |_| open_shop());
    view! {
        <Title text="The live shop · Shopkeeper workbench"/>
        <Suspense fallback=|| view! { <p class="muted">"Loading…"</p> }>
            {move || {
                let viewer = viewer.get()?;
                let info = info.get()?;
                Some(match (viewer, info) {
                    (Ok(Some(v)), Ok(ShopStatus::Ready(info))) => view! { <Shop viewer=v info=*info/> }.into_any(),
                    (Ok(Some(_)), Ok(ShopStatus::NoModels { hint })) => view! {
                        <section class="panel shop">
                            <h1>"The live shop"</h1>
                            <p id="no-models">{hint}</p>
                        </section>
                    }.into_any(),
                    (Ok(None), _) => view! { <ErrorTemplate error=AppError::Unauthorized/> }.into_any(),
                    (Err(error), _) | (_, Err(error)) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}

/// The page's state: the conversation, the database as edited now, the form, the answers.
#[derive(Clone, Copy)]
struct ShopState {
    conversation: RwSignal<ConversationView>,
    database: RwSignal<DbView>,
    /// How many edits the database has had (names each edited version).
    edits: RwSignal<usize>,
    reply: RwSignal<Option<ReplyView>>,
    replay: RwSignal<Option<Vec<ReplayTurn>>>,
    follow: RwSignal<String>,
    error: RwSignal<Option<String>>,
    busy: RwSignal<bool>,
}

impl ShopState {
    /// The conversation with the database as it is now as one of its versions, and its index.
    fn with_current(&self) -> (ConversationView, usize) {
        let mut conversation = self.conversation.get_untracked();
        let database = self.database.get_untracked();
        let index = match conversation.databases.iter().position(|d| d.id == database.id) {
            Some(index) => index,
            None => {
                conversation.databases.push(database);
                conversation.databases.len() - 1
            }
        };
        (conversation, index)
    }

    fn failed(&self, error: AppError) {
        self.error.set(Some(error.to_string()));
        self.busy.set(false);
    }
}

fn seed() -> u64 {
    // Any value will do; it only seeds the simulator's own random choices.
    (crate::client::now_ms() * 1000.0) as u64 ^ 0x5eed_5eed
}

#[component]
fn Shop(viewer: Viewer, info: ShopInfo) -> impl IntoView {
    let start = info
        .databases
        .get(info.start)
        .cloned()
        .unwrap_or(DbView { id: String::new(), rows: vec![] });
    let follow = if info.systems.iter().any(|s| s == "proposed") {
        "proposed".to_owned()
    } else {
        info.systems.first().cloned().unwrap_or_default()
    };
    let state = ShopState {
        conversation: RwSignal::new(ConversationView::default()),
        database: RwSignal::new(start),
        edits: RwSignal::new(0),
        reply: RwSignal::new(None),
        replay: RwSignal::new(None),
        follow: RwSignal::new(follow),
        error: RwSignal::new(None),
        busy: RwSignal::new(false),
    };
    let info = StoredValue::new(info);
    // Until the page is live a click would submit the form natively: controls wait for it.
    let hydrated = RwSignal::new(false);
    Effect::new(move |_| hydrated.set(true));
    let action = RwSignal::new("C_ENTERS".to_owned());
    let walk_to = RwSignal::new("CAMERA_1".to_owned());
    let topic = RwSignal::new(String::new());
    let said = RwSignal::new(String::new());
    let asr = RwSignal::new(false);

    let speaks =
        move || info.with_value(|i| i.actions.iter().any(|a| a.code == action.get() && a.speaks));
    let suggestions = move || {
        let (a, t) = (action.get(), topic.get());
        info.with_value(|i| {
            i.suggestions
                .iter()
                .filter(|s| {
                    s.action == a
                        && (s.topic.as_deref().unwrap_or("") == t
                            || a != "C_QUESTION_ABOUT_FEATURE")
                })
                .flat_map(|s| s.utterances.clone())
                .take(12)
                .collect::<Vec<_>>()
        })
    };

    let send = move || {
        if state.busy.get_untracked() {
            return;
        }
        let (mut conversation, index) = state.with_current();
        if conversation.turns.is_empty() {
            conversation.seed = seed();
        }
        let next = MoveView {
            action: action.get_untracked(),
            walk_to: (action.get_untracked() == "C_WALKS_TO_CAMERA")
                .then(|| walk_to.get_untracked()),
            topic: Some(topic.get_untracked()).filter(|t| !t.is_empty()),
            said: said.get_untracked(),
            asr: asr.get_untracked(),
        };
        state.busy.set(true);
        state.error.set(None);
        leptos::task::spawn_local(async move {
            match shop_turn(conversation.clone(), index, next).await {
                Ok(reply) => {
                    let followed = state.follow.get_untracked();
                    let chosen = reply
                        .answers
                        .iter()
                        .find(|a| a.system == followed)
                        .or(reply.answers.first());
                    if let Some(chosen) = chosen {
                        conversation.turns.push(TurnView {
                            customer: reply.customer.clone(),
                            database: index,
                            shopkeeper: chosen.output.clone(),
                            followed: chosen.system.clone(),
                        });
                    }
                    state.conversation.set(conversation);
                    state.reply.set(Some(reply));
                    state.replay.set(None);
                    said.set(String::new());
                    // The customer usually walks to a camera next, then asks.
                    let next_action = match action.get_untracked().as_str() {
                        "C_ENTERS" => Some("C_WALKS_TO_CAMERA"),
                        "C_WALKS_TO_CAMERA" => Some("C_QUESTION_ABOUT_FEATURE"),
                        _ => None,
                    };
                    if let Some(next_action) = next_action {
                        action.set(next_action.to_owned());
                    }
                    state.busy.set(false);
                }
                Err(error) => state.failed(error),
            }
        });
    };

    let restart = move |_| {
        state.conversation.set(ConversationView::default());
        state.reply.set(None);
        state.replay.set(None);
        state.error.set(None);
        action.set("C_ENTERS".to_owned());
    };

    let run_replay = move |_| {
        let (conversation, index) = state.with_current();
        state.busy.set(true);
        state.error.set(None);
        leptos::task::spawn_local(async move {
            match shop_replay(conversation, index).await {
                Ok(turns) => {
                    state.replay.set(Some(turns));
                    state.busy.set(false);
                }
                Err(error) => state.failed(error),
            }
        });
    };

    let export = move |format: &'static str| {
        let conversation = state.conversation.get_untracked();
        state.error.set(None);
        leptos::task::spawn_local(async move {
            match shop_export(conversation, format.to_owned()).await {
                Ok(text) => {
                    let mime = if format == "json" { "application/json" } else { "text/csv" };
                    crate::client::save_text(
                        &format!("live-shop-transcript.{format}"),
                        mime,
                        &text,
                    );
                }
                Err(error) => state.error.set(Some(error.to_string())),
            }
        });
    };

    let edit = move |edit: EditView| {
        let database = state.database.get_untracked();
        state.error.set(None);
        leptos::task::spawn_local(async move {
            match shop_edit(database.clone(), edit).await {
                Ok(mut edited) => {
                    if edited.rows != database.rows {
                        let n = state.edits.get_untracked() + 1;
                        state.edits.set(n);
                        let root =
                            database.id.split("-edit-").next().unwrap_or(&database.id).to_owned();
                        edited.id = format!("{root}-edit-{n}");
                        state.database.set(edited);
                    }
                }
                Err(error) => {
                    state.error.set(Some(error.to_string()));
                    // Put the table back to what is stored.
                    state.database.set(database);
                }
            }
        });
    };
    let reset_database = move |index: usize| {
        if let Some(db) = info.with_value(|i| i.databases.get(index).cloned()) {
            state.database.set(db);
        }
    };

    let over = move || {
        state.conversation.with(|c| c.turns.last().is_some_and(|t| t.customer.action == "C_LEAVES"))
    };
    let started = move || state.conversation.with(|c| !c.turns.is_empty());
    let researcher = viewer.role == Role::Researcher;
    let csrf = StoredValue::new(viewer.csrf.clone());
    let study_name = RwSignal::new(String::new());
    let make_study = move |ev: leptos::ev::SubmitEvent| {
        ev.prevent_default();
        let conversation = state.conversation.get_untracked();
        let name = study_name.get_untracked();
        state.busy.set(true);
        state.error.set(None);
        leptos::task::spawn_local(async move {
            match shop_study(csrf.get_value(), name, conversation).await {
                Ok(id) => {
                    state.busy.set(false);
                    let navigate = leptos_router::hooks::use_navigate();
                    navigate(&format!("/studies/{id}"), Default::default());
                }
                Err(error) => state.failed(error),
            }
        });
    };

    view! {
        <section class="panel shop">
            <h1>"The live shop"</h1>
            <p class="muted">
                "You are the customer. The shopkeepers trained on fold " {info.with_value(|i| i.fold)}
                " (" {info.with_value(|i| i.trained_on.join(", "))} ") answer each of your turns side by side; "
                "change the products in the table and the next answer reads them. Nothing here is a study: the systems are named."
            </p>
            <div class="shop-grid">
                <div class="shop-talk">
                    <h2>"Conversation"</h2>
                    <Transcript conversation=state.conversation/>
                    {view! { <form class="customer-turn" on:submit=move |ev| { ev.prevent_default(); send(); }>
                        <fieldset disabled=move || !hydrated.get() || over() || state.busy.get()>
                            <legend>"Your turn as the customer"</legend>
                            <label>"Action "
                                <select id="shop-action" prop:value=move || action.get() on:change=move |ev| action.set(event_target_value(&ev))>
                                    {info.with_value(|i| i.actions.iter().map(|a| {
                                        let code = a.code.clone();
                                        view! { <option value=code.clone() selected=move || action.get() == code>{a.label.clone()}</option> }
                                    }).collect_view())}
                                </select>
                            </label>
                            <label hidden=move || action.get() != "C_WALKS_TO_CAMERA">" to "
                                <select id="shop-walk" prop:value=move || walk_to.get() on:change=move |ev| walk_to.set(event_target_value(&ev))>
                                    <option value="CAMERA_1">"camera 1"</option>
                                    <option value="CAMERA_2">"camera 2"</option>
                                    <option value="CAMERA_3">"camera 3"</option>
                                    <option value="SERVICE_COUNTER">"the service counter"</option>
                                </select>
                            </label>
                            <label hidden=move || action.get() != "C_QUESTION_ABOUT_FEATURE">" about "
                                <select id="shop-topic" prop:value=move || topic.get() on:change=move |ev| topic.set(event_target_value(&ev))>
                                    <option value="">"(not saying)"</option>
                                    {info.with_value(|i| i.attributes.iter().map(|(column, label)| view! {
                                        <option value=column.clone()>{label.clone()}</option>
                                    }).collect_view())}
                                </select>
                            </label>
                            <div class="said" hidden=move || !speaks()>
                                <label for="shop-said">"Say"</label>
                                <input id="shop-said" type="text" maxlength="500" list="shop-suggestions" autocomplete="off"
                                    placeholder="type, or pick a customer utterance of the simulated data"
                                    prop:value=move || said.get() on:input=move |ev| said.set(event_target_value(&ev))/>
                                <datalist id="shop-suggestions">
                                    {move || suggestions().into_iter().map(|s| view! { <option value=s/> }).collect_view()}
                                </datalist>
                                <label class="check"><input type="checkbox" id="shop-asr" prop:checked=move || asr.get() on:change=move |ev| asr.set(event_target_checked(&ev))/>" speech-recognition noise"</label>
                            </div>
                            <label>"Continue with "
                                <select id="shop-follow" prop:value=move || state.follow.get() on:change=move |ev| state.follow.set(event_target_value(&ev))>
                                    {info.with_value(|i| i.systems.iter().map(|s| view! { <option value=s.clone()>{format!("{s}'s answer")}</option> }).collect_view())}
                                </select>
                            </label>
                            <button type="submit" id="shop-send">{move || if state.busy.get() { "Answering…" } else { "Send" }}</button>
                        </fieldset>
                    </form> }.into_any()}
                    <p class="error" role="alert" id="shop-error" hidden=move || state.error.get().is_none()>{move || state.error.get().unwrap_or_default()}</p>
                    <Answers reply=state.reply/>
                    <div class="shop-actions">
                        <button type="button" class="secondary" on:click=restart disabled=move || !started()>"New conversation"</button>
                        <button type="button" id="shop-replay" on:click=run_replay disabled=move || !started() || state.busy.get()>"Replay against the database as it is now"</button>
                        <button type="button" class="quiet" id="shop-json" on:click=move |_| export("json") disabled=move || !started()>"Download JSON"</button>
                        <button type="button" class="quiet" id="shop-csv" on:click=move |_| export("csv") disabled=move || !started()>"Download CSV"</button>
                    </div>
                    {researcher.then(|| view! {
                        <form class="shop-study" on:submit=make_study>
                            <label>"Study name " <input type="text" id="shop-study-name" required maxlength="120" placeholder="hard cases from the live shop"
                                prop:value=move || study_name.get() on:input=move |ev| study_name.set(event_target_value(&ev))/></label>
                            <button type="submit" id="shop-study" disabled=move || !started() || state.busy.get()>"Turn this conversation into a study"</button>
                        </form>
                    })}
                    <Replay turns=state.replay/>
                </div>
                <div class="shop-db">
                    <DatabaseTable
                        database=state.database
                        catalog=info.with_value(|i| i.catalog.clone())
                        attributes=info.with_value(|i| i.attributes.clone())
                        starts=info.with_value(|i| i.databases.iter().map(|d| d.id.clone()).collect::<Vec<_>>())
                        on_edit=Callback::new(edit)
                        on_reset=Callback::new(reset_database)
                    />
                </div>
            </div>
        </section>
    }
    .into_any()
}
