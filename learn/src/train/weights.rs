//! Inverse-frequency loss weights (paper §5.2, after King & Zeng): speech classes weighted
//! `n / (k · count)` over the training turns (scikit-learn's "balanced", k = classes that are
//! not junk), junk clusters 0, classes absent from training 1; each attribute index treated as a
//! binary classifier with one weight per target value, `n / (2 · count)`, counted over the
//! training turns that mention any attribute — the authors' formulas (`actionPrediction18.py`).

use serde::{Deserialize, Serialize};

use super::examples::SequenceExample;
use crate::shop::ATTRIBUTES;

/// The loss weights of one training set.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ClassWeights {
    /// One weight per speech class.
    pub speech: Vec<f32>,
    /// `attributes[v][a]`: the weight of attribute `a`'s loss when its target is `v` (0 or 1).
    pub attributes: [[f32; ATTRIBUTES]; 2],
}

impl ClassWeights {
    /// Weights from the training sequences; `junk[c]` marks junk speech classes.
    pub fn from_training(training: &[&SequenceExample], junk: &[bool]) -> ClassWeights {
        let classes = junk.len();
        let mut counts = vec![0usize; classes];
        let mut attribute_counts = [0usize; ATTRIBUTES];
        let mut with_attributes = 0usize;
        for turn in training.iter().flat_map(|s| &s.turns) {
            if let Some(c) = counts.get_mut(turn.target.speech as usize) {
                *c += 1;
            }
            if turn.target.attributes.iter().any(|&a| a) {
                with_attributes += 1;
                for (count, &on) in attribute_counts.iter_mut().zip(&turn.target.attributes) {
                    *count += usize::from(on);
                }
            }
        }
        let kept = junk.iter().filter(|&&j| !j).count().max(1);
        let n: usize = counts.iter().zip(junk).filter(|&(_, &j)| !j).map(|(&c, _)| c).sum();
        let speech = counts
            .iter()
            .zip(junk)
            .map(|(&count, &junk)| match (junk, count) {
                (true, _) => 0.0,
                (false, 0) => 1.0,
                (false, count) => (n as f64 / (kept * count) as f64) as f32,
            })
            .collect();
        let m = with_attributes as f64;
        let mut attributes = [[1.0f32; ATTRIBUTES]; 2];
        if with_attributes > 0 {
            for a in 0..ATTRIBUTES {
                // As the authors: a count of 0 counts as 1 (and so does an attribute in every turn).
                let ones = attribute_counts[a].clamp(1, with_attributes.saturating_sub(1).max(1));
                let zeros = (with_attributes - ones).max(1);
                attributes[0][a] = (m / (2.0 * zeros as f64)) as f32;
                attributes[1][a] = (m / (2.0 * ones as f64)) as f32;
            }
        }
        ClassWeights { speech, attributes }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::train::examples::{ActionTarget, TurnExample};

    fn turn(speech: u32, attributes: &[usize]) -> TurnExample {
        TurnExample {
            input: vec![],
            target: ActionTarget {
                speech,
                location: 0,
                formation: 0,
                target: 0,
                cameras: [false; 3],
                attributes: std::array::from_fn(|a| attributes.contains(&a)),
            },
        }
    }

    #[test]
    fn balanced_speech_and_attribute_weights() {
        let turns = vec![
            turn(0, &[]),
            turn(0, &[]),
            turn(1, &[7]),
            turn(1, &[7, 1]),
            turn(2, &[7]),
            turn(2, &[]),
        ];
        let sequence = SequenceExample {
            interaction: 0,
            has: vec![],
            turns,
            database: 0,
            words: vec![],
            counted_from: 0,
        };
        // Classes: 0 silence, 1, 2 junk, 3 never seen.
        let w = ClassWeights::from_training(&[&sequence], &[false, false, true, false]);
        // n = 4 non-junk turns, k = 3 non-junk classes: 4 / (3 · 2).
        assert_eq!(w.speech, [4.0 / 6.0, 4.0 / 6.0, 0.0, 1.0]);
        // Three turns mention attributes; price (7) in all three counts as two of three.
        assert_eq!(w.attributes[1][7], 3.0 / 4.0);
        assert_eq!(w.attributes[0][7], 3.0 / 2.0);
        assert_eq!(w.attributes[1][1], 3.0 / 2.0);
        assert_eq!(w.attributes[0][1], 3.0 / 4.0);
        // Never mentioned: counted once.
        assert_eq!(w.attributes[1][0], 3.0 / 2.0);
    }
}
