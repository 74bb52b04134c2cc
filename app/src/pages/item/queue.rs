//! The evaluator's item list (issue 20, 8): every item of their queue with its state — done,
//! partly labelled, not started — and their flags, filterable by state (`?show=`), each a link
//! to the item. The item screen's `l` opens it and Shift+N jumps to the next item not done.

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::{use_params_map, use_query_map};
use serde::{Deserialize, Serialize};

use crate::error::{AppError, ErrorTemplate};

/// One item of the list.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueueItem {
    pub position: i64,
    /// 1-based place in the viewer's queue.
    pub number: i64,
    pub interaction_id: String,
    pub turn: i64,
    /// "done", "partial" or "empty".
    pub state: String,
    pub flagged: bool,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct QueueView {
    pub study_id: i64,
    pub study: String,
    pub items: Vec<QueueItem>,
}

#[server(endpoint = "queue")]
pub async fn get_queue(study: i64) -> Result<QueueView, AppError> {
    struct QueueRow {
        position: i64,
        interaction_id: String,
        turn: i64,
        outputs: i64,
        complete: i64,
        labelled: i64,
        flagged: bool,
    }
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Evaluator)).await?;
    let access = super::access::access(&state.pool, &viewer, study).await?;
    let overlap_only = access.overlap_only();
    let name = crate::sql!(&state.pool, one, "SELECT name FROM studies WHERE id = $1", study)?;
    let rows = crate::sql!(
        &state.pool,
        all as QueueRow,
        {
            sqlite: r#"SELECT i.position, i.interaction_id, i.turn,
                  (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id) AS "outputs!: i64",
                  (SELECT COUNT(*) FROM outputs o CROSS JOIN labels l ON l.output_id = o.id
                   WHERE o.item_id = i.id AND l.evaluator_id = $3
                     AND (l.label <> 'incorrect' OR l.error_category IS NOT NULL))
                    AS "complete!: i64",
                  (SELECT COUNT(*) FROM outputs o CROSS JOIN labels l ON l.output_id = o.id
                   WHERE o.item_id = i.id AND l.evaluator_id = $3) AS "labelled!: i64",
                  EXISTS (SELECT 1 FROM item_flags f WHERE f.item_id = i.id AND f.evaluator_id = $3)
                    AS "flagged!: bool"
           FROM items i WHERE i.study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR i.overlap = 1)
           ORDER BY i.position"#,
            // Counted per output through the labels' unique (output, evaluator) index
            // (access::done_items says why).
            postgres: r#"SELECT i.position, i.interaction_id, i.turn,
                  (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id) AS "outputs!: i64",
                  (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id
                     AND EXISTS (SELECT 1 FROM labels l WHERE l.output_id = o.id
                       AND l.evaluator_id = $3
                       AND (l.label <> 'incorrect' OR l.error_category IS NOT NULL)))
                    AS "complete!: i64",
                  (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id
                     AND EXISTS (SELECT 1 FROM labels l WHERE l.output_id = o.id
                       AND l.evaluator_id = $3)) AS "labelled!: i64",
                  EXISTS (SELECT 1 FROM item_flags f WHERE f.item_id = i.id AND f.evaluator_id = $3)
                    AS "flagged!: bool"
           FROM items i WHERE i.study_id = $1 AND (CAST($2 AS BIGINT) = 0 OR i.overlap = 1)
           ORDER BY i.position"#,
        },
        study,
        overlap_only,
        viewer.id,
    )?;
    let items = rows
        .into_iter()
        .enumerate()
        .map(|(k, r)| QueueItem {
            position: r.position,
            number: k as i64 + 1,
            interaction_id: r.interaction_id,
            turn: r.turn,
            state: if r.complete >= r.outputs && r.outputs > 0 {
                "done"
            } else if r.labelled > 0 {
                "partial"
            } else {
                "empty"
            }
            .to_owned(),
            flagged: r.flagged,
        })
        .collect();
    Ok(QueueView { study_id: study, study: name, items })
}

/// The filters, as `?show=` values with their names.
const FILTERS: [(&str, &str); 6] = [
    ("all", "All"),
    ("open", "Not done"),
    ("partial", "Partly labelled"),
    ("empty", "Not started"),
    ("done", "Done"),
    ("flagged", "Flagged"),
];

fn shown(filter: &str, item: &QueueItem) -> bool {
    match filter {
        "open" => item.state != "done",
        "partial" | "empty" | "done" => item.state == filter,
        "flagged" => item.flagged,
        _ => true,
    }
}

#[component]
pub fn QueuePage() -> impl IntoView {
    let params = use_params_map();
    let query = use_query_map();
    let study = move || params.read().get("study").and_then(|v| v.parse::<i64>().ok());
    let list = Resource::new(study, |study| async move {
        match study {
            Some(study) => get_queue(study).await,
            None => Err(AppError::NotFound),
        }
    });
    let filter = move || query.read().get("show").unwrap_or_else(|| "all".to_owned());
    view! {
        <Suspense fallback=|| view! { <p class="muted">"Loading the list…"</p> }>
            {move || {
                list.get().map(|result| match result {
                    Ok(queue) => {
                        let base = format!("/studies/{}/queue", queue.study_id);
                        let items_base = format!("/studies/{}/items", queue.study_id);
                        let active = filter();
                        let counts = |f: &str| queue.items.iter().filter(|i| shown(f, i)).count();
                        view! {
                            <Title text=format!("Items · {} · Shopkeeper workbench", queue.study)/>
                            <section class="panel queue">
                                <h1>{format!("{}: your items", queue.study)}</h1>
                                <nav class="filters" aria-label="Show">
                                    {FILTERS.iter().map(|(code, name)| {
                                        let current = active == *code;
                                        view! {
                                            <a
                                                href=format!("{base}?show={code}")
                                                aria-current=current.then_some("page")
                                                data-filter=*code
                                            >
                                                {format!("{name} ({})", counts(code))}
                                            </a>
                                        }
                                    }).collect_view()}
                                </nav>
                                <ol class="queue-items" id="queue-items">
                                    {queue.items.iter().filter(|i| shown(&active, i)).map(|i| view! {
                                        <li data-state=i.state.clone() data-position=i.position>
                                            <a href=format!("{items_base}/{}", i.position)>
                                                {format!("Item {}", i.number)}
                                            </a>
                                            <span class="muted">{format!(" · {} turn {}", i.interaction_id, i.turn)}</span>
                                            <span class=format!("state {}", i.state)>
                                                {match i.state.as_str() {
                                                    "done" => " · done",
                                                    "partial" => " · partly labelled",
                                                    _ => " · not started",
                                                }}
                                            </span>
                                            {i.flagged.then(|| view! { <span class="flagged">" · ⚑ flagged"</span> })}
                                        </li>
                                    }).collect_view()}
                                </ol>
                            </section>
                        }.into_any()
                    }
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}
