//! Flagging an item for the researcher (issue 20, 9): an evaluator's note on an item — the
//! transcript looks broken, the database seems wrong — kept apart from the labels and from
//! "cannot judge". Shown to the researcher on the study page and in the adjudication view.

use leptos::prelude::*;

use crate::client;
use crate::error::AppError;

/// Flags the item at `position` with `note`, or removes the viewer's flag (`flagged = false`).
#[server(endpoint = "flag_item")]
pub async fn flag_item(
    csrf: String,
    study: i64,
    position: i64,
    flagged: bool,
    note: String,
) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let session = crate::auth::ssr::session_hash().ok_or(AppError::Unauthorized)?;
    let (viewer, target) =
        super::access::evaluator_target(&state.pool, &session, &csrf, study, position).await?;
    let note = note.trim();
    if note.chars().count() > super::store::MAX_COMMENT {
        return Err(AppError::BadRequest(format!(
            "a note may have at most {} characters",
            super::store::MAX_COMMENT
        )));
    }
    if flagged {
        crate::sql!(
            &state.writer,
            execute,
            [
                r#"INSERT INTO item_flags (item_id, evaluator_id, note) VALUES ($1, $2, $3)
             ON CONFLICT (item_id, evaluator_id) DO UPDATE SET note = excluded.note,"#,
                {
                    sqlite: r#"
               updated_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')"#,
                    postgres: r#"
               updated_at = shopkeeper_now()"#,
                },
            ],
            target.item.id,
            viewer.id,
            note,
        )?;
    } else {
        crate::sql!(
            &state.writer,
            execute,
            "DELETE FROM item_flags WHERE item_id = $1 AND evaluator_id = $2",
            target.item.id,
            viewer.id
        )?;
    }
    Ok(())
}

/// The viewer's flag of an item: `None`, or the note (possibly empty).
#[cfg(feature = "ssr")]
pub async fn viewer_flag(
    pool: &crate::store::Db,
    item: i64,
    viewer: i64,
) -> Result<Option<String>, AppError> {
    Ok(crate::sql!(
        pool,
        optional,
        "SELECT note FROM item_flags WHERE item_id = $1 AND evaluator_id = $2",
        item,
        viewer
    )?)
}

/// The flag control: a button (key `f`) that opens the note, which Enter saves.
#[component]
pub fn FlagBox(study: i64, position: i64, csrf: String, flag: Option<String>) -> impl IntoView {
    let flagged = RwSignal::new(flag.is_some());
    let open = RwSignal::new(false);
    let note = RwSignal::new(flag.unwrap_or_default());
    let status = RwSignal::new(String::new());
    let csrf = StoredValue::new(csrf);
    let send = move |on: bool| {
        let text = note.get_untracked();
        status.set("saving…".into());
        leptos::task::spawn_local(async move {
            match flag_item(csrf.get_value(), study, position, on, text).await {
                Ok(()) => {
                    flagged.set(on);
                    open.set(false);
                    client::focus("item-keys");
                    if !on {
                        note.set(String::new());
                    }
                    status
                        .set(if on { "flagged for the researcher" } else { "flag removed" }.into());
                }
                Err(error) => status.set(format!("not saved: {error}")),
            }
        });
    };
    view! {
        <div class="flag" id="flag" data-flagged=move || flagged.get().to_string()>
            <button
                type="button"
                class="quiet"
                id="flag-toggle"
                aria-expanded=move || open.get().to_string()
                on:click=move |_| {
                    open.update(|o| *o = !*o);
                    if open.get_untracked() {
                        // Once the form is shown (the DOM updates after this handler).
                        request_animation_frame(|| client::focus("flag-note"));
                    }
                }
            >
                {move || if flagged.get() { "⚑ Flagged" } else { "⚐ Flag for the researcher" }}
                " " <kbd>"f"</kbd>
            </button>
            <form
                class="flag-form"
                hidden=move || !open.get()
                on:submit=move |event| {
                    event.prevent_default();
                    send(true);
                }
            >
                <label for="flag-note" class="visually-hidden">"Note for the researcher"</label>
                <input
                    type="text"
                    id="flag-note"
                    maxlength="2000"
                    placeholder="What should the researcher look at?"
                    prop:value=move || note.get()
                    on:input=move |event| note.set(event_target_value(&event))
                />
                <button type="submit">"Flag"</button>
                {move || flagged.get().then(|| view! {
                    <button type="button" class="quiet" id="flag-remove" on:click=move |_| send(false)>
                        "Remove flag"
                    </button>
                })}
            </form>
            <span class="flag-status" aria-live="polite">{move || status.get()}</span>
        </div>
    }
}
