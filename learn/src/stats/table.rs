//! The report as text: the paper's Table 4 (with Wilson intervals and counts) followed by the
//! test lines a researcher pastes into a paper, as `shopkeeper stats` prints them without
//! `--json`.

use std::fmt::Write;

use super::apa::{self, bounded};
use super::labels::Subset;
use super::report::{Comparison, Report};

/// Renders `report` as plain text (UTF-8: χ², κ, α, φ).
pub fn render(report: &Report) -> String {
    let mut out = String::new();
    let w = &mut out;
    let _ = writeln!(
        w,
        "{} labels by {} evaluator(s); {} cannot_judge excluded. Primary evaluator: {}.\n",
        report.labels,
        report.evaluators.len(),
        report.cannot_judge,
        report.primary_evaluator
    );
    rates_table(w, report);
    tests(w, report);
    agreement(w, report);
    errors(w, report);
    if !report.warnings.is_empty() {
        let _ = writeln!(w, "Warnings");
        for warning in &report.warnings {
            let _ = writeln!(w, "- {warning}");
        }
    }
    out
}

fn comparison<'a>(report: &'a Report, a: &str, b: &str, subset: Subset) -> Option<&'a Comparison> {
    report.comparisons.iter().find(|c| c.a == a && c.b == b && c.subset == subset)
}

fn rates_table(w: &mut String, report: &Report) {
    let _ = writeln!(
        w,
        "Percentage of output actions judged correct (Table 4; {}, Wilson 95 % CI, correct/judged)",
        report.primary_evaluator
    );
    let mut rows = vec![
        std::iter::once("system".to_owned())
            .chain(Subset::ALL.iter().map(|s| s.name().to_owned()))
            .collect::<Vec<_>>(),
    ];
    let reference = report.systems.first();
    for system in &report.systems {
        let mut row = vec![system.clone()];
        for subset in Subset::ALL {
            let Some(rate) =
                report.rates.iter().find(|r| &r.system == system && r.subset == subset)
            else {
                continue;
            };
            let star = reference
                .filter(|r| *r != system)
                .and_then(|r| comparison(report, r, system, subset))
                .and_then(|c| c.p)
                .is_some_and(|p| p < 0.001);
            row.push(match (rate.rate, rate.wilson_low, rate.wilson_high) {
                (Some(r), Some(lo), Some(hi)) => format!(
                    "{:.0}%{} [{:.0}, {:.0}] {}/{}",
                    r * 100.0,
                    if star { "*" } else { "" },
                    lo * 100.0,
                    hi * 100.0,
                    rate.correct,
                    rate.judged
                ),
                _ => "n/a (none judged)".to_owned(),
            });
        }
        rows.push(row);
    }
    columns(w, &rows);
    if let Some(reference) = reference.filter(|_| report.systems.len() > 1) {
        let _ = writeln!(
            w,
            "* p < .001 against {reference} (Pearson χ², no continuity correction), as the paper \
             marks Table 4."
        );
    }
    let _ = writeln!(w);
}

fn columns(w: &mut String, rows: &[Vec<String>]) {
    let count = rows.iter().map(Vec::len).max().unwrap_or(0);
    let widths: Vec<usize> = (0..count)
        .map(|j| rows.iter().filter_map(|r| r.get(j)).map(|c| c.chars().count()).max().unwrap_or(0))
        .collect();
    for row in rows {
        let mut line = String::new();
        for (cell, width) in row.iter().zip(&widths) {
            let _ = write!(line, "{cell}{}  ", " ".repeat(width - cell.chars().count()));
        }
        let _ = writeln!(w, "{}", line.trim_end());
    }
}

