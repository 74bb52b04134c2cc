//! Tests on system × correct tables: the paper's Pearson chi-square (§5.4), Yates' correction,
//! φ, McNemar's and Cochran's Q paired tests, and Holm's step-down adjustment. Each mirrors
//! one scipy / statsmodels function, named in its doc comment; distributions come from statrs.

use statrs::distribution::{Binomial, ChiSquared, ContinuousCDF, DiscreteCDF};

use super::Undefined;

/// Two systems' pooled judgements: rows are systems, columns correct / incorrect.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct TwoByTwo {
    pub a_correct: u64,
    pub a_incorrect: u64,
    pub b_correct: u64,
    pub b_incorrect: u64,
}

impl TwoByTwo {
    pub fn n(&self) -> u64 {
        self.a_correct + self.a_incorrect + self.b_correct + self.b_incorrect
    }

    fn cells(&self) -> [[f64; 2]; 2] {
        [
            [self.a_correct as f64, self.a_incorrect as f64],
            [self.b_correct as f64, self.b_incorrect as f64],
        ]
    }
}

/// A chi-square statistic with its degrees of freedom and upper-tail p-value.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ChiSquare {
    pub statistic: f64,
    pub df: u64,
    pub p: f64,
}

/// The upper tail of the chi-square distribution, `scipy.stats.chi2.sf(x, df)`.
pub fn chi2_sf(x: f64, df: u64) -> Result<f64, Undefined> {
    if !x.is_finite() || x < 0.0 {
        return Err(Undefined("chi-square statistic is not finite"));
    }
    let dist = ChiSquared::new(df as f64).map_err(|_| Undefined("no degrees of freedom"))?;
    Ok(dist.sf(x))
}

/// Pearson's chi-square test of independence on the 2×2 table,
/// `scipy.stats.chi2_contingency(table, correction=yates)`. With `yates`, every observed count
/// moves towards its expected count by 0.5, or by less when it is closer than that
/// (scipy's rule). Undefined when an expected count is zero (a row or column without labels).
pub fn pearson(table: &TwoByTwo, yates: bool) -> Result<ChiSquare, Undefined> {
    let observed = table.cells();
    let n = table.n() as f64;
    if n == 0.0 {
        return Err(Undefined("no judged labels"));
    }
    let rows = [observed[0][0] + observed[0][1], observed[1][0] + observed[1][1]];
    let cols = [observed[0][0] + observed[1][0], observed[0][1] + observed[1][1]];
    if rows.contains(&0.0) {
        return Err(Undefined("a system has no judged labels"));
    }
    if cols.contains(&0.0) {
        return Err(Undefined("every label is the same, so an expected count is zero"));
    }
    let mut statistic = 0.0;
    for (i, row) in observed.iter().enumerate() {
        for (j, &o) in row.iter().enumerate() {
            let e = rows[i] * cols[j] / n;
            let o = if yates { o + (e - o).signum() * (e - o).abs().min(0.5) } else { o };
            statistic += (o - e) * (o - e) / e;
        }
    }
    Ok(ChiSquare { statistic, df: 1, p: chi2_sf(statistic, 1)? })
}

/// φ, signed: positive when system a has the higher rate. Its magnitude is
/// `scipy.stats.contingency.association(table, method="cramer")`, √(χ²/N) of the uncorrected
/// test.
pub fn phi(table: &TwoByTwo) -> Result<f64, Undefined> {
    let plain = pearson(table, false)?;
    let [[a, b], [c, d]] = table.cells();
    let magnitude = (plain.statistic / table.n() as f64).sqrt();
    Ok(if a * d == b * c { 0.0 } else { magnitude.copysign(a * d - b * c) })
}

/// Items both systems have judged: concordant and discordant pairs.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub struct Paired {
    pub both_correct: u64,
    /// a correct, b incorrect.
    pub only_a: u64,
    /// a incorrect, b correct.
    pub only_b: u64,
    pub both_incorrect: u64,
}

impl Paired {
    pub fn pairs(&self) -> u64 {
        self.both_correct + self.only_a + self.only_b + self.both_incorrect
    }
}

/// McNemar's exact test: two-sided binomial p on the discordant pairs,
/// `statsmodels.stats.contingency_tables.mcnemar(table, exact=True).pvalue`
/// (1 when there are no discordant pairs, as statsmodels gives).
pub fn mcnemar_exact(paired: &Paired) -> Result<f64, Undefined> {
    if paired.pairs() == 0 {
        return Err(Undefined("no items judged for both systems"));
    }
    let discordant = paired.only_a + paired.only_b;
    if discordant == 0 {
        return Ok(1.0);
    }
    let dist = Binomial::new(0.5, discordant).map_err(|_| Undefined("invalid binomial"))?;
    Ok((2.0 * dist.cdf(paired.only_a.min(paired.only_b))).min(1.0))
}

/// McNemar's chi-square with continuity correction, (|b − c| − 1)² / (b + c),
/// `mcnemar(table, exact=False, correction=True)`; like statsmodels it does not clamp
/// |b − c| − 1 at zero. Undefined without discordant pairs.
pub fn mcnemar_corrected(paired: &Paired) -> Result<ChiSquare, Undefined> {
    if paired.pairs() == 0 {
        return Err(Undefined("no items judged for both systems"));
    }
    let discordant = (paired.only_a + paired.only_b) as f64;
    if discordant == 0.0 {
        return Err(Undefined("no discordant pairs"));
    }
    let diff = (paired.only_a as f64 - paired.only_b as f64).abs() - 1.0;
    let statistic = diff * diff / discordant;
    Ok(ChiSquare { statistic, df: 1, p: chi2_sf(statistic, 1)? })
}

