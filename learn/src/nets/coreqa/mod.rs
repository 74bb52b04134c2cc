//! COREQA, the paper's generation-based comparison system (§5.1; He et al., "Generating
//! Natural Answers by Incorporating Copying and Retrieving Mechanisms in Sequence-to-Sequence
//! Learning", ACL 2017): it says the shopkeeper utterance word by word, each word either
//! *generated* from the output vocabulary or *retrieved* from a database fact, and predicts the
//! location, spatial formation and state target with heads like the other systems'.
//!
//! How it follows He et al. and §5.1:
//! - The question encoder is replaced by the §4.3.1 input encoder (§5.1: "uses the input
//!   encoder"): one causal pass per interaction, every turn's encoding at once.
//! - Only the retrieve mode is kept beside generation (§5.1: "only uses the retrieve score");
//!   there is no copy mode from the input.
//! - Facts are (camera, attribute, value) triples, 45 per database, each part a token
//!   sequence encoded by a bidirectional GRU of 100 units per direction (`facts.rs`,
//!   `bigru.rs`); a fact's encoding is [camera; attribute; value] final states.
//! - Generate and retrieve scores share one softmax and a word's probability sums over every
//!   entry that says it (He et al., eq. 4; `joint.rs`). The retrieve score is He et al.'s
//!   bilinear form with the key from "a single dense layer of size 100" (§5.1) over
//!   [token state; fact encoding; interaction encoding], dotted with the decoder state
//!   (`retrieve.rs`).
//! - The decoder is a GRU of 100 units; its input at each step is the previous word's
//!   embedding, the *selective read* (He et al., §3.3) of the candidates that said it, and the
//!   interaction encoding. Teacher forcing in training, greedy decoding with an end token at
//!   prediction, at most 83 words (§5.1's output length); the vocabulary is every token of the
//!   training shopkeeper utterances (the paper: 1,702 words).
//! - The facts come from the database given at prediction time, so a retrieved word is that
//!   database's value even when it was never seen in training.
//!
//! Where it departs (decisions where neither paper says):
//! - He et al. retrieve a fact's object as one word; values here have several tokens
//!   ("$ 350", "24.1 megapixels"), so every value token is a candidate with its own key
//!   (its BiGRU state is part of the key's input), and multi-token values are said one token
//!   at a time.
//! - The selective read weights the candidates that said the previous word uniformly, where
//!   He et al. weight them by their retrieve probability at that step. This keeps teacher
//!   forcing one fused GRU pass over all steps (the weights depend only on the words), which
//!   is what makes training affordable on two CPU cores; greedy decoding uses the same rule.
//! - The decoder starts from a zero state and reads the interaction encoding at every step
//!   (He et al. attend over the question's states; our "question" is one encoding per turn).
//! - The word loss is the per-turn sum of the words' negative log-likelihoods (no class
//!   weights; those of §5.2 belong to the speech-cluster and attribute heads COREQA lacks).
//! - The authors' own variant (`../shared/original/README.md`: 45 facts, 1,702 words, 83
//!   steps) decoded all 83 steps and cut at the first end token; we stop at it.
//!
//! How a training batch stays cheap on two CPU cores (none of it changes the model; results
//! move only by floating-point order):
//! - Teacher forcing runs the decoder packed (PyTorch's `PackedSequence` order: step 0 of
//!   every utterance, then step 1 of those still going, …; `layout.rs`, `nets::fused`), so no
//!   padded step is stored, computed or given a gradient. The fact BiGRU runs packed too, and
//!   projects only the real value tokens (3.6 on average, 12 at most).
//! - Each distinct database of a batch (shard) is encoded once, whatever its turns, and each
//!   distinct value of those databases once (databases share many cells). The retrieve
//!   layer's candidate share is summed from its parts — token state, camera, attribute, value —
//!   each distinct part projected once (`retrieve.rs`), not the 800-wide concatenation per
//!   candidate.
//! - The retrieve keys, rows × candidates × hidden, would be the batch's largest tensor; in
//!   teacher forcing they never become one: one fused op keys each row in a cache-sized
//!   scratch block and scores its positions, forward and backward (`keyed.rs`); the
//!   joint loss gathers the few allowed entries per position instead of masking a dense copy
//!   of the scores, and on the CPU is one op each way with the generate layer inside it, so
//!   the positions × vocabulary scores are never a graph node (`joint.rs`).

pub mod bigru;
pub mod context;
pub mod facts;
pub mod greedy;
pub mod joint;
pub mod keyed;
pub mod layout;
pub mod model;
pub mod retrieve;
pub mod scores;
pub mod words;

use serde::{Deserialize, Serialize};

pub use facts::{DatabaseFacts, FACTS};
pub use greedy::{Generated, Source};
pub use joint::{JointLoss, joint_nll};
pub use model::{Coreqa, CoreqaBatch, Heads, Teacher};
pub use words::Words;

/// COREQA's shape beyond the encoder's `NetConfig` (the decoder and the retrieve keys have
/// the encoder's hidden width).
#[derive(Clone, Copy, Debug, PartialEq, Eq, Serialize, Deserialize)]
pub struct CoreqaConfig {
    /// Output vocabulary size, specials included.
    pub words: usize,
    /// Word embedding width.
    pub embedding: usize,
    /// Units per direction of the fact BiGRU.
    pub fact_hidden: usize,
    /// Most words said per turn, the end token included in training.
    pub max_len: usize,
    /// Tokens per fact value, the end token included: the authors' COREQA's fixed `dbValLen`
    /// (`nets::coreqa_based`); 0 for the retrieve model, which reads values of any length.
    #[serde(default)]
    pub value_len: usize,
}

impl CoreqaConfig {
    /// §5.1's sizes for a vocabulary: embeddings and fact BiGRU of 100, 83 steps.
    pub fn paper(words: usize) -> CoreqaConfig {
        CoreqaConfig { words, embedding: 100, fact_hidden: 100, max_len: 83, value_len: 0 }
    }
}
