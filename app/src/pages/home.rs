//! The home page: a researcher's studies with their progress (items done per evaluator, κ so
//! far, last label), an evaluator's assignments, and — for researchers, folded — the database
//! status read live.
//!
//! Its status panel is also the end-to-end proof of the stack: the first
//! render comes from the server, the Refresh button works only once the page
//! has hydrated, and each refresh is a `#[server]` round trip to SQLite.

use leptos::prelude::*;
use serde::{Deserialize, Serialize};

use crate::error::AppError;

/// Rows in one table of the workbench database.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TableCount {
    pub table: String,
    pub rows: i64,
}

/// The status panel's contents.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Status {
    /// The store: `"sqlite"` or `"postgres"`.
    pub backend: String,
    /// Version of the newest applied migration.
    pub schema_version: i64,
    /// Number of applied migrations.
    pub migrations: i64,
    pub tables: Vec<TableCount>,
    /// Server time of the query, RFC 3339 with milliseconds.
    pub checked_at: String,
}

/// One study as the home page lists it.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct StudySummary {
    pub id: i64,
    pub name: String,
    pub source_format: String,
    pub items: i64,
    pub systems: i64,
    pub created_at: String,
    /// Each assigned evaluator's items done of their queue, e.g. "eva (primary) 34 / 458".
    pub progress: Vec<String>,
    /// Cohen's κ of the first evaluator pair so far (APA), when defined.
    pub kappa: Option<String>,
    /// The newest label change.
    pub last_activity: Option<String>,
    pub archived: bool,
}

/// A study assigned to the signed-in evaluator, with where to continue.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Assignment {
    pub study_id: i64,
    pub name: String,
    /// `primary` (every item) or `second` (the overlap subset).
    pub role: String,
    pub done: i64,
    pub assigned: i64,
    pub resume: Option<i64>,
}

/// Every study (researchers only).
#[server(endpoint = "studies")]
pub async fn list_studies() -> Result<Vec<StudySummary>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    ssr::studies(&state.pool).await
}

/// The signed-in evaluator's studies.
#[server(endpoint = "assignments")]
pub async fn my_assignments() -> Result<Vec<Assignment>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Evaluator)).await?;
    ssr::assignments(&state.pool, viewer.id).await
}

/// The status panel's contents for researchers; `None` for everyone else (anonymous visitors
/// and evaluators learn nothing about the database, not even its row counts).
#[server(endpoint = "status")]
pub async fn get_status() -> Result<Option<Status>, AppError> {
    let state = expect_context::<crate::state::AppState>();
    match crate::auth::ssr::viewer().await? {
        Some(viewer) if viewer.role == crate::auth::Role::Researcher => {
            Ok(Some(ssr::status(&state.pool).await?))
        }
        _ => Ok(None),
    }
}

#[cfg(feature = "ssr")]
mod ssr {
    use super::{Assignment, Status, StudySummary, TableCount};
    use crate::error::AppError;
    use crate::pages::item::{Access, done_items, resume_position};

    struct AssignedRow {
        id: i64,
        name: String,
        role: String,
        assigned: i64,
    }

    pub async fn assignments(
        pool: &crate::store::Db,
        user: i64,
    ) -> Result<Vec<Assignment>, AppError> {
        let rows = crate::sql!(
            pool,
            all as AssignedRow,
            r#"SELECT s.id AS "id!: i64", s.name, a.role,
                      (SELECT COUNT(*) FROM items i WHERE i.study_id = s.id
                         AND (a.role = 'primary' OR i.overlap = 1)) AS "assigned!: i64"
               FROM assignments a JOIN studies s ON s.id = a.study_id
               WHERE a.user_id = $1 AND s.archived_at IS NULL ORDER BY s.id"#,
            user
        )?;
        let mut list = Vec::with_capacity(rows.len());
        for row in rows {
            let access = if row.role == "primary" { Access::Primary } else { Access::Second };
            list.push(Assignment {
                study_id: row.id,
                name: row.name,
                role: row.role,
                done: done_items(pool, row.id, access, user).await?,
                assigned: row.assigned,
                resume: resume_position(pool, row.id, access, user).await?,
            });
        }
        Ok(list)
    }

