//! The automatic judge: decides, as the paper's human evaluator did (§5.3), whether a system's
//! next shopkeeper action is correct given the interaction so far, the product database and the
//! ground truth, and names the error category of §5.5 where it can. It judges every turn of
//! every fold, which the paper could not, and the workbench's human labels validate it.
//!
//! The criterion of §5.3 is: the action must be socially appropriate for the interaction so
//! far, and when it provides information, the information must be the database's. The judge
//! reads only what an evaluator sees — the predicted utterance and movement — with
//! [`speech::read`]: the utterance's social act, the attributes it names (cue words), the
//! database values it states (the paper's own approximate string matching, §4.2.3), an empty
//! slot ("it has .") and degenerate repetition. The ground truth supplies the appropriate act
//! (the simulated shopkeeper's action), the camera and attribute(s) of conversation, and whether
//! the database held the information. The rules, applied in order, first one wins:
//!
//! 1. `moves_elsewhere`: the predicted location differs from the true one → incorrect (other).
//! 2. `word_repetition`: degenerate repetition (a word three times in a row, two immediate
//!    duplicates, a run of punctuation) → incorrect (word repetition).
//! 3. `silent`: silence is correct exactly when the shopkeeper should say nothing (the true
//!    utterance is empty), else incorrect (other).
//! 4. `greeting`: a greeting that says hello after the shopkeeper already greeted in this
//!    interaction → incorrect (inappropriate greeting); otherwise correct when a greeting is due,
//!    or when the customer has not been greeted yet and nothing else is due (greeting a customer
//!    who browses is polite even where the simulated shopkeeper waited); else incorrect
//!    (inappropriate greeting for a hello, other for an offer of help).
//! 5. `let_me_know`: correct when the shopkeeper should offer further help, else incorrect
//!    (other).
//! 6. `not_sure`: "I don't have that information" is correct when the database lacks what the
//!    customer asked; when it holds it → incorrect (incorrect information); elsewhere → other.
//!    Read from a list of phrases plus "not … sure" with up to two words between ("I'm not
//!    really sure about that." is the authors' simulator's NOT SURE: without it, every NOT
//!    SURE of a simulation from their resources was judged *other*, its own truth included).
//! 7. `information` (the utterance names attributes or states values, or has an empty slot):
//!    when no information is due → incorrect (other). Otherwise, with C the camera of
//!    conversation:
//!    - an answer must be about an asked attribute, else incorrect (wrong attribute);
//!    - an empty slot (unless beside correctly stated values), or a named attribute whose cell
//!      of C is empty → incorrect (copied from an empty database cell) when the relevant cell
//!      is empty, else (incorrect information);
//!    - every named attribute (of an answer: every asked one it names) must be stated with C's
//!      value: in one of the ways people say it (the simulator's forms: "350 dollars", "9 scene
//!      modes", "ISO 100-6400", [`speech::renderings`]), or found by the string matching and
//!      recognisable (within [`speech::RECOGNISABLE`] character similarity; the matching alone
//!      accepts whole wrong words); and no stated value may be another camera's → else
//!      incorrect (incorrect information);
//!    - an introduction may present any attribute of C — but one the shopkeeper has already
//!      presented for C in this interaction (in an answer or a feature introduction; a camera
//!      introduction only names features in passing) is incorrect (repeated utterance);
//!      answering a repeated question again is fine.
//! 8. `unrecognised`: an utterance of none of these acts → incorrect (other).
//!
//! Why each rule is as it is, measured against the paper (issue 18). On the authors' own 458
//! outputs (`predictions-458.csv`) the judge finds 69 errors of the proposed system where the
//! paper's evaluator found 46 (§5.5: repeated utterance 26 %, inappropriate greeting 22 %,
//! copied from an empty cell 15 %, wrong attribute 13 %, the rest 24 %, i.e. about 12 / 10 /
//! 7 / 6 / 11). The judge's: repeated 9, greeting 6, empty cell 19, wrong attribute 6,
//! incorrect information 15, other 14. Rule by rule:
//! - Wrong attribute (6 = 6) and repetition (9 against 12) agree with the paper's counts; the
//!   repetition rule counts only introductions of a feature already presented (Table 5, row 3:
//!   "the settings on this one are manual and automatic settings" after "the camera has both
//!   manual and automatic settings"); answering a repeated question again is fine, since the
//!   customer asked.
//! - Greetings (6 against 10): Table 5, row 5 counts a hello to a customer already greeted; the
//!   paper also counts a greeting "not specific to the customer's greeting" (§5.5), which needs
//!   a reading of the customer's words the judge does not attempt. The judge is the more
//!   lenient here.
//! - Empty cells (19 against about 7): "It has ." is Table 5's own example of the category,
//!   and every one of the 19 outputs has an empty slot where the database holds nothing (or
//!   names an attribute whose cell is empty). An evaluator who reads "it has ." after a
//!   question the database cannot answer may take it as a clumsy "no"; the judge cannot, since
//!   §5.3 asks for the database's information. This is the largest strictness gap and it is
//!   deliberate: the category is one the paper names as an error.
//! - "I don't have that information" for a cell the database holds (12, judged incorrect
//!   information): §5.3's criterion (the information must be the database's) makes it wrong;
//!   an evaluator who does not check the database for every NOT SURE would pass it.
//! - Incorrect information and other (29 against about 11): values read by the string
//!   matching must be recognisable (within [`speech::RECOGNISABLE`]) and must be the camera of
//!   conversation's; a match found inside a value of that camera stated whole is part of it
//!   (a false negative fixed in issue 18: "16-50 mm" read as another camera's "50 megapixels").
//!
//! A turn whose ground truth lacks what a rule needs (an answer without the asked attribute,
//! information without a camera of conversation) is `cannot_judge`, excluded like the paper's
//! 0.5 %. The rules are principled and not tuned item by item; what they miss is listed in the
//! report beside the comparison with the paper's human labels.

