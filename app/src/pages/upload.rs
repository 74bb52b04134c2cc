//! Importing a study from the browser (researchers only): a plain multipart form posted to the
//! server's `/studies/upload` route, which stores the study in one transaction and redirects to
//! it, or back here with a one-line error naming the file and line at fault.

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::use_query_map;

use crate::auth::{Role, current_viewer};
use crate::error::{AppError, ErrorTemplate};

/// The error message of a redirect back to the form, if this server signed it
/// (`crate::notice`): text merely typed into a link is never shown.
#[server(endpoint = "upload_notice")]
pub async fn upload_notice(error: String, sig: String) -> Result<Option<String>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    Ok(crate::notice::verify(state.notice_key.as_slice(), &error, &sig).then_some(error))
}

#[component]
pub fn UploadPage() -> impl IntoView {
    let viewer = Resource::new(|| (), |_| current_viewer());
    let query = use_query_map();
    let (error, sig) = query.with_untracked(|q| (q.get("error"), q.get("sig")));
    // What was typed before a refused import (the server sends it back with the error).
    let typed = |key: &str, default: &str| {
        query.with_untracked(|q| q.get(key)).unwrap_or_else(|| default.to_owned())
    };
    let (name, overlap, seed) =
        (typed("name", ""), typed("overlap", "0.11"), typed("seed", "2021"));
    let notice = Resource::new(
        move || (error.clone(), sig.clone()),
        |(error, sig)| async move {
            match (error, sig) {
                (Some(error), Some(sig)) => upload_notice(error, sig).await.ok().flatten(),
                _ => None,
            }
        },
    );
    view! {
        <Title text="New study · Shopkeeper workbench"/>
        <Suspense fallback=|| ()>
            {move || {
                let error = notice.get().flatten();
                let (name, overlap, seed) = (name.clone(), overlap.clone(), seed.clone());
                viewer.get().map(move |v| match v {
                    Ok(Some(v)) if v.role == Role::Researcher => view! {
                        <section class="panel narrow">
                            <h1>"Import a study"</h1>
                            <p class="lede">
                                "An evaluation set is either the paper authors' "
                                <code>"predictions-458.csv"</code>
                                " together with its "
                                <code>"handmade_database_0-NN.csv"</code>
                                " files, or an evaluation-set JSON written by "
                                <code>"shopkeeper reproduce"</code>
                                " (" <code>"study.json"</code> "). Select all files at once."
                            </p>
                            {error.map(|e| view! { <p class="error" role="alert" id="upload-error">{e}</p> })}
                            <form method="post" action="/studies/upload" enctype="multipart/form-data" id="upload-form">
                                <input type="hidden" name="csrf" value=v.csrf/>
                                <label>"Study name" <input type="text" name="name" required maxlength="200" value=name/></label>
                                <label>"Files" <input type="file" name="files" multiple required accept=".csv,.json"/></label>
                                <label>
                                    "Overlap subset for second evaluators (share of items)"
                                    <input type="number" name="overlap" min="0" max="1" step="0.01" value=overlap/>
                                </label>
                                <label>"Seed of the overlap draw" <input type="number" name="seed" value=seed/></label>
                                <p class="hint">"The seed only picks the overlap subset; the order of the outputs on screen comes from a secret key the server draws for each study."</p>
                                <button type="submit">"Import"</button>
                            </form>
                        </section>
                    }.into_any(),
                    Ok(Some(_)) => view! { <ErrorTemplate error=AppError::Forbidden/> }.into_any(),
                    Ok(None) => view! { <ErrorTemplate error=AppError::Unauthorized/> }.into_any(),
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Suspense>
    }
}
