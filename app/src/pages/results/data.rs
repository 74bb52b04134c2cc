//! Server side of the results page and the exports: the study's stored labels as a
//! `learn::stats::LabelSet`, the report computed from it, and what the report does not hold
//! (the judge's verdicts beside the human labels, customer turns with ASR noise, disagreeing
//! units with the items they belong to). Nothing here caches: every call reads the labels anew.

use std::collections::BTreeMap;

use learn::stats::{self, Label, LabelSet, Subset, Verdict};

use crate::error::AppError;

/// One stored label with what the exports and the page need beside it.
#[derive(Clone, Debug)]
pub struct StoredLabel {
    pub item_id: i64,
    pub position: i64,
    pub interaction_id: String,
    pub turn: i64,
    pub database_id: String,
    pub fold: Option<i64>,
    pub subset: String,
    pub system: String,
    pub display_position: i64,
    pub evaluator: String,
    pub label: String,
    pub error_category: Option<String>,
    pub comment: String,
    pub created_at: String,
    pub updated_at: String,
    pub duration_ms: i64,
    pub judge_label: Option<String>,
    /// Whether the customer turn the shopkeeper answers carries ASR noise.
    pub asr_noise: Option<bool>,
}

/// Every label of `study`, ordered by item, system and evaluator (the export order). Once a
/// researcher has adjudicated a unit, the study also has the evaluator [`stats::ADJUDICATED`]:
/// the adjudicated label of every adjudicated unit and the primary evaluator's elsewhere.
pub async fn stored_labels(
    pool: &crate::store::Db,
    study: i64,
) -> Result<Vec<StoredLabel>, AppError> {
    let mut labels = rater_labels(pool, study).await?;
    let decided = adjudications(pool, study).await?;
    if decided.is_empty() {
        return Ok(labels);
    }
    let primary = primary_evaluator(pool, study).await?;
    let units: std::collections::BTreeSet<(i64, &str)> =
        decided.iter().map(|l| (l.item_id, l.system.as_str())).collect();
    let kept: Vec<StoredLabel> = labels
        .iter()
        .filter(|l| Some(&l.evaluator) == primary.as_ref())
        .filter(|l| !units.contains(&(l.item_id, l.system.as_str())))
        .map(|l| StoredLabel { evaluator: stats::ADJUDICATED.to_owned(), ..l.clone() })
        .collect();
    labels.extend(kept);
    labels.extend(decided);
    labels.sort_by(|a, b| {
        (a.position, &a.system, &a.evaluator).cmp(&(b.position, &b.system, &b.evaluator))
    });
    Ok(labels)
}

struct DecisionRow {
    item_id: i64,
    position: i64,
    interaction_id: String,
    turn: i64,
    database_id: String,
    fold: Option<i64>,
    subset: String,
    system: String,
    judge_label: Option<String>,
    label: String,
    error_category: Option<String>,
    comment: String,
    created_at: String,
    updated_at: String,
    asr_noise: Option<bool>,
}

/// The researchers' adjudications of `study` as labels of [`stats::ADJUDICATED`].
async fn adjudications(pool: &crate::store::Db, study: i64) -> Result<Vec<StoredLabel>, AppError> {
    let rows = crate::sql!(
        pool,
        all as DecisionRow,
        [
            r#"WITH noise AS MATERIALIZED (
             SELECT i.id, CASE WHEN i.transcript_id IS NULL"#,
            {
                sqlite: r#"
                    THEN json_extract(i.context_json, '$[#-1].asr_noise')"#,
                postgres: r#"
                    THEN CAST(CAST(i.context_json AS json) -> -1 ->> 'asr_noise' AS BOOLEAN)"#,
            },
            r#"
                    WHEN i.context_turns > 0"#,
            {
                sqlite: r#"
                    THEN (SELECT json_extract(t.turns_json,
                                 '$[' || (i.context_turns - 1) || '].asr_noise')"#,
                postgres: r#"
                    THEN (SELECT CAST(CAST(t.turns_json AS json)
                                        -> CAST(i.context_turns - 1 AS INTEGER) ->> 'asr_noise'
                                      AS BOOLEAN)"#,
            },
            r#"
                          FROM transcripts t WHERE t.id = i.transcript_id) END AS asr_noise
             FROM items i WHERE i.study_id = $1)
           SELECT i.id AS "item_id!: i64", i.position, i.interaction_id, i.turn, i.database_id,
                  i.fold, i.subset, o.system, o.judge_label,
                  a.label, a.error_category, a.comment, a.created_at, a.updated_at,
                  n.asr_noise AS "asr_noise?: bool"
           FROM adjudications a
           JOIN outputs o ON o.id = a.output_id
           JOIN items i ON i.id = o.item_id
           JOIN noise n ON n.id = i.id
           WHERE i.study_id = $1
           ORDER BY i.position, o.system"#,
        ],
        study,
    )?;
    Ok(rows
        .into_iter()
        .map(|r| StoredLabel {
            item_id: r.item_id,
            position: r.position,
            interaction_id: r.interaction_id,
            turn: r.turn,
            database_id: r.database_id,
            fold: r.fold,
            subset: r.subset,
            system: r.system,
            display_position: 0,
            evaluator: stats::ADJUDICATED.to_owned(),
            label: r.label,
            error_category: r.error_category,
            comment: r.comment,
            created_at: r.created_at,
            updated_at: r.updated_at,
            duration_ms: 0,
            judge_label: r.judge_label,
            asr_noise: r.asr_noise,
        })
        .collect())
}

