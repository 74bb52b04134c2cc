//! The live shop's pieces: the transcript, the answers side by side (the proposed system's
//! database addressing as a heat strip), the editable database and the replay's comparison.

use leptos::prelude::*;

use super::api::EditView;
use super::model::*;

fn place(code: &str) -> String {
    code.to_lowercase().replace('_', " ")
}

fn stance(o: &OutputView) -> String {
    let mut s = format!("at {}", place(&o.location));
    if o.formation != "NONE" {
        s.push_str(&format!(", {}", place(&o.formation)));
    }
    if o.target != "NONE" {
        s.push_str(&format!(" ({})", place(&o.target)));
    }
    s
}

fn silent(utterance: &str) -> String {
    if utterance.is_empty() { "(silent)".to_owned() } else { utterance.to_owned() }
}

fn action_label(code: &str) -> String {
    code.trim_start_matches("C_").to_lowercase().replace('_', " ")
}

/// The conversation so far, oldest first; its list scrolls in its own box, kept at the newest
/// turn whenever one is added.
#[component]
pub fn Transcript(conversation: RwSignal<ConversationView>) -> impl IntoView {
    Effect::new(move |_| {
        conversation.with(|c| c.turns.len());
        request_animation_frame(|| crate::client::scroll_to_end("shop-transcript"));
    });
    view! {
        <ol class="shop-transcript" id="shop-transcript">
            {move || conversation.with(|c| c.turns.iter().map(|t| {
                let c = &t.customer;
                let heard = (c.heard != c.said.to_lowercase() && !c.heard.is_empty()).then(|| format!(" (heard: “{}”)", c.heard));
                view! {
                    <li>
                        <p class="customer"><span class="who">"Customer"</span>" "
                            {action_label(&c.action)} " · " {place(&c.location)}
                            {(!c.said.is_empty()).then(|| format!(": “{}”", c.said))}
                            <span class="muted">{heard}</span>
                        </p>
                        <p class="shopkeeper"><span class="who">{format!("Shopkeeper ({})", t.followed)}</span>" "
                            {silent(&t.shopkeeper.utterance)}
                            <span class="muted">{format!(" · {}", stance(&t.shopkeeper))}</span>
                        </p>
                    </li>
                }
            }).collect_view())}
        </ol>
    }
}

/// The camera × attribute addressing (c_i · a_j) of the proposed system, as 3 × 15 cells.
#[component]
fn HeatStrip(
    cameras: Vec<f32>,
    attributes: Vec<f32>,
    has: Option<f32>,
    top: String,
) -> impl IntoView {
    let names = ["camera 1", "camera 2", "camera 3"];
    view! {
        <table class="heat" aria-label="The proposed system's camera and attribute indices">
            <tbody>
                {cameras.iter().enumerate().map(|(i, c)| view! {
                    <tr>
                        <th scope="row">{format!("{} {:.2}", names.get(i).copied().unwrap_or("camera"), c)}</th>
                        {attributes.iter().map(|a| {
                            let w = (c * a).clamp(0.0, 1.0);
                            view! { <td style=format!("opacity:{:.3}", 0.08 + 0.92 * w) title=format!("{w:.2}")></td> }
                        }).collect_view()}
                    </tr>
                }).collect_view()}
            </tbody>
        </table>
        <p class="muted small">
            {has.map(|h| format!("has information {h:.2}")).unwrap_or_default()}
            " · strongest attributes: "
            {top}
        </p>
    }
}

/// The latest answers: one card per system and the simulator's.
#[component]
pub fn Answers(reply: RwSignal<Option<ReplyView>>) -> impl IntoView {
    view! {
        <div class="shop-answers" id="shop-answers" aria-live="polite">
            {move || reply.get().map(|r| view! {
                {r.answers.into_iter().map(|a| {
                    let id = format!("answer-{}", a.system);
                    let strip = (!a.cameras.is_empty()).then(|| view! { <HeatStrip cameras=a.cameras.clone() attributes=a.attributes.clone() has=a.has_information top=a.addressed.clone()/> });
                    view! {
                        <article class="answer" id=id data-system=a.system.clone()>
                            <h3>{a.system.clone()}</h3>
                            {(!a.about.is_empty()).then(|| view! { <p class="muted small about">{a.about.clone()}</p> })}
                            <p class="utterance">{silent(&a.output.utterance)}</p>
                            <p class="muted small">{stance(&a.output)}</p>
                            {(!a.template.is_empty()).then(|| view! {
                                <p class="muted small template">{format!("cluster {} · “{}”", a.cluster.map(|c| c.to_string()).unwrap_or_else(|| "junk".into()), a.template)}</p>
                            })}
                            {(!a.copied_empty.is_empty()).then(|| view! { <p class="warning small">{format!("copied empty cells: {}", a.copied_empty.join(", "))}</p> })}
                            {strip}
                        </article>
                    }
                }).collect_view()}
                <article class="answer truth" id="answer-simulator">
                    <h3>"the simulator's shopkeeper"</h3>
                    <p class="utterance">{silent(&r.truth.output.utterance)}</p>
                    <p class="muted small">{format!("{} · {}", r.truth.action, stance(&r.truth.output))}</p>
                </article>
            })}
        </div>
    }
}

