//! The proposed network (§4.3, Fig. 4): the context encoder, camera (3) and attribute (15)
//! sigmoid index heads that address the database (§4.3.2), the has-information scalar
//! Σᵢ Σⱼ cᵢ aⱼ Hᵢⱼ over the database given at run time, fed into the speech head beside the
//! encoding, and the four action heads.

use candle_core::{D, Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::affine::linear;
use super::dense::dense;
use super::encoder::Encoder;
use super::heads::ActionHeads;
use super::input::InputBatch;
use super::{Addressing, HasInformation, NetConfig, Outputs};
use crate::shop::{ATTRIBUTES, CAMERAS};

/// Weights under `encoder.*`, `camera_index.*`, `attribute_index.*` and the heads' names.
#[derive(Clone, Debug)]
pub struct Proposed {
    encoder: Encoder,
    camera_index: Linear,
    attribute_index: Linear,
    heads: ActionHeads,
    has_information: HasInformation,
}

impl Proposed {
    pub fn new(config: &NetConfig, vb: VarBuilder) -> Result<Proposed> {
        let enc = config.encoding_dim();
        Ok(Proposed {
            encoder: Encoder::new(config, vb.pp("encoder"))?,
            camera_index: dense(enc, CAMERAS, vb.pp("camera_index"))?,
            attribute_index: dense(enc, ATTRIBUTES, vb.pp("attribute_index"))?,
            heads: ActionHeads::new(config, 1, vb)?,
            has_information: config.has_information,
        })
    }

    pub fn forward(&self, batch: &InputBatch) -> Result<Outputs> {
        let encoding = self.encoder.forward(batch)?;
        let camera_logits = linear(&self.camera_index, &encoding)?;
        let attribute_logits = linear(&self.attribute_index, &encoding)?;
        let cameras = match self.has_information {
            HasInformation::Equation1 => candle_nn::ops::sigmoid(&camera_logits)?,
            // The paper run's sum: every camera's row counts fully.
            HasInformation::Unweighted => camera_logits.ones_like()?,
        };
        let has_information = has_information(
            &cameras,
            &candle_nn::ops::sigmoid(&attribute_logits)?,
            &batch.has_rows,
        )?;
        let speech_input = Tensor::cat(&[&encoding, &has_information], 1)?;
        let heads = self.heads.forward(&encoding, &speech_input)?;
        Ok(Outputs {
            location: heads.location,
            formation: heads.formation,
            target: heads.target,
            speech: heads.speech,
            addressing: Some(Addressing { camera_logits, attribute_logits, has_information }),
        })
    }
}

/// Equation (1): Σᵢ Σⱼ cᵢ aⱼ Hᵢⱼ for every row, `(rows, 1)`, from the camera indices
/// `(rows, 3)`, the attribute indices `(rows, 15)` and each row's `H` `(rows, 3, 15)`.
pub fn has_information(cameras: &Tensor, attributes: &Tensor, has: &Tensor) -> Result<Tensor> {
    let outer = cameras.unsqueeze(2)?.broadcast_mul(&attributes.unsqueeze(1)?)?;
    (outer * has)?.sum(D::Minus1)?.sum_keepdim(D::Minus1)
}
