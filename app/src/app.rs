//! The HTML shell and the router: which page answers which path.

use leptos::prelude::*;
use leptos_meta::{MetaTags, Stylesheet, Title, provide_meta_context};
use leptos_router::{
    SsrMode, StaticSegment,
    components::{Route, Router, Routes},
    path,
};

use crate::error::{AppError, ErrorTemplate};
use crate::pages::home::HomePage;
use crate::pages::item::ItemPage;

/// The document around the app, rendered on the server only.
pub fn shell(options: LeptosOptions) -> impl IntoView {
    view! {
        <!DOCTYPE html>
        <html lang="en">
            <head>
                <meta charset="utf-8"/>
                <meta name="viewport" content="width=device-width, initial-scale=1"/>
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
        <Stylesheet id="leptos" href="/pkg/shopkeeper.css"/>
        <Title text="Shopkeeper workbench"/>
        <Router>
            <header class="topbar">
                <a class="brand" href="/">"Shopkeeper workbench"</a>
            </header>
            <main>
                <Routes fallback=|| {
                    view! { <ErrorTemplate error=AppError::NotFound/> }
                }>
                    <Route path=StaticSegment("") view=HomePage ssr=SsrMode::Async/>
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
