//! The database facts as the authors' COREQA reads them (`datapreprocessing2_dbl.py`, "format
//! 2 - as in the COREQA paper"): each of a database's 45 cells as three sequences of token ids
//! over the model's one vocabulary — the camera (`camera_1`, then the end token), the
//! attribute (`optical_zoom`, end) and the value (its string-search tokens, end) — padded with
//! *nothing* (the authors pad with `-1`, which `tf.one_hot` turns into a zero vector) — and the
//! encoder that reads them: bidirectional GRUs straight on the one-hot tokens (no embedding),
//! one layer for the camera and for the attribute, two stacked layers for the value. The GRUs
//! run over the padding too (the authors call `stack_bidirectional_dynamic_rnn` without
//! sequence lengths), so the backward direction starts in the padding.

use candle_core::{Device, Result, Tensor};
use candle_nn::VarBuilder;

use crate::nets::coreqa::DatabaseFacts;
use crate::nets::coreqa::FACTS;
use crate::nets::coreqa::facts::cell_of;
use crate::nets::coreqa::words::Words;
use crate::nets::gru::{Gru, GruCell, gru};
use crate::shop::Attribute;

/// Tokens of a fact's camera and attribute parts, the end token included (`maxCamLen`,
/// `maxAttrLen`).
pub const PART_LEN: usize = 2;

/// A camera as one token, as the authors tokenise `CAMERA_1` (`_` is kept).
pub fn camera_token(camera: usize) -> String {
    format!("camera_{}", camera + 1)
}

/// An attribute as one token: its column name, lower case.
pub fn attribute_token(attribute: Attribute) -> String {
    attribute.column().to_lowercase()
}

/// One database's facts as token ids, time-major within a part: `values[f * len + p]` is
/// token `p` of fact `f`'s value, `None` for padding.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct FactIds {
    pub cameras: Vec<Option<u32>>,
    pub attributes: Vec<Option<u32>>,
    pub values: Vec<Option<u32>>,
    /// Tokens per value, the end token included (`dbValLen`).
    pub value_len: usize,
}

impl FactIds {
    /// The ids of `facts` in `words`; a value longer than `value_len − 1` tokens is cut (a
    /// live edit can make one), a token outside the vocabulary is [`Words::UNK`].
    pub fn new(facts: &DatabaseFacts, words: &Words, value_len: usize) -> FactIds {
        let end = Some(Words::END);
        let part = |token: String| [Some(words.id_or_unk(&token)), end];
        let mut out = FactIds {
            cameras: Vec::with_capacity(FACTS * PART_LEN),
            attributes: Vec::with_capacity(FACTS * PART_LEN),
            values: Vec::with_capacity(FACTS * value_len),
            value_len,
        };
        for (f, value) in facts.values.iter().enumerate() {
            let cell = cell_of(f);
            out.cameras.extend(part(camera_token(cell.camera)));
            out.attributes.extend(part(attribute_token(cell.attribute)));
            let said = value.len().min(value_len.saturating_sub(1));
            out.values.extend(value[..said].iter().map(|t| Some(words.id_or_unk(t))));
            out.values.push(end);
            out.values.extend(std::iter::repeat_n(None, value_len - said - 1));
        }
        out
    }
}

/// One bidirectional GRU layer on one-hot tokens or on the layer below.
#[derive(Clone, Debug)]
struct BiLayer {
    forward: Gru,
    backward: Gru,
}

impl BiLayer {
    fn new(in_dim: usize, hidden: usize, cell: GruCell, vb: VarBuilder) -> Result<BiLayer> {
        Ok(BiLayer {
            forward: gru(in_dim, hidden, 0, cell, vb.pp("forward"))?,
            backward: gru(in_dim, hidden, 0, cell, vb.pp("backward"))?,
        })
    }
}

/// Both directions' states at every position, time-major `(len, sequences, H)`, the backward
/// one back in reading order (its final state is at position 0).
struct BiStates {
    forward: Tensor,
    backward: Tensor,
}

impl BiStates {
    fn finals(&self) -> Result<(Tensor, Tensor)> {
        let len = self.forward.dim(0)?;
        Ok((self.forward.get(len - 1)?, self.backward.get(0)?))
    }

    fn joined(&self) -> Result<Tensor> {
        Tensor::cat(&[&self.forward, &self.backward], 2)
    }
}

