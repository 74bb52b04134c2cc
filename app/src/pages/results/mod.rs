//! The results page (researchers only): the paper's Table 4 computed live from the stored labels
//! by `learn::stats`, its tests, the equation (2) decomposition, agreement between evaluators
//! with the disagreeing units, error breakdowns, the automatic judge beside the human labels,
//! accuracy on customer turns with ASR noise, and the exports.
//!
//! The server turns `learn::stats::Report` into the display model below (the browser bundle
//! holds no `learn`); no number is computed in the browser.

use leptos::prelude::*;
use leptos_meta::Title;
use leptos_router::hooks::{use_params_map, use_query_map};
use serde::{Deserialize, Serialize};

use crate::charts::{Bar, BarChart, Downloads, Heatmap};
use crate::error::{AppError, ErrorTemplate};

#[cfg(feature = "ssr")]
mod copy;
#[cfg(feature = "ssr")]
pub mod data;
mod live;
#[cfg(feature = "ssr")]
mod methods;
#[cfg(feature = "ssr")]
mod model;
mod tables;

use tables::{ActionHeatmaps, EmptyResults, JudgeTable, RatesTable};

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct RateView {
    pub system: String,
    pub subset: String,
    pub correct: u64,
    pub judged: u64,
    pub rate: Option<f64>,
    pub low: Option<f64>,
    pub high: Option<f64>,
}

