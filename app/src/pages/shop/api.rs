//! The live shop's server functions: the models' description, one customer turn answered by
//! every trained system (and the simulator's shopkeeper), a database edit, the replay of a
//! conversation against an edited database, and its export. Every call carries the whole
//! conversation (JSON bodies, bounded by `learn::converse`'s limits and the server's 64 KiB);
//! inference runs on the blocking pool, never on the async workers that serve labeling.

use leptos::prelude::*;
use leptos::server_fn::codec::Json;

use super::model::*;
use crate::error::AppError;

/// The models loaded by `shopkeeper serve --models`, or how to make them.
#[server(endpoint = "open_shop")]
pub async fn open_shop() -> Result<ShopStatus, AppError> {
    crate::auth::ssr::require(None).await?;
    let state = expect_context::<crate::state::AppState>();
    Ok(match &state.shop {
        Some(shop) => ShopStatus::Ready(Box::new(ssr::info(shop))),
        None => ShopStatus::NoModels { hint: ssr::NO_MODELS.to_owned() },
    })
}

/// Every system's answer to the customer's next move after `conversation`, against its
/// database number `database`.
#[server(endpoint = "shop_turn", input = Json)]
pub async fn shop_turn(
    conversation: ConversationView,
    database: usize,
    next: MoveView,
) -> Result<ReplyView, AppError> {
    crate::auth::ssr::require(None).await?;
    let shop = ssr::models()?;
    ssr::blocking(move || ssr::turn(&shop, &conversation, database, &next)).await
}

/// A change to the database (a cell, or a camera swapped for one of the catalogue's),
/// checked as an imported database is; the database as it is after it.
#[server(endpoint = "shop_edit", input = Json)]
pub async fn shop_edit(database: DbView, edit: EditView) -> Result<DbView, AppError> {
    crate::auth::ssr::require(None).await?;
    ssr::edit(&database, &edit)
}

/// Every turn of `conversation` answered as it was and against its database number
/// `database` (the edited one).
#[server(endpoint = "shop_replay", input = Json)]
pub async fn shop_replay(
    conversation: ConversationView,
    database: usize,
) -> Result<Vec<ReplayTurn>, AppError> {
    crate::auth::ssr::require(None).await?;
    let shop = ssr::models()?;
    ssr::blocking(move || ssr::replay(&shop, &conversation, database)).await
}

/// The transcript as `json` (an evaluation set `shopkeeper import --format json` takes) or
/// `csv` (one row per turn and system, with the database of each turn).
#[server(endpoint = "shop_export", input = Json)]
pub async fn shop_export(
    conversation: ConversationView,
    format: String,
) -> Result<String, AppError> {
    crate::auth::ssr::require(None).await?;
    let shop = ssr::models()?;
    ssr::blocking(move || ssr::export(&shop, &conversation, &format)).await
}

/// Researchers: the transcript imported as a study named `name` (its turns as items with the
/// trained systems' outputs, the simulator's answers as ground truth), through the same import
/// as `shopkeeper import`; the new study's id.
#[server(endpoint = "shop_study", input = Json)]
pub async fn shop_study(
    csrf: String,
    name: String,
    conversation: ConversationView,
) -> Result<i64, AppError> {
    let viewer = crate::auth::ssr::require(Some(crate::auth::Role::Researcher)).await?;
    crate::auth::ssr::check_csrf(&viewer, &csrf)?;
    let state = expect_context::<crate::state::AppState>();
    let shop = ssr::models()?;
    let set = ssr::blocking(move || ssr::eval_set(&shop, &conversation)).await?;
    let seed = 0;
    let imported = crate::import::import(&state.pool, &name, "ours", seed, &set).await.map_err(
        |e| match e {
            crate::import::StudyError::Sql(e) => AppError::internal("shop study", e),
            other => AppError::BadRequest(other.to_string()),
        },
    )?;
    Ok(imported.study_id)
}

/// A change to the database: set `attribute` of camera `camera` (0-based) to `value`, or with
/// `swap` replace the camera by the catalogue's camera of that name.
#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct EditView {
    pub camera: usize,
    pub attribute: Option<String>,
    pub value: String,
    pub swap: Option<String>,
}

