//! The four action heads of §4.3.3: dense leaky-ReLU layers from the input encoding to the
//! shopkeeper's next location (6), spatial formation (4), state target (4) and speech cluster
//! (N, silence included). The speech head may read extra inputs after the encoding (the
//! proposed network's has-information scalar).

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::NetConfig;
use super::dense::{dense, dense_leaky};
use crate::text::{LOCATIONS, SPATIAL_FORMATIONS, STATE_TARGETS};

/// Weights under `location.*`, `formation.*`, `target.*` and `speech.*`.
#[derive(Clone, Debug)]
pub struct ActionHeads {
    location: Linear,
    formation: Linear,
    target: Linear,
    speech: Linear,
    slope: f64,
}

/// The heads' leaky-ReLU activations (the softmax inputs), one row per turn.
#[derive(Clone, Debug)]
pub struct HeadOutputs {
    pub location: Tensor,
    pub formation: Tensor,
    pub target: Tensor,
    pub speech: Tensor,
}

impl ActionHeads {
    /// `speech_extra`: inputs the speech head reads beyond the encoding.
    pub fn new(config: &NetConfig, speech_extra: usize, vb: VarBuilder) -> Result<ActionHeads> {
        let enc = config.encoding_dim();
        Ok(ActionHeads {
            location: dense(enc, LOCATIONS, vb.pp("location"))?,
            formation: dense(enc, SPATIAL_FORMATIONS, vb.pp("formation"))?,
            target: dense(enc, STATE_TARGETS, vb.pp("target"))?,
            speech: dense(enc + speech_extra, config.speech_classes, vb.pp("speech"))?,
            slope: config.leaky_slope,
        })
    }

    /// `speech_input` is the encoding, or the encoding with the extra inputs after it.
    pub fn forward(&self, encoding: &Tensor, speech_input: &Tensor) -> Result<HeadOutputs> {
        Ok(HeadOutputs {
            location: dense_leaky(&self.location, encoding, self.slope)?,
            formation: dense_leaky(&self.formation, encoding, self.slope)?,
            target: dense_leaky(&self.target, encoding, self.slope)?,
            speech: dense_leaky(&self.speech, speech_input, self.slope)?,
        })
    }
}
