//! The customer's turn in the live shop, in the simulator's own vocabulary (Table 1): what the
//! person chose (an action, where to walk, what to say), where that leaves the customer, and
//! what the systems hear — the words as typed, or after the simulator's speech-recognition
//! noise model (§3.1.4) when the person switches it on.

use rand::Rng;
use serde::{Deserialize, Serialize};

use super::{Conversation, ConverseError, CustomerTurn};
use crate::shop::Attribute;
use crate::sim::asr::{AsrModel, transcript};
use crate::sim::{CustomerAction, Location, UtteranceBank};

/// Characters a customer utterance may have.
pub const SPEECH_LIMIT: usize = 500;

/// What the person playing the customer chose for the next turn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CustomerMove {
    pub action: CustomerAction,
    /// For `WALKS TO CAMERA`: where to (a camera or the service counter).
    pub walk_to: Option<Location>,
    /// What the customer says (ignored for the silent actions).
    pub said: String,
    /// Whether the words pass through the simulator's speech-recognition noise.
    pub asr: bool,
    /// For a question: the attribute asked about, if the person says.
    #[serde(default)]
    pub topic: Option<Attribute>,
}

impl CustomerMove {
    /// The customer's turn after `conversation`, checked: the words bounded and printable, a
    /// walk going somewhere, and the customer neither entering twice nor acting after leaving.
    pub fn turn<R: Rng>(
        &self,
        conversation: &Conversation,
        rng: &mut R,
    ) -> Result<CustomerTurn, ConverseError> {
        conversation.check_next(self.action)?;
        let location = location_after(conversation.customer_location(), self.action, self.walk_to)?;
        if self.said.chars().count() > SPEECH_LIMIT {
            return Err(ConverseError::Move(format!(
                "what the customer says is limited to {SPEECH_LIMIT} characters"
            )));
        }
        if self.said.chars().any(char::is_control) {
            return Err(ConverseError::Move(
                "what the customer says may not contain control characters".into(),
            ));
        }
        let said = if self.action.speaks() { self.said.trim().to_owned() } else { String::new() };
        let (heard, asr) = hear(&said, self.asr, rng);
        let topic =
            if self.action == CustomerAction::QuestionAboutFeature { self.topic } else { None };
        Ok(CustomerTurn { action: self.action, location, said, heard, asr, topic })
    }
}

/// Where the customer stands after `action` from `from`: at the door entering or leaving, at
/// the chosen place after a walk, where they were otherwise.
pub fn location_after(
    from: Location,
    action: CustomerAction,
    walk_to: Option<Location>,
) -> Result<Location, ConverseError> {
    Ok(match action {
        CustomerAction::Enters | CustomerAction::Leaves => Location::Door,
        CustomerAction::WalksToCamera => match walk_to {
            Some(
                to @ (Location::Camera1
                | Location::Camera2
                | Location::Camera3
                | Location::ServiceCounter),
            ) => to,
            _ => {
                return Err(ConverseError::Move(
                    "a walk goes to camera 1, 2 or 3 or to the service counter".into(),
                ));
            }
        },
        _ => from,
    })
}

/// What the systems hear of `said`: the recogniser's transcript (lower case, words only, as
/// every simulated customer utterance is), with the noise model's errors when `asr` is on.
pub fn hear<R: Rng>(said: &str, asr: bool, rng: &mut R) -> (String, Option<crate::sim::AsrKind>) {
    if said.is_empty() {
        return (String::new(), None);
    }
    if !asr {
        return (transcript(said), None);
    }
    let (heard, kind) = AsrModel::PAPER.transcribe(said, rng);
    (heard, Some(kind))
}

/// Customer utterances of the simulator's resources, per action (and asked attribute), to pick
/// from instead of typing.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Suggestions {
    pub groups: Vec<SuggestionGroup>,
}

/// The utterances of one action (and attribute, for questions).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuggestionGroup {
    pub action: CustomerAction,
    pub attribute: Option<Attribute>,
    pub utterances: Vec<String>,
}

impl Suggestions {
    /// Every non-empty group of `bank`, at most `per_group` utterances each (the first ones:
    /// the files list them without order).
    pub fn from_bank(bank: &UtteranceBank, per_group: usize) -> Suggestions {
        let mut groups = Vec::new();
        for &action in CustomerAction::ALL.iter() {
            let topics = std::iter::once(None).chain(Attribute::ALL.into_iter().map(Some));
            for attribute in topics {
                let said = bank.customer(action, attribute);
                if !said.is_empty() {
                    let utterances = said.iter().take(per_group).cloned().collect();
                    groups.push(SuggestionGroup { action, attribute, utterances });
                }
            }
        }
        Suggestions { groups }
    }
}