    struct StudyRow {
        id: i64,
        name: String,
        source_format: String,
        created_at: String,
        archived: bool,
        items: i64,
        overlap: i64,
        systems: i64,
        last_activity: Option<String>,
    }

    struct Person {
        id: i64,
        name: String,
        role: String,
    }

    /// Every study with its progress per evaluator, κ so far and last activity; archived
    /// studies last.
    pub async fn studies(pool: &crate::store::Db) -> Result<Vec<StudySummary>, AppError> {
        use crate::pages::results::data;
        let rows = crate::sql!(
            pool,
            all as StudyRow,
            r#"SELECT s.id AS "id!: i64", s.name, s.source_format, s.created_at,
                      s.archived_at IS NOT NULL AS "archived!: bool",
                      (SELECT COUNT(*) FROM items i WHERE i.study_id = s.id) AS "items!: i64",
                      (SELECT COUNT(*) FROM items i WHERE i.study_id = s.id AND i.overlap = 1)
                        AS "overlap!: i64",
                      (SELECT COUNT(DISTINCT o.system) FROM outputs o
                         JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id) AS "systems!: i64",
                      (SELECT MAX(l.updated_at) FROM labels l JOIN outputs o ON o.id = l.output_id
                         JOIN items i ON i.id = o.item_id WHERE i.study_id = s.id)
                        AS "last_activity?: String"
               FROM studies s ORDER BY s.archived_at IS NOT NULL, s.id"#
        )?;
        let mut studies = Vec::with_capacity(rows.len());
        for row in rows {
            let people = crate::sql!(
                pool,
                all as Person,
                r#"SELECT u.id AS "id!: i64", u.name, a.role FROM assignments a
                   JOIN users u ON u.id = a.user_id WHERE a.study_id = $1 ORDER BY a.role, u.name"#,
                row.id
            )?;
            let mut progress = Vec::with_capacity(people.len());
            for p in people {
                let (access, queue) = if p.role == "primary" {
                    (Access::Primary, row.items)
                } else {
                    (Access::Second, row.overlap)
                };
                let done = done_items(pool, row.id, access, p.id).await?;
                progress.push(format!("{} ({}) {done} / {queue}", p.name, p.role));
            }
            let labels = data::stored_labels(pool, row.id).await?;
            let kappa = data::report(&labels, None)?
                .and_then(|r| r.agreement.first().and_then(|a| a.apa.clone()));
            studies.push(StudySummary {
                id: row.id,
                name: row.name,
                source_format: row.source_format,
                items: row.items,
                systems: row.systems,
                created_at: row.created_at,
                progress,
                kappa,
                last_activity: row.last_activity,
                archived: row.archived,
            });
        }
        Ok(studies)
    }

    struct Migrations {
        version: i64,
        count: i64,
    }

    struct Counts {
        studies: i64,
        items: i64,
        outputs: i64,
        users: i64,
        labels: i64,
        now: String,
    }

    pub async fn status(pool: &crate::store::Db) -> Result<Status, AppError> {
        let migrations = crate::sql!(
            pool,
            one as Migrations,
            r#"SELECT COALESCE(MAX(version), 0) AS "version!: i64", COUNT(*) AS "count!: i64"
               FROM _sqlx_migrations WHERE success"#
        )?;
        let counts = crate::sql!(
            pool,
            one as Counts,
            [
                r#"SELECT
                 (SELECT COUNT(*) FROM studies) AS "studies!: i64",
                 (SELECT COUNT(*) FROM items) AS "items!: i64",
                 (SELECT COUNT(*) FROM outputs) AS "outputs!: i64",
                 (SELECT COUNT(*) FROM users) AS "users!: i64",
                 (SELECT COUNT(*) FROM labels) AS "labels!: i64","#,
                {
                    sqlite: r#"
                 strftime('%Y-%m-%dT%H:%M:%fZ', 'now') AS "now!: String""#,
                    postgres: r#"
                 shopkeeper_now() AS "now!: String""#,
                },
            ],
        )?;
        let tables = [
            ("studies", counts.studies),
            ("items", counts.items),
            ("outputs", counts.outputs),
            ("users", counts.users),
            ("labels", counts.labels),
        ]
        .into_iter()
        .map(|(table, rows)| TableCount { table: table.to_owned(), rows })
        .collect();
        Ok(Status {
            backend: pool.backend().to_owned(),
            schema_version: migrations.version,
            migrations: migrations.count,
            tables,
            checked_at: counts.now,
        })
    }
}

