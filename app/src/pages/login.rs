//! Signing in, and creating the first researcher account on a fresh workbench. Both forms work
//! without JavaScript (they post to their server functions, which redirect).

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::use_query_map;

use crate::auth::{Login, Setup, needs_setup};

#[component]
pub fn LoginPage() -> impl IntoView {
    let login = ServerAction::<Login>::new();
    let next = use_query_map().read_untracked().get("next").unwrap_or_default();
    let setup = Resource::new(|| (), |_| needs_setup());
    view! {
        <Title text="Sign in · Shopkeeper workbench"/>
        <section class="panel narrow">
            <h1>"Sign in"</h1>
            <ActionForm action=login attr:id="login-form">
                <input type="hidden" name="next" value=next/>
                <label>"Name" <input type="text" name="name" autocomplete="username" required autofocus/></label>
                <label>
                    "Password"
                    <input type="password" name="password" autocomplete="current-password" required/>
                </label>
                <button type="submit">"Sign in"</button>
            </ActionForm>
            <FormError message=Signal::derive(move || error_text(&login.value().get()))/>
            <Suspense fallback=|| ()>
                {move || {
                    setup.get().and_then(Result::ok).filter(|&needed| needed).map(|_| view! {
                        <p class="notice">
                            "This workbench has no accounts yet: "
                            <a href="/setup">"create the first researcher account"</a>
                            "."
                        </p>
                    })
                }}
            </Suspense>
        </section>
    }
}

#[component]
pub fn SetupPage() -> impl IntoView {
    let setup = ServerAction::<Setup>::new();
    let needed = Resource::new(|| (), |_| needs_setup());
    view! {
        <Title text="Set up · Shopkeeper workbench"/>
        <Suspense fallback=|| ()>
            {move || {
                needed.get().map(|n| match n {
                    Ok(false) => view! {
                        <section class="panel narrow" id="already-set-up">
                            <h1>"Already set up"</h1>
                            <p>
                                "This workbench has accounts. "
                                <a href="/login">"Sign in"</a>
                                "; a researcher creates further accounts on People."
                            </p>
                        </section>
                    }
                    .into_any(),
                    _ => view! { <SetupForm setup/> }.into_any(),
                })
            }}
        </Suspense>
    }
}

/// The first researcher account's form (while the workbench has no account).
#[component]
fn SetupForm(setup: ServerAction<Setup>) -> impl IntoView {
    view! {
        <section class="panel narrow">
            <h1>"Create the first researcher account"</h1>
            <p class="lede">
                "Researchers import studies, create evaluator accounts and read the results. "
                "This form works only while the workbench has no account."
            </p>
            <ActionForm action=setup attr:id="setup-form">
                <label>"Name" <input type="text" name="name" autocomplete="username" required/></label>
                <label>
                    "Password (at least 8 characters)"
                    <input type="password" name="password" autocomplete="new-password" required minlength="8"/>
                </label>
                <label>
                    "Password again"
                    <input type="password" name="confirm" autocomplete="new-password" required minlength="8"/>
                </label>
                <button type="submit">"Create account"</button>
            </ActionForm>
            <FormError message=Signal::derive(move || error_text(&setup.value().get()))/>
        </section>
    }
}

/// The message of a failed submit.
pub fn error_text<T>(value: &Option<Result<T, crate::AppError>>) -> Option<String> {
    match value {
        Some(Err(e)) => Some(e.to_string()),
        _ => None,
    }
}

/// The last submit's error, if it failed.
#[component]
pub fn FormError(message: Signal<Option<String>>) -> impl IntoView {
    move || message.get().map(|m| view! { <p class="error" role="alert">{m}</p> })
}
