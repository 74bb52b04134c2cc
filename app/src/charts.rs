//! Charts for the results pages, drawn as SVG by Leptos itself (no JavaScript charting library).
//! Every mark carries its number as text and a `<title>` tooltip, so nothing depends on colour
//! alone; the page shows the same numbers in a table beside each chart.

use leptos::prelude::*;

/// One horizontal bar: a share in 0–1, optionally with an interval.
#[derive(Clone, Debug, PartialEq)]
pub struct Bar {
    pub label: String,
    pub value: f64,
    pub interval: Option<(f64, f64)>,
    /// What the bar's end says (e.g. "410 / 456 = 90 %").
    pub text: String,
}

/// Room for the value text at a bar's end, the bars' own length, and the row height.
const VALUE: f64 = 150.0;
const PLOT: f64 = 320.0;
const ROW: f64 = 24.0;
/// Width of one character of the charts' 12 px text, generously.
const CHAR: f64 = 7.2;

/// The width that `labels` need as text.
fn text_width<'a>(labels: impl IntoIterator<Item = &'a String>) -> f64 {
    labels.into_iter().map(|l| l.chars().count()).max().unwrap_or(0) as f64 * CHAR + 12.0
}

/// Horizontal bars on a 0–100 % axis, with Wilson-interval whiskers where given.
#[component]
pub fn BarChart(title: String, bars: Vec<Bar>) -> impl IntoView {
    let aria = title.clone();
    let label = text_width(bars.iter().map(|b| &b.label)).max(80.0);
    let width = label + PLOT + VALUE;
    let x = move |value: f64| label + value.clamp(0.0, 1.0) * PLOT;
    let height = ROW * bars.len() as f64 + 28.0;
    let axis_y = ROW * bars.len() as f64 + 4.0;
    view! {
        <svg
            class="chart bars"
            role="img"
            aria-label=aria
            viewBox=format!("0 0 {width} {height}")
            width=width
            height=height
        >
            <title>{title}</title>
            {[0.0, 0.25, 0.5, 0.75, 1.0]
                .into_iter()
                .map(|tick| {
                    view! {
                        <line class="grid" x1=x(tick) x2=x(tick) y1="0" y2=axis_y></line>
                        <text class="tick" x=x(tick) y=axis_y + 14.0 text-anchor="middle">
                            {format!("{:.0} %", tick * 100.0)}
                        </text>
                    }
                })
                .collect_view()}
            {bars
                .into_iter()
                .enumerate()
                .map(|(i, bar)| {
                    let y = ROW * i as f64;
                    let tip = format!("{}: {}", bar.label, bar.text);
                    view! {
                        <g class="bar">
                            <title>{tip}</title>
                            <text class="label" x=label - 8.0 y=y + 16.0 text-anchor="end">{bar.label}</text>
                            <rect x=label y=y + 4.0 width=x(bar.value) - label height=ROW - 8.0></rect>
                            {bar.interval.map(|(low, high)| view! {
                                <line class="whisker" x1=x(low) x2=x(high) y1=y + ROW / 2.0 y2=y + ROW / 2.0></line>
                                <line class="whisker" x1=x(low) x2=x(low) y1=y + 6.0 y2=y + ROW - 6.0></line>
                                <line class="whisker" x1=x(high) x2=x(high) y1=y + 6.0 y2=y + ROW - 6.0></line>
                            })}
                            <text class="value" x=width - VALUE + 8.0 y=y + 16.0>{bar.text}</text>
                        </g>
                    }
                })
                .collect_view()}
        </svg>
    }
}

/// A matrix of counts (rows × columns), each cell shaded by its share of the largest count and
/// labelled with the count itself.
#[component]
pub fn Heatmap(
    title: String,
    row_title: String,
    column_title: String,
    rows: Vec<String>,
    columns: Vec<String>,
    counts: Vec<Vec<u64>>,
) -> impl IntoView {
    let aria = title.clone();
    let cell = text_width(&columns).max(56.0);
    let left = text_width(&rows).max(80.0);
    let top = 54.0;
    let width = left + cell * columns.len() as f64 + 8.0;
    let height = top + cell * rows.len() as f64 + 8.0;
    let max = counts.iter().flatten().copied().max().unwrap_or(0).max(1) as f64;
    view! {
        <svg
            class="chart heatmap"
            role="img"
            aria-label=aria
            viewBox=format!("0 0 {width} {height}")
            width=width
            height=height
        >
            <title>{title}</title>
            <text class="axis-title" x=left y="14">{column_title.clone()}</text>
            <text class="axis-title" x="4" y=top - 6.0>{row_title.clone()}</text>
            {columns
                .iter()
                .enumerate()
                .map(|(j, c)| view! {
                    <text class="tick" x=left + cell * (j as f64 + 0.5) y=top - 8.0 text-anchor="middle">{c.clone()}</text>
                })
                .collect_view()}
            {rows
                .iter()
                .enumerate()
                .map(|(i, r)| {
                    let y = top + cell * i as f64;
                    let cells = counts.get(i).cloned().unwrap_or_default();
                    let columns = columns.clone();
                    let (row_title, column_title) = (row_title.clone(), column_title.clone());
                    view! {
                        <text class="label" x=left - 8.0 y=y + cell / 2.0 + 5.0 text-anchor="end">{r.clone()}</text>
                        {cells
                            .into_iter()
                            .enumerate()
                            .map(|(j, n)| {
                                let xj = left + cell * j as f64;
                                let shade = format!("{:.3}", 0.08 + 0.82 * n as f64 / max);
                                let tip = format!(
                                    "{row_title} {r}, {column_title} {}: {n}",
                                    columns.get(j).cloned().unwrap_or_default()
                                );
                                let dark = n as f64 / max > 0.55;
                                view! {
                                    <g class="cell">
                                        <title>{tip}</title>
                                        <rect x=xj y=y width=cell - 2.0 height=cell - 2.0 fill-opacity=shade></rect>
                                        <text
                                            class=if dark { "count dark" } else { "count" }
                                            x=xj + cell / 2.0 - 1.0
                                            y=y + cell / 2.0 + 5.0
                                            text-anchor="middle"
                                        >
                                            {n}
                                        </text>
                                    </g>
                                }
                            })
                            .collect_view()}
                    }
                })
                .collect_view()}
        </svg>
    }
}
