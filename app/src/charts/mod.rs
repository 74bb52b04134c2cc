//! Charts for the results pages, drawn as SVG by Leptos itself (no JavaScript charting library).
//! Every mark carries its number as text and a `<title>` tooltip, so nothing depends on colour
//! alone; the page shows the same numbers in a table beside each chart. Each SVG carries its
//! own style (so a downloaded file looks as on the page) and its text is laid out with the
//! advance widths of the font it asks for (`widths.rs`), so no label is clipped.

use leptos::prelude::*;

mod download;
mod widths;

pub use download::Downloads;

/// The charts' text size in pixels and the font whose widths lay it out.
const FONT_PX: f64 = 12.0;
/// Everything a chart needs to look as on the page when saved on its own.
const STYLE: &str = "text { font: 12px 'DejaVu Sans', 'Bitstream Vera Sans', Verdana, sans-serif; fill: #1d2329; }
.tick, .axis-title { fill: #5b6570; } line.grid { stroke: #d5dbe1; }
g.bar rect { fill: #1f5fa8; fill-opacity: 0.75; } line.whisker { stroke: #1d2329; stroke-width: 1.5; }
g.cell rect { fill: #1f5fa8; } text.count.dark { fill: #fff; font-weight: 600; }
.chart-title { font-weight: 600; }";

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
/// The width of `text` in the charts' font: each printable ASCII character by its advance
/// width, anything else as a full em (wider than any of them), bold as 10 % wider.
pub fn measure(text: &str) -> f64 {
    text.chars()
        .map(|c| match c as u32 {
            code @ 0x20..=0x7e => widths::ASCII[(code - 0x20) as usize],
            _ => 1.0,
        })
        .sum::<f64>()
        * FONT_PX
}

/// The width that the widest of `labels` needs, with a margin.
fn text_width<'a>(labels: impl IntoIterator<Item = &'a String>) -> f64 {
    labels.into_iter().map(|l| measure(l)).fold(0.0, f64::max) + 12.0
}

/// Horizontal bars on a 0–100 % axis, with Wilson-interval whiskers where given.
#[component]
pub fn BarChart(title: String, bars: Vec<Bar>) -> impl IntoView {
    let aria = title.clone();
    let label = text_width(bars.iter().map(|b| &b.label)).max(80.0);
    let value = text_width(bars.iter().map(|b| &b.text)).max(VALUE);
    let head = 24.0;
    let width = (label + PLOT + value).max(measure(&title) * 1.1 + 8.0);
    let x = move |v: f64| label + v.clamp(0.0, 1.0) * PLOT;
    let height = head + ROW * bars.len() as f64 + 28.0;
    let axis_y = ROW * bars.len() as f64 + 4.0;
    let value_x = label + PLOT + 8.0;
    view! {
        <svg
            class="chart bars"
            role="img"
            aria-label=aria
            viewBox=format!("0 {} {width} {height}", -head)
            width=width
            height=height
            xmlns="http://www.w3.org/2000/svg"
        >
            <style>{STYLE}</style>
            <title>{title.clone()}</title>
            <text class="chart-title" x="4" y=-head + 16.0>{title}</text>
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
                            <text class="value" x=value_x y=y + 16.0>{bar.text}</text>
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
    // Cells fit their counts; column labels are turned 45° so the grid stays narrow and three
    // heatmaps fit side by side; the space above and to the right is what the turned labels need.
    let widest_count = counts.iter().flatten().map(|n| measure(&n.to_string())).fold(0.0, f64::max);
    let cell = (widest_count + 14.0).max(36.0);
    let left = text_width(&rows).max(measure(&row_title) + 12.0).max(80.0);
    let turned = text_width(&columns) * std::f64::consts::FRAC_1_SQRT_2;
    let top = 40.0 + turned;
    let grid = cell * columns.len() as f64;
    let width = (left + grid + turned + 8.0).max(measure(&title) * 1.1 + 8.0);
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
            xmlns="http://www.w3.org/2000/svg"
        >
            <style>{STYLE}</style>
            <title>{title.clone()}</title>
            <text class="chart-title" x="4" y="16">{title}</text>
            <text class="axis-title" x=left y="34">{format!("{column_title} →")}</text>
            <text class="axis-title" x="4" y=top - 6.0>{format!("{row_title} ↓")}</text>
            {columns
                .iter()
                .enumerate()
                .map(|(j, c)| {
                    let (cx, cy) = (left + cell * (j as f64 + 0.5), top - 6.0);
                    view! {
                        <text class="tick" x=cx y=cy transform=format!("rotate(-45 {cx} {cy})")>{c.clone()}</text>
                    }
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