#[cfg(feature = "ssr")]
pub mod ssr {
    use std::sync::Arc;

    use learn::converse::{
        Catalog, Conversation, ConverseError, CustomerMove, DatabaseEdit, Shopkeepers, Suggestions,
        TranscriptTurn,
    };
    use learn::shop::{Attribute, Database};
    use learn::sim::{CustomerAction, Location};

    use super::*;
    use crate::pages::shop::convert::*;

    /// What the page says when the server has no models.
    pub const NO_MODELS: &str = "This server has no trained models. Train them with \
        `shopkeeper reproduce --quick --data data/sim --out data/reproduce` (about ten minutes; \
        `scripts/run.sh` does it on first start), then start the server again, or point it at a \
        fold of a full reproduction: `shopkeeper serve --models data/full/folds/fold-0`.";

    /// Conversations hold at most this many databases (each edit between two turns is one);
    /// with the turn limit it keeps a request under the 64 KiB body limit.
    pub const DATABASE_LIMIT: usize = 12;

    pub fn models() -> Result<Arc<Shopkeepers>, AppError> {
        let state = expect_context::<crate::state::AppState>();
        state.shop.clone().ok_or_else(|| AppError::BadRequest(NO_MODELS.to_owned()))
    }

    /// How many inferences may run at once: half the cores (at least one), so however many
    /// visitors play, the other half stays free for labeling requests.
    fn inference_permits() -> &'static tokio::sync::Semaphore {
        static PERMITS: std::sync::OnceLock<tokio::sync::Semaphore> = std::sync::OnceLock::new();
        PERMITS.get_or_init(|| {
            let cores = std::thread::available_parallelism().map_or(2, |n| n.get());
            tokio::sync::Semaphore::new((cores / 2).max(1))
        })
    }

    /// Runs `work` on tokio's blocking pool, at most [`inference_permits`] at a time:
    /// inference never holds an async worker, and never takes every core.
    pub async fn blocking<T: Send + 'static>(
        work: impl FnOnce() -> Result<T, AppError> + Send + 'static,
    ) -> Result<T, AppError> {
        let permit = inference_permits()
            .acquire()
            .await
            .map_err(|e| AppError::internal("shop inference", e))?;
        let done = tokio::task::spawn_blocking(work).await;
        drop(permit);
        done.map_err(|e| AppError::internal("shop inference", e))?
    }

    pub fn converse(e: ConverseError) -> AppError {
        match e {
            ConverseError::Train(e) => AppError::internal("shop inference", e),
            other => bad(other),
        }
    }

    /// The project's 11 databases and their cameras, parsed once per process (every page
    /// open and every edit reads them).
    fn project() -> &'static (Vec<Database>, Catalog) {
        static PROJECT: std::sync::OnceLock<(Vec<Database>, Catalog)> = std::sync::OnceLock::new();
        PROJECT.get_or_init(|| {
            let databases = learn::sim::fixtures::databases().unwrap_or_default();
            let catalog = Catalog::new(&databases);
            (databases, catalog)
        })
    }

    pub fn info(shop: &Shopkeepers) -> ShopInfo {
        let (databases, catalog) = project();
        let start = shop
            .test_database()
            .and_then(|id| databases.iter().position(|d| d.id == id))
            .unwrap_or(0);
        let suggestions = Suggestions::from_bank(&shop.bank, 12)
            .groups
            .into_iter()
            .map(|g| SuggestionView {
                action: g.action.code().to_owned(),
                topic: g.attribute.map(|a| a.column().to_owned()),
                utterances: g.utterances,
            })
            .collect();
        ShopInfo {
            systems: shop.systems(),
            fold: shop.fold,
            models: shop.dir.display().to_string(),
            trained_on: shop.trained_on().to_vec(),
            start,
            catalog: catalog.names(),
            databases: databases.iter().map(db_view).collect(),
            actions: CustomerAction::ALL
                .iter()
                .map(|a| ActionChoice {
                    code: a.code().to_owned(),
                    label: a.label().to_lowercase(),
                    speaks: a.speaks(),
                })
                .collect(),
            attributes: Attribute::ALL
                .iter()
                .map(|a| (a.column().to_owned(), a.label().to_owned()))
                .collect(),
            suggestions,
        }
    }

    fn pick(conversation: &Conversation, database: usize) -> Result<&Database, AppError> {
        conversation
            .databases
            .get(database)
            .ok_or_else(|| bad("no such database in the conversation"))
    }

    pub fn turn(
        shop: &Shopkeepers,
        v: &ConversationView,
        database: usize,
        next: &MoveView,
    ) -> Result<ReplyView, AppError> {
        let conversation = conversation(v)?;
        let db = pick(&conversation, database)?;
        let step = CustomerMove {
            action: code("customer action", &next.action, CustomerAction::from_code)?,
            walk_to: next
                .walk_to
                .as_deref()
                .map(|w| code("place", w, Location::from_code))
                .transpose()?,
            said: next.said.clone(),
            asr: next.asr,
            topic: next.topic.as_deref().filter(|t| !t.is_empty()).map(attribute).transpose()?,
        };
        let customer = step.turn(&conversation, &mut rand::rng()).map_err(converse)?;
        let answers = shop.answer(&conversation, &customer, db).map_err(converse)?;
        let truth =
            learn::converse::simulated(&conversation, &customer, db, &shop.bank, conversation.seed);
        Ok(ReplyView {
            customer: customer_view(&customer),
            answers: answers.iter().map(answer_view).collect(),
            truth: truth_view(&truth.shopkeeper),
        })
    }

    pub fn edit(v: &DbView, e: &EditView) -> Result<DbView, AppError> {
        let db = database(v)?;
        learn::converse::check_database(&db).map_err(bad)?;
        let edit = match &e.swap {
            Some(name) => DatabaseEdit::Swap { camera: e.camera, name: name.clone() },
            None => DatabaseEdit::Cell {
                camera: e.camera,
                attribute: attribute(e.attribute.as_deref().unwrap_or_default())?,
                value: e.value.clone(),
            },
        };
        let (_, catalog) = project();
        Ok(db_view(&edit.apply(&db, catalog).map_err(bad)?))
    }

    pub fn replay(
        shop: &Shopkeepers,
        v: &ConversationView,
        database: usize,
    ) -> Result<Vec<ReplayTurn>, AppError> {
        let conversation = conversation(v)?;
        let db = pick(&conversation, database)?;
        let before = shop.replay(&conversation, None).map_err(converse)?;
        let after = shop.replay(&conversation, Some(db)).map_err(converse)?;
        Ok(before
            .iter()
            .zip(&after)
            .map(|(b, a)| ReplayTurn {
                customer: customer_view(&b.customer),
                before: b.answers.iter().map(answer_view).collect(),
                after: a.answers.iter().map(answer_view).collect(),
            })
            .collect())
    }

    /// The transcript of `v` as it happened.
    pub fn transcript(
        shop: &Shopkeepers,
        v: &ConversationView,
    ) -> Result<(Conversation, Vec<TranscriptTurn>), AppError> {
        let conversation = conversation(v)?;
        if conversation.turns.is_empty() {
            return Err(bad("the conversation has no turns yet"));
        }
        let transcript = shop.replay(&conversation, None).map_err(converse)?;
        Ok((conversation, transcript))
    }

    /// The transcript as an evaluation set: items named `live-<seed>`.
    pub fn eval_set(
        shop: &Shopkeepers,
        v: &ConversationView,
    ) -> Result<learn::evalset::EvalSet, AppError> {
        let (conversation, transcript) = transcript(shop, v)?;
        let id = format!("live-{:016x}", conversation.seed);
        Ok(learn::converse::to_eval_set(&conversation, &transcript, &id, Some(shop.fold as u32)))
    }

    pub fn export(
        shop: &Shopkeepers,
        v: &ConversationView,
        format: &str,
    ) -> Result<String, AppError> {
        match format {
            "json" => {
                let set = eval_set(shop, v)?;
                serde_json::to_string_pretty(&set).map_err(|e| AppError::internal("shop export", e))
            }
            "csv" => {
                let (conversation, transcript) = transcript(shop, v)?;
                Ok(learn::converse::to_csv(&conversation, &transcript))
            }
            other => Err(bad(format!("unknown export format {other:?} (json or csv)"))),
        }
    }
}
