//! `POST /studies/upload`: the researchers' import form. The files land in a temporary folder,
//! are read by the same readers as `shopkeeper import`, and the study is stored in one
//! transaction; the browser is sent to the new study, or back to the form with a one-line error.

use std::path::Path;

use app::auth::{Role, ssr as auth};
use app::state::AppState;
use axum::extract::{Multipart, State};
use axum::response::{IntoResponse, Redirect, Response};
use http::HeaderMap;
use learn::evalset::EvalSet;

/// The largest upload accepted (the authors' 458-turn file is 1.1 MB).
pub const MAX_UPLOAD_BYTES: usize = 64 * 1024 * 1024;

/// What the researcher typed into the form's text fields, sent back with an error so the form
/// keeps it (bounded, control characters dropped; shown only as input values).
#[derive(Default)]
struct Typed {
    name: String,
    overlap: String,
    seed: String,
}

impl Typed {
    fn keep(text: &str, most: usize) -> String {
        text.chars().filter(|c| !c.is_control()).take(most).collect()
    }

    /// `&name=…&overlap=…&seed=…` for the fields that were read.
    fn query(&self) -> String {
        let mut q = form_urlencoded::Serializer::new(String::new());
        for (key, value) in [("name", &self.name), ("overlap", &self.overlap), ("seed", &self.seed)]
        {
            if !value.is_empty() {
                q.append_pair(key, value);
            }
        }
        let q = q.finish();
        if q.is_empty() { q } else { format!("&{q}") }
    }
}

struct Form {
    csrf: String,
    name: String,
    overlap: f64,
    seed: i64,
    files: Vec<(String, Vec<u8>)>,
}

pub async fn upload(
    State(state): State<AppState>,
    headers: HeaderMap,
    multipart: Multipart,
) -> Response {
    let viewer = match auth::session_token_in(&headers) {
        Some(token) => auth::viewer_of(&state.pool, &token).await.ok().flatten(),
        None => None,
    };
    let Some(viewer) = viewer else {
        return Redirect::to("/login?next=/studies/new").into_response();
    };
    if viewer.role != Role::Researcher {
        return (http::StatusCode::FORBIDDEN, "your account may not import studies")
            .into_response();
    }
    let mut typed = Typed::default();
    match import(&state, &viewer, multipart, &mut typed).await {
        Ok(id) => Redirect::to(&format!("/studies/{id}")).into_response(),
        Err(message) => {
            tracing::info!("study upload refused: {message}");
            // Signed, so the form shows only messages this server wrote (`app::notice`); what
            // was typed comes back as plain values for the form's fields.
            let query = app::notice::error_query(state.notice_key.as_slice(), &message);
            Redirect::to(&format!("/studies/new?{query}{}", typed.query())).into_response()
        }
    }
}

async fn import(
    state: &AppState,
    viewer: &app::auth::Viewer,
    multipart: Multipart,
    typed: &mut Typed,
) -> Result<i64, String> {
    let form = read_form(multipart, typed).await?;
    auth::check_csrf(viewer, &form.csrf).map_err(|e| e.to_string())?;
    if form.files.is_empty() {
        return Err("choose the files to import".into());
    }
    let (set, format) = read_set(&form.files)?;
    // Errors of the storing step name the uploaded file(s) too.
    let names: Vec<&str> = form.files.iter().map(|(name, _)| name.as_str()).collect();
    let files = names.join(", ");
    let imported =
        crate::study::import_with(&state.pool, &form.name, format, form.seed, form.overlap, &set)
            .await
            .map_err(|e| match e {
                crate::study::StudyError::Sql(e) => {
                    tracing::error!("study upload: {e}");
                    format!(
                        "{files}: the study could not be stored; the server log has the details"
                    )
                }
                crate::study::StudyError::Exists(_) | crate::study::StudyError::EmptyName => {
                    e.to_string()
                }
                other => format!("{files}: {other}"),
            })?;
    Ok(imported.study_id)
}

