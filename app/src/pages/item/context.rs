//! What the evaluator reads to judge an item, shared with the adjudication view: the
//! interaction so far, the product database of that interaction, and speech as spoken.

use leptos::prelude::*;

use super::TurnView;

/// The interaction so far, one line per turn.
#[component]
pub(crate) fn Transcript(turns: Vec<TurnView>) -> impl IntoView {
    view! {
        <ol class="transcript">
            {turns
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
    }
}

/// The product database snapshot with the cameras as columns and the attributes as rows, so a
/// whole camera reads top to bottom without scrolling; empty cells are shown as such and the
/// attributes the customer just named are highlighted.
#[component]
pub(crate) fn DatabaseTable(
    columns: Vec<String>,
    rows: Vec<Vec<Option<String>>>,
    asked: Vec<String>,
) -> impl IntoView {
    let cameras: Vec<String> = rows
        .iter()
        .enumerate()
        .map(|(i, r)| r.first().cloned().flatten().unwrap_or_else(|| format!("CAMERA_{}", i + 1)))
        .collect();
    let attributes: Vec<(usize, String)> = columns.into_iter().enumerate().skip(1).collect();
    view! {
        <table class="database">
            <thead>
                <tr>
                    <th scope="col">"Attribute"</th>
                    {cameras.into_iter().map(|c| view! { <th scope="col">{c.replace('_', " ").to_lowercase()}</th> }).collect_view()}
                </tr>
            </thead>
            <tbody>
                {attributes
                    .into_iter()
                    .map(|(j, attribute)| {
                        let is_asked = asked.contains(&attribute);
                        view! {
                            <tr class:asked=is_asked data-attribute=attribute.clone()>
                                <th scope="row">
                                    {attribute.replace('_', " ")}
                                    {is_asked.then(|| view! { <span class="asked-mark">" · asked"</span> })}
                                </th>
                                {rows
                                    .iter()
                                    .map(|row| match row.get(j).cloned().flatten() {
                                        Some(v) => view! { <td>{v}</td> }.into_any(),
                                        None => view! { <td class="empty">"(no information)"</td> }.into_any(),
                                    })
                                    .collect_view()}
                            </tr>
                        }
                    })
                    .collect_view()}
            </tbody>
        </table>
    }
}

/// An utterance in quotes, or a visible note that nothing was said.
#[component]
pub(crate) fn Speech(text: String) -> impl IntoView {
    if text.trim().is_empty() {
        view! { <span class="muted">"(no speech)"</span> }.into_any()
    } else {
        view! { <q>{text}</q> }.into_any()
    }
}
