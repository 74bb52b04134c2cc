//! Exports for researchers: the labels in the long schema of DESIGN.md (one row per label,
//! system unblinded, display position kept), the overlap subset wide (one row per unit, one
//! column per evaluator) for agreement tools, and the statistics as JSON in the shape of
//! `shopkeeper stats --json`. CSV is UTF-8 with RFC 4180 quoting (the `csv` crate), written
//! row by row into the response body.

use app::auth::{Role, ssr as auth};
use app::pages::results::data::{self, StoredLabel};
use app::state::AppState;
use axum::body::Body;
use axum::extract::{Path, Query, State};
use axum::response::{IntoResponse, Response};
use http::{HeaderMap, StatusCode, header};

/// The header of the long labels CSV (also what `shopkeeper stats --labels` reads).
pub const LABEL_COLUMNS: [&str; 15] = [
    "item_id",
    "interaction_id",
    "turn",
    "database_id",
    "fold",
    "subset",
    "system",
    "display_position",
    "evaluator",
    "label",
    "error_category",
    "comment",
    "created_at",
    "updated_at",
    "duration_ms",
];

#[derive(serde::Deserialize)]
pub struct StatsQuery {
    evaluator: Option<String>,
}

/// A refusal as a short plain-text response.
fn refuse(status: StatusCode, message: &str) -> Response {
    (status, message.to_owned()).into_response()
}

/// The researcher behind the request, or the response that refuses it.
async fn researcher(state: &AppState, headers: &HeaderMap) -> Result<(), Response> {
    let viewer = match auth::session_token_in(headers) {
        Some(token) => auth::viewer_of(&state.pool, &token).await.ok().flatten(),
        None => None,
    };
    match viewer {
        None => Err(refuse(StatusCode::UNAUTHORIZED, "sign in to export")),
        Some(v) if v.role != Role::Researcher => {
            Err(refuse(StatusCode::FORBIDDEN, "your account may not export results"))
        }
        Some(_) => Ok(()),
    }
}

/// The study's name and labels, for a researcher; otherwise the response that refuses.
async fn study_labels(
    state: &AppState,
    headers: &HeaderMap,
    study: i64,
) -> Result<(String, Vec<StoredLabel>), Response> {
    researcher(state, headers).await?;
    let name = app::sql!(&state.pool, optional, "SELECT name FROM studies WHERE id = $1", study)
        .map_err(|e| {
            tracing::error!("export: {e}");
            refuse(StatusCode::INTERNAL_SERVER_ERROR, "the export failed; see the server log")
        })?
        .ok_or_else(|| refuse(StatusCode::NOT_FOUND, "no such study"))?;
    let labels = data::stored_labels(&state.pool, study)
        .await
        .map_err(|e| refuse(e.status_code(), &e.to_string()))?;
    Ok((name, labels))
}

/// A file name made of the study's name (letters, digits, `-` and `_` only).
fn file_name(study: &str, suffix: &str) -> String {
    let stem: String = study
        .chars()
        .map(|c| if c.is_ascii_alphanumeric() || c == '-' || c == '_' { c } else { '_' })
        .collect();
    format!("{stem}-{suffix}")
}

/// Streams CSV rows: each row is encoded as it is sent, never the whole file at once. Every
/// cell is neutralised against spreadsheet formulas (`learn::stats::formula`: a leading
/// `= + - @`, tab or CR gets a `'`), so a comment such as `=HYPERLINK(…)` stays text.
fn csv_response(name: String, header_row: Vec<String>, rows: Vec<Vec<String>>) -> Response {
    let lines = std::iter::once(header_row).chain(rows).map(|row| {
        let mut writer =
            csv::WriterBuilder::new().terminator(csv::Terminator::CRLF).from_writer(Vec::new());
        let cells = row.iter().map(|cell| learn::stats::formula::neutralise(cell));
        writer
            .write_record(cells.map(|c| c.into_owned()))
            .and_then(|()| writer.flush().map_err(Into::into))?;
        writer.into_inner().map_err(|e| csv::Error::from(e.into_error()))
    });
    let stream = futures_util::stream::iter(lines.map(|r| r.map_err(std::io::Error::other)));
    (
        [
            (header::CONTENT_TYPE, "text/csv; charset=utf-8".to_owned()),
            (header::CONTENT_DISPOSITION, format!("attachment; filename=\"{name}\"")),
        ],
        Body::from_stream(stream),
    )
        .into_response()
}

