//! The authors' human-human resources (`../shared/original/`, their README):
//! `customer_utterance_data.csv` (`ACTION, TOPIC, UTTERANCE`, real ASR output)
//! and `shopkeeper_utterance_templates.csv` (`ACTION, TOPIC, CAMERA_OF_CONVERSATION,
//! UTTERANCE`, `{}` = the topic's value, `#` = no utterance). This maps their
//! codes onto Table 1; the rows it skips are listed here so the choice is visible.

use crate::shop::Attribute;
use crate::sim::action::{CustomerAction, ShopkeeperAction};
use crate::sim::utterances::template::Template;

pub const CUSTOMER_FILE: &str = "customer_utterance_data.csv";
pub const SHOPKEEPER_FILE: &str = "shopkeeper_utterance_templates.csv";
pub const CUSTOMER_HEADER: [&str; 3] = ["ACTION", "TOPIC", "UTTERANCE"];
pub const SHOPKEEPER_HEADER: [&str; 4] = ["ACTION", "TOPIC", "CAMERA_OF_CONVERSATION", "UTTERANCE"];
/// The worker name given to every authors' template.
pub const WORKER: &str = "doering2021";

/// Maps one customer row. Skipped: movements (`C_ENTERS` … have no speech),
/// actions outside Table 1 (`C_GOODBYE`, `C_DECIDE_TO_BUY`, `C_YES`, …), and
/// questions whose topic is not a database column (`ISO_what`: what ISO *means*).
pub fn customer(
    code: &str,
    topic: &str,
    text: &str,
) -> Option<(CustomerAction, Option<Attribute>, String)> {
    let action = CustomerAction::from_code(code).filter(|a| a.speaks())?;
    if text.is_empty() {
        return None;
    }
    let topic = match action {
        CustomerAction::QuestionAboutFeature => {
            Some(Attribute::from_column(topic).filter(|&a| a != Attribute::CameraId)?)
        }
        _ => None,
    };
    Some((action, topic, text.to_owned()))
}

/// Maps one shopkeeper row. `S_GREET_RESPONSE` is a greeting too; skipped are
/// `#` rows, movements, actions outside Table 1 (`S_THANK_YOU`, `S_YES`,
/// `S_TRY_IT_OUT`, …) and topics that are not database columns (`black`,
/// `manual_settings`, `bulb_mode_what`, …).
pub fn shopkeeper(
    code: &str,
    topic: &str,
    text: &str,
) -> Option<(ShopkeeperAction, Option<Attribute>, Template)> {
    use ShopkeeperAction as S;
    let action = match code {
        "S_GREET_RESPONSE" => S::Greets,
        code => S::from_code(code).filter(|a| a.speaks())?,
    };
    if text.is_empty() || text == "#" {
        return None;
    }
    let column = Attribute::from_column(topic).filter(|&a| a != Attribute::CameraId);
    let (topic, slot) = match action {
        S::AnswersQuestionAboutFeature | S::IntroducesFeature => (Some(column?), column),
        S::IntroducesCamera => (None, Some(Attribute::CameraName)),
        _ => (None, None),
    };
    let template = Template::parse(WORKER, text, slot).ok()?;
    // A template must copy exactly what its row is about.
    let fits = match slot {
        Some(attribute) => template.attributes().all(|a| a == attribute) && template.has_slots(),
        None => !template.has_slots(),
    };
    fits.then_some((action, topic, template))
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn maps_table_1_actions_and_skips_the_rest() {
        let q = customer("C_QUESTION_ABOUT_FEATURE", "price", "how much is it").unwrap();
        assert_eq!((q.0, q.1), (CustomerAction::QuestionAboutFeature, Some(Attribute::Price)));
        assert!(customer("C_QUESTION_ABOUT_FEATURE", "ISO_what", "what is iso").is_none());
        assert!(customer("C_GOODBYE", "", "bye").is_none());
        assert!(customer("C_ENTERS", "", "").is_none());

        let (action, topic, t) = shopkeeper("S_INTRODUCES_CAMERA", "", "Here is the {}.").unwrap();
        assert_eq!((action, topic), (ShopkeeperAction::IntroducesCamera, None));
        assert_eq!(t.attributes().collect::<Vec<_>>(), [Attribute::CameraName]);
        let (action, ..) = shopkeeper("S_GREET_RESPONSE", "", "hi there").unwrap();
        assert_eq!(action, ShopkeeperAction::Greets);
        assert!(shopkeeper("S_ANSWERS_QUESTION_ABOUT_FEATURE", "bulb_mode", "#").is_none());
        assert!(shopkeeper("S_ANSWERS_QUESTION_ABOUT_FEATURE", "black", "In {}.").is_none());
        assert!(shopkeeper("S_YOURE_WELCOME", "", "you're welcome").is_none());
        assert!(shopkeeper("S_NONE", "", "").is_none());
    }
}
