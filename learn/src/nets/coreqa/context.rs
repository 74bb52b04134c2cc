//! The decoder's per-row context, built once per batch before any step: the facts of the
//! batch's databases through the BiGRU (the fixed camera and attribute parts once, each
//! distinct value once), the retrieve keys' shares — per candidate slot and per decoded row —
//! that `keyed.rs` (teacher forcing) or `retrieve::keys` (greedy decoding) turn into keys, the
//! candidates' token states for the selective read, and the decoder input's encoding share.

use std::collections::HashMap;

use candle_core::{Result, Tensor};

use super::facts::{FACTS, attribute_tokens, camera_tokens};
use super::model::{Coreqa, CoreqaBatch};
use super::retrieve::Part;
use super::words::Words;
use crate::shop::{ATTRIBUTES, Attribute, CAMERAS};

/// The per-row context of the decoder.
pub(super) struct Context {
    /// The decoder input's encoding share, `W_ih,enc e + b_ih`, `(rows, 3H)`: the same at
    /// every step.
    pub encoding_input: Tensor,
    /// The retrieve keys' candidate share, `(databases × C, H)`, database slot-major.
    pub parts: Tensor,
    /// The retrieve keys' encoding share of each decoded row, `(rows, H)`, bias included: a
    /// row's keys are `tanh(parts[its slot] + key_encoding[row])` (`retrieve::keys`).
    pub key_encoding: Tensor,
    /// Token states of the candidates, database slot-major, `(databases × C, 2F)`, for the
    /// selective read.
    pub token_states: Tensor,
    /// Candidates per database slot (the widest database's count, at least 1).
    pub width: usize,
    /// Each decoded row's own candidates (the first of its `width` columns).
    pub counts: Vec<usize>,
}

impl Coreqa {
    /// Encodes the batch's facts and builds each decoded row's keys, values and mask.
    pub(super) fn context(
        &self,
        batch: &CoreqaBatch<'_>,
        encoding: &Tensor,
        words: &Words,
    ) -> Result<Context> {
        let device = encoding.device();
        let ids =
            |tokens: &[String]| -> Vec<u32> { tokens.iter().map(|t| words.id_or_unk(t)).collect() };
        let select = |t: &Tensor, idx: Vec<u32>| -> Result<Tensor> {
            let n = idx.len();
            t.index_select(&Tensor::from_vec(idx, n, device)?, 0)
        };
        // Camera and attribute parts: the same for every database.
        let mut fixed: Vec<Vec<u32>> = (0..CAMERAS).map(|c| ids(&camera_tokens(c))).collect();
        fixed.extend(Attribute::ALL.iter().map(|&a| ids(&attribute_tokens(a))));
        let fixed = self.facts.encode(&fixed, &self.embedding)?.sequences;
        // Values: each distinct token sequence of the batch's databases once (databases share
        // many cells); `value_of[slot · FACTS + k]` is fact k's.
        let (mut distinct, mut seen) = (Vec::new(), HashMap::new());
        let value_of: Vec<usize> = batch
            .databases
            .iter()
            .flat_map(|d| d.values.iter())
            .map(|v| {
                *seen.entry(ids(v)).or_insert_with_key(|key| {
                    distinct.push(key.clone());
                    distinct.len() - 1
                })
            })
            .collect();
        let mut value_start = Vec::with_capacity(distinct.len());
        distinct.iter().fold(0, |at, v: &Vec<u32>| {
            value_start.push(at);
            at + v.len()
        });
        let encoded = self.facts.encode(&distinct, &self.embedding)?;
        // The keys' fact share, `(databases × FACTS, H)`: the projections of the 3 cameras, 15
        // attributes and distinct values, each once, gathered per fact.
        let fact_rows = value_of.len();
        let camera_of = (0..fact_rows).map(|k| ((k % FACTS) / ATTRIBUTES) as u32).collect();
        let attribute_of = (0..fact_rows).map(|k| ((k % FACTS) % ATTRIBUTES) as u32).collect();
        let retrieve = &self.retrieve;
        let cameras = retrieve.part(Part::Camera, &fixed.narrow(0, 0, CAMERAS)?)?;
        let attributes = retrieve.part(Part::Attribute, &fixed.narrow(0, CAMERAS, ATTRIBUTES)?)?;
        let values = retrieve.part(Part::Value, &encoded.sequences)?;
        let value_of_fact = value_of.iter().map(|&u| u as u32).collect();
        let fact_part = ((select(&values, value_of_fact)? + select(&cameras, camera_of)?)?
            + select(&attributes, attribute_of)?)?;
        // Candidate slots: database-major, `width` each; padding points at a zero token row.
        let width = batch.databases.iter().map(|d| d.candidates.len()).max().unwrap_or(0).max(1);
        let zero_token = encoded.tokens.dim(0)? as u32;
        let (mut token_at, mut fact_at) = (Vec::new(), Vec::new());
        for (slot, facts) in batch.databases.iter().enumerate() {
            for c in 0..width {
                match facts.candidates.get(c) {
                    Some(&(k, position)) => {
                        let fact = slot * FACTS + k;
                        token_at.push((value_start[value_of[fact]] + position) as u32);
                        fact_at.push(fact as u32);
                    }
                    None => {
                        token_at.push(zero_token);
                        fact_at.push(0);
                    }
                }
            }
        }
        let token_dim = self.facts.dim();
        let tokens = Tensor::cat(
            &[encoded.tokens, Tensor::zeros((1, token_dim), encoding.dtype(), device)?],
            0,
        )?;
        let token_states = select(&tokens, token_at)?;
        let parts = (retrieve.part(Part::Token, &token_states)? + select(&fact_part, fact_at)?)?;
        // Per decoded row.
        let row_encoding = select(encoding, batch.rows.iter().map(|&r| r as u32).collect())?;
        let key_encoding = retrieve.encoding_part(&row_encoding)?;
        let (w_ih, b_ih) = self.decoder.input_weights()?;
        let e_cols = self.config.embedding + token_dim;
        let w_enc = w_ih.narrow(1, e_cols, w_ih.dim(1)? - e_cols)?;
        let encoding_input = row_encoding.matmul(&w_enc.t()?)?.broadcast_add(b_ih)?;
        let counts =
            batch.row_database.iter().map(|&s| batch.databases[s].candidates.len()).collect();
        Ok(Context { encoding_input, parts, key_encoding, token_states, width, counts })
    }
}