struct Version {
    labels: i64,
    labelled: Option<String>,
    decisions: i64,
    decided: Option<String>,
}

/// A fingerprint of everything the results are computed from — the count and newest change of
/// the study's labels and of its adjudications — so a page can ask cheaply whether to compute
/// them again. Read before the labels themselves: a change landing in between shows as a newer
/// fingerprint on the next ask.
pub async fn labels_version(pool: &crate::store::Db, study: i64) -> Result<String, AppError> {
    let row = crate::sql!(
        pool,
        one as Version,
        r#"SELECT (SELECT COUNT(*) FROM labels l JOIN outputs o ON o.id = l.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = $1) AS "labels!: i64",
                  (SELECT MAX(l.updated_at) FROM labels l JOIN outputs o ON o.id = l.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = $1) AS "labelled?: String",
                  (SELECT COUNT(*) FROM adjudications a JOIN outputs o ON o.id = a.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = $1) AS "decisions!: i64",
                  (SELECT MAX(a.updated_at) FROM adjudications a JOIN outputs o ON o.id = a.output_id
                   JOIN items i ON i.id = o.item_id WHERE i.study_id = $1) AS "decided?: String""#,
        study
    )?;
    Ok(format!(
        "{}@{}/{}@{}",
        row.labels,
        row.labelled.unwrap_or_default(),
        row.decisions,
        row.decided.unwrap_or_default()
    ))
}

struct RaterRow {
    item_id: i64,
    position: i64,
    interaction_id: String,
    turn: i64,
    database_id: String,
    fold: Option<i64>,
    subset: String,
    asr_noise: Option<bool>,
    system: String,
    judge_label: Option<String>,
    display_position: i64,
    evaluator: String,
    label: String,
    error_category: Option<String>,
    comment: String,
    created_at: String,
    updated_at: String,
    duration_ms: i64,
}

/// The evaluators' own labels of `study`. Whether the answered customer turn is ASR-noisy is
/// read once per item (the last turn of its context), not once per label.
async fn rater_labels(pool: &crate::store::Db, study: i64) -> Result<Vec<StoredLabel>, AppError> {
    let rows = crate::sql!(
        pool,
        all as RaterRow,
        [
            r#"WITH noise AS MATERIALIZED (
             SELECT i.id, CASE WHEN i.transcript_id IS NULL"#,
            {
                sqlite: r#"
                    THEN json_extract(i.context_json, '$[#-1].asr_noise')"#,
                postgres: r#"
                    THEN CAST(CAST(i.context_json AS json) -> -1 ->> 'asr_noise' AS BOOLEAN)"#,
            },
            r#"
                    WHEN i.context_turns > 0"#,
            {
                sqlite: r#"
                    THEN (SELECT json_extract(t.turns_json,
                                 '$[' || (i.context_turns - 1) || '].asr_noise')"#,
                postgres: r#"
                    THEN (SELECT CAST(CAST(t.turns_json AS json)
                                        -> CAST(i.context_turns - 1 AS INTEGER) ->> 'asr_noise'
                                      AS BOOLEAN)"#,
            },
            r#"
                          FROM transcripts t WHERE t.id = i.transcript_id) END AS asr_noise
             FROM items i WHERE i.study_id = $1)
           SELECT i.id AS "item_id!: i64", i.position, i.interaction_id, i.turn, i.database_id,
                  i.fold, i.subset, n.asr_noise AS "asr_noise?: bool",
                  o.system, o.judge_label,
                  l.display_position, u.name AS evaluator, l.label, l.error_category, l.comment,
                  l.created_at, l.updated_at, l.duration_ms
           FROM labels l
           JOIN outputs o ON o.id = l.output_id
           JOIN items i ON i.id = o.item_id
           JOIN noise n ON n.id = i.id
           JOIN users u ON u.id = l.evaluator_id
           WHERE i.study_id = $1
           ORDER BY i.position, o.system, u.name"#,
        ],
        study,
    )?;
    rows.into_iter()
        .map(|r| {
            Ok(StoredLabel {
                item_id: r.item_id,
                position: r.position,
                interaction_id: r.interaction_id,
                turn: r.turn,
                database_id: r.database_id,
                fold: r.fold,
                subset: r.subset,
                system: r.system,
                display_position: r.display_position,
                evaluator: r.evaluator,
                label: r.label,
                error_category: r.error_category,
                comment: r.comment,
                created_at: r.created_at,
                updated_at: r.updated_at,
                duration_ms: r.duration_ms,
                judge_label: r.judge_label,
                asr_noise: r.asr_noise,
            })
        })
        .collect()
}

