//! The results page follows the labels while it is open (issue 21, 9): every [`LIVE_EVERY`] it
//! asks for the fingerprint of the study's labels and adjudications (`data::labels_version`)
//! — a cheap query — and only when that moved are the numbers computed again. Nothing runs in
//! a background tab or with the switch off.

use leptos::prelude::*;

use crate::error::AppError;

/// The fingerprint of the study's labels and adjudications (see `ResultsView::version`).
#[server(endpoint = "results_version")]
pub async fn results_version(study: i64) -> Result<String, AppError> {
    let state = expect_context::<crate::state::AppState>();
    crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    super::data::labels_version(&state.pool, study).await
}

/// How often an open results page asks whether anything changed.
pub const LIVE_EVERY: std::time::Duration = std::time::Duration::from_secs(5);

/// The switch and the time of the last check.
#[derive(Clone, Copy)]
pub struct Live {
    pub on: RwSignal<bool>,
    pub checked: RwSignal<Option<String>>,
}

/// Asks for the fingerprint of `study()`'s labels every [`LIVE_EVERY`] and moves `changes`
/// when it differs from `shown` (the fingerprint of the numbers on screen).
pub fn watch(
    study: impl Fn() -> Option<i64> + Clone + 'static,
    shown: StoredValue<String>,
    changes: RwSignal<u64>,
) -> Live {
    let live = Live { on: RwSignal::new(true), checked: RwSignal::new(None) };
    Effect::new(move |_| {
        let study = study.clone();
        let Ok(handle) = set_interval_with_handle(
            move || {
                let Some(study) = study() else { return };
                if !live.on.get_untracked() || crate::client::hidden() {
                    return;
                }
                leptos::task::spawn_local(async move {
                    if let Ok(version) = results_version(study).await {
                        live.checked.set(Some(crate::client::clock_now()));
                        if !shown.get_value().is_empty() && version != shown.get_value() {
                            shown.set_value(version);
                            changes.update(|c| *c += 1);
                        }
                    }
                });
            },
            LIVE_EVERY,
        ) else {
            return;
        };
        on_cleanup(move || handle.clear());
    });
    live
}

/// "Live: …" with its switch and the time of the last check.
#[component]
pub fn LiveSwitch(live: Live) -> impl IntoView {
    view! {
        <p class="live muted" id="live" aria-live="polite">
            <label>
                <input type="checkbox" id="live-toggle" prop:checked=move || live.on.get()
                    on:change=move |ev| live.on.set(event_target_checked(&ev))/>
                " Live: the numbers follow the evaluators' labels"
            </label>
            {move || live.checked.get().map(|at| format!(" · checked {at}"))}
        </p>
    }
}
