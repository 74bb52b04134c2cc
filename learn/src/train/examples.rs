//! Training examples in the networks' terms (paper §4.2.5): for every turn, the set indices of
//! its input vector and the target action — speech class, location, spatial formation, state
//! target and, for the proposed system, the camera and attribute indices of the database
//! contents its utterance mentions.

use serde::{Deserialize, Serialize};

use crate::shop::{ATTRIBUTES, CAMERAS};

/// The shopkeeper action a turn should produce.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct ActionTarget {
    /// Speech class: 0 = silence, then the speech clusters (see `train::clusters`).
    pub speech: u32,
    pub location: u32,
    pub formation: u32,
    pub target: u32,
    /// Cameras whose contents the utterance mentions (all false when it mentions none).
    pub cameras: [bool; CAMERAS],
    /// Attributes the utterance mentions.
    pub attributes: [bool; ATTRIBUTES],
}

/// Which cameras a turn's camera-index target holds when its utterance mentions cells of
/// several (a protocol switch, `reproduce::protocol`).
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum CameraTarget {
    /// Every camera the utterance mentions (multi-hot; ours).
    #[default]
    Every,
    /// The one camera mentioned most often, ties to the lowest index: the authors'
    /// `datapreprocessing2_dbl.py`, `max(set(allCamIndices), key=allCamIndices.count)` over
    /// the utterance's symbol candidates (a set of small integers iterates in ascending order,
    /// and `max` keeps the first of equals).
    MostFrequent,
}

impl CameraTarget {
    pub fn name(self) -> &'static str {
        match self {
            CameraTarget::Every => "every",
            CameraTarget::MostFrequent => "most_frequent",
        }
    }

    pub fn from_name(name: &str) -> Option<CameraTarget> {
        match name {
            "every" => Some(CameraTarget::Every),
            "most_frequent" | "most-frequent" => Some(CameraTarget::MostFrequent),
            _ => None,
        }
    }

    pub fn is_every(&self) -> bool {
        *self == CameraTarget::Every
    }

    /// The target of an utterance whose mentions are of the cameras `mentioned` (one entry
    /// per mention, repeats counted).
    pub fn cameras(self, mentioned: &[usize]) -> [bool; CAMERAS] {
        let mut target = [false; CAMERAS];
        match self {
            CameraTarget::Every => mentioned.iter().for_each(|&c| target[c] = true),
            CameraTarget::MostFrequent => {
                let mut counts = [0usize; CAMERAS];
                mentioned.iter().for_each(|&c| counts[c] += 1);
                // The first camera of the highest count (`max_by_key` would keep the last).
                let best = (0..CAMERAS).fold(0, |b, c| if counts[c] > counts[b] { c } else { b });
                if counts[best] > 0 {
                    target[best] = true;
                }
            }
        }
        target
    }
}

/// One turn: what the network reads and what it should output.
#[derive(Clone, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct TurnExample {
    /// Set indices of the turn's input vector (`text::TurnLayout`), ascending.
    pub input: Vec<u32>,
    pub target: ActionTarget,
}

/// One interaction's turns, with the database it took place in.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SequenceExample {
    /// The interaction's id in its dataset.
    pub interaction: usize,
    /// `H` of the interaction's database (`Database::has_matrix`).
    pub has: Vec<[f32; ATTRIBUTES]>,
    pub turns: Vec<TurnExample>,
    /// The position of the interaction's database in its dataset.
    #[serde(default)]
    pub database: usize,
    /// COREQA: each turn's shopkeeper utterance as tokens (`coreqa::words::tokens`); empty
    /// for the other systems.
    #[serde(default)]
    pub words: Vec<Vec<String>>,
    /// The turns before this one are context only: no loss, no hits (an input window's
    /// history, [`SequenceExample::windows`]). 0 for a whole interaction.
    #[serde(default)]
    pub counted_from: usize,
}

impl SequenceExample {
    /// The inputs as slices, for `nets::input::Sequence`.
    pub fn input_slices(&self) -> Vec<&[u32]> {
        self.turns.iter().map(|t| t.input.as_slice()).collect()
    }

    /// The turns whose targets count.
    pub fn counted(&self) -> usize {
        self.turns.len().saturating_sub(self.counted_from)
    }

