//! The baseline network (§5.1): the proposed network without the camera and attribute index
//! layers and without the has-information scalar: the encoder and the four action heads. It is
//! trained on its own speech clustering without attribute symbols, and it never sees a database.

use candle_core::Result;
use candle_nn::VarBuilder;

use super::encoder::Encoder;
use super::heads::ActionHeads;
use super::input::InputBatch;
use super::{NetConfig, Outputs};

/// Weights under `encoder.*` and the heads' names.
#[derive(Clone, Debug)]
pub struct Baseline {
    encoder: Encoder,
    heads: ActionHeads,
}

impl Baseline {
    pub fn new(config: &NetConfig, vb: VarBuilder) -> Result<Baseline> {
        Ok(Baseline {
            encoder: Encoder::new(config, vb.pp("encoder"))?,
            heads: ActionHeads::new(config, 0, vb)?,
        })
    }

    /// The outputs; `batch.has_rows` is ignored.
    pub fn forward(&self, batch: &InputBatch) -> Result<Outputs> {
        let encoding = self.encoder.forward(batch)?;
        let heads = self.heads.forward(&encoding, &encoding)?;
        Ok(Outputs {
            location: heads.location,
            formation: heads.formation,
            target: heads.target,
            speech: heads.speech,
            addressing: None,
        })
    }
}
