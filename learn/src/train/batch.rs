//! Batches of interactions for training and evaluation: the networks' padded input and the
//! targets, masks and per-row loss weights of the same rows (`b * steps + t`). Padding rows
//! have mask 0 and every weight 0, so they add nothing to a loss or an accuracy.

use candle_core::{Device, Result, Tensor};

use super::coreqa::{CoreqaData, CoreqaTargets};
use super::examples::SequenceExample;
use super::weights::ClassWeights;
use crate::nets::InputBatch;
use crate::nets::input::Sequence;
use crate::shop::{ATTRIBUTES, CAMERAS};

/// The targets of a batch.
#[derive(Clone, Debug)]
pub struct TargetBatch {
    pub speech: Tensor,
    pub location: Tensor,
    pub formation: Tensor,
    pub target: Tensor,
    /// 1 for real turns, `(rows,)`.
    pub mask: Tensor,
    /// Class weight of the target speech class on real turns, `(rows,)`.
    pub speech_weight: Tensor,
    /// 1 on real turns whose speech class is not junk: the rows speech accuracy counts.
    pub speech_counted: Tensor,
    pub cameras: Tensor,
    /// 1 on real turns that mention a camera, `(rows, 1)`.
    pub camera_weight: Tensor,
    pub attributes: Tensor,
    /// Per-attribute weights on real turns that mention an attribute, `(rows, 15)`.
    pub attribute_weight: Tensor,
    /// Number of real turns.
    pub real: usize,
    /// What the loss terms divide by: the real turns of the whole batch, of which this may be
    /// a shard.
    pub denominator: usize,
}

/// A batch ready for a forward pass and a loss.
#[derive(Clone, Debug)]
pub struct Batch {
    pub input: InputBatch,
    pub targets: TargetBatch,
    /// COREQA's utterance tokens and facts (`train::coreqa`); `None` for the other systems.
    pub coreqa: Option<CoreqaTargets>,
}

impl Batch {
    /// A batch (or shard) of `sequences` with COREQA's part when `coreqa` is given.
    pub fn build(
        sequences: &[&SequenceExample],
        batch_turns: usize,
        weights: &ClassWeights,
        coreqa: Option<&CoreqaData<'_>>,
        input_dim: usize,
        device: &Device,
    ) -> Result<Batch> {
        let mut batch = Batch::shard(sequences, batch_turns, weights, input_dim, device)?;
        if let Some(data) = coreqa {
            batch.coreqa = Some(CoreqaTargets::new(sequences, batch.input.steps, data));
        }
        Ok(batch)
    }

    pub fn new(
        sequences: &[&SequenceExample],
        weights: &ClassWeights,
        input_dim: usize,
        device: &Device,
    ) -> Result<Batch> {
        let turns = sequences.iter().map(|s| s.counted()).sum();
        Batch::shard(sequences, turns, weights, input_dim, device)
    }

    /// A shard of a batch of `batch_turns` real turns in all: its loss is that share of the
    /// batch's loss, so the shards' gradients add up to the batch's.
    pub fn shard(
        sequences: &[&SequenceExample],
        batch_turns: usize,
        weights: &ClassWeights,
        input_dim: usize,
        device: &Device,
    ) -> Result<Batch> {
        let inputs: Vec<Vec<&[u32]>> = sequences.iter().map(|s| s.input_slices()).collect();
        let views: Vec<Sequence<'_>> = sequences
            .iter()
            .zip(&inputs)
            .map(|(s, turns)| Sequence { turns, has: &s.has })
            .collect();
        let input = InputBatch::new(&views, input_dim, device)?;
        let rows = input.rows();
        let steps = input.steps;
        let mut speech = vec![0u32; rows];
        let mut location = vec![0u32; rows];
        let mut formation = vec![0u32; rows];
        let mut target = vec![0u32; rows];
        let mut mask = vec![0f32; rows];
        let mut speech_weight = vec![0f32; rows];
        let mut speech_counted = vec![0f32; rows];
        let mut cameras = vec![0f32; rows * CAMERAS];
        let mut camera_weight = vec![0f32; rows];
        let mut attributes = vec![0f32; rows * ATTRIBUTES];
        let mut attribute_weight = vec![0f32; rows * ATTRIBUTES];
        let mut real = 0;
        for (b, sequence) in sequences.iter().enumerate() {
            for (t, turn) in sequence.turns.iter().enumerate().skip(sequence.counted_from) {
                let r = b * steps + t;
                let y = &turn.target;
                real += 1;
                speech[r] = y.speech;
                location[r] = y.location;
                formation[r] = y.formation;
                target[r] = y.target;
                mask[r] = 1.0;
                let w = weights.speech.get(y.speech as usize).copied().unwrap_or(1.0);
                speech_weight[r] = w;
                speech_counted[r] = f32::from(w > 0.0);
                if y.cameras.iter().any(|&c| c) {
                    camera_weight[r] = 1.0;
                    for (c, &on) in y.cameras.iter().enumerate() {
                        cameras[r * CAMERAS + c] = f32::from(on);
                    }
                }
                if y.attributes.iter().any(|&a| a) {
                    for (a, &on) in y.attributes.iter().enumerate() {
                        attributes[r * ATTRIBUTES + a] = f32::from(on);
                        attribute_weight[r * ATTRIBUTES + a] =
                            weights.attributes[usize::from(on)][a];
                    }
                }
            }
        }
        let ids = |v: Vec<u32>| Tensor::from_vec(v, rows, device);
        let floats = |v: Vec<f32>| Tensor::from_vec(v, rows, device);
        let targets = TargetBatch {
            speech: ids(speech)?,
            location: ids(location)?,
            formation: ids(formation)?,
            target: ids(target)?,
            mask: floats(mask)?,
            speech_weight: floats(speech_weight)?,
            speech_counted: floats(speech_counted)?,
            cameras: Tensor::from_vec(cameras, (rows, CAMERAS), device)?,
            camera_weight: Tensor::from_vec(camera_weight, (rows, 1), device)?,
            attributes: Tensor::from_vec(attributes, (rows, ATTRIBUTES), device)?,
            attribute_weight: Tensor::from_vec(attribute_weight, (rows, ATTRIBUTES), device)?,
            real,
            denominator: batch_turns,
        };
        Ok(Batch { input, targets, coreqa: None })
    }
}
