//! One test per rule of the judge, each through `check`: a hand-made database, an interaction
//! so far, the true shopkeeper action and a predicted utterance.

use std::path::Path;

use super::*;
use crate::evalset::{ContextTurn, SystemOutput, Truth};
use crate::sim::action::{Location, SpatialFormation, StateTarget};

const DB: &str = "camera_ID,camera_name,camera_type,color,weight,preset_modes,effects,price,resolution,optical_zoom,settings,autofocus_points,sensor_size,ISO,long_exposure\n\
    CAMERA_1,Sony Alpha 5100,e-mount interchangeable lens camera,black or silver,283 grams,9 scene modes (e.g. landscape and macro),,$350,24.3 megapixels,,manual and automatic settings,179 autofocus points,APS-C (23.5 x 15.6 mm) CMOS sensor,100 to 25600 ISO,up to 30 seconds\n\
    CAMERA_2,Canon PowerShot G7,compact digital camera,black,304 grams,,12 effects,$700,20 megapixels,4.2x optical zoom,manual and automatic settings,31 autofocus points,1 inch CMOS sensor,125 to 12800 ISO,up to 30 seconds\n\
    CAMERA_3,Nikon Z6,mirrorless camera,black,675 grams,,,$1800,24.5 megapixels,,manual and automatic settings,273 autofocus points,full frame CMOS sensor,100 to 51200 ISO,up to 900 seconds\n";

fn database() -> Database {
    Database::from_csv_str(DB, Path::new("judge-test.csv")).unwrap()
}

fn turn(actor: Actor, action: &str, utterance: &str) -> ContextTurn {
    ContextTurn {
        actor,
        action: action.to_owned(),
        utterance: utterance.to_owned(),
        location: Location::Camera1,
        spatial_formation: SpatialFormation::PresentObject,
        state_target: StateTarget::Camera1,
        asr_noise: None,
    }
}

/// The situation of a test: what was said before (shopkeeper actions with their utterances),
/// the customer's last action, the true response and what the database is asked about.
struct Case<'a> {
    before: &'a [(&'a str, &'a str)],
    customer: &'a str,
    due: ShopkeeperAction,
    due_utterance: &'a str,
    asked: &'a [Attribute],
    has_info: Option<bool>,
}

impl Default for Case<'_> {
    fn default() -> Self {
        Case {
            before: &[],
            customer: "C_QUESTION_ABOUT_FEATURE",
            due: ShopkeeperAction::AnswersQuestionAboutFeature,
            due_utterance: "it costs $350",
            asked: &[Attribute::Price],
            has_info: Some(true),
        }
    }
}

fn item(case: &Case<'_>, predicted: &str, location: Location) -> EvalItem {
    let mut context = Vec::new();
    for (action, utterance) in case.before {
        context.push(turn(Actor::Customer, "C_SILENT_OR_BACKCHANNEL", "ok"));
        context.push(turn(Actor::Shopkeeper, action, utterance));
    }
    context.push(turn(Actor::Customer, case.customer, "tell me"));
    let output = |utterance: &str, location: Location| ActionOutput {
        utterance: utterance.to_owned(),
        location,
        spatial_formation: SpatialFormation::PresentObject,
        state_target: StateTarget::Camera1,
    };
    EvalItem {
        interaction_id: "0".to_owned(),
        turn: 1,
        database_id: "judge-test".to_owned(),
        fold: None,
        subset: Subset::of(case.due),
        context,
        truth: Truth {
            action: case.due,
            output: output(case.due_utterance, Location::Camera1),
            camera: Some(0),
            attributes: case.asked.to_vec(),
            database_has_info: case.has_info,
        },
        outputs: vec![SystemOutput {
            system: "proposed".to_owned(),
            output: output(predicted, location),
            judgement: None,
        }],
    }
}

/// Judges `predicted` in `case`; expects the rule, the verdict and the category.
#[track_caller]
fn check(case: Case<'_>, predicted: &str, expect: (&str, Verdict, Option<&str>)) {
    check_at(case, predicted, Location::Camera1, expect);
}

#[track_caller]
fn check_at(case: Case<'_>, predicted: &str, at: Location, expect: (&str, Verdict, Option<&str>)) {
    check_in(&database(), case, predicted, at, expect);
}

#[track_caller]
fn check_in(
    db: &Database,
    case: Case<'_>,
    predicted: &str,
    at: Location,
    expect: (&str, Verdict, Option<&str>),
) {
    let item = item(&case, predicted, at);
    let got = judge_output(&item, &Shop::new(db), &item.outputs[0].output);
    let (rule, verdict, category) = expect;
    assert_eq!(
        (got.rule.as_str(), got.verdict, got.category.as_deref()),
        (rule, verdict, category),
        "{predicted:?}"
    );
}

