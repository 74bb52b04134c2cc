//! Studies in the workbench database: an evaluation set (learn::evalset)
//! stored as items and per-system outputs, written in one transaction so a
//! failed import leaves nothing behind. Server only; `shopkeeper import`, the upload form
//! (`server::upload`) and the live shop's "turn this conversation into a study" all call it.

use learn::evalset::overlap::{self, PAPER_OVERLAP_FRACTION};
use learn::evalset::{EvalSet, PAPER_ERROR_CATEGORIES};

#[derive(Debug, thiserror::Error)]
pub enum StudyError {
    #[error("a study named {0:?} already exists")]
    Exists(String),
    #[error("study name must not be empty")]
    EmptyName,
    #[error("a study name needs at most 200 characters and no control characters")]
    BadName,
    #[error("{0}")]
    Invalid(#[from] learn::evalset::InvalidSet),
    #[error("item {interaction} turn {turn}: database {database} is not in the evaluation set")]
    MissingDatabase { interaction: String, turn: u32, database: String },
    #[error("overlap fraction {0} is not between 0 and 1")]
    OverlapFraction(f64),
    #[error("database error: {0}")]
    Sql(#[from] sqlx::Error),
    #[error("cannot encode item as JSON: {0}")]
    Json(#[from] serde_json::Error),
    #[error("the operating system's random number generator failed: {0}")]
    Random(String),
}

/// A new study's secret display-order key: 256 bits from the operating system's RNG. It is
/// stored with the study and never leaves the server (`crate::pages::item::access::shuffled`);
/// the `--seed` of an import only draws the overlap subset.
fn new_order_key() -> Result<Vec<u8>, StudyError> {
    use rand::TryRngCore;
    let mut key = vec![0_u8; 32];
    rand::rngs::OsRng.try_fill_bytes(&mut key).map_err(|e| StudyError::Random(e.to_string()))?;
    Ok(key)
}

/// What an import wrote.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Imported {
    pub study_id: i64,
    pub items: usize,
    /// Items in the overlap subset.
    pub overlap: usize,
    pub outputs: usize,
    pub systems: Vec<String>,
}

/// Stores `set` as a new study called `name` with the paper's 11 % overlap subset.
pub async fn import(
    pool: &crate::store::Db,
    name: &str,
    source_format: &str,
    seed: i64,
    set: &EvalSet,
) -> Result<Imported, StudyError> {
    import_with(pool, name, source_format, seed, PAPER_OVERLAP_FRACTION, set).await
}

/// Stores `set` as a new study called `name`; `overlap_fraction` of its items (seeded,
/// stratified by database and subset) form the overlap subset second evaluators label.
pub async fn import_with(
    pool: &crate::store::Db,
    name: &str,
    source_format: &str,
    seed: i64,
    overlap_fraction: f64,
    set: &EvalSet,
) -> Result<Imported, StudyError> {
    if !(0.0..=1.0).contains(&overlap_fraction) {
        return Err(StudyError::OverlapFraction(overlap_fraction));
    }
    let name = name.trim();
    if name.is_empty() {
        return Err(StudyError::EmptyName);
    }
    if name.chars().count() > 200 || name.chars().any(char::is_control) {
        return Err(StudyError::BadName);
    }
    // The same checks whichever reader produced the set (CSV or JSON, CLI or form).
    set.validate()?;
    let mut tx = pool.begin().await?;
    let exists = crate::sql!(
        &mut tx,
        one,
        r#"SELECT COUNT(*) AS "count!: i64" FROM studies WHERE name = $1"#,
        name
    )?;
    if exists > 0 {
        return Err(StudyError::Exists(name.to_owned()));
    }
    let categories = serde_json::to_string(&PAPER_ERROR_CATEGORIES)?;
    let order_key = new_order_key()?;
    let study_id = crate::sql!(
        &mut tx,
        one,
        r#"INSERT INTO studies (name, source_format, seed, overlap_fraction, error_categories,
                                order_key)
           VALUES ($1, $2, $3, $4, $5, $6) RETURNING id AS "id!: i64""#,
        name,
        source_format,
        seed,
        overlap_fraction,
        categories,
        order_key
    )?;
    let sample = overlap::sample(&set.items, overlap_fraction, seed as u64);
    // Each interaction's longest history, stored once, when every item of the interaction
    // shows a prefix of it (as "the interaction so far" always is).
    let mut transcripts: std::collections::HashMap<&str, (i64, usize)> = Default::default();
    for (interaction, longest) in shared_transcripts(set) {
        let turns = serde_json::to_string(longest)?;
        let id = crate::sql!(
            &mut tx,
            one,
            r#"INSERT INTO transcripts (study_id, interaction_id, turns_json) VALUES ($1, $2, $3)
               RETURNING id AS "id!: i64""#,
            study_id,
            interaction,
            turns
        )?;
        transcripts.insert(interaction, (id, longest.len()));
    }
    let mut outputs = 0;
    for (position, item) in set.items.iter().enumerate() {
        let in_overlap = i64::from(sample.binary_search(&position).is_ok());
        let database =
            set.database(&item.database_id).ok_or_else(|| StudyError::MissingDatabase {
                interaction: item.interaction_id.clone(),
                turn: item.turn,
                database: item.database_id.clone(),
            })?;
        let position = position as i64;
        let turn = i64::from(item.turn);
        let fold = item.fold.map(i64::from);
        let subset = item.subset.code();
        let shared = transcripts.get(item.interaction_id.as_str());
        let transcript = shared.map(|&(id, _)| id);
        let context_turns = shared.map(|_| item.context.len() as i64);
        // The item's own copy only when its interaction has no shared transcript.
        let context =
            if shared.is_some() { String::new() } else { serde_json::to_string(&item.context)? };
        let database = serde_json::to_string(database)?;
        let truth = serde_json::to_string(&item.truth)?;
        let item_id = crate::sql!(
            &mut tx,
            one,
            r#"INSERT INTO items (study_id, position, interaction_id, turn, database_id, fold,
                                  subset, context_json, database_json, truth_json, overlap,
                                  transcript_id, context_turns)
               VALUES ($1, $2, $3, $4, $5, $6, $7, $8, $9, $10, $11, $12, $13) RETURNING id AS "id!: i64""#,
            study_id,
            position,
            item.interaction_id,
            turn,
            item.database_id,
            fold,
            subset,
            context,
            database,
            truth,
            in_overlap,
            transcript,
            context_turns
        )?;
        for output in &item.outputs {
            let action = &output.output;
            let location = action.location.code();
            let formation = action.spatial_formation.code();
            let target = action.state_target.code();
            // The judge's "cannot judge" is stored as no verdict (the column allows two).
            let judge_label = output
                .judgement
                .as_ref()
                .and_then(|j| j.verdict.judged())
                .map(|correct| if correct { "correct" } else { "incorrect" });
            let judge_category = output.judgement.as_ref().and_then(|j| j.category.clone());
            crate::sql!(
                &mut tx,
                execute,
                "INSERT INTO outputs (item_id, system, utterance, location, spatial_formation,
                                      state_target, judge_label, judge_category)
                 VALUES ($1, $2, $3, $4, $5, $6, $7, $8)",
                item_id,
                output.system,
                action.utterance,
                location,
                formation,
                target,
                judge_label,
                judge_category
            )?;
            outputs += 1;
        }
    }
    tx.commit().await?;
    if let crate::store::Db::Postgres(pool) = pool {
        // Statistics for the new rows now rather than at autovacuum's next round, so the first
        // evaluators' queue queries are planned from the study's real size. (A maintenance
        // statement without parameters or results: nothing for `sql!` to check.)
        sqlx::query("ANALYZE items, outputs, transcripts").execute(pool).await?;
    }
    Ok(Imported {
        study_id,
        items: set.items.len(),
        overlap: sample.len(),
        outputs,
        systems: set.systems(),
    })
}

/// The interactions whose items' histories are all prefixes of one longest history, with that
/// history: what is stored once in `transcripts`.
fn shared_transcripts(set: &EvalSet) -> Vec<(&str, &[learn::evalset::ContextTurn])> {
    let mut longest: std::collections::BTreeMap<&str, &[learn::evalset::ContextTurn]> =
        Default::default();
    for item in &set.items {
        let entry = longest.entry(item.interaction_id.as_str()).or_insert(&item.context);
        if item.context.len() > entry.len() {
            *entry = &item.context;
        }
    }
    longest
        .into_iter()
        .filter(|(interaction, history)| {
            set.items
                .iter()
                .filter(|i| i.interaction_id == *interaction)
                .all(|i| history.starts_with(&i.context))
        })
        .collect()
}