/// The labels as the statistics engine reads them (item ids are the stored item ids).
pub fn label_set(labels: &[StoredLabel]) -> Result<LabelSet, AppError> {
    let labels = labels
        .iter()
        .map(|l| {
            Ok(Label {
                item_id: l.item_id.to_string(),
                subset: Subset::from_label(&l.subset)
                    .ok_or_else(|| AppError::internal("stored subset", &l.subset))?,
                system: l.system.clone(),
                evaluator: l.evaluator.clone(),
                verdict: Verdict::from_name(&l.label)
                    .ok_or_else(|| AppError::internal("stored label", &l.label))?,
                error_category: l.error_category.clone(),
            })
        })
        .collect::<Result<Vec<_>, AppError>>()?;
    LabelSet::from_labels(labels).map_err(|e| AppError::internal("stored labels", e))
}

struct FactsRow {
    overlap_fraction: f64,
    items: i64,
    overlap: i64,
}

/// The study's size, overlap subset and assignments, for the methods paragraph.
pub async fn study_facts(
    pool: &crate::store::Db,
    study: i64,
) -> Result<super::methods::StudyFacts, AppError> {
    let row = crate::sql!(
        pool,
        one as FactsRow,
        r#"SELECT overlap_fraction,
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id) AS "items!: i64",
                  (SELECT COUNT(*) FROM items WHERE study_id = s.id AND overlap = 1)
                    AS "overlap!: i64"
           FROM studies s WHERE s.id = $1"#,
        study
    )?;
    let assignments = crate::sql!(
        pool,
        all,
        "SELECT u.name, a.role FROM assignments a JOIN users u ON u.id = a.user_id
         WHERE a.study_id = $1 ORDER BY a.role, u.name",
        study
        => |r| (r.name, r.role)
    )?;
    Ok(super::methods::StudyFacts {
        items: row.items as u64,
        overlap: row.overlap as u64,
        overlap_fraction: row.overlap_fraction,
        assignments,
    })
}

/// The study's assigned primary evaluator, if it has one.
pub async fn primary_evaluator(
    pool: &crate::store::Db,
    study: i64,
) -> Result<Option<String>, AppError> {
    Ok(crate::sql!(
        pool,
        optional,
        "SELECT u.name FROM assignments a JOIN users u ON u.id = a.user_id
         WHERE a.study_id = $1 AND a.role = 'primary'",
        study
    )?)
}

/// The evaluator whose labels a report shows when none is asked for: the assigned primary
/// evaluator once they have labels; otherwise `None`, the statistics' own rule (the
/// evaluator with the most labels).
pub fn default_evaluator(labels: &[StoredLabel], primary: Option<String>) -> Option<String> {
    primary.filter(|p| labels.iter().any(|l| &l.evaluator == p))
}

struct ItemCount {
    id: i64,
    overlap: i64,
    outputs: i64,
}

