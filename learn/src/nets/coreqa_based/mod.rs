//! COREQA as the authors built it for the paper (`learning4.py`'s `CoreqaBased` with its
//! decoder cell `copynet.CopyNetWrapper4`, `MalcolmDoering/DatabaseLearning` at c296750): the
//! system behind the paper's 37 / 3 / 70. It differs from He et al.'s retrieve model that
//! `nets::coreqa` implements (the `coreqa-retrieve` extension) in ways that matter:
//!
//! - **No teacher forcing.** The decoder is rolled out free-running in training too
//!   (`teacher_forcing_prob` is fixed at 0): each step's input is the previous step's *raw
//!   output scores* over the whole vocabulary (not a word, not a softmax), and the gradient
//!   flows back through them.
//! - **One vocabulary for everything** — the shopkeeper utterances' tokens, every database
//!   value's, the attribute names and camera ids, `<go>` and the end token — and the facts are
//!   one-hot token sequences through bidirectional GRUs (`facts.rs`).
//! - **Database addressing by tanh scores, not a softmax.** At every step each of the 45 facts
//!   gets `a_f = tanh(w · [fact; interaction encoding; decoder state] + b)`; the facts are
//!   summed with these weights into `c_KB` (fed to the generate layer, and accumulated over the
//!   steps into a history), into one *blended value*: its token states and its token one-hots,
//!   `Σ_f a_f · value_f`.
//! - **Copying from the blended value** ("only the retrieve score", §5.1): position `l` of it
//!   scores `tanh(states_l W_c) · [decoder output; c_KB history]`, and a word's copy score is
//!   the sum over the positions, weighted by how much of that word the blend holds there.
//!   Copy and generate scores are *added* into one vector of logits (no shared softmax over
//!   modes); the selective read of the next step reads the blended positions that hold the
//!   word just said, weighted by their copy scores and divided by the vocabulary size (the
//!   authors' `reduce_mean` over the one-hot axis).
//! - The decoder GRU starts from the interaction encoding (`clone(cell_state=input_encoding)`)
//!   and reads `[previous output scores; selective read]`. The loss is the softmax cross
//!   entropy of every step's logits against the target word (end token included), summed over
//!   the steps and averaged over the turns, plus the location, formation and target heads'.
//!   Adam at 1e-4 with gradients clipped to ±1 (`Settings` gives COREQA that rate).
//!
//! Where ours must differ, or is free to be cheaper without changing a number:
//! - The decoder is as wide as the input encoding (the authors' is, since they sum the GRU
//!   layers): 100 under `--encoding sum`, 200 under our concatenation.
//! - Our GRUs have PyTorch's gate equations and zero biases unless the run says
//!   `--gru tensorflow` (`nets::gru`: TensorFlow's `GRUCell`, which resets the state before
//!   its product and starts the gate biases at 1; part of `--protocol authors`).
//! - A step's loss needs only the turns whose utterance is still going, and a turn's later
//!   outputs never reach its earlier ones, so training stops each turn at its end token
//!   (the authors ran all 83 steps and masked the rest: the same loss and gradients).
//! - The blends are linear in the fact weights, so the products with fixed matrices are taken
//!   once per database before the steps (`Σ_f a_f (value_f W_c)` for `(Σ_f a_f value_f) W_c`,
//!   `Σ_f a_f (fact_f W_g)` for `c_KB W_g`), and copy scores are added into the vocabulary by
//!   index instead of through the blend's dense one-hot tensor.
//! - Rows are decoded per database of the batch (each database's facts encoded once).
//! - The copy keys' tanh and their product with the query are one op on the CPU
//!   (`copy.rs`: the keys' pre-activations are a tensor, the keys are not); the decoder
//!   GRU's weights are joined (`Gru::steps`) and sliced once per batch, not per step; the
//!   products with a weight or table every step reads take that side's gradient a block of
//!   rows at a time, not a buffer per step (`shared.rs`).
//! - Predicted tokens are detokenised up to the first end token; `<go>` and `<unk>`, which
//!   no shopkeeper says, are left out of the text.

pub mod copy;
pub mod decode;
pub mod facts;
pub mod shared;
#[cfg(test)]
mod tests;

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::NetConfig;
use super::coreqa::CoreqaConfig;
use super::dense::dense;
use super::encoder::Encoder;
use super::gru::{Gru, gru};
use super::heads::MovementHeads;
use super::init::{glorot_normal, he_normal};
pub use facts::{EncodedFacts, FactEncoder, FactIds};

/// The first decoder input, a vocabulary entry of its own (never a target).
pub const GO: &str = "<go>";

/// Weights under `encoder.*`, `facts.*`, `score.*` (`DBFactScoreLayer`), `copy.weight`
/// (`CopyWeight`), `decoder.*_l0`, `projection.weight` (`OutputProjection`), `location.*`,
/// `formation.*`, `target.*`.
#[derive(Clone, Debug)]
pub struct CoreqaBased {
    encoder: Encoder,
    facts: FactEncoder,
    score: Linear,
    copy: Tensor,
    decoder: Gru,
    projection: Tensor,
    movement: MovementHeads,
    config: CoreqaConfig,
    /// The decoder's width: the input encoding's.
    width: usize,
}

impl CoreqaBased {
    /// `config.fact_hidden` units per direction in the fact GRUs; `config.value_len` tokens
    /// per value; `config.words` the one vocabulary (with [`GO`] in it).
    pub fn new(net: &NetConfig, config: &CoreqaConfig, vb: VarBuilder) -> Result<CoreqaBased> {
        if config.value_len < 1 {
            candle_core::bail!("the authors' coreqa needs its value length (\"value_len\")");
        }
        let (v, d, h) = (config.words, net.encoding_dim(), config.fact_hidden);
        let facts = FactEncoder::new(v, h, net.gru, vb.pp("facts"))?;
        let f = facts.fact_width();
        Ok(CoreqaBased {
            encoder: Encoder::new(net, vb.pp("encoder"))?,
            score: dense(f + 2 * d, 1, vb.pp("score"))?,
            copy: vb.get_with_hints((2 * h, d + f), "copy.weight", he_normal(2 * h))?,
            decoder: gru(v + 2 * h, d, 0, net.gru, vb.pp("decoder"))?,
            projection: vb.get_with_hints(
                (d + f, v),
                "projection.weight",
                glorot_normal(d + f, v),
            )?,
            movement: MovementHeads::new(d, net.leaky_slope, &vb)?,
            facts,
            config: *config,
            width: d,
        })
    }

    pub fn config(&self) -> &CoreqaConfig {
        &self.config
    }

    /// The input encoding of every row and the heads on it.
    fn encode(&self, input: &super::input::InputBatch) -> Result<(Tensor, super::coreqa::Heads)> {
        let encoding = self.encoder.forward(input)?;
        let heads = self.movement.forward(&encoding)?;
        Ok((encoding, heads))
    }
}