/// Cochran's Q over items (rows) × systems (columns) of correct / incorrect,
/// `statsmodels.stats.contingency_tables.cochrans_q(x)`. Undefined with fewer than two
/// systems, no items, or when every item has the same outcome for all systems.
pub fn cochran_q(items: &[Vec<bool>]) -> Result<ChiSquare, Undefined> {
    let Some(k) = items.first().map(Vec::len) else {
        return Err(Undefined("no items judged for every system"));
    };
    if k < 2 {
        return Err(Undefined("needs at least two systems"));
    }
    if items.iter().any(|row| row.len() != k) {
        return Err(Undefined("items differ in their number of systems"));
    }
    let row_success: Vec<f64> =
        items.iter().map(|row| row.iter().filter(|&&x| x).count() as f64).collect();
    let col_success: Vec<f64> =
        (0..k).map(|j| items.iter().filter(|row| row[j]).count() as f64).collect();
    let total: f64 = row_success.iter().sum();
    let k = k as f64;
    let denominator = k * total - row_success.iter().map(|r| r * r).sum::<f64>();
    if denominator == 0.0 {
        return Err(Undefined("every item has the same outcome for all systems"));
    }
    let numerator =
        (k - 1.0) * (k * col_success.iter().map(|c| c * c).sum::<f64>() - total * total);
    let statistic = numerator / denominator;
    let df = k as u64 - 1;
    Ok(ChiSquare { statistic, df, p: chi2_sf(statistic, df)? })
}

/// Holm's step-down adjusted p-values, in the input's order,
/// `statsmodels.stats.multitest.multipletests(p, method="holm")[1]`.
pub fn holm(p: &[f64]) -> Vec<f64> {
    let m = p.len();
    let mut order: Vec<usize> = (0..m).collect();
    order.sort_by(|&i, &j| p[i].total_cmp(&p[j]));
    let mut adjusted = vec![0.0; m];
    let mut running: f64 = 0.0;
    for (rank, &i) in order.iter().enumerate() {
        running = running.max((m - rank) as f64 * p[i]);
        adjusted[i] = running.min(1.0);
    }
    adjusted
}

#[cfg(test)]
mod tests {
    use super::*;

    fn table(a_correct: u64, a_judged: u64, b_correct: u64, b_judged: u64) -> TwoByTwo {
        TwoByTwo {
            a_correct,
            a_incorrect: a_judged - a_correct,
            b_correct,
            b_incorrect: b_judged - b_correct,
        }
    }

    #[track_caller]
    fn close(got: f64, want: f64) {
        assert!((got - want).abs() <= 1e-9 * want.abs().max(1e-300), "{got} vs {want}");
    }

    #[test]
    fn pearson_reproduces_the_papers_overall_test() {
        // §5.4: proposed 410/456 vs baseline 242/456 gives χ²(1, N = 912) = 151.84.
        let t = table(410, 456, 242, 456);
        let plain = pearson(&t, false).unwrap();
        assert_eq!(format!("{:.2}", plain.statistic), "151.84");
        assert!(plain.p < 1e-30);
        assert!(pearson(&t, true).unwrap().statistic < plain.statistic);
        assert!(phi(&t).unwrap() > 0.0 && phi(&table(242, 456, 410, 456)).unwrap() < 0.0);
    }

    #[test]
    fn degenerate_tables_are_undefined_not_nan() {
        assert!(pearson(&table(10, 10, 12, 12), false).is_err());
        assert!(pearson(&table(0, 0, 5, 12), true).is_err());
        assert!(phi(&table(0, 0, 0, 0)).is_err());
        let none = Paired::default();
        assert!(mcnemar_exact(&none).is_err() && mcnemar_corrected(&none).is_err());
        let tied = Paired { both_correct: 4, ..Paired::default() };
        assert_eq!(mcnemar_exact(&tied), Ok(1.0));
        assert!(mcnemar_corrected(&tied).is_err());
        assert!(cochran_q(&[]).is_err());
        assert!(cochran_q(&[vec![true], vec![false]]).is_err());
        assert!(cochran_q(&[vec![true, true], vec![false, false]]).is_err());
    }

    #[test]
    fn mcnemar_matches_statsmodels() {
        // mcnemar([[5, 9], [2, 4]], exact=True).pvalue; exact=False, correction=True
        let p = Paired { both_correct: 5, only_a: 9, only_b: 2, both_incorrect: 4 };
        close(mcnemar_exact(&p).unwrap(), 0.0654296875);
        let c = mcnemar_corrected(&p).unwrap();
        close(c.statistic, 36.0 / 11.0);
        close(c.p, 0.070440429272088);
    }

    #[test]
    fn cochran_q_with_two_systems_is_uncorrected_mcnemar() {
        let rows: Vec<Vec<bool>> = [(true, false); 9]
            .into_iter()
            .chain([(false, true); 2])
            .chain([(true, true); 5])
            .map(|(a, b)| vec![a, b])
            .collect();
        let q = cochran_q(&rows).unwrap();
        close(q.statistic, 49.0 / 11.0);
        assert_eq!(q.df, 1);
    }

    #[test]
    fn holm_is_monotone_and_capped() {
        // multipletests([0.01, 0.04, 0.03, 0.5], method="holm")[1]
        let got = holm(&[0.01, 0.04, 0.03, 0.5]);
        for (g, w) in got.iter().zip([0.04, 0.09, 0.09, 0.5]) {
            close(*g, w);
        }
        assert_eq!(holm(&[0.6, 0.7]), vec![1.0, 1.0]);
        assert!(holm(&[]).is_empty());
    }
}