#[component]
pub fn HomePage() -> impl IntoView {
    let refreshes = RwSignal::new(0_u32);
    let status = Resource::new(move || refreshes.get(), |_| get_status());
    // Effects run only in the browser, so this marks the page as hydrated.
    let hydrated = RwSignal::new(false);
    Effect::new(move |_| hydrated.set(true));

    view! {
        <section class="panel status" data-hydrated=move || hydrated.get().to_string()>
            <h1>"Shopkeeper workbench"</h1>
            <p class="lede">
                "Human evaluation of the shopkeeper action predictors of Doering, Brščić & Kanda (THRI 2021)."
            </p>
            <StudyList/>
            <Suspense fallback=|| ()>
                <ErrorBoundary fallback=|errors| {
                    view! {
                        <p class="error" role="alert">
                            {move || {
                                errors.get().into_iter().map(|(_, e)| e.to_string()).collect::<Vec<_>>().join("; ")
                            }}
                        </p>
                    }
                }>
                    {move || {
                        status
                            .get()
                            .map(|result| {
                                result
                                    .map(|s| {
                                        s.map(|s| {
                                            view! {
                                              <details id="database-status">
                                                <summary>"Database status"</summary>
                                                <StatusTable status=s/>
                                                <p class="actions">
                                                    <button
                                                        id="refresh-status"
                                                        disabled=move || !hydrated.get()
                                                        on:click=move |_| refreshes.update(|n| *n += 1)
                                                    >
                                                        "Refresh"
                                                    </button>
                                                    <span class="muted" id="refresh-count">
                                                        {move || format!("refreshed {} times", refreshes.get())}
                                                    </span>
                                                </p>
                                              </details>
                                            }
                                        })
                                    })
                            })
                    }}
                </ErrorBoundary>
            </Suspense>
        </section>
    }
}

/// What the signed-in person works on: every study for researchers, their assignments for
/// evaluators, a sign-in prompt otherwise.
#[component]
fn StudyList() -> impl IntoView {
    let viewer = Resource::new(|| (), |_| crate::auth::current_viewer());
    view! {
        <Suspense fallback=|| ()>
            {move || {
                viewer.get().map(|v| match v {
                    Ok(Some(v)) if v.role == crate::auth::Role::Researcher => view! { <ResearcherStudies/> }.into_any(),
                    Ok(Some(_)) => view! { <EvaluatorStudies/> }.into_any(),
                    Ok(None) => view! {
                        <p id="sign-in-prompt">
                            <a href="/login">"Sign in"</a>
                            " to label or to manage studies."
                        </p>
                    }.into_any(),
                    Err(e) => view! { <p class="error" role="alert">{e.to_string()}</p> }.into_any(),
                })
            }}
        </Suspense>
    }
}

#[component]
fn EvaluatorStudies() -> impl IntoView {
    let list = Resource::new(|| (), |_| my_assignments());
    view! {
        <h2>"Your studies"</h2>
        <Suspense fallback=|| ()>
            {move || list.get().map(|result| match result {
                Ok(list) if list.is_empty() => view! {
                    <p class="muted" id="no-assignments">"No study is assigned to you yet."</p>
                }.into_any(),
                Ok(list) => view! {
                    <ul class="assignments" id="assignments">
                        {list.into_iter().map(|a| {
                            let href = a.resume.map(|p| format!("/studies/{}/items/{p}", a.study_id));
                            view! {
                                <li>
                                    <strong>{a.name}</strong>
                                    " "
                                    <progress max=a.assigned value=a.done></progress>
                                    {format!(" {} of {} items labelled ", a.done, a.assigned)}
                                    {href.map(|href| view! { <a class="continue" href=href>"Continue labeling"</a> })}
                                </li>
                            }
                        }).collect_view()}
                    </ul>
                }.into_any(),
                Err(e) => view! { <p class="error" role="alert">{e.to_string()}</p> }.into_any(),
            })}
        </Suspense>
    }
}

