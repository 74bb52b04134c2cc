//! The overlap subset: the items a second evaluator also labels so agreement can be measured
//! (the paper had 50 of 458 turns, 11 %, labelled twice). The sample is seeded, so a study
//! always gets the same subset, and stratified by (database, subset) so every product database
//! and both halves of Table 4 are represented in proportion.

use std::collections::BTreeMap;

use rand::SeedableRng;
use rand::seq::index;
use rand_chacha::ChaCha8Rng;

use super::EvalItem;

/// The paper's overlap share: 50 of 458 turns.
pub const PAPER_OVERLAP_FRACTION: f64 = 0.11;

/// Indices (ascending) of the items in the overlap sample of `items`: `round(n × fraction)`
/// items in all, shared out among the (database, subset) strata by largest remainder, each
/// stratum sampled without replacement from `seed`.
///
/// `fraction` outside 0–1 is clamped; an empty `items` gives an empty sample.
pub fn sample(items: &[EvalItem], fraction: f64, seed: u64) -> Vec<usize> {
    let fraction = if fraction.is_nan() { 0.0 } else { fraction.clamp(0.0, 1.0) };
    let mut strata: BTreeMap<(&str, &str), Vec<usize>> = BTreeMap::new();
    for (i, item) in items.iter().enumerate() {
        strata.entry((item.database_id.as_str(), item.subset.code())).or_default().push(i);
    }
    let total = (items.len() as f64 * fraction).round() as usize;
    // Largest-remainder apportionment of `total` over the strata.
    let quotas: Vec<f64> = strata.values().map(|m| m.len() as f64 * fraction).collect();
    let mut counts: Vec<usize> = quotas.iter().map(|q| q.floor() as usize).collect();
    let mut order: Vec<usize> = (0..quotas.len()).collect();
    order.sort_by(|&a, &b| {
        let (ra, rb) = (quotas[a] - quotas[a].floor(), quotas[b] - quotas[b].floor());
        rb.total_cmp(&ra).then(a.cmp(&b))
    });
    let mut missing = total.saturating_sub(counts.iter().sum());
    for &s in order.iter().cycle().take(order.len() * 2) {
        if missing == 0 {
            break;
        }
        if counts[s] < strata.values().nth(s).map_or(0, Vec::len) {
            counts[s] += 1;
            missing -= 1;
        }
    }
    let mut chosen = Vec::with_capacity(total);
    for (s, (key, members)) in strata.iter().enumerate() {
        let mut rng = ChaCha8Rng::seed_from_u64(seed ^ stratum_hash(key));
        let picked = index::sample(&mut rng, members.len(), counts[s]);
        chosen.extend(picked.into_iter().map(|k| members[k]));
    }
    chosen.sort_unstable();
    chosen
}

/// FNV-1a over the stratum key, so each stratum draws from its own stream.
fn stratum_hash((database, subset): &(&str, &str)) -> u64 {
    let mut hash = 0xcbf2_9ce4_8422_2325_u64;
    for byte in database.bytes().chain([0]).chain(subset.bytes()) {
        hash ^= u64::from(byte);
        hash = hash.wrapping_mul(0x0100_0000_01b3);
    }
    hash
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::evalset::{ActionOutput, Subset, Truth};
    use crate::sim::action::{Location, ShopkeeperAction, SpatialFormation, StateTarget};

    fn item(database: &str, subset: Subset, turn: u32) -> EvalItem {
        let output = ActionOutput {
            utterance: String::new(),
            location: Location::ServiceCounter,
            spatial_formation: SpatialFormation::Waiting,
            state_target: StateTarget::None,
        };
        EvalItem {
            interaction_id: format!("{database}-{turn}"),
            turn,
            database_id: database.to_owned(),
            fold: None,
            subset,
            context: Vec::new(),
            truth: Truth {
                action: ShopkeeperAction::Greets,
                output,
                camera: None,
                attributes: Vec::new(),
                database_has_info: None,
            },
            outputs: Vec::new(),
        }
    }

    /// 458 items like the paper's: 11 databases, about half providing information.
    fn paper_like() -> Vec<EvalItem> {
        (0..458)
            .map(|i| {
                let subset = if i % 2 == 0 { Subset::ProvidesInformation } else { Subset::Other };
                item(&format!("db{:02}", i % 11), subset, i as u32)
            })
            .collect()
    }

    #[track_caller]
    fn check(items: &[EvalItem], fraction: f64, expected_size: usize) {
        let chosen = sample(items, fraction, 7);
        assert_eq!(chosen.len(), expected_size, "sample size");
        assert!(chosen.windows(2).all(|w| w[0] < w[1]), "ascending and distinct: {chosen:?}");
        assert!(chosen.iter().all(|&i| i < items.len()));
        assert_eq!(sample(items, fraction, 7), chosen, "same seed, same sample");
    }

    #[test]
    fn sizes_follow_the_fraction() {
        let items = paper_like();
        check(&items, PAPER_OVERLAP_FRACTION, 50);
        check(&items, 0.0, 0);
        check(&items, 1.0, 458);
        check(&items, 2.0, 458);
        check(&items, f64::NAN, 0);
        check(&[], 0.5, 0);
        check(&items[..3], 0.5, 2);
    }

    #[test]
    fn every_stratum_is_represented_in_proportion() {
        let items = paper_like();
        let chosen = sample(&items, 0.25, 3);
        let mut per_stratum: BTreeMap<(String, Subset), (usize, usize)> = BTreeMap::new();
        for (i, item) in items.iter().enumerate() {
            let entry = per_stratum.entry((item.database_id.clone(), item.subset)).or_default();
            entry.0 += 1;
            entry.1 += usize::from(chosen.contains(&i));
        }
        for ((database, subset), (n, k)) in per_stratum {
            let expected = n as f64 * 0.25;
            assert!(
                (k as f64 - expected).abs() < 1.0,
                "{database} {subset:?}: {k} of {n}, expected about {expected}"
            );
        }
    }

    #[test]
    fn another_seed_gives_another_sample() {
        let items = paper_like();
        assert_ne!(sample(&items, 0.11, 1), sample(&items, 0.11, 2));
    }
}
