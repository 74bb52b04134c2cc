//! Table 4 and the tests as text a paper can take: Markdown and LaTeX (`tabular`, booktabs
//! rules), built on the server from the same display model the page shows, so every number
//! is the page's (`tests/results.rs` checks it).

use super::{RateView, TestView, percent, subset_title};

const SUBSETS: [&str; 3] = ["overall", "provides_information", "other"];

/// The systems of `rates` in their order.
fn systems(rates: &[RateView]) -> Vec<&str> {
    let mut out: Vec<&str> = Vec::new();
    for r in rates {
        if !out.contains(&r.system.as_str()) {
            out.push(&r.system);
        }
    }
    out
}

/// One cell of Table 4: `85.0 % (389/458)`.
fn cell(rates: &[RateView], system: &str, subset: &str) -> String {
    rates
        .iter()
        .find(|r| r.system == system && r.subset == subset)
        .map(|r| format!("{} ({}/{})", percent(r.rate), r.correct, r.judged))
        .unwrap_or_else(|| "–".to_owned())
}

/// LaTeX's special characters escaped.
fn tex(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    for c in text.chars() {
        match c {
            '\\' => out.push_str("\\textbackslash{}"),
            '%' | '&' | '#' | '$' | '_' | '{' | '}' => {
                out.push('\\');
                out.push(c);
            }
            '~' => out.push_str("\\textasciitilde{}"),
            '^' => out.push_str("\\textasciicircum{}"),
            'χ' => out.push_str("$\\chi$"),
            '²' => out.push_str("$^2$"),
            'φ' => out.push_str("$\\varphi$"),
            '–' => out.push_str("--"),
            '<' => out.push_str("$<$"),
            '>' => out.push_str("$>$"),
            _ => out.push(c),
        }
    }
    out
}

/// Table 4 as a Markdown table.
pub fn table4_markdown(rates: &[RateView]) -> String {
    let mut md =
        String::from("| System | Overall | Provides information | Other |\n|---|---:|---:|---:|\n");
    for system in systems(rates) {
        let cells: Vec<String> = SUBSETS.iter().map(|s| cell(rates, system, s)).collect();
        md.push_str(&format!("| {system} | {} |\n", cells.join(" | ")));
    }
    md
}

/// Table 4 as a LaTeX `tabular`.
pub fn table4_latex(rates: &[RateView]) -> String {
    let heads: Vec<&str> = SUBSETS.iter().map(|s| subset_title(s)).collect();
    let mut tex_out = format!(
        "\\begin{{tabular}}{{lrrr}}\n\\toprule\nSystem & {} \\\\\n\\midrule\n",
        heads.join(" & ")
    );
    for system in systems(rates) {
        let cells: Vec<String> = SUBSETS.iter().map(|s| tex(&cell(rates, system, s))).collect();
        tex_out.push_str(&format!("{} & {} \\\\\n", tex(system), cells.join(" & ")));
    }
    tex_out.push_str("\\bottomrule\n\\end{tabular}\n");
    tex_out
}

fn test_cells(t: &TestView) -> [String; 5] {
    [t.what.clone(), t.apa.clone(), t.p_holm.clone(), t.mcnemar.clone(), t.phi.clone()]
}

/// The tests as a Markdown table.
pub fn tests_markdown(tests: &[TestView]) -> String {
    let mut md = String::from(
        "| Comparison | Pearson χ² (no correction) | Holm p | McNemar (paired) | φ |\n|---|---|---|---|---:|\n",
    );
    for t in tests {
        md.push_str(&format!("| {} |\n", test_cells(t).join(" | ")));
    }
    md
}

/// The tests as a LaTeX `tabular`.
pub fn tests_latex(tests: &[TestView]) -> String {
    let mut out = String::from(
        "\\begin{tabular}{llllr}\n\\toprule\nComparison & Pearson $\\chi^2$ & Holm $p$ & McNemar & $\\varphi$ \\\\\n\\midrule\n",
    );
    for t in tests {
        let cells: Vec<String> = test_cells(t).iter().map(|c| tex(c)).collect();
        out.push_str(&format!("{} \\\\\n", cells.join(" & ")));
    }
    out.push_str("\\bottomrule\n\\end{tabular}\n");
    out
}

#[cfg(test)]
mod tests {
    use super::*;

    fn rate(system: &str, subset: &str, correct: u64, judged: u64) -> RateView {
        RateView {
            system: system.into(),
            subset: subset.into(),
            correct,
            judged,
            rate: Some(correct as f64 / judged as f64),
            low: None,
            high: None,
        }
    }

    #[test]
    fn table_4_as_markdown_and_latex() {
        let rates = [
            rate("proposed", "overall", 389, 458),
            rate("proposed", "provides_information", 171, 222),
            rate("proposed", "other", 218, 236),
            rate("coreqa_b", "overall", 1, 4),
        ];
        let md = table4_markdown(&rates);
        assert!(
            md.contains("| proposed | 84.9 % (389/458) | 77.0 % (171/222) | 92.4 % (218/236) |"),
            "{md}"
        );
        assert!(md.contains("| coreqa_b | 25.0 % (1/4) | – | – |"), "{md}");
        let tex = table4_latex(&rates);
        assert!(
            tex.contains(
                "proposed & 84.9 \\% (389/458) & 77.0 \\% (171/222) & 92.4 \\% (218/236) \\\\"
            ),
            "{tex}"
        );
        assert!(tex.contains("coreqa\\_b & 25.0 \\% (1/4) & -- & -- \\\\"), "{tex}");
        assert!(tex.starts_with("\\begin{tabular}{lrrr}") && tex.ends_with("\\end{tabular}\n"));
    }
}