/// `W_ih x + b_ih` of one-hot `ids` (time-major over `len`), a padding id projecting to the
/// bias alone.
fn one_hot_projection(layer: &Gru, ids: &[Option<u32>], device: &Device) -> Result<Tensor> {
    let (w, b) = layer.input_weights()?;
    let at: Vec<u32> = ids.iter().map(|i| i.unwrap_or(0)).collect();
    let real: Vec<f32> = ids.iter().map(|i| f32::from(u8::from(i.is_some()))).collect();
    let n = ids.len();
    let rows = w.t()?.contiguous()?.index_select(&Tensor::from_vec(at, n, device)?, 0)?;
    rows.broadcast_mul(&Tensor::from_vec(real, (n, 1), device)?)?.broadcast_add(b)
}

/// `xs` (time-major) in reverse time order.
fn reversed(xs: &Tensor) -> Result<Tensor> {
    let len = xs.dim(0)?;
    let order: Vec<u32> = (0..len as u32).rev().collect();
    xs.index_select(&Tensor::from_vec(order, len, xs.device())?, 0)
}

impl BiLayer {
    /// Over one-hot ids, `(len × sequences)` time-major.
    fn one_hot(&self, ids: &[Option<u32>], len: usize, device: &Device) -> Result<BiStates> {
        let sequences = ids.len() / len;
        let h3 = 3 * self.forward.hidden();
        let lengths = vec![len; sequences];
        // Position-major ids → time-major rows.
        let time_major: Vec<Option<u32>> =
            (0..len).flat_map(|t| (0..sequences).map(move |s| ids[s * len + t])).collect();
        let gi = one_hot_projection(&self.forward, &time_major, device)?
            .reshape((len, sequences, h3))?;
        let forward = self.forward.recur_time_major(&gi, &lengths)?;
        let gi = one_hot_projection(&self.backward, &time_major, device)?
            .reshape((len, sequences, h3))?;
        let backward = reversed(&self.backward.recur_time_major(&reversed(&gi)?, &lengths)?)?;
        Ok(BiStates { forward, backward })
    }

    /// Over the states of the layer below, `(len, sequences, in)`.
    fn dense(&self, xs: &Tensor) -> Result<BiStates> {
        let lengths = vec![xs.dim(0)?; xs.dim(1)?];
        let forward = self.forward.forward_time_major(xs, &lengths)?;
        let backward =
            reversed(&self.backward.forward_time_major(&reversed(xs)?.contiguous()?, &lengths)?)?;
        Ok(BiStates { forward, backward })
    }
}

/// A database's facts encoded: what the decoder attends over and copies from.
pub struct EncodedFacts {
    /// `(45, 8H)`: [camera fw, bw; attribute fw, bw; value fw₁, fw₂, bw₁, bw₂] final states —
    /// the authors' `db_fact_encodings`.
    pub facts: Tensor,
    /// `(45, len, 2H)`: the value's top-layer states at every position (`db_val_seq_encodings`).
    pub value_states: Tensor,
}

/// Weights under `camera.*`, `attribute.*`, `value.first.*`, `value.second.*`.
#[derive(Clone, Debug)]
pub struct FactEncoder {
    camera: BiLayer,
    attribute: BiLayer,
    value_first: BiLayer,
    value_second: BiLayer,
    hidden: usize,
}

impl FactEncoder {
    pub fn new(words: usize, hidden: usize, cell: GruCell, vb: VarBuilder) -> Result<FactEncoder> {
        Ok(FactEncoder {
            camera: BiLayer::new(words, hidden, cell, vb.pp("camera"))?,
            attribute: BiLayer::new(words, hidden, cell, vb.pp("attribute"))?,
            value_first: BiLayer::new(words, hidden, cell, vb.pp("value.first"))?,
            value_second: BiLayer::new(2 * hidden, hidden, cell, vb.pp("value.second"))?,
            hidden,
        })
    }

    /// The width of a fact's encoding, `8H`.
    pub fn fact_width(&self) -> usize {
        8 * self.hidden
    }

    pub fn encode(&self, ids: &FactIds, device: &Device) -> Result<EncodedFacts> {
        let (cf, cb) = self.camera.one_hot(&ids.cameras, PART_LEN, device)?.finals()?;
        let (af, ab) = self.attribute.one_hot(&ids.attributes, PART_LEN, device)?.finals()?;
        let first = self.value_first.one_hot(&ids.values, ids.value_len, device)?;
        let second = self.value_second.dense(&first.joined()?)?;
        let (f1, b1) = first.finals()?;
        let (f2, b2) = second.finals()?;
        let facts = Tensor::cat(&[&cf, &cb, &af, &ab, &f1, &f2, &b1, &b2], 1)?;
        let value_states = second.joined()?.transpose(0, 1)?.contiguous()?;
        Ok(EncodedFacts { facts, value_states })
    }
}