fn tests(w: &mut String, report: &Report) {
    if report.comparisons.is_empty() {
        return;
    }
    let family = report.comparisons.iter().filter(|c| c.p.is_some()).count();
    let _ = writeln!(
        w,
        "System comparisons (Pearson χ² without continuity correction; Holm over {family} \
         comparisons)"
    );
    for c in &report.comparisons {
        let head = format!("{}, {} vs {}", c.subset.name(), c.a, c.b);
        match (&c.apa, c.phi, c.p_holm) {
            (Some(text), Some(phi), Some(holm)) => {
                let _ = writeln!(
                    w,
                    "{head}: {text}, φ = {} (Holm {})",
                    bounded(phi, 2),
                    apa::p_value(holm)
                );
            }
            _ => {
                let _ = writeln!(w, "{head}: n/a ({})", c.reason.as_deref().unwrap_or("undefined"));
            }
        }
        if let (Some(chi2), Some(p)) = (c.chi2_yates, c.p_yates) {
            let _ = writeln!(w, "    Yates' correction: {}", apa::chi_square(1, c.n, chi2, p));
        }
        if let Some(exact) = c.mcnemar_exact_p {
            let corrected = match (c.mcnemar_chi2, c.mcnemar_p) {
                (Some(chi2), Some(p)) => apa::chi_square(1, c.pairs, chi2, p),
                _ => "χ² n/a (no discordant pairs)".to_owned(),
            };
            let _ = writeln!(
                w,
                "    McNemar, {} pairs ({} vs {} discordant): exact {}; {corrected}",
                c.pairs,
                c.only_a_correct,
                c.only_b_correct,
                apa::p_value(exact)
            );
        }
    }
    let _ = writeln!(w, "\nCochran's Q across {}", report.systems.join(", "));
    for row in &report.cochran_q {
        match &row.apa {
            Some(text) => {
                let _ = writeln!(w, "{}: {text}", row.subset.name());
            }
            None => {
                let reason = row.reason.as_deref().unwrap_or("undefined");
                let _ = writeln!(w, "{}: n/a ({reason})", row.subset.name());
            }
        }
    }
    let _ = writeln!(w);
}

fn agreement(w: &mut String, report: &Report) {
    if report.agreement.is_empty() {
        return;
    }
    let _ = writeln!(w, "Agreement (Cohen's κ on the (item, system) units both evaluators judged)");
    for row in &report.agreement {
        let head = format!("{} vs {}", row.a, row.b);
        match (&row.apa, row.se, row.ci_low, row.ci_high, row.band) {
            (Some(text), Some(se), Some(lo), Some(hi), Some(band)) => {
                let _ = writeln!(
                    w,
                    "{head}: {text}, SE = {}, 95 % CI [{}, {}], {} ({} units)",
                    bounded(se, 2),
                    bounded(lo, 2),
                    bounded(hi, 2),
                    band.name(),
                    row.units
                );
            }
            _ => {
                let reason = row.reason.as_deref().unwrap_or("undefined");
                let _ = writeln!(w, "{head}: n/a ({reason}; {} units)", row.units);
            }
        }
    }
    let many = |name: &str, value: Option<f64>, units: u64, reason: &Option<String>| match value {
        Some(v) => format!("{name} = {} ({units} units)", bounded(v, 2)),
        None => format!("{name}: n/a ({})", reason.as_deref().unwrap_or("undefined")),
    };
    let _ = writeln!(
        w,
        "{}\n{}\n",
        many("Fleiss' κ", report.fleiss_kappa, report.fleiss_units, &report.fleiss_reason),
        many(
            "Krippendorff's α",
            report.krippendorff_alpha,
            report.krippendorff_units,
            &report.krippendorff_reason
        )
    );
}

fn errors(w: &mut String, report: &Report) {
    if report.errors.is_empty() {
        return;
    }
    let _ = writeln!(w, "Error categories (share of each system's incorrect labels)");
    for system in &report.systems {
        let parts: Vec<String> = report
            .errors
            .iter()
            .filter(|e| &e.system == system)
            .map(|e| format!("{} {} ({:.0}%)", e.category, e.count, e.share * 100.0))
            .collect();
        if !parts.is_empty() {
            let _ = writeln!(w, "{system}: {}", parts.join(", "));
        }
    }
    let _ = writeln!(w);
}
