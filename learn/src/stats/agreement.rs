//! Inter-rater agreement (§5.3: "a kappa coefficient of 0.671"): Cohen's kappa with its
//! asymptotic standard error, Fleiss' kappa and Krippendorff's alpha (nominal), each over any
//! number of categories, and the Landis–Koch bands used to describe them.

use serde::{Deserialize, Serialize};

use super::Undefined;

/// Cohen's kappa with its standard error and confidence interval.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Kappa {
    pub kappa: f64,
    /// The asymptotic standard error of Fleiss, Cohen & Everitt (1969), not assuming κ = 0:
    /// `statsmodels.stats.inter_rater.cohens_kappa(table).std_kappa`.
    pub se: f64,
    pub ci_low: f64,
    pub ci_high: f64,
}

/// Cohen's kappa on a square agreement table (rows: rater a's category, columns: rater b's),
/// as `sklearn.metrics.cohen_kappa_score` and `statsmodels...cohens_kappa`; the interval is
/// κ ± z·SE. Undefined when both raters used one and the same category only (chance
/// agreement is 1), or the table is empty or not square.
pub fn cohen(table: &[Vec<u64>], z: f64) -> Result<Kappa, Undefined> {
    let k = table.len();
    if k == 0 || table.iter().any(|row| row.len() != k) {
        return Err(Undefined("agreement table is not square"));
    }
    let n: f64 = table.iter().flatten().sum::<u64>() as f64;
    if n == 0.0 {
        return Err(Undefined("no units judged by both evaluators"));
    }
    let p = |i: usize, j: usize| table[i][j] as f64 / n;
    let row: Vec<f64> = (0..k).map(|i| (0..k).map(|j| p(i, j)).sum()).collect();
    let col: Vec<f64> = (0..k).map(|j| (0..k).map(|i| p(i, j)).sum()).collect();
    let observed: f64 = (0..k).map(|i| p(i, i)).sum();
    let chance: f64 = (0..k).map(|i| row[i] * col[i]).sum();
    if chance >= 1.0 {
        return Err(Undefined("both evaluators used a single category, so kappa is undefined"));
    }
    let kappa = (observed - chance) / (1.0 - chance);
    let term_a: f64 =
        (0..k).map(|i| p(i, i) * (1.0 - (row[i] + col[i]) * (1.0 - kappa)).powi(2)).sum();
    let off_diagonal: f64 = (0..k)
        .flat_map(|i| (0..k).filter(move |&j| j != i).map(move |j| (i, j)))
        .map(|(i, j)| p(i, j) * (col[i] + row[j]).powi(2))
        .sum();
    let term_b = (1.0 - kappa).powi(2) * off_diagonal;
    let term_c = (kappa - chance * (1.0 - kappa)).powi(2);
    // Rounding can leave a variance of -1e-17 where it is exactly 0 (perfect agreement).
    let variance = ((term_a + term_b - term_c) / (1.0 - chance).powi(2) / n).max(0.0);
    let se = variance.sqrt();
    Ok(Kappa { kappa, se, ci_low: kappa - z * se, ci_high: kappa + z * se })
}

/// Landis & Koch's (1977) descriptive bands for kappa-like coefficients.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Band {
    Poor,
    Slight,
    Fair,
    Moderate,
    Substantial,
    AlmostPerfect,
}

impl Band {
    /// Below 0 poor; up to .20 slight, .40 fair, .60 moderate, .80 substantial; above almost
    /// perfect (upper bounds inclusive).
    pub fn of(kappa: f64) -> Band {
        match kappa {
            k if k < 0.0 => Band::Poor,
            k if k <= 0.2 => Band::Slight,
            k if k <= 0.4 => Band::Fair,
            k if k <= 0.6 => Band::Moderate,
            k if k <= 0.8 => Band::Substantial,
            _ => Band::AlmostPerfect,
        }
    }

    pub fn name(self) -> &'static str {
        match self {
            Band::Poor => "poor",
            Band::Slight => "slight",
            Band::Fair => "fair",
            Band::Moderate => "moderate",
            Band::Substantial => "substantial",
            Band::AlmostPerfect => "almost perfect",
        }
    }
}

/// Fleiss' kappa over units × categories counts, every unit rated by the same number of raters,
/// `statsmodels.stats.inter_rater.fleiss_kappa(counts, method="fleiss")`.
pub fn fleiss(counts: &[Vec<u64>]) -> Result<f64, Undefined> {
    let Some(raters) = counts.first().map(|unit| unit.iter().sum::<u64>()) else {
        return Err(Undefined("no units judged by every evaluator"));
    };
    if counts.iter().any(|unit| unit.iter().sum::<u64>() != raters) {
        return Err(Undefined("units differ in their number of ratings"));
    }
    if raters < 2 {
        return Err(Undefined("needs at least two ratings per unit"));
    }
    let categories = counts[0].len();
    let total = (counts.len() as u64 * raters) as f64;
    let r = raters as f64;
    let chance: f64 = (0..categories)
        .map(|c| counts.iter().map(|unit| unit[c]).sum::<u64>() as f64 / total)
        .map(|p| p * p)
        .sum();
    if chance >= 1.0 {
        return Err(Undefined("every rating is the same category, so kappa is undefined"));
    }
    let observed = counts
        .iter()
        .map(|unit| (unit.iter().map(|&x| (x * x) as f64).sum::<f64>() - r) / (r * (r - 1.0)))
        .sum::<f64>()
        / counts.len() as f64;
    Ok((observed - chance) / (1.0 - chance))
}