/// Whose labels a report shows and how far they are, e.g. "primary evaluator eva: 34 of 458
/// items — preliminary": the items of the evaluator's queue (every item for a primary or an
/// unassigned evaluator, the overlap subset for a second) whose every output they labelled.
pub async fn coverage(
    pool: &crate::store::Db,
    study: i64,
    labels: &[StoredLabel],
    evaluator: &str,
) -> Result<String, AppError> {
    let role = crate::sql!(
        pool,
        optional,
        "SELECT a.role FROM assignments a JOIN users u ON u.id = a.user_id
         WHERE a.study_id = $1 AND u.name = $2",
        study,
        evaluator
    )?;
    let items = crate::sql!(
        pool,
        all as ItemCount,
        r#"SELECT i.id AS "id!: i64", i.overlap AS "overlap!: i64",
                  (SELECT COUNT(*) FROM outputs o WHERE o.item_id = i.id) AS "outputs!: i64"
           FROM items i WHERE i.study_id = $1"#,
        study
    )?;
    let second = role.as_deref() == Some("second");
    let mut done: BTreeMap<i64, i64> = BTreeMap::new();
    for l in labels.iter().filter(|l| l.evaluator == evaluator) {
        *done.entry(l.item_id).or_default() += 1;
    }
    let queue: Vec<_> = items.iter().filter(|i| !second || i.overlap == 1).collect();
    let complete =
        queue.iter().filter(|i| done.get(&i.id).is_some_and(|&n| n >= i.outputs)).count();
    let who = match role.as_deref() {
        Some("primary") => "primary evaluator",
        Some("second") => "second evaluator",
        _ => "evaluator",
    };
    let of = if second { " overlap" } else { "" };
    let preliminary = if complete < queue.len() { " — preliminary" } else { "" };
    if evaluator == stats::ADJUDICATED {
        return Ok(format!(
            "adjudicated labels (the researchers' decisions, the primary evaluator's labels \
             elsewhere): {complete} of {} items{preliminary}",
            queue.len()
        ));
    }
    Ok(format!("{who} {evaluator}: {complete} of {}{of} items{preliminary}", queue.len()))
}

struct JudgeRow {
    system: String,
    subset: String,
    judge_label: String,
}

/// Table 4 by the automatic judge over every item of the study (labelled or not), from the
/// verdicts stored with the outputs at import: per system, overall then each subset,
/// `(system, subset, correct, judged)`. Empty when the study was imported without verdicts.
pub async fn judge_rates(
    pool: &crate::store::Db,
    study: i64,
) -> Result<Vec<(String, Subset, u64, u64)>, AppError> {
    let rows = crate::sql!(
        pool,
        all as JudgeRow,
        r#"SELECT o.system, i.subset, o.judge_label AS "judge_label!: String"
           FROM outputs o JOIN items i ON i.id = o.item_id
           WHERE i.study_id = $1 AND o.judge_label IS NOT NULL"#,
        study
    )?;
    let mut counts: BTreeMap<(String, Subset), (u64, u64)> = BTreeMap::new();
    for row in &rows {
        let Some(ok) = Verdict::from_name(&row.judge_label).and_then(Verdict::judged) else {
            continue;
        };
        let subset = Subset::from_label(&row.subset)
            .ok_or_else(|| AppError::internal("stored subset", &row.subset))?;
        for s in [Subset::Overall, subset] {
            let c = counts.entry((row.system.clone(), s)).or_default();
            c.0 += u64::from(ok);
            c.1 += 1;
        }
    }
    let systems = stats::analysis::order_systems(counts.keys().map(|(s, _)| s.as_str()));
    let mut out = Vec::new();
    for system in systems {
        for subset in [Subset::Overall, Subset::ProvidesInformation, Subset::Other] {
            if let Some(&(correct, judged)) = counts.get(&(system.clone(), subset)) {
                out.push((system.clone(), subset, correct, judged));
            }
        }
    }
    Ok(out)
}

/// The statistics report of the labels, for `evaluator` (default: the one with most labels).
pub fn report(
    labels: &[StoredLabel],
    evaluator: Option<&str>,
) -> Result<Option<stats::Report>, AppError> {
    if labels.is_empty() {
        return Ok(None);
    }
    let set = label_set(labels)?;
    match stats::analyse(&set, evaluator) {
        Ok(report) => Ok(Some(report)),
        Err(e) => Err(AppError::BadRequest(e.to_string())),
    }
}

/// Human × judge counts for one evaluator: `[human correct?][judge correct?]`, per system.
pub fn judge_confusion(labels: &[StoredLabel], evaluator: &str) -> BTreeMap<String, [[u64; 2]; 2]> {
    let mut tables: BTreeMap<String, [[u64; 2]; 2]> = BTreeMap::new();
    for l in labels.iter().filter(|l| l.evaluator == evaluator) {
        let human = Verdict::from_name(&l.label).and_then(Verdict::judged);
        let judge = l.judge_label.as_deref().and_then(Verdict::from_name).and_then(Verdict::judged);
        if let (Some(human), Some(judge)) = (human, judge) {
            tables.entry(l.system.clone()).or_default()[usize::from(!human)]
                [usize::from(!judge)] += 1;
        }
    }
    tables
}

