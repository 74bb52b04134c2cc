//! Keyboard-first labeling: every action of the item screen has a key, listed on screen by
//! [`Help`]. Keys are ignored while typing in a text field (Escape leaves it).

use leptos::prelude::*;
use leptos_router::hooks::use_navigate;

use super::labeling::{Card, Context, LabelState};
use crate::client;

/// The shortcuts, as [`Help`] shows them.
pub const SHORTCUTS: [(&str, &str); 14] = [
    ("1 – 9", "select output (while picking a category: choose that category)"),
    ("c", "selected output is correct"),
    ("i", "selected output is incorrect, then 1 – 9 for the error category"),
    ("u", "cannot judge the selected output"),
    ("a", "every output not yet labelled is correct"),
    ("m", "write a comment on the selected output"),
    ("z", "undo the last change"),
    ("f", "flag the item for the researcher, with a note (Enter saves)"),
    ("n or →", "next item"),
    ("p or ←", "previous item"),
    ("N", "next item not done (Shift + n)"),
    ("l", "the list of all your items"),
    ("?", "show or hide the guidelines"),
    ("Esc", "stop picking a category / leave the comment box / close the guidelines"),
];

/// What the key handler acts on.
pub struct Shortcuts {
    pub ctx: Context,
    pub cards: Vec<Card>,
    pub categories: Vec<String>,
    pub selected: RwSignal<usize>,
    pub picking: RwSignal<bool>,
    pub undo: StoredValue<Vec<(usize, LabelState)>>,
    pub previous: Option<String>,
    pub next: Option<String>,
    /// Whether the guidelines overlay is open: it takes `?` and Esc, and no other key acts.
    pub guidelines: RwSignal<bool>,
    pub next_open: Option<String>,
    /// The viewer's item list.
    pub queue: String,
}

/// Listens for keys on the window while the item screen is shown.
pub fn install(keys: Shortcuts) {
    let navigate = use_navigate();
    let handle = window_event_listener(leptos::ev::keydown, move |event| {
        if event.ctrl_key() || event.meta_key() || event.alt_key() {
            return;
        }
        let key = event.key();
        if keys.guidelines.get_untracked() {
            if key == "Escape" || key == "?" {
                keys.guidelines.set(false);
                event.prevent_default();
            }
            return;
        }
        if client::typing_in_field(&event) {
            if key == "Escape" {
                client::focus("item-keys");
            }
            return;
        }
        let card = |d: usize| keys.cards.get(d.wrapping_sub(1)).copied();
        let selected = keys.selected.get_untracked();
        let advance = || {
            if selected < keys.cards.len() {
                keys.selected.set(selected + 1);
            }
        };
        let label = |code: &str| {
            if let Some(card) = card(selected) {
                let before = card.change(keys.ctx, |s| s.label = Some(code.to_owned()));
                keys.undo.update_value(|u| u.push((selected, before)));
            }
        };
        let handled = match key.as_str() {
            digit if digit.len() == 1 && digit.as_bytes()[0].is_ascii_digit() && digit != "0" => {
                let n = usize::from(digit.as_bytes()[0] - b'0');
                if keys.picking.get_untracked() {
                    if let (Some(category), Some(card)) =
                        (keys.categories.get(n - 1), card(selected))
                    {
                        let category = category.clone();
                        let before = card.change(keys.ctx, |s| s.category = Some(category));
                        keys.undo.update_value(|u| u.push((selected, before)));
                        keys.picking.set(false);
                        advance();
                    }
                } else if n <= keys.cards.len() {
                    keys.selected.set(n);
                }
                true
            }
            "c" => {
                label("correct");
                keys.picking.set(false);
                advance();
                true
            }
            "u" => {
                label("cannot_judge");
                keys.picking.set(false);
                advance();
                true
            }
            "a" => {
                // One undo step per output, so `z` takes them back one at a time.
                for (k, card) in keys.cards.iter().enumerate() {
                    if card.state.get_untracked().label.is_none() {
                        let before = card.change(keys.ctx, |s| s.label = Some("correct".into()));
                        keys.undo.update_value(|u| u.push((k + 1, before)));
                    }
                }
                keys.picking.set(false);
                true
            }
            "i" => {
                label("incorrect");
                keys.picking.set(true);
                true
            }
            "m" => {
                client::focus(&format!("comment-{selected}"));
                true
            }
            "z" => {
                if let Some((display, before)) = keys.undo.try_update_value(|u| u.pop()).flatten()
                    && let Some(card) = card(display)
                {
                    card.change(keys.ctx, |s| {
                        s.label = before.label;
                        s.category = before.category;
                        s.comment = before.comment;
                    });
                    keys.selected.set(display);
                    keys.picking.set(false);
                }
                true
            }
            "Escape" => {
                keys.picking.set(false);
                true
            }
            "f" => {
                client::click("flag-toggle");
                true
            }
            "?" => {
                keys.guidelines.set(true);
                true
            }
            "n" | "ArrowRight" => go(&keys.ctx, keys.next.as_deref(), &navigate),
            "p" | "ArrowLeft" => go(&keys.ctx, keys.previous.as_deref(), &navigate),
            "N" => go(&keys.ctx, keys.next_open.as_deref(), &navigate),
            "l" => go(&keys.ctx, Some(&keys.queue), &navigate),
            _ => false,
        };
        if handled {
            event.prevent_default();
        }
    });
    on_cleanup(move || handle.remove());
}

fn go(
    ctx: &Context,
    href: Option<&str>,
    navigate: &impl Fn(&str, leptos_router::NavigateOptions),
) -> bool {
    match href {
        Some(href) => {
            ctx.send_time();
            navigate(href, Default::default());
            true
        }
        None => false,
    }
}

/// The shortcut list, always on screen beside the outputs.
#[component]
pub fn Help() -> impl IntoView {
    view! {
        <aside class="keys" id="item-keys" tabindex="-1" aria-label="Keyboard shortcuts">
            <h2>"Keyboard"</h2>
            <dl>
                {SHORTCUTS
                    .iter()
                    .map(|(key, what)| view! { <dt><kbd>{*key}</kbd></dt><dd>{*what}</dd> })
                    .collect_view()}
            </dl>
        </aside>
    }
}