async fn read_form(mut multipart: Multipart, typed: &mut Typed) -> Result<Form, String> {
    let mut form = Form {
        csrf: String::new(),
        name: String::new(),
        overlap: 0.11,
        seed: 2021,
        files: Vec::new(),
    };
    while let Some(field) =
        multipart.next_field().await.map_err(|e| format!("unreadable upload: {e}"))?
    {
        let name = field.name().unwrap_or_default().to_owned();
        let file_name = field.file_name().map(str::to_owned);
        let bytes = field.bytes().await.map_err(|e| format!("unreadable upload: {e}"))?;
        let text = || String::from_utf8_lossy(&bytes).trim().to_owned();
        match name.as_str() {
            "csrf" => form.csrf = text(),
            "name" => {
                form.name = text();
                typed.name = Typed::keep(&form.name, 200);
            }
            "overlap" => {
                typed.overlap = Typed::keep(&text(), 32);
                form.overlap = text()
                    .parse()
                    .map_err(|_| format!("overlap share {:?} is not a number", text()))?
            }
            "seed" => {
                typed.seed = Typed::keep(&text(), 32);
                form.seed =
                    text().parse().map_err(|_| format!("seed {:?} is not an integer", text()))?
            }
            "files" => {
                if let Some(file_name) = file_name.filter(|n| !n.is_empty()) {
                    form.files.push((file_name, bytes.to_vec()));
                }
            }
            other => return Err(format!("unexpected form field {other:?}")),
        }
    }
    Ok(form)
}

/// Reads the uploaded files as an evaluation set: one JSON evaluation set, or the authors'
/// predictions CSV plus its database CSVs.
fn read_set(files: &[(String, Vec<u8>)]) -> Result<(EvalSet, &'static str), String> {
    let file_name =
        |name: &str| Path::new(name).file_name().map(|n| n.to_string_lossy().into_owned());
    if let [(name, bytes)] = files
        && name.ends_with(".json")
    {
        // A byte-order mark is accepted, as the CSV readers accept it.
        let bytes = bytes.strip_prefix(b"\xEF\xBB\xBF").unwrap_or(bytes);
        let text = std::str::from_utf8(bytes).map_err(|e| {
            let line = bytes[..e.valid_up_to()].iter().filter(|&&b| b == b'\n').count() + 1;
            format!("{name}:{line}: not UTF-8 text")
        })?;
        let set: EvalSet = serde_json::from_str(text)
            .map_err(|e| format!("{name}:{}: not an evaluation set: {e}", e.line()))?;
        return Ok((set, "ours"));
    }
    let folder = tempfile::tempdir().map_err(|e| format!("cannot stage the upload: {e}"))?;
    let databases = folder.path().join("databases");
    std::fs::create_dir(&databases).map_err(|e| format!("cannot stage the upload: {e}"))?;
    let mut predictions = None;
    for (name, bytes) in files {
        let base = file_name(name).ok_or_else(|| format!("{name:?} is not a file name"))?;
        let header = bytes.split(|&b| b == b'\n').next().unwrap_or_default();
        let is_predictions =
            String::from_utf8_lossy(header).contains("PROPOSED_PRED_SHOPKEEPER_SPEECH");
        let target = if is_predictions {
            if predictions.is_some() {
                return Err("upload one predictions file at a time".into());
            }
            let path = folder.path().join(&base);
            predictions = Some(path.clone());
            path
        } else if base.ends_with(".csv") {
            databases.join(&base)
        } else {
            return Err(format!(
                "{base}: expected a .csv predictions or database file, or one .json evaluation set"
            ));
        };
        std::fs::write(&target, bytes).map_err(|e| format!("cannot stage {base}: {e}"))?;
    }
    let predictions = predictions.ok_or_else(|| {
        "no predictions file among the upload (the authors' format has a PROPOSED_PRED_SHOPKEEPER_SPEECH column)"
            .to_owned()
    })?;
    let set = learn::evalset::doering2021::read(&predictions, &databases)
        .map_err(|e| e.to_string().replace(&format!("{}/", folder.path().display()), ""))?;
    Ok((set, "doering2021"))
}
