//! The study's guidelines as an overlay on the item screen (issue 20, 10): open by itself on an
//! evaluator's first entry, and on `?` or its button at any time; Esc, `?` or the close button
//! dismiss it, and keyboard focus moves to its top while it is open.

use leptos::prelude::*;

use crate::client;

/// `return_to` is the id of the element that takes focus back when the overlay closes (the
/// selected output, so the keys and the focus ring stay on one output).
#[component]
pub fn Guidelines(html: String, open: RwSignal<bool>, return_to: Signal<String>) -> impl IntoView {
    // Focus goes to the close button when the overlay opens, and back to `return_to` after.
    Effect::new(move |was_open: Option<bool>| {
        let now = open.get();
        if now {
            // The sheet itself, so reading starts at the top (Tab reaches the close button).
            request_animation_frame(|| client::focus("guidelines-sheet"));
        } else if was_open == Some(true) {
            client::focus(&return_to.get_untracked());
        }
        now
    });
    view! {
        <button type="button" class="quiet" id="guidelines-open" on:click=move |_| open.set(true)>
            "Guidelines " <kbd>"?"</kbd>
        </button>
        <div class="overlay" id="guidelines" hidden=move || !open.get()>
            <div
                class="sheet"
                id="guidelines-sheet"
                tabindex="-1"
                role="dialog"
                aria-modal="true"
                aria-labelledby="guidelines-title"
            >
                <h2 id="guidelines-title">"Guidelines"</h2>
                <div class="guidelines-text" inner_html=html></div>
                <button type="button" id="guidelines-close" on:click=move |_| open.set(false)>
                    "Close " <kbd>"Esc"</kbd>
                </button>
            </div>
        </div>
    }
}
