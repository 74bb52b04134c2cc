//! Report strings in APA style, ready to paste into a paper: `χ²(1, N = 912) = 151.84, p <
//! .001`, `κ = .67`. Statistics bounded by 1 (p, κ, φ, α) lose their leading zero; p is given
//! to three decimals, as `p < .001` below that and `p > .999` above.

/// `x` to `places` decimals without the leading zero (`.67`, `-.12`), for values in [-1, 1].
pub fn bounded(x: f64, places: usize) -> String {
    let text = format!("{x:.places$}");
    let text = match text.strip_prefix('-') {
        Some(rest) => format!("-{}", rest.strip_prefix('0').unwrap_or(rest)),
        None => text.strip_prefix('0').unwrap_or(&text).to_owned(),
    };
    // "-.00" reads as a sign error; rounding to zero drops the sign.
    if text.trim_start_matches('-').chars().all(|c| c == '.' || c == '0') {
        text.trim_start_matches('-').to_owned()
    } else {
        text
    }
}

/// `p = .697`, `p < .001` or `p > .999`.
pub fn p_value(p: f64) -> String {
    if p < 0.001 {
        "p < .001".to_owned()
    } else if p > 0.999 {
        "p > .999".to_owned()
    } else {
        format!("p = {}", bounded(p, 3))
    }
}

/// `χ²(df, N = n) = statistic, p …`.
pub fn chi_square(df: u64, n: u64, statistic: f64, p: f64) -> String {
    format!("χ²({df}, N = {n}) = {statistic:.2}, {}", p_value(p))
}

/// `κ = .67`.
pub fn kappa(kappa: f64) -> String {
    format!("κ = {}", bounded(kappa, 2))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(got: String, want: &str) {
        assert_eq!(got, want);
    }

    #[test]
    fn formats_as_the_paper_does() {
        check(chi_square(1, 912, 151.84205, 6.9e-35), "χ²(1, N = 912) = 151.84, p < .001");
        check(chi_square(1, 466, 0.15199, 0.69664), "χ²(1, N = 466) = 0.15, p = .697");
        check(kappa(0.6710526), "κ = .67");
        check(kappa(-0.126), "κ = -.13");
        check(bounded(0.5, 3), ".500");
        check(kappa(1.0), "κ = 1.00");
        check(bounded(-0.001, 2), ".00");
        check(p_value(0.001), "p = .001");
        check(p_value(0.00099), "p < .001");
        check(p_value(0.9995), "p > .999");
        check(p_value(1.0), "p > .999");
        check(p_value(0.0449), "p = .045");
    }
}
