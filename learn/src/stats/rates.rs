//! Correctness rates with Wilson score intervals (the percentages of the paper's Table 4).
//! Matches `statsmodels.stats.proportion.proportion_confint(method="wilson")`, including its
//! clipping to [0, 1].

use statrs::distribution::{ContinuousCDF, Normal};

use super::Undefined;

/// The two-sided 95 % standard-normal critical value, `scipy.stats.norm.isf(0.025)`.
pub fn z_95() -> f64 {
    Normal::standard().inverse_cdf(0.975)
}

/// A rate `correct / judged` with its Wilson score interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Rate {
    pub rate: f64,
    pub low: f64,
    pub high: f64,
}

/// The rate and Wilson interval at critical value `z`; undefined without judgements.
pub fn wilson(correct: u64, judged: u64, z: f64) -> Result<Rate, Undefined> {
    if judged == 0 {
        return Err(Undefined("no judged labels"));
    }
    if correct > judged {
        return Err(Undefined("more correct labels than judged labels"));
    }
    let n = judged as f64;
    let q = correct as f64 / n;
    let z2 = z * z;
    let denom = 1.0 + z2 / n;
    let center = (q + z2 / (2.0 * n)) / denom;
    let dist = z * (q * (1.0 - q) / n + z2 / (4.0 * n * n)).sqrt() / denom;
    Ok(Rate {
        rate: q,
        low: (center - dist).clamp(0.0, 1.0),
        high: (center + dist).clamp(0.0, 1.0),
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[track_caller]
    fn check(correct: u64, judged: u64, expect: Option<(f64, f64)>) {
        let got = wilson(correct, judged, z_95());
        match (got, expect) {
            (Ok(r), Some((low, high))) => {
                assert!((r.low - low).abs() < 1e-12, "low {} vs {low}", r.low);
                assert!((r.high - high).abs() < 1e-12, "high {} vs {high}", r.high);
            }
            (Err(_), None) => {}
            (got, expect) => panic!("{got:?} vs {expect:?}"),
        }
    }

    #[test]
    fn matches_statsmodels_wilson() {
        // proportion_confint(410, 456, method="wilson")
        check(410, 456, Some((0.8680609468466997, 0.9235162218007545)));
        // proportion_confint(0, 10, method="wilson") and (10, 10): clipped at the bound.
        check(0, 10, Some((0.0, 0.27753279986288926)));
        check(10, 10, Some((0.7224672001371106, 1.0)));
        check(0, 0, None);
        check(3, 2, None);
    }

    #[test]
    fn critical_value_is_scipy_s() {
        // scipy.stats.norm.isf(0.025)
        assert!((z_95() - 1.959963984540054).abs() < 1e-14);
    }
}