/// The database as it is now: attributes down, cameras across, every cell editable; a camera
/// can be swapped for another of the catalogue, the whole table reset to a project database.
#[component]
pub fn DatabaseTable(
    database: RwSignal<DbView>,
    catalog: Vec<String>,
    attributes: Vec<(String, String)>,
    starts: Vec<String>,
    on_edit: Callback<EditView>,
    on_reset: Callback<usize>,
) -> impl IntoView {
    let catalog = StoredValue::new(catalog);
    view! {
        <h2>"Products " <span class="muted small" id="shop-db-id">{move || database.with(|d| d.id.clone())}</span></h2>
        <label class="small">"Start again from "
            <select id="shop-start" on:change=move |ev| {
                if let Ok(i) = event_target_value(&ev).parse::<usize>() { on_reset.run(i) }
            }>
                <option value="">"(choose a database)"</option>
                {starts.into_iter().enumerate().map(|(i, id)| view! { <option value=i.to_string()>{id}</option> }).collect_view()}
            </select>
        </label>
        <div class="table-scroll">
            <table class="shop-database" id="shop-database">
                <thead>
                    <tr>
                        <th scope="col">"attribute"</th>
                        {(0..3).map(|camera| view! {
                            <th scope="col">
                                {format!("camera {}", camera + 1)}
                                <select class="swap" aria-label=format!("Swap camera {} for another", camera + 1) on:change=move |ev| {
                                    let id = event_target_value(&ev);
                                    if !id.is_empty() {
                                        on_edit.run(EditView { camera, attribute: None, value: String::new(), swap: Some(id) });
                                    }
                                }>
                                    <option value="">"swap…"</option>
                                    {catalog.with_value(|c| c.iter().map(|name| view! { <option value=name.clone()>{name.clone()}</option> }).collect_view())}
                                </select>
                            </th>
                        }).collect_view()}
                    </tr>
                </thead>
                <tbody>
                    {attributes.into_iter().enumerate().map(|(j, (column, label))| view! {
                        <tr>
                            <th scope="row" title=column.clone()>{label}</th>
                            {(0..3).map(|camera| {
                                let column = column.clone();
                                let value = move || database.with(|d| d.rows.get(camera).and_then(|r| r.get(j).cloned()).flatten().unwrap_or_default());
                                let empty = move || value().is_empty();
                                view! {
                                    <td class:empty=empty>
                                        <input type="text" maxlength="200" data-camera=camera data-attribute=column.clone()
                                            aria-label=format!("camera {} {}", camera + 1, column)
                                            prop:value=value
                                            on:change=move |ev| on_edit.run(EditView {
                                                camera, attribute: Some(column.clone()), value: event_target_value(&ev), swap: None,
                                            })/>
                                    </td>
                                }
                            }).collect_view()}
                        </tr>
                    }).collect_view()}
                </tbody>
            </table>
        </div>
    }
    .into_any()
}

/// Every turn answered as it was and against the edited database; changed answers marked.
#[component]
pub fn Replay(turns: RwSignal<Option<Vec<ReplayTurn>>>) -> impl IntoView {
    view! {
        {move || turns.get().map(|turns| {
            let changed: usize = turns.iter().map(|t| t.before.iter().zip(&t.after).filter(|(b, a)| b.output != a.output).count()).sum();
            view! {
                <section class="shop-replay" id="shop-replay-result">
                    <h2>"Replay against the edited database"</h2>
                    <p class="muted" id="shop-replay-changed">{match changed {
                        0 => "No answer changed: the edit touched nothing the systems said.".to_owned(),
                        1 => "1 answer changed (marked ✱).".to_owned(),
                        n => format!("{n} answers changed (marked ✱)."),
                    }}</p>
                    <div class="table-scroll">
                        <table>
                            <thead><tr><th scope="col">"turn"</th><th scope="col">"system"</th><th scope="col">"as it was"</th><th scope="col">"now"</th></tr></thead>
                            <tbody>
                                {turns.into_iter().enumerate().flat_map(|(k, t)| {
                                    let said = t.customer.said.clone();
                                    t.before.into_iter().zip(t.after).map(move |(b, a)| {
                                        let differs = b.output != a.output;
                                        view! {
                                            <tr class:changed=differs data-system=a.system.clone()>
                                                <td title=said.clone()>{k + 1}</td>
                                                <td>{a.system.clone()}</td>
                                                <td>{silent(&b.output.utterance)}</td>
                                                <td>{silent(&a.output.utterance)}{differs.then_some(" ✱")}</td>
                                            </tr>
                                        }
                                    }).collect::<Vec<_>>()
                                }).collect_view()}
                            </tbody>
                        </table>
                    </div>
                </section>
            }
        })}
    }
}
