//! Reading an item for the screen (server only): the stored context, database and truth turned
//! into display text, the outputs in the viewer's own order, and the viewer's own labels —
//! never anyone else's, and never a system name or an output id.

use learn::evalset::{ActionOutput, ContextTurn, Truth};
use learn::shop::{Attribute, Database};
use learn::sim::action::{Location, SpatialFormation, StateTarget};

use super::access::{self, Access};
use super::labeling::LabelState;
use super::{ItemView, OutputView, TurnView};
use crate::auth::Viewer;
use crate::error::AppError;

fn stance(location: Location, formation: SpatialFormation, target: StateTarget) -> [String; 3] {
    [location.label().to_owned(), formation.label().to_owned(), target.label().to_owned()]
}

/// An action in words ("asks about a feature", "walks to camera 2"), not its code; a code
/// this build does not know is shown as it is.
pub fn action_words(code: &str, location: Location) -> String {
    use learn::sim::action::{CustomerAction as C, ShopkeeperAction as S};
    let at = || location.label().to_owned();
    if let Some(action) = C::from_code(code) {
        return match action {
            C::Enters => "enters the shop".to_owned(),
            C::Greets => "greets".to_owned(),
            C::WalksToCamera => format!("walks to {}", at()),
            C::LookingForACamera => "says what camera they are looking for".to_owned(),
            C::ExaminesCamera => format!("looks at {}", at()),
            C::Leaves => "leaves".to_owned(),
            C::QuestionAboutFeature => "asks about a feature".to_owned(),
            C::SilentOrBackchannel => "listens or says little".to_owned(),
            C::ThankYou => "says thank you".to_owned(),
        };
    }
    match S::from_code(code) {
        Some(S::None) => "does nothing new".to_owned(),
        Some(S::Greets) => "greets".to_owned(),
        Some(S::ReturnsToCounter) => "returns to the counter".to_owned(),
        Some(S::LetMeKnowIfYouNeedHelp) => "offers more help".to_owned(),
        Some(S::AnswersQuestionAboutFeature) => "answers the question".to_owned(),
        Some(S::IntroducesFeature) => "introduces a feature".to_owned(),
        Some(S::IntroducesCamera) => "introduces the camera".to_owned(),
        Some(S::NotSure) => "says the database does not have it".to_owned(),
        None => code.to_owned(),
    }
}

fn turn_view(turn: ContextTurn) -> TurnView {
    let [location, formation, target] =
        stance(turn.location, turn.spatial_formation, turn.state_target);
    TurnView {
        actor: turn.actor.label().to_owned(),
        action: action_words(&turn.action, turn.location),
        utterance: turn.utterance,
        location,
        formation,
        target,
    }
}

/// Punctuation tokens that attach to the word before them.
const GLUED: [&str; 15] =
    [".", ",", "?", "!", ":", ";", "%", ")", "'s", "n't", "'re", "'m", "'ll", "'ve", "'d"];
/// Sentence punctuation: a run of these keeps its spaces after the first, so a repeated
/// token (". . .", a real COREQA error) stays visible as repetition, not an ellipsis.
const SENTENCE_MARKS: [&str; 6] = [".", ",", "?", "!", ":", ";"];

/// How an output's utterance is shown: one surface style for every system, so no system can
/// be told by its look (a blinding cue; the paper's COREQA outputs mostly lack final
/// punctuation, the proposed system's medoids are tokenised and lower case). Words are
/// lower-cased, tokeniser spacing before punctuation is removed, the pronoun "I" and each
/// sentence start are capitalised, and a final full stop is added when there is no final
/// `.`, `?` or `!`. The words themselves, their order and their repetitions are left alone.
pub fn normalise_utterance(text: &str) -> String {
    let mut out = String::with_capacity(text.len() + 1);
    let mut previous_mark = false;
    for word in text.split_whitespace() {
        let word = word.to_lowercase();
        let mark = SENTENCE_MARKS.contains(&word.as_str());
        let glue = GLUED.contains(&word.as_str()) && !(mark && previous_mark)
            || out.ends_with('(')
            || out.ends_with('$');
        if !out.is_empty() && !glue {
            out.push(' ');
        }
        out.push_str(if word == "i" { "I" } else { &word });
        previous_mark = mark;
    }
    if !out.is_empty() && !out.ends_with(['.', '?', '!']) {
        out.push('.');
    }
    capitalise_sentences(&out)
}

/// The first letter of the text and of every word after `.`, `?` or `!` in upper case.
fn capitalise_sentences(text: &str) -> String {
    let mut out = String::with_capacity(text.len());
    let mut start = true;
    for c in text.chars() {
        if start && c.is_alphabetic() {
            out.extend(c.to_uppercase());
            start = false;
        } else {
            out.push(c);
            if matches!(c, '.' | '?' | '!') {
                start = true;
            } else if !c.is_whitespace() && c != '"' && c != '(' {
                start = false;
            }
        }
    }
    out
}

