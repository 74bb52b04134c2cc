//! The HTML shell and the router: which page answers which path.

use leptos::prelude::*;
use leptos_meta::{MetaTags, Title, provide_meta_context};
use leptos_router::{
    SsrMode, StaticSegment,
    components::{Route, Router, Routes},
    path,
};

use crate::auth::{Logout, current_viewer};
use crate::error::{AppError, ErrorTemplate};
use crate::pages::adjudicate::AdjudicatePage;
use crate::pages::home::HomePage;
use crate::pages::item::{ItemPage, QueuePage};
use crate::pages::login::{LoginPage, SetupPage};
use crate::pages::people::PeoplePage;
use crate::pages::results::ResultsPage;
use crate::pages::settings::SettingsPage;
use crate::pages::shop::ShopPage;
use crate::pages::study::StudyPage;
use crate::pages::upload::UploadPage;

/// The document around the app, rendered on the server only.
pub fn shell(options: LeptosOptions) -> impl IntoView {
    view! {
        <!DOCTYPE html>
        <html lang="en">
            <head>
                <meta charset="utf-8"/>
                <meta name="viewport" content="width=device-width, initial-scale=1"/>
                <link rel="stylesheet" id="leptos" href=crate::assets::stylesheet_href(&options)/>
                <AutoReload options=options.clone()/>
                <HydrationScripts options/>
                <MetaTags/>
            </head>
            <body>
                <App/>
            </body>
        </html>
    }
}

/// The application: every route of the workbench.
///
/// Routes render with `SsrMode::Async` so the complete page arrives in the
/// first response; out-of-order streaming would hide content from clients
/// without JavaScript.
#[component]
pub fn App() -> impl IntoView {
    provide_meta_context();
    view! {
        <Title text="Shopkeeper workbench"/>
        <Router>
            <header class="topbar">
                <a class="brand" href="/">"Shopkeeper workbench"</a>
                <SignedIn/>
            </header>
            <main>
                <Routes fallback=|| {
                    view! { <ErrorTemplate error=AppError::NotFound/> }
                }>
                    <Route path=StaticSegment("") view=HomePage ssr=SsrMode::Async/>
                    <Route path=StaticSegment("login") view=LoginPage ssr=SsrMode::Async/>
                    <Route path=StaticSegment("setup") view=SetupPage ssr=SsrMode::Async/>
                    <Route path=StaticSegment("people") view=PeoplePage ssr=SsrMode::Async/>
                    <Route path=StaticSegment("settings") view=SettingsPage ssr=SsrMode::Async/>
                    <Route path=StaticSegment("shop") view=ShopPage ssr=SsrMode::Async/>
                    <Route path=path!("/studies/new") view=UploadPage ssr=SsrMode::Async/>
                    <Route path=path!("/studies/:study") view=StudyPage ssr=SsrMode::Async/>
                    <Route path=path!("/studies/:study/results") view=ResultsPage ssr=SsrMode::Async/>
                    <Route path=path!("/studies/:study/adjudicate/:position") view=AdjudicatePage ssr=SsrMode::Async/>
                    <Route path=path!("/studies/:study/queue") view=QueuePage ssr=SsrMode::Async/>
                    <Route
                        path=path!("/studies/:study/items/:position")
                        view=ItemPage
                        ssr=SsrMode::Async
                    />
                </Routes>
            </main>
        </Router>
    }
}

/// Who is signed in, with a sign-out button; or a sign-in link.
#[component]
fn SignedIn() -> impl IntoView {
    let logout = ServerAction::<Logout>::new();
    // Asked again on every navigation, so signing in or out shows at once.
    let location = leptos_router::hooks::use_location();
    let viewer = Resource::new(move || location.pathname.get(), |_| current_viewer());
    view! {
        <Suspense fallback=|| ()>
            {move || {
                viewer.get().map(|v| match v {
                    Ok(Some(v)) => view! {
                        <span class="who-am-i" id="who-am-i">{format!("{} ({})", v.name, v.role.code())}</span>
                        <a href="/shop" class="shop-link">"Live shop"</a>
                        <a href="/settings" class="settings-link">"Settings"</a>
                        <ActionForm action=logout attr:class="logout">
                            <input type="hidden" name="csrf" value=v.csrf/>
                            <button type="submit">"Sign out"</button>
                        </ActionForm>
                    }.into_any(),
                    _ => view! { <a href="/login" class="sign-in">"Sign in"</a> }.into_any(),
                })
            }}
        </Suspense>
    }
}