#[component]
fn ResearcherStudies() -> impl IntoView {
    let studies = Resource::new(|| (), |_| list_studies());
    view! {
        <h2>"Studies"</h2>
        <p class="actions">
            <a href="/studies/new">"Import a study"</a>
            " · "
            <a href="/people">"People"</a>
        </p>
        <Suspense fallback=|| ()>
            {move || {
                studies
                    .get()
                    .map(|result| match result {
                        Ok(list) if list.is_empty() => {
                            view! {
                                <p class="muted" id="no-studies">
                                    "No study yet: import one here or with "
                                    <code>"shopkeeper import --study NAME --predictions FILE"</code>
                                    "."
                                </p>
                            }
                                .into_any()
                        }
                        Ok(list) => {
                            view! {
                                <table class="studies" id="studies">
                                    <thead>
                                        <tr>
                                            <th scope="col">"Study"</th>
                                            <th scope="col" class="num">"Items"</th>
                                            <th scope="col">"Items done per evaluator"</th>
                                            <th scope="col">"κ so far"</th>
                                            <th scope="col">"Last label"</th>
                                            <th scope="col">"Source · systems · created"</th>
                                        </tr>
                                    </thead>
                                    <tbody>
                                        {list
                                            .into_iter()
                                            .map(|s| {
                                                view! {
                                                    <tr class:archived=s.archived>
                                                        <td>
                                                            <a href=format!("/studies/{}", s.id)>{s.name}</a>
                                                            {s.archived.then(|| view! { <span class="muted">" (archived)"</span> })}
                                                            " · "
                                                            <a href=format!("/studies/{}/results", s.id)>"results"</a>
                                                        </td>
                                                        <td class="num">{s.items}</td>
                                                        <td class="progress-list">
                                                            {if s.progress.is_empty() {
                                                                view! { <span class="muted">"nobody assigned"</span> }.into_any()
                                                            } else {
                                                                s.progress.iter().map(|p| view! { <span>{p.clone()}</span> }).collect_view().into_any()
                                                            }}
                                                        </td>
                                                        <td>{s.kappa.clone().unwrap_or_else(|| "–".into())}</td>
                                                        <td>{s.last_activity.as_deref().map(crate::when::readable).unwrap_or_else(|| "–".into())}</td>
                                                        <td class="muted">
                                                            {format!("{} · {} systems · ", s.source_format, s.systems)}
                                                            <time datetime=s.created_at.clone()>{crate::when::readable(&s.created_at)}</time>
                                                        </td>
                                                    </tr>
                                                }
                                            })
                                            .collect_view()}
                                    </tbody>
                                </table>
                            }
                                .into_any()
                        }
                        Err(e) => view! { <p class="error" role="alert">{e.to_string()}</p> }.into_any(),
                    })
            }}
        </Suspense>
    }
}

#[component]
fn StatusTable(status: Status) -> impl IntoView {
    view! {
        <dl class="facts">
            <dt>"Store"</dt>
            <dd id="store-backend">{if status.backend == "postgres" { "PostgreSQL" } else { "SQLite" }}</dd>
            <dt>"Schema version"</dt>
            <dd id="schema-version">{status.schema_version}</dd>
            <dt>"Migrations applied"</dt>
            <dd>{status.migrations}</dd>
            <dt>"Checked at"</dt>
            <dd><time id="checked-at" datetime=status.checked_at.clone()>{crate::when::readable(&status.checked_at)}</time></dd>
        </dl>
        <table class="counts">
            <thead>
                <tr>
                    <th scope="col">"Table"</th>
                    <th scope="col" class="num">"Rows"</th>
                </tr>
            </thead>
            <tbody>
                {status
                    .tables
                    .into_iter()
                    .map(|t| {
                        let name = t.table.clone();
                        view! {
                            <tr data-table=name>
                                <td>{t.table}</td>
                                <td class="num">{t.rows}</td>
                            </tr>
                        }
                    })
                    .collect_view()}
            </tbody>
        </table>
    }
}
