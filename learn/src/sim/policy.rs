//! Action transition probabilities (paper §3.1.2) and the table of transitions
//! the simulator may take. The paper gives one figure (after INTRODUCES CAMERA,
//! about 50 % silent and 50 % a question); the others are set, as the authors
//! did, by hand from the shape of the human-human interactions, and tuned so the
//! dataset's turn statistics match §3.2 (16.4 ± 7.9 turns per interaction).

use serde::{Deserialize, Serialize};

use crate::shop::{ATTRIBUTES, Attribute};
use crate::sim::action::{CustomerAction, ShopkeeperAction};

/// Weights of the customer's next move while a camera is being discussed.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct Conversation {
    pub question: f64,
    pub silent: f64,
    pub thank_you: f64,
}

/// Every probability and weight of the simulation.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Policy {
    /// After the shopkeeper introduces a camera (the paper's 50 / 50).
    pub after_introduces_camera: Conversation,
    pub after_answer: Conversation,
    pub after_introduces_feature: Conversation,
    pub after_not_sure: Conversation,
    /// The first conversation's opening move after greetings:
    /// LOOKING FOR A CAMERA, a question, or silence.
    pub first_opener: [f64; 3],
    /// A later conversation's opening move: a question or silence.
    pub later_opener: [f64; 2],
    /// The shopkeeper approaches a customer examining a camera before being greeted.
    pub shopkeeper_approaches: f64,
    /// A customer examining a camera walks on to another without talking.
    pub browse_on: f64,
    /// After LET ME KNOW IF YOU NEED HELP, the customer visits a camera not yet discussed.
    pub visit_another: f64,
    /// Share of SILENT OR BACKCHANNEL turns with no speech at all.
    pub silent_backchannel: f64,
    /// How likely customers ask about each attribute (by column index).
    pub question_weights: [f64; ATTRIBUTES],
    /// How likely the shopkeeper introduces each attribute unasked (price first, mostly).
    pub introduction_weights: [f64; ATTRIBUTES],
}

impl Default for Policy {
    fn default() -> Policy {
        let weights = |pairs: &[(Attribute, f64)], rest: f64| {
            let mut w = [rest; ATTRIBUTES];
            w[Attribute::CameraId.index()] = 0.0;
            for &(a, v) in pairs {
                w[a.index()] = v;
            }
            w
        };
        Policy {
            after_introduces_camera: Conversation { question: 0.5, silent: 0.5, thank_you: 0.0 },
            after_answer: Conversation { question: 0.61, silent: 0.23, thank_you: 0.16 },
            after_introduces_feature: Conversation { question: 0.54, silent: 0.3, thank_you: 0.16 },
            after_not_sure: Conversation { question: 0.6, silent: 0.15, thank_you: 0.25 },
            first_opener: [0.86, 0.1, 0.04],
            later_opener: [0.72, 0.28],
            shopkeeper_approaches: 0.15,
            browse_on: 0.12,
            visit_another: 0.31,
            silent_backchannel: 0.25,
            question_weights: weights(
                &[
                    (Attribute::CameraName, 0.5),
                    (Attribute::Price, 2.0),
                    (Attribute::Weight, 1.5),
                    (Attribute::Color, 1.5),
                ],
                1.0,
            ),
            introduction_weights: weights(
                &[
                    (Attribute::CameraName, 0.0),
                    (Attribute::Price, 10.0),
                    (Attribute::Weight, 2.0),
                    (Attribute::Settings, 2.0),
                    (Attribute::Resolution, 1.5),
                ],
                0.7,
            ),
        }
    }
}

impl Policy {
    /// The customer's weights after a shopkeeper action in a conversation.
    pub fn conversation(&self, after: ShopkeeperAction) -> Option<Conversation> {
        use ShopkeeperAction as S;
        match after {
            S::IntroducesCamera => Some(self.after_introduces_camera),
            S::AnswersQuestionAboutFeature => Some(self.after_answer),
            S::IntroducesFeature => Some(self.after_introduces_feature),
            S::NotSure => Some(self.after_not_sure),
            _ => None,
        }
    }

