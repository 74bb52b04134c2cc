//! The four action heads of §4.3.3: dense leaky-ReLU layers from the input encoding to the
//! shopkeeper's next location (6), spatial formation (4), state target (4) and speech cluster
//! (N, silence included). The speech head may read extra inputs after the encoding (the
//! proposed network's has-information scalar).

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::NetConfig;
use super::dense::{dense, dense_leaky};
use crate::text::{LOCATIONS, SPATIAL_FORMATIONS, STATE_TARGETS};

/// Weights under `location.*`, `formation.*` and `target.*`: the three heads every system puts
/// on its input encoding (both COREQAs have only these; the speech is their decoder's).
#[derive(Clone, Debug)]
pub struct MovementHeads {
    location: Linear,
    formation: Linear,
    target: Linear,
    slope: f64,
}

/// The movement heads' leaky-ReLU activations (the softmax inputs), one row per input row.
#[derive(Clone, Debug)]
pub struct Movement {
    pub location: Tensor,
    pub formation: Tensor,
    pub target: Tensor,
}

impl MovementHeads {
    /// Heads from an encoding `width` wide, leaky ReLU with `slope`.
    pub fn new(width: usize, slope: f64, vb: &VarBuilder) -> Result<MovementHeads> {
        Ok(MovementHeads {
            location: dense(width, LOCATIONS, vb.pp("location"))?,
            formation: dense(width, SPATIAL_FORMATIONS, vb.pp("formation"))?,
            target: dense(width, STATE_TARGETS, vb.pp("target"))?,
            slope,
        })
    }

    pub fn forward(&self, encoding: &Tensor) -> Result<Movement> {
        Ok(Movement {
            location: dense_leaky(&self.location, encoding, self.slope)?,
            formation: dense_leaky(&self.formation, encoding, self.slope)?,
            target: dense_leaky(&self.target, encoding, self.slope)?,
        })
    }
}

/// Weights under `location.*`, `formation.*`, `target.*` and `speech.*`.
#[derive(Clone, Debug)]
pub struct ActionHeads {
    movement: MovementHeads,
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
            movement: MovementHeads::new(enc, config.leaky_slope, &vb)?,
            speech: dense(enc + speech_extra, config.speech_classes, vb.pp("speech"))?,
            slope: config.leaky_slope,
        })
    }

    /// `speech_input` is the encoding, or the encoding with the extra inputs after it.
    pub fn forward(&self, encoding: &Tensor, speech_input: &Tensor) -> Result<HeadOutputs> {
        let Movement { location, formation, target } = self.movement.forward(encoding)?;
        Ok(HeadOutputs {
            location,
            formation,
            target,
            speech: dense_leaky(&self.speech, speech_input, self.slope)?,
        })
    }
}