/// A table as text to paste into a paper.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TextCopy {
    /// `table4-markdown`, `table4-latex`, `tests-markdown`, `tests-latex`.
    pub id: String,
    pub title: String,
    pub text: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TestView {
    pub what: String,
    pub apa: String,
    /// The Holm-corrected p in APA style (`p = .257`, `p < .001`), or "–".
    pub p_holm: String,
    pub mcnemar: String,
    /// φ in APA style (`.12`), or "–".
    pub phi: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DecompositionView {
    pub system: String,
    pub share_information: f64,
    pub rate_information: f64,
    pub share_other: f64,
    pub rate_other: f64,
    pub overall: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AgreementView {
    pub pair: String,
    pub units: u64,
    pub kappa: String,
    pub interval: String,
    pub band: String,
    pub note: String,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DisagreementView {
    pub position: i64,
    pub unit: String,
    pub labels: String,
    /// "adjudicated: correct", once decided.
    pub adjudicated: Option<String>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ErrorView {
    pub system: String,
    pub category: String,
    pub count: u64,
    pub share: f64,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct JudgeView {
    pub system: String,
    /// `[human correct?][judge correct?]` counts.
    pub counts: [[u64; 2]; 2],
    pub kappa: String,
}

/// Ground-truth action × the act read from a system's output, over all the study's items.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionView {
    pub system: String,
    pub actions: Vec<String>,
    pub acts: Vec<String>,
    pub counts: Vec<Vec<u64>>,
}

#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ResultsView {
    pub study_id: i64,
    pub study: String,
    pub evaluator: Option<String>,
    /// Whose labels the page shows and how complete they are ("primary evaluator eva: 34 of
    /// 458 items — preliminary").
    pub coverage: Option<String>,
    pub evaluators: Vec<String>,
    pub labels: u64,
    pub cannot_judge: u64,
    pub rates: Vec<RateView>,
    pub tests: Vec<TestView>,
    pub cochran: Vec<String>,
    pub decomposition: Vec<DecompositionView>,
    pub agreement: Vec<AgreementView>,
    pub many_raters: Vec<String>,
    pub disagreements: Vec<DisagreementView>,
    pub errors: Vec<ErrorView>,
    pub judge: Vec<JudgeView>,
    pub asr: Vec<RateView>,
    pub actions: Vec<ActionView>,
    /// Table 4 by the automatic judge over every item (its verdicts stored at import).
    pub judge_table: Vec<RateView>,
    /// Table 4 and the tests as Markdown and LaTeX, from the numbers above (`copy.rs`).
    #[serde(default)]
    pub as_text: Vec<TextCopy>,
    pub warnings: Vec<String>,
    pub methods: Vec<(String, String)>,
    /// What the numbers were computed from (`data::labels_version`): the page asks for the
    /// fingerprint now and then and computes again only when it changed.
    #[serde(default)]
    pub version: String,
}

#[server(endpoint = "results")]
pub async fn get_results(study: i64, evaluator: Option<String>) -> Result<ResultsView, AppError> {
    let state = expect_context::<crate::state::AppState>();
    crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    model::results(&state.pool, study, evaluator.filter(|e| !e.is_empty())).await
}

#[component]
pub fn ResultsPage() -> impl IntoView {
    let params = use_params_map();
    let query = use_query_map();
    let key = move || {
        (
            params.read().get("study").and_then(|v| v.parse::<i64>().ok()),
            query.read().get("evaluator"),
        )
    };
    // Live: `changes` moves when the study's labels changed since the shown numbers, and the
    // numbers are computed again; the page stays as it is meanwhile (a transition).
    let changes = RwSignal::new(0_u64);
    let results = Resource::new(
        move || (key(), changes.get()),
        |((study, evaluator), _)| async move {
            match study {
                Some(study) => get_results(study, evaluator).await,
                None => Err(AppError::NotFound),
            }
        },
    );
    let shown = StoredValue::new(String::new());
    Effect::new(move |_| {
        if let Some(Ok(r)) = results.get() {
            shown.set_value(r.version.clone());
        }
    });
    let live = live::watch(move || key().0, shown, changes);
    view! {
        <live::LiveSwitch live/>
        <Transition fallback=|| view! { <p class="muted">"Computing the results…"</p> }>
            {move || {
                results.get().map(|r| match r {
                    Ok(r) => view! { <Results results=r/> }.into_any(),
                    Err(error) => view! { <ErrorTemplate error/> }.into_any(),
                })
            }}
        </Transition>
    }
}

fn percent(rate: Option<f64>) -> String {
    rate.map(|r| format!("{:.1} %", r * 100.0)).unwrap_or_else(|| "–".into())
}

fn subset_title(subset: &str) -> &'static str {
    match subset {
        "overall" => "Overall",
        "provides_information" => "Provides information",
        _ => "Other",
    }
}

#[component]
fn Results(results: ResultsView) -> impl IntoView {
    if results.labels == 0 {
        return view! {
            <EmptyResults
                study=results.study
                notices=results.warnings
                judge=results.judge_table
                actions=results.actions
            />
        }
        .into_any();
    }
    let id = results.study_id;
    let navigate = leptos_router::hooks::use_navigate();
    let exports = format!("/studies/{id}/export");
    let evaluator_query =
        results.evaluator.clone().map(|e| format!("?evaluator={e}")).unwrap_or_default();
    let bars: Vec<Bar> = results
        .rates
        .iter()
        .filter(|r| r.rate.is_some())
        .map(|r| Bar {
            label: format!("{} · {}", r.system, subset_title(&r.subset)),
            value: r.rate.unwrap_or(0.0),
            interval: r.low.zip(r.high),
            text: format!("{} / {} = {}", r.correct, r.judged, percent(r.rate)),
        })
        .collect();
    let error_bars: Vec<Bar> = results
        .errors
        .iter()
        .map(|e| Bar {
            label: format!("{} · {}", e.system, e.category.replace('_', " ")),
            value: e.share,
            interval: None,
            text: format!("{} ({:.0} %)", e.count, e.share * 100.0),
        })
        .collect();
    view! {
        <Title text=format!("Results · {} · Shopkeeper workbench", results.study)/>
        <section class="panel results">
            <h1>{format!("Results · {}", results.study)}</h1>
            <form method="get" class="actions" id="evaluator-form">
                <label>
                    "Labels of "
                    <select
                        name="evaluator"
                        id="evaluator"
                        on:change=move |ev| {
                            // In place, without reloading the page (the button is for no script).
                            let evaluator: String =
                                form_urlencoded::byte_serialize(event_target_value(&ev).as_bytes())
                                    .collect();
                            navigate(&format!("/studies/{id}/results?evaluator={evaluator}"), Default::default());
                        }
                    >
                        {results.evaluators.iter().map(|e| {
                            let selected = results.evaluator.as_deref() == Some(e.as_str());
                            view! { <option value=e.clone() selected=selected>{e.clone()}</option> }
                        }).collect_view()}
                    </select>
                </label>
                <button type="submit">"Show"</button>
                <span class="muted">{format!("{} labels, {} cannot judge (excluded)", results.labels, results.cannot_judge)}</span>
            </form>
            {results.coverage.clone().map(|c| view! { <p id="coverage" class="coverage">{c}</p> })}
            <p class="actions exports">
                "Export: "
                <a href=format!("{exports}/labels.csv") download>"labels (CSV, long)"</a>
                <a href=format!("{exports}/overlap.csv") download>"overlap subset (CSV, wide)"</a>
                <a href=format!("{exports}/stats.json{evaluator_query}") download>"statistics (JSON)"</a>
            </p>
            {results.warnings.iter().map(|w| view! { <p class="notice">{w.clone()}</p> }).collect_view()}

            <h2>"Table 4: correct actions"</h2>
            <RatesTable id="table4" rates=results.rates.clone()/>
            <figure class="chart-figure" id="chart-table4">
                <BarChart title="Table 4: share of correct actions, Wilson 95 % intervals".to_owned() bars/>
                <figcaption><Downloads figure="chart-table4".to_owned() file="table4".to_owned()/></figcaption>
            </figure>

            <h2>"Tests"</h2>
            <table id="tests">
                <thead>
                    <tr>
                        <th scope="col">"Comparison"</th>
                        <th scope="col">"Pearson χ² (no correction, as in the paper)"</th>
                        <th scope="col" class="num">"Holm p"</th>
                        <th scope="col">"McNemar (paired)"</th>
                        <th scope="col" class="num">"φ"</th>
                    </tr>
                </thead>
                <tbody>
                    {results.tests.iter().map(|t| view! {
                        <tr>
                            <td>{t.what.clone()}</td>
                            <td class="apa">{t.apa.clone()}</td>
                            <td class="num holm">{t.p_holm.clone()}</td>
                            <td>{t.mcnemar.clone()}</td>
                            <td class="num phi">{t.phi.clone()}</td>
                        </tr>
                    }).collect_view()}
                </tbody>
            </table>
            <ul class="cochran">{results.cochran.iter().map(|c| view! { <li>{c.clone()}</li> }).collect_view()}</ul>
            <details class="as-text" id="as-text">
                <summary>"Table 4 and the tests as Markdown or LaTeX, and a methods paragraph"</summary>
                {results.as_text.iter().map(|t| {
                    let text = t.text.clone();
                    view! {
                        <figure class="copy">
                            <figcaption>
                                {t.title.clone()} " "
                                <button type="button" class="quiet" on:click=move |_| crate::client::copy_text(&text)>"Copy"</button>
                            </figcaption>
                            // The text as content for the first render, and as the value so that
                            // numbers recomputed in place (live, another evaluator) replace it.
                            <textarea id=t.id.clone() readonly rows="6" prop:value=t.text.clone()>{t.text.clone()}</textarea>
                        </figure>
                    }
                }).collect_view()}
            </details>

            <h2>"Overall correctness from its two subsets (equation 2)"</h2>
            <ul class="decomposition" id="decomposition">
                {results.decomposition.iter().map(|d| view! {
                    <li>
                        <strong>{d.system.clone()}</strong>
                        {format!(
                            ": {:.3} × {:.1} % + {:.3} × {:.1} % = {:.1} %",
                            d.share_information, d.rate_information * 100.0,
                            d.share_other, d.rate_other * 100.0, d.overall * 100.0
                        )}
                    </li>
                }).collect_view()}
            </ul>

            <h2>"Agreement between evaluators"</h2>
            {if results.agreement.is_empty() {
                view! { <p class="muted">"Agreement needs a second evaluator's labels on the overlap subset."</p> }.into_any()
            } else {
                view! {
                    <table id="agreement">
                        <thead>
                            <tr>
                                <th scope="col">"Evaluators"</th>
                                <th scope="col" class="num">"Units"</th>
                                <th scope="col" class="num">"Cohen's κ"</th>
                                <th scope="col">"95 % CI"</th>
                                <th scope="col">"Landis & Koch"</th>
                                <th scope="col">"Note"</th>
                            </tr>
                        </thead>
                        <tbody>
                            {results.agreement.iter().map(|a| view! {
                                <tr>
                                    <td>{a.pair.clone()}</td>
                                    <td class="num">{a.units}</td>
                                    <td class="num kappa">{a.kappa.clone()}</td>
                                    <td>{a.interval.clone()}</td>
                                    <td>{a.band.clone()}</td>
                                    <td class="muted">{a.note.clone()}</td>
                                </tr>
                            }).collect_view()}
                        </tbody>
                    </table>
                }.into_any()
            }}
            <ul>{results.many_raters.iter().map(|m| view! { <li>{m.clone()}</li> }).collect_view()}</ul>
            {(!results.disagreements.is_empty()).then(|| view! {
                <details open>
                    <summary>{format!("{} disagreeing units", results.disagreements.len())}</summary>
                    <ul class="disagreements" id="disagreements">
                        {results.disagreements.iter().map(|d| view! {
                            <li>
                                <a href=format!("/studies/{id}/adjudicate/{}", d.position)>{d.unit.clone()}</a>
                                ": " {d.labels.clone()}
                                {d.adjudicated.clone().map(|a| view! { " · " <strong>{a}</strong> })}
                            </li>
                        }).collect_view()}
                    </ul>
                </details>
            })}

            <h2>"Errors by category"</h2>
            {if results.errors.is_empty() {
                view! { <p class="muted">"No incorrect label yet."</p> }.into_any()
            } else {
                view! {
                    <figure class="chart-figure" id="chart-errors">
                        <BarChart title="Share of each system's incorrect actions per error category".to_owned() bars=error_bars/>
                        <figcaption><Downloads figure="chart-errors".to_owned() file="error-categories".to_owned()/></figcaption>
                    </figure>
                }.into_any()
            }}
            <table id="errors">
                <thead><tr><th scope="col">"System"</th><th scope="col">"Category"</th><th scope="col" class="num">"Count"</th><th scope="col" class="num">"Share"</th></tr></thead>
                <tbody>
                    {results.errors.iter().map(|e| view! {
                        <tr><td>{e.system.clone()}</td><td>{e.category.replace('_', " ")}</td><td class="num">{e.count}</td><td class="num">{format!("{:.1} %", e.share * 100.0)}</td></tr>
                    }).collect_view()}
                </tbody>
            </table>

            <h2>"The automatic judge beside the human labels"</h2>
            {if results.judge.is_empty() {
                view! { <p class="muted">"No labelled output carries an automatic verdict."</p> }.into_any()
            } else {
                results.judge.iter().map(|j| view! {
                    <figure class="judge-confusion" id=format!("chart-judge-{}", j.system)>
                        <Heatmap
                            title=format!("{}: human label × judge verdict", j.system)
                            row_title="human".to_owned()
                            column_title="judge".to_owned()
                            rows=vec!["correct".to_owned(), "incorrect".to_owned()]
                            columns=vec!["correct".to_owned(), "incorrect".to_owned()]
                            counts=j.counts.iter().map(|r| r.to_vec()).collect()
                        />
                        <figcaption>
                            {format!("{}: {} ", j.system, j.kappa)}
                            <Downloads figure=format!("chart-judge-{}", j.system) file=format!("judge-{}", j.system)/>
                        </figcaption>
                    </figure>
                }).collect_view().into_any()
            }}

            <h3>"Table 4 by the automatic judge"</h3>
            <JudgeTable rates=results.judge_table.clone()/>

            <h2>"What each system did, by the shopkeeper's real action"</h2>
            <p class="muted">
                "Rows: the ground-truth action; columns: the kind of act the judge reads from the system's utterance (every item, labelled or not)."
            </p>
            <ActionHeatmaps actions=results.actions.clone()/>

            <h2>"Customer turns with speech-recognition noise"</h2>
            {if results.asr.is_empty() {
                view! { <p class="muted">"No labelled item answers a customer turn marked as noisy."</p> }.into_any()
            } else {
                view! {
                    <table id="asr">
                        <thead><tr><th scope="col">"System"</th><th scope="col" class="num">"Correct"</th><th scope="col" class="num">"Judged"</th><th scope="col" class="num">"Rate"</th></tr></thead>
                        <tbody>
                            {results.asr.iter().map(|r| view! {
                                <tr><td>{r.system.clone()}</td><td class="num">{r.correct}</td><td class="num">{r.judged}</td><td class="num">{percent(r.rate)}</td></tr>
                            }).collect_view()}
                        </tbody>
                    </table>
                }.into_any()
            }}
            <details class="methods">
                <summary>"Methods"</summary>
                <dl>{results.methods.iter().map(|(k, v)| view! { <dt>{k.clone()}</dt><dd>{v.clone()}</dd> }).collect_view()}</dl>
            </details>
        </section>
    }
    .into_any()
}