    /// A problem with the numbers, if any (negative weights, probabilities outside 0..=1).
    pub fn problem(&self) -> Option<String> {
        let probabilities = [
            ("shopkeeper_approaches", self.shopkeeper_approaches),
            ("browse_on", self.browse_on),
            ("visit_another", self.visit_another),
            ("silent_backchannel", self.silent_backchannel),
        ];
        if let Some((name, p)) = probabilities.iter().find(|(_, p)| !(0.0..=1.0).contains(p)) {
            return Some(format!("{name} = {p} is not a probability"));
        }
        let conversations = [
            self.after_introduces_camera,
            self.after_answer,
            self.after_introduces_feature,
            self.after_not_sure,
        ];
        let weights = conversations
            .iter()
            .flat_map(|c| [c.question, c.silent, c.thank_you])
            .chain(self.first_opener)
            .chain(self.later_opener)
            .chain(self.question_weights)
            .chain(self.introduction_weights);
        let mut weights = weights;
        weights
            .any(|w| !(w >= 0.0 && w.is_finite()))
            .then(|| "weights must be finite and non-negative".to_owned())
    }
}

/// Whether a customer action may follow the previous turn: the customer's and
/// the shopkeeper's previous actions (`None` before the first turn).
pub fn customer_may_follow(
    previous: Option<(CustomerAction, ShopkeeperAction)>,
    next: CustomerAction,
) -> bool {
    use CustomerAction as C;
    use ShopkeeperAction as S;
    let Some((customer, shopkeeper)) = previous else {
        return next == C::Enters;
    };
    let opener =
        matches!(next, C::LookingForACamera | C::QuestionAboutFeature | C::SilentOrBackchannel);
    match (customer, shopkeeper) {
        (C::Leaves, _) => false,
        (C::Enters, S::None) => next == C::WalksToCamera,
        (C::WalksToCamera, S::None) => next == C::ExaminesCamera,
        (C::ExaminesCamera, S::None) => matches!(next, C::Greets | C::WalksToCamera),
        (C::ExaminesCamera | C::Greets, S::Greets) => opener,
        (_, S::LetMeKnowIfYouNeedHelp) => matches!(next, C::WalksToCamera | C::Leaves),
        (
            _,
            S::IntroducesCamera
            | S::AnswersQuestionAboutFeature
            | S::IntroducesFeature
            | S::NotSure,
        ) => {
            matches!(next, C::QuestionAboutFeature | C::SilentOrBackchannel | C::ThankYou)
        }
        _ => false,
    }
}

/// Whether the shopkeeper may answer a customer action with `response`.
pub fn shopkeeper_may_answer(customer: CustomerAction, response: ShopkeeperAction) -> bool {
    use CustomerAction as C;
    use ShopkeeperAction as S;
    match customer {
        C::Enters | C::WalksToCamera => response == S::None,
        C::ExaminesCamera => matches!(response, S::None | S::Greets),
        C::Greets => response == S::Greets,
        C::LookingForACamera => {
            matches!(
                response,
                S::IntroducesCamera | S::IntroducesFeature | S::LetMeKnowIfYouNeedHelp
            )
        }
        C::QuestionAboutFeature => matches!(response, S::AnswersQuestionAboutFeature | S::NotSure),
        C::SilentOrBackchannel => {
            matches!(
                response,
                S::IntroducesCamera | S::IntroducesFeature | S::LetMeKnowIfYouNeedHelp
            )
        }
        C::ThankYou => response == S::LetMeKnowIfYouNeedHelp,
        C::Leaves => response == S::ReturnsToCounter,
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn default_policy_is_sound_and_follows_the_paper() {
        let policy = Policy::default();
        assert_eq!(policy.problem(), None);
        let c = policy.conversation(ShopkeeperAction::IntroducesCamera).unwrap();
        assert_eq!((c.question, c.silent), (0.5, 0.5));
        assert_eq!(policy.question_weights[Attribute::CameraId.index()], 0.0);
        let bad = Policy { visit_another: 1.5, ..Policy::default() };
        assert!(bad.problem().unwrap().contains("visit_another"));
    }

    #[test]
    fn transition_table_allows_the_paper_example() {
        use CustomerAction as C;
        use ShopkeeperAction as S;
        assert!(customer_may_follow(None, C::Enters));
        assert!(!customer_may_follow(None, C::Greets));
        assert!(customer_may_follow(
            Some((C::LookingForACamera, S::IntroducesCamera)),
            C::QuestionAboutFeature
        ));
        assert!(!customer_may_follow(Some((C::ThankYou, S::LetMeKnowIfYouNeedHelp)), C::ThankYou));
        assert!(shopkeeper_may_answer(C::QuestionAboutFeature, S::NotSure));
        assert!(!shopkeeper_may_answer(C::Leaves, S::Greets));
    }
}
