//! The signed-in person's own settings: for now the item screen's keyboard shortcuts (issue
//! 20, 14; WCAG 2.1.4) — switched off, or each command on a key of the evaluator's choosing.

use leptos::prelude::*;
use leptos_meta::Title;

use super::item::keymap::{COMMANDS, KeyMap};
use super::login::{FormError, error_text};
use crate::auth::{Viewer, current_viewer};
use crate::error::{AppError, ErrorTemplate};

/// The viewer's shortcuts (the defaults until they save their own).
#[server(endpoint = "shortcuts")]
pub async fn get_shortcuts() -> Result<KeyMap, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(None).await?;
    stored(&state.pool, viewer.id).await
}

#[cfg(feature = "ssr")]
pub async fn stored(pool: &crate::store::Db, user: i64) -> Result<KeyMap, AppError> {
    let json =
        crate::sql!(pool, optional, "SELECT shortcuts FROM users WHERE id = $1", user)?.flatten();
    Ok(KeyMap::from_stored(json.as_deref()))
}

/// Saves the viewer's shortcuts: `enabled` is the checkbox (absent = off), `keys` one key per
/// command in `COMMANDS` order; `reset` puts the defaults back.
#[server(endpoint = "save_shortcuts")]
pub async fn save_shortcuts(
    csrf: String,
    enabled: Option<String>,
    keys: Vec<String>,
    reset: Option<String>,
) -> Result<(), AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(None).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let json = if reset.is_some() {
        None
    } else {
        let map = KeyMap::checked(enabled.is_some(), keys).map_err(AppError::BadRequest)?;
        Some(serde_json::to_string(&map).map_err(|_| AppError::Internal)?)
    };
    crate::sql!(
        &state.writer,
        execute,
        "UPDATE users SET shortcuts = $1 WHERE id = $2",
        json,
        viewer.id
    )?;
    Ok(())
}

#[component]
pub fn SettingsPage() -> impl IntoView {
    let viewer = Resource::new(|| (), |_| current_viewer());
    view! {
        <Title text="Your settings · Shopkeeper workbench"/>
        <Suspense fallback=|| view! { <p class="muted">"Loading…"</p> }>
            {move || {
                viewer.get().map(|v| match v {
                    Ok(Some(v)) => view! { <Settings viewer=v/> }.into_any(),
                    Ok(None) => view! { <ErrorTemplate error=AppError::Unauthorized/> }.into_any(),
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}

#[component]
fn Settings(viewer: Viewer) -> impl IntoView {
    let save = ServerAction::<SaveShortcuts>::new();
    let map = Resource::new(move || save.version().get(), |_| get_shortcuts());
    let saved = move || save.value().get().is_some_and(|r| r.is_ok());
    view! {
        <section class="panel settings">
            <h1>"Your settings"</h1>
            <h2>"Keyboard shortcuts of the item screen"</h2>
            <p class="muted">
                "Switch the one-key shortcuts off if they get in the way of speech input or other "
                "assistive software, or give a command another key: one character, a key such as "
                <kbd>"F2"</kbd> ", or either with " <kbd>"Alt+"</kbd> " or " <kbd>"Ctrl+"</kbd>
                " in front. The digits 1 – 9 (outputs and categories), Esc and the arrow keys keep "
                "their meaning; with the shortcuts off, every control is reached with Tab."
            </p>
            <Suspense fallback=|| ()>
                {move || map.get().map(|m| match m {
                    Ok(m) => {
                        let csrf = viewer.csrf.clone();
                        view! {
                            <ActionForm action=save attr:id="shortcuts">
                                <input type="hidden" name="csrf" value=csrf/>
                                <label class="check">
                                    <input type="checkbox" name="enabled" value="on" checked=m.enabled/>
                                    " Use the keyboard shortcuts"
                                </label>
                                <table class="keymap">
                                    <thead><tr><th scope="col">"Key"</th><th scope="col">"Command"</th></tr></thead>
                                    <tbody>
                                        {COMMANDS.iter().zip(m.keys).enumerate().map(|(i, ((_, default, what), key))| view! {
                                            <tr>
                                                <td>
                                                    <input
                                                        type="text"
                                                        name=format!("keys[{i}]")
                                                        value=key
                                                        maxlength="16"
                                                        size="8"
                                                        required
                                                        aria-label=format!("Key for: {what}")
                                                        data-default=*default
                                                    />
                                                </td>
                                                <td>{*what}</td>
                                            </tr>
                                        }).collect_view()}
                                    </tbody>
                                </table>
                                <button type="submit">"Save shortcuts"</button>
                                " "
                                <button type="submit" name="reset" value="1" class="secondary">"Back to the defaults"</button>
                            </ActionForm>
                        }.into_any()
                    }
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })}
            </Suspense>
            <p class="notice" id="shortcuts-saved" role="status" hidden=move || !saved()>"Saved."</p>
            <FormError message=Signal::derive(move || error_text(&save.value().get()))/>
        </section>
    }
}
