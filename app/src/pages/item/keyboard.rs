//! Keyboard-first labeling: every action of the item screen has a key, listed on screen by
//! [`Help`]. Keys are ignored while typing in a text field (Escape leaves it). Which key does
//! what is the evaluator's own [`KeyMap`]; switched off, only Esc acts.

use leptos::prelude::*;
use leptos_router::hooks::use_navigate;

use super::keymap::{COMMANDS, Command, KeyMap, pressed};
use super::labeling::{Card, Context, LabelState};
use crate::client;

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
    /// The viewer's keys.
    pub map: KeyMap,
}

/// Listens for keys on the window while the item screen is shown.
pub fn install(keys: Shortcuts) {
    let navigate = use_navigate();
    let handle = window_event_listener(leptos::ev::keydown, move |event| {
        if event.meta_key() {
            return;
        }
        let key = event.key();
        let modified = event.ctrl_key() || event.alt_key();
        let command = keys
            .map
            .enabled
            .then(|| keys.map.command(&pressed(&key, event.ctrl_key(), event.alt_key())))
            .flatten();
        if keys.guidelines.get_untracked() {
            if key == "Escape" || command == Some(Command::Guidelines) {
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
        let fixed = match (modified, key.as_str()) {
            (false, "Escape") => Some(Fixed::Escape),
            _ if !keys.map.enabled || modified => None,
            (_, "ArrowRight") => Some(Fixed::Next),
            (_, "ArrowLeft") => Some(Fixed::Previous),
            (_, digit)
                if digit.len() == 1 && digit.as_bytes()[0].is_ascii_digit() && digit != "0" =>
            {
                Some(Fixed::Digit(usize::from(digit.as_bytes()[0] - b'0')))
            }
            _ => None,
        };
        let handled = match (fixed, command) {
            (Some(Fixed::Digit(n)), _) => {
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
            (_, Some(Command::Correct)) => {
                label("correct");
                keys.picking.set(false);
                advance();
                true
            }
            (_, Some(Command::CannotJudge)) => {
                label("cannot_judge");
                keys.picking.set(false);
                advance();
                true
            }
            (_, Some(Command::AllCorrect)) => {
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
            (_, Some(Command::Incorrect)) => {
                label("incorrect");
                keys.picking.set(true);
                true
            }
            (_, Some(Command::Comment)) => {
                client::focus(&format!("comment-{selected}"));
                true
            }
            (_, Some(Command::Undo)) => {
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
            (Some(Fixed::Escape), _) => {
                keys.picking.set(false);
                true
            }
            (_, Some(Command::Flag)) => {
                client::click("flag-toggle");
                true
            }
            (_, Some(Command::Guidelines)) => {
                keys.guidelines.set(true);
                true
            }
            (Some(Fixed::Next), _) | (_, Some(Command::Next)) => {
                go(&keys.ctx, keys.next.as_deref(), &navigate)
            }
            (Some(Fixed::Previous), _) | (_, Some(Command::Previous)) => {
                go(&keys.ctx, keys.previous.as_deref(), &navigate)
            }
            (_, Some(Command::NextOpen)) => go(&keys.ctx, keys.next_open.as_deref(), &navigate),
            (_, Some(Command::List)) => go(&keys.ctx, Some(&keys.queue), &navigate),
            (None, None) => false,
        };
        if handled {
            event.prevent_default();
        }
    });
    on_cleanup(move || handle.remove());
}

/// The keys whose meaning no map changes.
#[derive(Clone, Copy)]
enum Fixed {
    Digit(usize),
    Escape,
    Next,
    Previous,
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

/// The shortcut list, always on screen beside the outputs: the evaluator's own keys, or a
/// note that they are off, with a link to change them.
#[component]
pub fn Help(map: KeyMap) -> impl IntoView {
    let rows = map.enabled.then(|| {
        let fixed = [
            ("1 – 9", "select output (while picking a category: choose that category)"),
            ("→ / ←", "next / previous item"),
        ];
        let own: Vec<(String, &str)> =
            COMMANDS.iter().zip(&map.keys).map(|((_, _, what), key)| (key.clone(), *what)).collect();
        view! {
            <dl>
                {fixed.iter().map(|(key, what)| view! { <dt><kbd>{*key}</kbd></dt><dd>{*what}</dd> }).collect_view()}
                {own.into_iter().map(|(key, what)| view! { <dt><kbd>{key}</kbd></dt><dd>{what}</dd> }).collect_view()}
                <dt><kbd>"Esc"</kbd></dt>
                <dd>"stop picking a category / leave the comment box / close the guidelines"</dd>
            </dl>
        }
        .into_any()
    });
    let off = (!map.enabled).then(|| {
        view! {
            <p class="muted" id="shortcuts-off">
                "Shortcuts are off: Tab reaches every control; Esc leaves a text box."
            </p>
        }
        .into_any()
    });
    view! {
        <aside class="keys" id="item-keys" tabindex="-1" aria-label="Keyboard shortcuts">
            <h2>"Keyboard"</h2>
            {rows}
            {off}
            <p><a href="/settings" id="change-keys">"Change or switch off the keys"</a></p>
        </aside>
    }
}