fn output_view(display: usize, output: ActionOutput) -> OutputView {
    let [location, formation, target] =
        stance(output.location, output.spatial_formation, output.state_target);
    OutputView {
        display,
        utterance: normalise_utterance(&output.utterance),
        location,
        formation,
        target,
    }
}

fn stored<T: serde::de::DeserializeOwned>(json: &str, what: &str) -> Result<T, AppError> {
    serde_json::from_str(json).map_err(|e| AppError::internal(what, e))
}

fn code<T>(parsed: Option<T>, code: &str) -> Result<T, AppError> {
    parsed.ok_or_else(|| AppError::internal("stored output code", code))
}

struct ItemRow {
    interaction_id: String,
    turn: i64,
    subset: String,
    context_json: String,
    database_json: String,
    truth_json: String,
    study: String,
    instructions: Option<String>,
}

struct OutputRow {
    id: i64,
    utterance: String,
    location: String,
    spatial_formation: String,
    state_target: String,
}

struct OwnLabel {
    output_id: i64,
    label: String,
    error_category: Option<String>,
    comment: String,
    revision: i64,
}

/// The item at `position` of `study` as `viewer` sees it.
pub async fn item(
    pool: &crate::store::Db,
    viewer: &Viewer,
    study: i64,
    position: i64,
) -> Result<ItemView, AppError> {
    let access = access::access(pool, viewer, study).await?;
    let queued = access::queued_item(pool, study, position, access).await?;
    let row = crate::sql!(
        pool,
        one as ItemRow,
        [
            r#"SELECT i.interaction_id, i.turn, i.subset,
                  CASE WHEN i.transcript_id IS NULL THEN i.context_json ELSE"#,
            {
                sqlite: r#"
                    (SELECT json_group_array(json(j.value) ORDER BY j.key)
                     FROM transcripts t, json_each(t.turns_json) j
                     WHERE t.id = i.transcript_id AND j.key < i.context_turns) END"#,
                postgres: r#"
                    (SELECT CAST(json_agg(j.turn ORDER BY j.k) AS TEXT)
                     FROM transcripts t,
                          json_array_elements(CAST(t.turns_json AS json)) WITH ORDINALITY AS j (turn, k)
                     WHERE t.id = i.transcript_id AND j.k <= i.context_turns) END"#,
            },
            r#"
                    AS "context_json!: String", i.database_json,
                  i.truth_json, s.name AS study, s.instructions
           FROM items i JOIN studies s ON s.id = i.study_id WHERE i.id = $1"#,
        ],
        queued.id,
    )?;
    // A preview is the same for every researcher (viewer 0); evaluators get their own order.
    let order_viewer = if access.labels() { viewer.id } else { 0 };
    let order = access::display_order(pool, &queued, order_viewer).await?;
    let stored_outputs = crate::sql!(
        pool,
        all as OutputRow,
        r#"SELECT id AS "id!: i64", utterance, location, spatial_formation, state_target
           FROM outputs WHERE item_id = $1"#,
        queued.id
    )?;
    let own_labels = crate::sql!(
        pool,
        all as OwnLabel,
        [
            r#"SELECT l.output_id, l.label, l.error_category, l.comment,
                  l.revision AS "revision!: i64""#,
            {
                sqlite: r#"
           FROM outputs o CROSS JOIN labels l ON l.output_id = o.id"#,
                postgres: r#"
           FROM outputs o JOIN labels l ON l.output_id = o.id"#,
            },
            r#"
           WHERE o.item_id = $1 AND l.evaluator_id = $2"#,
        ],
        queued.id,
        viewer.id,
    )?;
    let mut outputs = Vec::with_capacity(order.len());
    let mut labels = Vec::with_capacity(order.len());
    for (i, id) in order.iter().enumerate() {
        let o = stored_outputs
            .iter()
            .find(|o| o.id == *id)
            .ok_or_else(|| AppError::internal("output order", id))?;
        let action = ActionOutput {
            utterance: o.utterance.clone(),
            location: code(Location::from_code(&o.location), &o.location)?,
            spatial_formation: code(
                SpatialFormation::from_code(&o.spatial_formation),
                &o.spatial_formation,
            )?,
            state_target: code(StateTarget::from_code(&o.state_target), &o.state_target)?,
        };
        outputs.push(output_view(i + 1, action));
        labels.push(
            own_labels
                .iter()
                .find(|l| l.output_id == *id && access.labels())
                .map(|l| LabelState {
                    label: Some(l.label.clone()),
                    category: l.error_category.clone(),
                    comment: l.comment.clone(),
                    revision: l.revision,
                })
                .unwrap_or_default(),
        );
    }
    let place = access::queue_place(pool, study, position, access, viewer.id).await?;
    let spent_ms = crate::sql!(
        pool,
        optional,
        "SELECT duration_ms FROM item_visits WHERE item_id = $1 AND evaluator_id = $2",
        queued.id,
        viewer.id
    )?
    .unwrap_or(0);

    // Time on the study's items so far, for the "queue finished" summary.
    let queue_ms = crate::sql!(
        pool,
        one,
        r#"SELECT CAST(COALESCE(SUM(v.duration_ms), 0) AS BIGINT) AS "ms!: i64" FROM item_visits v
           JOIN items i ON i.id = v.item_id WHERE i.study_id = $1 AND v.evaluator_id = $2"#,
        study,
        viewer.id
    )?;
    // The guidelines open by themselves until the evaluator has started on the study.
    let started = crate::sql!(
        pool,
        one,
        r#"SELECT (SELECT COUNT(*) FROM item_visits v JOIN items i ON i.id = v.item_id
                   WHERE i.study_id = $1 AND v.evaluator_id = $2)
                + (SELECT COUNT(*) FROM labels l JOIN outputs o ON o.id = l.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = $1 AND l.evaluator_id = $2)
                AS "n!: i64""#,
        study,
        viewer.id
    )?;
    let guidelines_html = crate::markdown::to_html(
        row.instructions.as_deref().unwrap_or(learn::evalset::PAPER_GUIDELINES),
    );
    let context: Vec<ContextTurn> = stored(&row.context_json, "stored context")?;
    let database: Database = stored(&row.database_json, "stored database")?;
    let truth: Truth = stored(&row.truth_json, "stored truth")?;
    let [location, formation, target] =
        stance(truth.output.location, truth.output.spatial_formation, truth.output.state_target);
    let asked: Vec<String> = context
        .iter()
        .rev()
        .find(|t| t.actor == learn::sim::action::Actor::Customer)
        .map(|t| {
            let matcher = learn::matching::Matcher::new(&database);
            let topics = learn::judge::speech::read(&t.utterance, &matcher).topics();
            topics.into_iter().map(|a| a.column().to_owned()).collect()
        })
        .unwrap_or_default();
    Ok(ItemView {
        study_id: study,
        study: row.study,
        position,
        interaction_id: row.interaction_id,
        turn: row.turn,
        subset: row.subset,
        transcript: context.into_iter().map(turn_view).collect(),
        columns: Attribute::ALL.iter().map(|a| a.column().to_owned()).collect(),
        database: database.rows.into_iter().map(|r| r.into_iter().collect()).collect(),
        asked,
        truth: TurnView {
            actor: "shopkeeper".to_owned(),
            action: action_words(truth.action.code(), truth.output.location),
            utterance: truth.output.utterance,
            location,
            formation,
            target,
        },
        outputs,
        can_label: access != Access::Preview,
        labels,
        categories: super::store::categories(pool, study).await?,
        queue_index: place.index,
        queue_length: place.length,
        queue_done: place.done,
        previous: place.previous,
        next: place.next,
        spent_ms,
        queue_ms,
        csrf: viewer.csrf.clone(),
        flag: super::flag::viewer_flag(pool, queued.id, viewer.id).await?,
        guidelines_html,
        first_entry: access.labels() && started == 0,
        next_open: if access.labels() {
            access::next_open(pool, study, access, viewer.id, position).await?
        } else {
            None
        },
        keys: crate::pages::settings::stored(pool, viewer.id).await?,
    })
}

#[cfg(test)]
mod tests {
    use super::normalise_utterance;

    #[track_caller]
    fn check(raw: &str, shown: &str) {
        assert_eq!(normalise_utterance(raw), shown, "{raw:?}");
    }

    #[test]
    fn utterances_share_one_style() {
        check("this one is $ 500 .", "This one is $500.");
        check("it has 24 megapixels , and it 's light", "It has 24 megapixels, and it's light.");
        check("  Hello!  ", "Hello!");
        check("", "");
        check("is n't it ?", "Isn't it?");
        check(
            "Good question. The ISO goes 100 to 6400",
            "Good question. The iso goes 100 to 6400.",
        );
        check("i think i 'm sure . yes", "I think I'm sure. Yes.");
        check("1.5 kg , nice", "1.5 kg, nice.");
    }

    #[test]
    fn repetitions_stay_visible() {
        check("the the the camera", "The the the camera.");
        check("it zooms . . . .", "It zooms. . . .");
        check("great , , , price", "Great, , , price.");
    }
}