/// Krippendorff's alpha for nominal data from units × categories value counts (units with
/// fewer than two values cannot be paired and drop out), as
/// `krippendorff.alpha(reliability_data, level_of_measurement="nominal")`.
pub fn krippendorff_nominal(counts: &[Vec<u64>]) -> Result<f64, Undefined> {
    let categories = counts.first().map_or(0, Vec::len);
    // The coincidence matrix o[c][k].
    let mut coincidences = vec![vec![0.0; categories]; categories];
    for unit in counts.iter().filter(|unit| unit.iter().sum::<u64>() >= 2) {
        let m = unit.iter().sum::<u64>() as f64;
        for c in 0..categories {
            for k in 0..categories {
                let pairs = unit[c] as f64 * (unit[k] as f64 - if c == k { 1.0 } else { 0.0 });
                coincidences[c][k] += pairs / (m - 1.0);
            }
        }
    }
    let marginals: Vec<f64> = coincidences.iter().map(|row| row.iter().sum()).collect();
    let n: f64 = marginals.iter().sum();
    if n < 2.0 {
        return Err(Undefined("no unit has two or more values to pair"));
    }
    let mut observed = 0.0;
    let mut expected = 0.0;
    for c in 0..categories {
        for k in (0..categories).filter(|&k| k != c) {
            observed += coincidences[c][k];
            expected += marginals[c] * marginals[k] / (n - 1.0);
        }
    }
    if expected == 0.0 {
        return Err(Undefined("every value is the same category, so alpha is undefined"));
    }
    Ok(1.0 - observed / expected)
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::stats::rates::z_95;

    #[track_caller]
    fn close(got: f64, want: f64) {
        assert!((got - want).abs() <= 1e-9 * want.abs().max(1e-12), "{got} vs {want}");
    }

    #[test]
    fn cohen_reproduces_the_papers_kappa() {
        // 35 both correct, 3 + 3 disagreements, 9 both incorrect: κ = .671 as in §5.3.
        // statsmodels cohens_kappa([[35, 3], [3, 9]]): std_kappa 0.12386524676288165.
        let k = cohen(&[vec![35, 3], vec![3, 9]], z_95()).unwrap();
        close(k.kappa, 0.6710526315789473);
        close(k.se, 0.12386524676288165);
        assert_eq!(Band::of(k.kappa), Band::Substantial);
    }

    #[test]
    fn degenerate_agreement_is_undefined() {
        assert!(cohen(&[vec![5, 0], vec![0, 0]], z_95()).is_err());
        assert!(cohen(&[vec![0, 0], vec![0, 0]], z_95()).is_err());
        assert!(cohen(&[vec![1, 2]], z_95()).is_err());
        assert!(fleiss(&[]).is_err());
        assert!(fleiss(&[vec![3, 0], vec![2, 0]]).is_err());
        assert!(fleiss(&[vec![3, 0], vec![3, 0]]).is_err());
        assert!(krippendorff_nominal(&[vec![1, 0], vec![0, 1]]).is_err());
        assert!(krippendorff_nominal(&[vec![2, 0], vec![3, 0]]).is_err());
        let perfect = cohen(&[vec![4, 0], vec![0, 6]], z_95()).unwrap();
        assert_eq!((perfect.kappa, perfect.se), (1.0, 0.0));
    }

    #[test]
    fn bands_follow_landis_and_koch() {
        let bands: Vec<Band> =
            [-0.1, 0.0, 0.2, 0.21, 0.41, 0.671, 0.8, 0.81, 1.0].into_iter().map(Band::of).collect();
        use Band::*;
        assert_eq!(
            bands,
            [
                Poor,
                Slight,
                Slight,
                Fair,
                Moderate,
                Substantial,
                Substantial,
                AlmostPerfect,
                AlmostPerfect
            ]
        );
    }

    #[test]
    fn krippendorff_matches_the_packages_example() {
        // The krippendorff package's docstring example (nominal: 0.691358), as value counts.
        let counts = [
            [1, 0, 0, 0],
            [0, 0, 0, 0],
            [0, 2, 0, 0],
            [2, 0, 0, 0],
            [0, 0, 2, 0],
            [0, 0, 2, 1],
            [0, 0, 0, 3],
            [1, 0, 1, 0],
            [0, 2, 0, 0],
            [2, 0, 0, 0],
            [2, 0, 0, 0],
            [0, 0, 2, 0],
            [0, 0, 2, 0],
            [0, 0, 0, 0],
            [0, 0, 1, 1],
        ];
        let counts: Vec<Vec<u64>> = counts.iter().map(|u| u.to_vec()).collect();
        assert_eq!(format!("{:.6}", krippendorff_nominal(&counts).unwrap()), "0.691358");
    }
}