/// Correct / judged per system on items whose customer turn carried ASR noise.
pub fn asr_accuracy(labels: &[StoredLabel], evaluator: &str) -> BTreeMap<String, (u64, u64)> {
    let mut rates: BTreeMap<String, (u64, u64)> = BTreeMap::new();
    for l in labels.iter().filter(|l| l.evaluator == evaluator && l.asr_noise == Some(true)) {
        if let Some(correct) = Verdict::from_name(&l.label).and_then(Verdict::judged) {
            let entry = rates.entry(l.system.clone()).or_default();
            entry.0 += u64::from(correct);
            entry.1 += 1;
        }
    }
    rates
}

/// A unit (item, system) that two evaluators labelled differently.
#[derive(Clone, Debug)]
pub struct Disagreement {
    pub position: i64,
    pub interaction_id: String,
    pub turn: i64,
    pub system: String,
    /// (evaluator, label) for every evaluator of the unit.
    pub labels: Vec<(String, String)>,
    /// The researcher's decision, once the unit is adjudicated.
    pub adjudicated: Option<String>,
}

/// The units the raters disagree on (the adjudicated labels are no rater's).
pub fn disagreements(labels: &[StoredLabel]) -> Vec<Disagreement> {
    let mut units: BTreeMap<(i64, String), Vec<&StoredLabel>> = BTreeMap::new();
    let mut decided: BTreeMap<(i64, &str), &str> = BTreeMap::new();
    for l in labels {
        if l.evaluator == stats::ADJUDICATED {
            decided.insert((l.position, &l.system), &l.label);
        } else {
            units.entry((l.position, l.system.clone())).or_default().push(l);
        }
    }
    units
        .into_values()
        .filter(|ls| ls.len() > 1 && ls.iter().any(|l| l.label != ls[0].label))
        .map(|ls| Disagreement {
            position: ls[0].position,
            interaction_id: ls[0].interaction_id.clone(),
            turn: ls[0].turn,
            system: ls[0].system.clone(),
            labels: ls.iter().map(|l| (l.evaluator.clone(), l.label.clone())).collect(),
            adjudicated: decided
                .get(&(ls[0].position, ls[0].system.as_str()))
                .map(|l| (*l).to_owned()),
        })
        .collect()
}

/// The kinds of act the judge reads from an output's text, the heatmap's columns.
pub const ACTS: [&str; 6] =
    ["silent", "greeting", "let me know", "not sure", "information", "unrecognised"];

struct ReadRow {
    database_json: String,
    truth_json: String,
    system: String,
    utterance: String,
}

/// For each system: ground-truth shopkeeper action (rows, in the paper's order) × the act read
/// from the system's utterance by the judge (`learn::judge::speech::read`, columns [`ACTS`]),
/// over every item of the study, labelled or not.
pub async fn action_confusion(
    pool: &crate::store::Db,
    study: i64,
) -> Result<(Vec<String>, BTreeMap<String, Vec<Vec<u64>>>), AppError> {
    use learn::judge::speech::{Act, read};
    use learn::matching::Matcher;
    use learn::shop::Database;
    use learn::sim::action::ShopkeeperAction;

    let rows = crate::sql!(
        pool,
        all as ReadRow,
        r#"SELECT i.database_json, i.truth_json, o.system, o.utterance
           FROM outputs o JOIN items i ON i.id = o.item_id WHERE i.study_id = $1
           ORDER BY i.position, o.system"#,
        study
    )?;
    let actions: Vec<String> = ShopkeeperAction::ALL.iter().map(|a| a.label().to_owned()).collect();
    let mut matchers: BTreeMap<String, Matcher> = BTreeMap::new();
    let mut tables: BTreeMap<String, Vec<Vec<u64>>> = BTreeMap::new();
    for row in rows {
        let truth: learn::evalset::Truth = serde_json::from_str(&row.truth_json)
            .map_err(|e| AppError::internal("stored truth", e))?;
        if !matchers.contains_key(&row.database_json) {
            let database: Database = serde_json::from_str(&row.database_json)
                .map_err(|e| AppError::internal("stored database", e))?;
            matchers.insert(row.database_json.clone(), Matcher::new(&database));
        }
        let reading = read(&row.utterance, &matchers[&row.database_json]);
        let column = match reading.act {
            Act::Silent => 0,
            Act::Greeting { .. } => 1,
            Act::LetMeKnow => 2,
            Act::NotSure => 3,
            Act::Information => 4,
            Act::Unrecognised => 5,
        };
        let table =
            tables.entry(row.system).or_insert_with(|| vec![vec![0; ACTS.len()]; actions.len()]);
        table[truth.action.index()][column] += 1;
    }
    Ok((actions, tables))
}