use Verdict::{CannotJudge, Correct, Incorrect};

#[test]
fn rule_1_moving_elsewhere_is_wrong() {
    let case = Case::default();
    check_at(
        case,
        "it is priced at $350 .",
        Location::ServiceCounter,
        ("moves_elsewhere", Incorrect, Some("other")),
    );
}

#[test]
fn rule_2_degenerate_repetition_is_word_repetition() {
    let why = ("word_repetition", Incorrect, Some("word_repetition"));
    check(Case::default(), "the camera has this $ camera camera . . . .", why);
    check(Case::default(), "this has has manual manual automatic", why);
    // One duplicate at a copied value's end is the copy artefact, judged on its content.
    let case = Case { asked: &[Attribute::CameraType], ..Case::default() };
    check(
        case,
        "this is a e-mount interchangeable lens camera camera .",
        ("information", Correct, None),
    );
}

#[test]
fn rule_3_silence_only_when_nothing_is_due() {
    let quiet = Case {
        customer: "C_WALKS_TO_CAMERA",
        due: ShopkeeperAction::None,
        due_utterance: "",
        asked: &[],
        has_info: None,
        ..Case::default()
    };
    check(quiet, "", ("silent", Correct, None));
    check(Case::default(), "", ("silent", Incorrect, Some("other")));
}

#[test]
fn rule_4_a_second_hello_is_an_inappropriate_greeting() {
    let greet = || Case {
        customer: "C_GREETS",
        due: ShopkeeperAction::Greets,
        due_utterance: "how can i help you",
        asked: &[],
        has_info: None,
        ..Case::default()
    };
    check(greet(), "good afternoon how can i help", ("greeting", Correct, None));
    let again = Case { before: &[("S_GREETS", "hello")], ..greet() };
    check(
        again,
        "good afternoon how can i help",
        ("greeting", Incorrect, Some("inappropriate_greeting")),
    );
    let again = Case { before: &[("S_GREETS", "hello")], ..greet() };
    check(again, "how can i help you", ("greeting", Correct, None));
    check(Case::default(), "hello there", ("greeting", Incorrect, Some("inappropriate_greeting")));
    // Greeting a browsing customer not yet greeted is polite, though the shopkeeper waited.
    let browsing = Case { customer: "C_EXAMINES_CAMERA", due: ShopkeeperAction::None, ..greet() };
    check(browsing, "good afternoon", ("greeting", Correct, None));
}

#[test]
fn rule_5_let_me_know_after_thanks() {
    let thanks = || Case {
        customer: "C_THANK_YOU",
        due: ShopkeeperAction::LetMeKnowIfYouNeedHelp,
        due_utterance: "feel free to ask",
        asked: &[],
        has_info: None,
        ..Case::default()
    };
    check(thanks(), "if you need any more help let me know", ("let_me_know", Correct, None));
    check(
        Case::default(),
        "let me know if you need help",
        ("let_me_know", Incorrect, Some("other")),
    );
}

#[test]
fn rule_6_not_sure_only_when_the_database_lacks_it() {
    let gap = || Case {
        due: ShopkeeperAction::NotSure,
        due_utterance: "sorry i don't know",
        asked: &[Attribute::Effects],
        has_info: Some(false),
        ..Case::default()
    };
    check(gap(), "sorry i do not have that information.", ("not_sure", Correct, None));
    // The authors' simulator's NOT SURE (`shopkeeper_utterance_templates.csv`), and hedges.
    check(gap(), "I'm not really sure about that.", ("not_sure", Correct, None));
    check(gap(), "i'm not 100% sure, sorry.", ("not_sure", Correct, None));
    check(
        Case::default(),
        "i'm not really sure about that.",
        ("not_sure", Incorrect, Some("incorrect_information")),
    );
    check(
        Case::default(),
        "i don't have that information",
        ("not_sure", Incorrect, Some("incorrect_information")),
    );
}

#[test]
fn rule_7_information_must_be_the_databases() {
    let price = || Case::default();
    check(price(), "it is priced at $350 .", ("information", Correct, None));
    // Another camera's price, and a price of no camera.
    check(
        price(),
        "it is priced at $700 .",
        ("information", Incorrect, Some("incorrect_information")),
    );
    check(
        price(),
        "it is priced at $3500.",
        ("information", Incorrect, Some("incorrect_information")),
    );
    // The string matching accepts whole wrong words; an evaluator does not.
    let settings = Case { asked: &[Attribute::Settings], ..Case::default() };
    check(
        settings,
        "this camera has manual and and",
        ("information", Incorrect, Some("incorrect_information")),
    );
    // An answer about another attribute than the one asked.
    check(
        price(),
        "this camera weighs 283 grams .",
        ("information", Incorrect, Some("wrong_attribute")),
    );
    // Information where none is due.
    let thanks = Case {
        customer: "C_THANK_YOU",
        due: ShopkeeperAction::LetMeKnowIfYouNeedHelp,
        due_utterance: "feel free to ask",
        asked: &[],
        has_info: None,
        ..Case::default()
    };
    check(thanks, "it is priced at $350 .", ("information", Incorrect, Some("other")));
}