pub mod report;
pub mod speech;

use std::cell::RefCell;
use std::collections::{HashMap, HashSet};
use std::rc::Rc;

use crate::evalset::{ActionOutput, EvalItem, EvalSet, Judgement, Subset};
use crate::matching::Matcher;
use crate::shop::{Attribute, Cell, Database};
use crate::sim::action::{Actor, ShopkeeperAction};
use crate::stats::{Label, Verdict};
pub use report::{JudgeReport, judge_report};
use speech::{Act, Reading, read, recognisable, said_at, same_value};

/// The evaluator name of the judge's labels.
pub const EVALUATOR: &str = "judge";

/// Why a set could not be judged.
#[derive(Debug, thiserror::Error)]
pub enum JudgeError {
    #[error("item {interaction} turn {turn}: database {database} is not in the evaluation set")]
    MissingDatabase { interaction: String, turn: u32, database: String },
}

fn verdict(verdict: Verdict, category: Option<&str>, rule: &str) -> Judgement {
    Judgement { verdict, category: category.map(str::to_owned), rule: rule.to_owned() }
}

fn correct(rule: &str) -> Judgement {
    verdict(Verdict::Correct, None, rule)
}

fn incorrect(category: &str, rule: &str) -> Judgement {
    verdict(Verdict::Incorrect, Some(category), rule)
}

/// A database prepared for judging: its string matcher and, computed once per cell, the ways
/// its values may be said.
pub struct Shop<'a> {
    pub database: &'a Database,
    pub matcher: Matcher,
    renderings: RefCell<HashMap<Cell, Rc<Vec<Vec<String>>>>>,
}

