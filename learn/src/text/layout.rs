//! The per-turn input vector of the networks (paper §4.2.2, 2,226 wide in the
//! paper), kept sparse: the previous shopkeeper utterance, the previous
//! shopkeeper location, the spatial formation and its target, the customer
//! utterance and the customer location, in the authors' order
//! (`datapreprocessing2_dbl.py`). Categories are plain indices here; the
//! simulator maps its own types onto them with the name tables below.

use super::TextError;
use super::vocab::{SparseVector, Vocabulary};

/// Typical stopping locations (§4.2.1).
pub const LOCATIONS: usize = 6;
/// Spatial formations (none, waiting, face-to-face, present object).
pub const SPATIAL_FORMATIONS: usize = 4;
/// Targets of "present object" (none or one of the three cameras).
pub const STATE_TARGETS: usize = 4;

/// The authors' one-hot order of locations.
pub const LOCATION_NAMES: [&str; LOCATIONS] =
    ["DOOR", "MIDDLE", "SERVICE_COUNTER", "CAMERA_1", "CAMERA_2", "CAMERA_3"];
/// The authors' one-hot order of spatial formations.
pub const SPATIAL_FORMATION_NAMES: [&str; SPATIAL_FORMATIONS] =
    ["NONE", "WAITING", "FACE_TO_FACE", "PRESENT_X"];
/// The authors' one-hot order of state targets.
pub const STATE_TARGET_NAMES: [&str; STATE_TARGETS] = ["NONE", "CAMERA_1", "CAMERA_2", "CAMERA_3"];

/// The one-hot index of `name` in one of the name tables (ASCII case ignored).
pub fn index_of(names: &[&str], name: &str) -> Option<usize> {
    names.iter().position(|n| n.eq_ignore_ascii_case(name))
}

/// Everything one turn contributes to the input vector.
#[derive(Clone, Copy, Debug)]
pub struct TurnInput<'a> {
    /// The previous shopkeeper utterance (empty before the first one).
    pub previous_shopkeeper_speech: &'a SparseVector,
    pub previous_shopkeeper_location: usize,
    pub spatial_formation: usize,
    pub state_target: usize,
    pub customer_speech: &'a SparseVector,
    pub customer_location: usize,
}

/// Offsets of the blocks of the per-turn vector.
#[derive(Clone, Copy, Debug, PartialEq, Eq)]
pub struct TurnLayout {
    shopkeeper_words: usize,
    customer_words: usize,
}

impl TurnLayout {
    pub fn new(customer: &Vocabulary, shopkeeper: &Vocabulary) -> TurnLayout {
        TurnLayout::with_sizes(customer.len(), shopkeeper.len())
    }

    /// A layout for vocabularies of the given sizes.
    pub fn with_sizes(customer_words: usize, shopkeeper_words: usize) -> TurnLayout {
        TurnLayout { shopkeeper_words, customer_words }
    }

    /// Width of the dense vector: words of both vocabularies, two locations,
    /// the formation and its target.
    pub fn dim(&self) -> usize {
        self.shopkeeper_words
            + self.customer_words
            + 2 * LOCATIONS
            + SPATIAL_FORMATIONS
            + STATE_TARGETS
    }

    /// The set indices of one turn's vector, ascending.
    pub fn encode(&self, turn: &TurnInput<'_>) -> Result<SparseVector, TextError> {
        let mut out = Vec::new();
        let mut offset = 0;
        let shopkeeper = turn.previous_shopkeeper_speech;
        push_words(&mut out, "shopkeeper word", shopkeeper, self.shopkeeper_words, offset)?;
        offset += self.shopkeeper_words;
        let blocks = [
            ("shopkeeper location", turn.previous_shopkeeper_location, LOCATIONS),
            ("spatial formation", turn.spatial_formation, SPATIAL_FORMATIONS),
            ("state target", turn.state_target, STATE_TARGETS),
        ];
        for (what, index, len) in blocks {
            check(what, index, len)?;
            out.push((offset + index) as u32);
            offset += len;
        }
        push_words(&mut out, "customer word", turn.customer_speech, self.customer_words, offset)?;
        offset += self.customer_words;
        check("customer location", turn.customer_location, LOCATIONS)?;
        out.push((offset + turn.customer_location) as u32);
        Ok(SparseVector::from_indices(out))
    }
}

fn push_words(
    out: &mut Vec<u32>,
    what: &'static str,
    words: &SparseVector,
    len: usize,
    offset: usize,
) -> Result<(), TextError> {
    for &i in words.indices() {
        check(what, i as usize, len)?;
        out.push((offset + i as usize) as u32);
    }
    Ok(())
}

fn check(what: &'static str, index: usize, len: usize) -> Result<(), TextError> {
    if index < len { Ok(()) } else { Err(TextError::OutOfRange { what, index, len }) }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn paper_vocabularies_give_the_paper_width() {
        assert_eq!(TurnLayout::with_sizes(613, 1593).dim(), 2226);
    }

    #[test]
    fn encodes_blocks_in_the_authors_order() {
        let layout = TurnLayout::with_sizes(3, 2);
        let shopkeeper = SparseVector::from_indices([1]);
        let customer = SparseVector::from_indices([0, 2]);
        let turn = TurnInput {
            previous_shopkeeper_speech: &shopkeeper,
            previous_shopkeeper_location: index_of(&LOCATION_NAMES, "service_counter").unwrap(),
            spatial_formation: index_of(&SPATIAL_FORMATION_NAMES, "PRESENT_X").unwrap(),
            state_target: 2,
            customer_speech: &customer,
            customer_location: 0,
        };
        // [s0 s1 | 6 locations | 4 formations | 4 targets | c0 c1 c2 | 6 locations]
        assert_eq!(layout.encode(&turn).unwrap().indices(), [1, 4, 11, 14, 16, 18, 19]);
        let bad = TurnInput { state_target: 4, ..turn };
        let err = layout.encode(&bad).unwrap_err().to_string();
        assert_eq!(err, "state target index 4 is out of range (expected below 4)");
        let word = SparseVector::from_indices([3]);
        let bad = TurnInput { customer_speech: &word, ..turn };
        assert!(layout.encode(&bad).is_err());
    }
}
