//! Pieces of the results page shown in more than one place: a Table 4 of rates (the human
//! evaluator's, and the automatic judge's over every item), and the page of a study that has
//! no labels yet — what to do next, and the judge's Table 4 and action breakdown, which need
//! no labels.

use leptos::prelude::*;
use leptos_meta::Title;

use super::{ActionView, RateView, percent, subset_title};
use crate::charts::{Downloads, Heatmap};

/// Rates per system and subset with Wilson 95 % intervals, under `id`.
#[component]
pub fn RatesTable(id: &'static str, rates: Vec<RateView>) -> impl IntoView {
    view! {
        <table id=id>
            <thead>
                <tr>
                    <th scope="col">"System"</th>
                    <th scope="col">"Subset"</th>
                    <th scope="col" class="num">"Correct"</th>
                    <th scope="col" class="num">"Judged"</th>
                    <th scope="col" class="num">"Rate"</th>
                    <th scope="col" class="num">"Wilson 95 % CI"</th>
                </tr>
            </thead>
            <tbody>
                {rates.into_iter().map(|r| view! {
                    <tr data-system=r.system.clone() data-subset=r.subset.clone()>
                        <td>{r.system.clone()}</td>
                        <td>{subset_title(&r.subset)}</td>
                        <td class="num correct">{r.correct}</td>
                        <td class="num judged">{r.judged}</td>
                        <td class="num rate">{percent(r.rate)}</td>
                        <td class="num">{match (r.low, r.high) {
                            (Some(l), Some(h)) => format!("{:.1} – {:.1} %", l * 100.0, h * 100.0),
                            _ => "–".into(),
                        }}</td>
                    </tr>
                }).collect_view()}
            </tbody>
        </table>
    }
}

/// The automatic judge's Table 4 over every item, when the study carries its verdicts.
#[component]
pub fn JudgeTable(rates: Vec<RateView>) -> impl IntoView {
    if rates.is_empty() {
        return view! {
            <p class="muted">"This study was imported without the automatic judge's verdicts (import it with them to compare)."</p>
        }
        .into_any();
    }
    view! {
        <p class="muted">"Every item of the study, labelled or not, by the verdicts the automatic judge gave at import."</p>
        <RatesTable id="judge-table" rates/>
    }
    .into_any()
}

/// What each system did, by the shopkeeper's real action: one heatmap per system.
#[component]
pub fn ActionHeatmaps(actions: Vec<ActionView>) -> impl IntoView {
    view! {
        <div class="action-confusion">
            {actions.into_iter().map(|a| view! {
                <figure id=format!("chart-actions-{}", a.system)>
                    <Heatmap
                        title=format!("{}: real action × act said", a.system)
                        row_title="real action".to_owned()
                        column_title=format!("{} said", a.system)
                        rows=a.actions
                        columns=a.acts
                        counts=a.counts
                    />
                    <figcaption>
                        <strong>{a.system.clone()}</strong> " "
                        <Downloads figure=format!("chart-actions-{}", a.system) file=format!("actions-{}", a.system)/>
                    </figcaption>
                </figure>
            }).collect_view()}
        </div>
    }
}

/// The results of a study nobody has labelled yet: the next step, the judge's Table 4, and
/// what each system did; no empty tables, charts or exports that would answer 404.
#[component]
pub fn EmptyResults(
    study: String,
    notices: Vec<String>,
    judge: Vec<RateView>,
    actions: Vec<ActionView>,
) -> impl IntoView {
    view! {
        <Title text=format!("Results · {study} · Shopkeeper workbench")/>
        <section class="panel results">
            <h1>{format!("Results · {study}")}</h1>
            {notices.into_iter().map(|w| view! { <p class="notice" id="next-step">{w}</p> }).collect_view()}
            <h2>"Table 4 by the automatic judge"</h2>
            <JudgeTable rates=judge/>
            <h2>"What each system did, by the shopkeeper's real action"</h2>
            <ActionHeatmaps actions/>
        </section>
    }
}