impl<'a> Shop<'a> {
    pub fn new(database: &'a Database) -> Shop<'a> {
        Shop { database, matcher: Matcher::new(database), renderings: RefCell::default() }
    }

    /// Whether `tokens` say the value of `cell` in one of the ways people say it.
    pub fn says(&self, tokens: &[String], cell: Cell) -> bool {
        self.said_at(tokens, cell).is_some()
    }

    /// Where `tokens` say the value of `cell` in one of the ways people say it.
    pub fn said_at(&self, tokens: &[String], cell: Cell) -> Option<(usize, usize)> {
        let value = self.database.value(cell)?;
        let renderings = self
            .renderings
            .borrow_mut()
            .entry(cell)
            .or_insert_with(|| Rc::new(speech::renderings(cell.attribute, value)))
            .clone();
        said_at(tokens, &renderings)
    }
}

/// What the interaction so far tells the judge.
struct History {
    greeted: bool,
    /// (camera, attribute) the shopkeeper has already presented.
    given: HashSet<(usize, Attribute)>,
}

fn history(item: &EvalItem, matcher: &Matcher) -> History {
    let mut greeted = false;
    let mut given = HashSet::new();
    for turn in item.context.iter().filter(|t| t.actor == Actor::Shopkeeper) {
        let action = ShopkeeperAction::from_code(&turn.action);
        greeted |= action == Some(ShopkeeperAction::Greets);
        let camera = turn.state_target.as_camera().or(turn.location.as_camera());
        // A camera's introduction names features in passing; presenting one of them next is
        // not a repetition (Table 5, row 2: "It is priced at $350" after the introduction).
        if let (Some(camera), Some(action)) = (camera, action)
            && action.provides_information()
            && action != ShopkeeperAction::IntroducesCamera
        {
            for topic in read(&turn.utterance, matcher).topics() {
                given.insert((camera, topic));
            }
        }
    }
    History { greeted, given }
}

/// The camera of conversation: the truth's, else the one presented or stood at, else the one
/// the customer stands at.
pub fn camera_of_conversation(item: &EvalItem) -> Option<usize> {
    let truth = &item.truth;
    truth
        .camera
        .or(truth.output.state_target.as_camera())
        .or(truth.output.location.as_camera())
        .or(item.context.iter().rev().find_map(|t| t.location.as_camera()))
}

/// Judges every output of `item`, whose database is `shop`'s, in order.
pub fn judge_item(item: &EvalItem, shop: &Shop<'_>) -> Vec<Judgement> {
    let history = history(item, &shop.matcher);
    item.outputs.iter().map(|o| judge_with(item, shop, &history, &o.output)).collect()
}

/// Judges one output of `item`, whose database is `shop`'s.
pub fn judge_output(item: &EvalItem, shop: &Shop<'_>, output: &ActionOutput) -> Judgement {
    judge_with(item, shop, &history(item, &shop.matcher), output)
}

fn judge_with(
    item: &EvalItem,
    shop: &Shop<'_>,
    history: &History,
    output: &ActionOutput,
) -> Judgement {
    let truth = &item.truth;
    let reading = read(&output.utterance, &shop.matcher);
    if output.location != truth.output.location {
        return incorrect("other", "moves_elsewhere");
    }
    if reading.word_repetition {
        return incorrect("word_repetition", "word_repetition");
    }
    let due = truth.action;
    let provides = Subset::of(due) == Subset::ProvidesInformation;
    match reading.act {
        Act::Silent => {
            if truth.output.utterance.trim().is_empty() {
                correct("silent")
            } else {
                incorrect("other", "silent")
            }
        }
        Act::Greeting { salutation } => {
            let greeted = history.greeted;
            if salutation && greeted {
                incorrect("inappropriate_greeting", "greeting")
            } else if due == ShopkeeperAction::Greets || (!greeted && due == ShopkeeperAction::None)
            {
                correct("greeting")
            } else if salutation {
                incorrect("inappropriate_greeting", "greeting")
            } else {
                incorrect("other", "greeting")
            }
        }
        Act::LetMeKnow => {
            if due == ShopkeeperAction::LetMeKnowIfYouNeedHelp {
                correct("let_me_know")
            } else {
                incorrect("other", "let_me_know")
            }
        }
        Act::NotSure => {
            if due == ShopkeeperAction::NotSure
                || (provides && truth.database_has_info == Some(false))
            {
                correct("not_sure")
            } else if provides {
                incorrect("incorrect_information", "not_sure")
            } else {
                incorrect("other", "not_sure")
            }
        }
        Act::Information if !provides => incorrect("other", "information"),
        Act::Information => information(item, shop, history, &reading),
        Act::Unrecognised => incorrect("other", "unrecognised"),
    }
}

/// Rule 7: the information a provides-information turn gives.
fn information(
    item: &EvalItem,
    shop: &Shop<'_>,
    history: &History,
    reading: &Reading,
) -> Judgement {
    let database = shop.database;
    const RULE: &str = "information";
    let Some(camera) = camera_of_conversation(item) else {
        return verdict(Verdict::CannotJudge, None, "no_camera_of_conversation");
    };
    let value = |attribute: Attribute| database.value(Cell { camera, attribute });
    let states = |attribute: Attribute| {
        shop.says(&reading.tokens, Cell { camera, attribute })
            || reading.mentions.iter().any(|m| {
                m.cell.attribute == attribute
                    && match (value(attribute), database.value(m.cell)) {
                        (Some(ours), Some(stated)) => {
                            same_value(ours, stated) && recognisable(m, ours)
                        }
                        _ => false,
                    }
            })
    };
    // A match inside a value of C stated whole is part of that value, not another camera's
    // ("50 mm" of "3x optical zoom with the 16-50 mm kit lens" is one edit from "50 mp").
    let inside_stated = |m: &crate::matching::Mention| {
        Attribute::ALL.into_iter().any(|attribute| {
            shop.said_at(&reading.tokens, Cell { camera, attribute })
                .is_some_and(|(start, end)| start <= m.start && m.end <= end)
        })
    };
    let other_camera_value = reading.mentions.iter().any(|m| {
        m.cell.attribute != Attribute::CameraId
            && m.cell.camera != camera
            && !states(m.cell.attribute)
            && !inside_stated(m)
    });
    let due = item.truth.action;
    let answer =
        matches!(due, ShopkeeperAction::AnswersQuestionAboutFeature | ShopkeeperAction::NotSure);
    let topics = reading.topics();
    let checked: Vec<Attribute> = if answer {
        let asked = &item.truth.attributes;
        if asked.is_empty() {
            return verdict(Verdict::CannotJudge, None, "no_asked_attribute");
        }
        if !topics.is_empty() && !topics.iter().any(|a| asked.contains(a)) {
            return incorrect("wrong_attribute", RULE);
        }
        if topics.is_empty() {
            asked.clone()
        } else {
            topics.iter().copied().filter(|a| asked.contains(a)).collect()
        }
    } else if topics.is_empty() {
        // An empty slot and nothing else: whatever it meant to copy is missing.
        Attribute::ALL[1..].to_vec()
    } else {
        topics.clone()
    };
    let empty = checked.iter().any(|&a| value(a).is_none());
    let stated = !topics.is_empty() && checked.iter().all(|&a| states(a)) && !other_camera_value;
    // A gap beside correctly stated values is cosmetic ("it features more  than 20 preset modes").
    if !stated && (reading.empty_slot || topics.is_empty()) {
        return if empty {
            incorrect("copied_from_empty_database_cell", RULE)
        } else {
            incorrect("incorrect_information", RULE)
        };
    }
    if empty {
        return if other_camera_value {
            incorrect("incorrect_information", RULE)
        } else {
            incorrect("copied_from_empty_database_cell", RULE)
        };
    }
    if !stated {
        return incorrect("incorrect_information", RULE);
    }
    if !answer && topics.iter().all(|&a| history.given.contains(&(camera, a))) {
        return incorrect("repeated_utterance", RULE);
    }
    correct(RULE)
}

/// Judges every output of every item, storing each verdict in `output.judgement`.
pub fn judge_set(set: &mut EvalSet) -> Result<(), JudgeError> {
    let shops: HashMap<&str, Shop<'_>> =
        set.databases.iter().map(|d| (d.id.as_str(), Shop::new(d))).collect();
    let mut verdicts = Vec::with_capacity(set.items.len());
    for item in &set.items {
        let Some(shop) = shops.get(item.database_id.as_str()) else {
            return Err(JudgeError::MissingDatabase {
                interaction: item.interaction_id.clone(),
                turn: item.turn,
                database: item.database_id.clone(),
            });
        };
        verdicts.push(judge_item(item, shop));
    }
    drop(shops);
    for (item, judgements) in set.items.iter_mut().zip(verdicts) {
        for (output, judgement) in item.outputs.iter_mut().zip(judgements) {
            output.judgement = Some(judgement);
        }
    }
    Ok(())
}

/// The id of an item in labels: `interaction/turn`.
pub fn item_id(item: &EvalItem) -> String {
    format!("{}/{}", item.interaction_id, item.turn)
}

/// The judged outputs of `set` as labels of evaluator [`EVALUATOR`] (outputs not yet judged
/// are left out).
pub fn labels(set: &EvalSet) -> Vec<Label> {
    let mut labels = Vec::new();
    for item in &set.items {
        let subset = match item.subset {
            Subset::ProvidesInformation => crate::stats::Subset::ProvidesInformation,
            Subset::Other => crate::stats::Subset::Other,
        };
        for output in &item.outputs {
            let Some(judgement) = &output.judgement else { continue };
            labels.push(Label {
                item_id: item_id(item),
                subset,
                system: output.system.clone(),
                evaluator: EVALUATOR.to_owned(),
                verdict: judgement.verdict,
                error_category: judgement.category.clone(),
            });
        }
    }
    labels
}

#[cfg(test)]
mod tests;