    /// The authors' input windows (`inputSeqLen`, `actionPrediction18.py`): one example per
    /// counted turn, holding the last `window` turns up to it, front-padded with empty turns
    /// (a zero input vector, as the authors' zero rows), of which only the last counts.
    pub fn windows(&self, window: usize) -> Vec<SequenceExample> {
        let window = window.max(1);
        let blank = TurnExample {
            input: Vec::new(),
            target: ActionTarget {
                speech: 0,
                location: 0,
                formation: 0,
                target: 0,
                cameras: [false; CAMERAS],
                attributes: [false; ATTRIBUTES],
            },
        };
        (self.counted_from..self.turns.len())
            .map(|t| {
                let start = (t + 1).saturating_sub(window);
                let pad = window - (t + 1 - start);
                let mut turns = vec![blank.clone(); pad];
                turns.extend_from_slice(&self.turns[start..=t]);
                let words = if self.words.is_empty() {
                    Vec::new()
                } else {
                    let mut words = vec![Vec::new(); pad];
                    words.extend(
                        (start..=t).map(|k| self.words.get(k).cloned().unwrap_or_default()),
                    );
                    words
                };
                SequenceExample {
                    interaction: self.interaction,
                    has: self.has.clone(),
                    turns,
                    database: self.database,
                    words,
                    counted_from: window - 1,
                }
            })
            .collect()
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn turn(k: u32) -> TurnExample {
        TurnExample {
            input: vec![k],
            target: ActionTarget {
                speech: k,
                location: 0,
                formation: 0,
                target: 0,
                cameras: [false; CAMERAS],
                attributes: [false; ATTRIBUTES],
            },
        }
    }

    #[test]
    fn the_camera_target_is_every_camera_or_the_most_frequent() {
        let check = |mentioned: &[usize], every: [bool; CAMERAS], most: [bool; CAMERAS]| {
            assert_eq!(CameraTarget::Every.cameras(mentioned), every, "every {mentioned:?}");
            let found = CameraTarget::MostFrequent.cameras(mentioned);
            assert_eq!(found, most, "most frequent {mentioned:?}");
        };
        const NONE: [bool; CAMERAS] = [false; CAMERAS];
        check(&[], NONE, NONE);
        check(&[1], [false, true, false], [false, true, false]);
        check(&[1, 1], [false, true, false], [false, true, false]);
        check(&[2, 0, 2], [true, false, true], [false, false, true]);
        // A tie goes to the lowest index, as Python's max over a set of small integers.
        check(&[2, 0], [true, false, true], [true, false, false]);
        check(&[2, 1, 1, 2], [false, true, true], [false, true, false]);
        for target in [CameraTarget::Every, CameraTarget::MostFrequent] {
            assert_eq!(CameraTarget::from_name(target.name()), Some(target));
        }
    }

    #[test]
    fn windows_hold_the_last_turns_front_padded() {
        let s = SequenceExample {
            interaction: 4,
            has: vec![[1.0; ATTRIBUTES]; CAMERAS],
            turns: (1..=5).map(turn).collect(),
            database: 2,
            words: (1..=5).map(|k| vec![format!("w{k}")]).collect(),
            counted_from: 0,
        };
        let w = s.windows(3);
        assert_eq!(w.len(), 5);
        let inputs = |e: &SequenceExample| -> Vec<Vec<u32>> {
            e.turns.iter().map(|t| t.input.clone()).collect()
        };
        assert_eq!(inputs(&w[0]), [vec![], vec![], vec![1]]);
        assert_eq!(inputs(&w[1]), [vec![], vec![1], vec![2]]);
        assert_eq!(inputs(&w[4]), [vec![3], vec![4], vec![5]]);
        assert!(w.iter().all(|e| e.counted() == 1 && e.counted_from == 2));
        assert_eq!(w[4].turns[2].target.speech, 5);
        assert_eq!(w[0].words, [vec![], vec![], vec!["w1".to_owned()]]);
        assert_eq!((w[3].interaction, w[3].database), (4, 2));
        // Every window is exactly the window's length, so batches of windows need no padding.
        assert!(s.windows(10).iter().all(|e| e.turns.len() == 10));
    }
}
