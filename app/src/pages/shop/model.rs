//! What the live shop's page and its server functions exchange: plain data that both the
//! server and the browser build know (the browser has no `learn`; `api.rs` converts on the
//! server). The conversation lives in the page, never on the server: every request carries it,
//! so nothing is kept per session and any workbench process can answer.

use serde::{Deserialize, Serialize};

/// A product database: `rows[camera][attribute]`, `None` = no information.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct DbView {
    pub id: String,
    pub rows: Vec<Vec<Option<String>>>,
}

/// A shopkeeper action: what is said and where and how to stand (codes as in the files).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct OutputView {
    pub utterance: String,
    pub location: String,
    pub formation: String,
    pub target: String,
}

/// The customer's side of one turn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct CustomerView {
    /// The action's code (`C_ENTERS`, …).
    pub action: String,
    pub location: String,
    pub said: String,
    pub heard: String,
    /// `correct` / `minor` / `nonsense` when the recogniser was on.
    pub asr: Option<String>,
    /// A question's attribute column, when known.
    pub topic: Option<String>,
}

/// One turn of the conversation as it continued.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TurnView {
    pub customer: CustomerView,
    /// Index into [`ConversationView::databases`].
    pub database: usize,
    pub shopkeeper: OutputView,
    pub followed: String,
}

/// The whole conversation, as the page keeps it.
#[derive(Clone, Debug, Default, PartialEq, Serialize, Deserialize)]
pub struct ConversationView {
    pub seed: u64,
    pub databases: Vec<DbView>,
    pub turns: Vec<TurnView>,
}

/// What the person chose for the customer's next turn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct MoveView {
    pub action: String,
    /// A walk's destination code (`CAMERA_2`, `SERVICE_COUNTER`).
    pub walk_to: Option<String>,
    pub topic: Option<String>,
    pub said: String,
    pub asr: bool,
}

/// One system's answer.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct AnswerView {
    pub system: String,
    /// What the system is and its overall rate in the paper's Table 4, for the visitor.
    pub about: String,
    pub output: OutputView,
    /// The speech cluster's typical utterance before filling, and its cluster id.
    pub template: String,
    pub cluster: Option<usize>,
    /// Proposed only: camera index (3), attribute index (15), has-information scalar.
    pub cameras: Vec<f32>,
    pub attributes: Vec<f32>,
    pub has_information: Option<f32>,
    /// Proposed only: its three strongest attribute indices, "price 0.97, …".
    pub addressed: String,
    /// `CAMERA_2:price` for each empty cell the copy step read.
    pub copied_empty: Vec<String>,
}

/// The simulator's own shopkeeper's answer: the ground truth of a simulated turn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct TruthView {
    /// Its action's words ("answers the question").
    pub action: String,
    pub output: OutputView,
}

/// The answers to one customer turn.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplyView {
    pub customer: CustomerView,
    pub answers: Vec<AnswerView>,
    pub truth: TruthView,
}

/// A customer action the page offers.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ActionChoice {
    pub code: String,
    pub label: String,
    pub speaks: bool,
}

/// Suggested customer utterances of one action (and question attribute).
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct SuggestionView {
    pub action: String,
    pub topic: Option<String>,
    pub utterances: Vec<String>,
}

/// Everything the page needs once: the models, the vocabulary, the starting databases.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ShopInfo {
    /// The trained systems, in answer order.
    pub systems: Vec<String>,
    pub fold: usize,
    pub models: String,
    pub trained_on: Vec<String>,
    /// The database the conversation starts with (the fold's test database when known).
    pub start: usize,
    /// The project's databases (the 11 of `fixtures/databases/`).
    pub databases: Vec<DbView>,
    /// The name of every camera the databases hold (33 in the project's).
    pub catalog: Vec<String>,
    pub actions: Vec<ActionChoice>,
    /// (column, label) of the 15 attributes.
    pub attributes: Vec<(String, String)>,
    pub suggestions: Vec<SuggestionView>,
}

/// Where there are no models to answer: how to make them.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub enum ShopStatus {
    Ready(Box<ShopInfo>),
    NoModels { hint: String },
}

/// One replayed turn: the answers as they were and as they are against the edited database.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct ReplayTurn {
    pub customer: CustomerView,
    pub before: Vec<AnswerView>,
    pub after: Vec<AnswerView>,
}