pub async fn labels_csv(
    State(state): State<AppState>,
    Path(study): Path<i64>,
    headers: HeaderMap,
) -> Response {
    let (name, labels) = match study_labels(&state, &headers, study).await {
        Ok(found) => found,
        Err(refusal) => return refusal,
    };
    let rows = labels
        .into_iter()
        .map(|l| {
            vec![
                l.item_id.to_string(),
                l.interaction_id,
                l.turn.to_string(),
                l.database_id,
                l.fold.map(|f| f.to_string()).unwrap_or_default(),
                l.subset,
                l.system,
                l.display_position.to_string(),
                l.evaluator,
                l.label,
                l.error_category.unwrap_or_default(),
                l.comment,
                l.created_at,
                l.updated_at,
                l.duration_ms.to_string(),
            ]
        })
        .collect();
    let header_row = LABEL_COLUMNS.iter().map(|c| (*c).to_owned()).collect();
    // Deleting a study with labels needs an export made after its last label change.
    if let Err(error) = app::sql!(
        &state.pool,
        execute,
        {
            sqlite: "UPDATE studies SET labels_exported_at = strftime('%Y-%m-%dT%H:%M:%fZ', 'now')
         WHERE id = $1",
            postgres: "UPDATE studies SET labels_exported_at = shopkeeper_now()
         WHERE id = $1",
        },
        study,
    ) {
        tracing::error!(%error, "recording the labels export");
        return refuse(StatusCode::INTERNAL_SERVER_ERROR, "the export failed; see the server log");
    }
    csv_response(file_name(&name, "labels.csv"), header_row, rows)
}

pub async fn overlap_csv(
    State(state): State<AppState>,
    Path(study): Path<i64>,
    headers: HeaderMap,
) -> Response {
    let (name, labels) = match study_labels(&state, &headers, study).await {
        Ok(found) => found,
        Err(refusal) => return refusal,
    };
    let mut evaluators: Vec<String> = labels.iter().map(|l| l.evaluator.clone()).collect();
    evaluators.sort();
    evaluators.dedup();
    // Units labelled by more than one evaluator: the overlap subset as labelled so far.
    let mut units: std::collections::BTreeMap<(i64, String), Vec<&StoredLabel>> =
        Default::default();
    for l in &labels {
        units.entry((l.position, l.system.clone())).or_default().push(l);
    }
    let rows = units
        .into_values()
        .filter(|ls| ls.len() > 1)
        .map(|ls| {
            let first = ls[0];
            let mut row = vec![
                first.item_id.to_string(),
                first.interaction_id.clone(),
                first.turn.to_string(),
                first.subset.clone(),
                first.system.clone(),
            ];
            row.extend(evaluators.iter().map(|e| {
                ls.iter().find(|l| &l.evaluator == e).map(|l| l.label.clone()).unwrap_or_default()
            }));
            row
        })
        .collect();
    let mut header_row: Vec<String> =
        ["item_id", "interaction_id", "turn", "subset", "system"].map(str::to_owned).to_vec();
    header_row.extend(evaluators);
    csv_response(file_name(&name, "overlap.csv"), header_row, rows)
}

pub async fn stats_json(
    State(state): State<AppState>,
    Path(study): Path<i64>,
    Query(query): Query<StatsQuery>,
    headers: HeaderMap,
) -> Response {
    let (name, labels) = match study_labels(&state, &headers, study).await {
        Ok(found) => found,
        Err(refusal) => return refusal,
    };
    let evaluator = match query.evaluator.filter(|e| !e.is_empty()) {
        Some(asked) => Some(asked),
        None => match data::primary_evaluator(&state.pool, study).await {
            Ok(primary) => data::default_evaluator(&labels, primary),
            Err(e) => return refuse(e.status_code(), &e.to_string()),
        },
    };
    match data::report(&labels, evaluator.as_deref()) {
        Ok(Some(report)) => (
            [
                (header::CONTENT_TYPE, "application/json".to_owned()),
                (
                    header::CONTENT_DISPOSITION,
                    format!("attachment; filename=\"{}\"", file_name(&name, "stats.json")),
                ),
            ],
            serde_json::to_string_pretty(&report).unwrap_or_default(),
        )
            .into_response(),
        Ok(None) => refuse(StatusCode::NOT_FOUND, "this study has no labels yet"),
        Err(e) => refuse(e.status_code(), &e.to_string()),
    }
}