/// Issue 18, kind (a): a zoom cell stated whole ("3x optical zoom with the 16-50 mm kit lens")
/// is the database's value, though the string matching also finds another camera's value
/// inside it ("50 mm" for "50 megapixels").
#[test]
fn rule_7_a_value_stated_whole_is_recognised() {
    // The database-10 of the default simulation: CAMERA_2's "50 megapixels" is found (one
    // edit away) in the "50 mm" of CAMERA_1's zoom.
    let zoom = DB
        .replace(
            "$350,24.3 megapixels,,",
            "$350,24.3 megapixels,3x optical zoom with the 16-50 mm kit lens,",
        )
        .replace("$700,20 megapixels", "$700,50 megapixels");
    let db = Database::from_csv_str(&zoom, Path::new("judge-test-zoom.csv")).unwrap();
    let case = || Case {
        due_utterance: "it has a 3x optical zoom with the 16-50 mm kit lens",
        asked: &[Attribute::OpticalZoom],
        ..Case::default()
    };
    let right = ("information", Correct, None);
    let at = Location::Camera1;
    check_in(&db, case(), "it zooms 3x optical zoom with the 16-50 mm kit lens.", at, right);
    check_in(
        &db,
        case(),
        "it zooms 4.2x optical zoom.",
        at,
        ("information", Incorrect, Some("incorrect_information")),
    );
}

#[test]
fn rule_7_empty_cells_and_empty_slots() {
    let gap = || Case {
        due: ShopkeeperAction::NotSure,
        due_utterance: "sorry i don't know",
        asked: &[Attribute::Effects],
        has_info: Some(false),
        ..Case::default()
    };
    let copied = ("information", Incorrect, Some("copied_from_empty_database_cell"));
    check(gap(), "it has .", copied);
    check(gap(), "it has 12 effects .", ("information", Incorrect, Some("incorrect_information")));
    // An empty slot where the database holds the value.
    check(
        Case::default(),
        "it is priced at .",
        ("information", Incorrect, Some("incorrect_information")),
    );
}

#[test]
fn rule_7_introductions_may_not_repeat() {
    let introduce = || Case {
        customer: "C_SILENT_OR_BACKCHANNEL",
        due: ShopkeeperAction::IntroducesFeature,
        due_utterance: "it weighs 283 grams",
        asked: &[Attribute::Weight],
        ..Case::default()
    };
    // Any correct, new attribute of the camera is a fine introduction.
    check(introduce(), "it is priced at $350 .", ("information", Correct, None));
    let told =
        Case { before: &[("S_ANSWERS_QUESTION_ABOUT_FEATURE", "it costs $350")], ..introduce() };
    check(told, "it is priced at $350 .", ("information", Incorrect, Some("repeated_utterance")));
    // Answering a question asked again is not a repetition.
    let asked_again = Case {
        before: &[("S_ANSWERS_QUESTION_ABOUT_FEATURE", "it costs $350")],
        ..Case::default()
    };
    check(asked_again, "it is priced at $350 .", ("information", Correct, None));
}

#[test]
fn rule_8_unrecognised_speech_is_wrong_and_missing_truth_cannot_be_judged() {
    check(Case::default(), "the weather is nice", ("unrecognised", Incorrect, Some("other")));
    let unknown = Case { asked: &[], ..Case::default() };
    check(unknown, "it is priced at $350 .", ("no_asked_attribute", CannotJudge, None));
}

#[test]
fn judged_sets_become_labels_and_a_report() {
    let db = database();
    let mut set = EvalSet {
        items: vec![item(&Case::default(), "it is priced at $350 .", Location::Camera1)],
        databases: vec![db],
    };
    judge_set(&mut set).unwrap();
    let labels = labels(&set);
    assert_eq!(labels.len(), 1);
    assert_eq!(labels[0].verdict, Correct);
    assert_eq!(labels[0].item_id, "0/1");
    let report = judge_report(&set).unwrap();
    let overall =
        report.stats.rates.iter().find(|r| r.subset == crate::stats::Subset::Overall).unwrap();
    assert_eq!((overall.correct, overall.judged), (1, 1));
    set.databases.clear();
    assert!(judge_set(&mut set).unwrap_err().to_string().contains("database judge-test"));
}
