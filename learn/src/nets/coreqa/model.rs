//! The COREQA network: the §4.3.1 input encoder, the fact encoder, the retrieve keys, the
//! decoder GRU with its generate layer over the output vocabulary, and the location,
//! formation and target heads. [`Coreqa::teacher`] scores every step of the target
//! utterances at once (teacher forcing) from the per-batch context of `context.rs`;
//! `greedy.rs` decodes step by step.

use candle_core::{Result, Tensor};
use candle_nn::{Linear, VarBuilder};

use super::CoreqaConfig;
use super::bigru::BiGru;
use super::context::Context;
use super::facts::DatabaseFacts;
use super::joint::{JointLoss, allowed_index, joint_nll};
use super::keyed::{KeyedRows, keyed_scores};
use super::layout::{Packing, lay_out};
use super::retrieve::Retrieve;
use super::words::Words;
use crate::nets::NetConfig;
use crate::nets::affine::linear;
use crate::nets::dense::dense;
use crate::nets::encoder::Encoder;
use crate::nets::gru::{Gru, gru};
use crate::nets::heads::{Movement, MovementHeads};
use crate::nets::init::he_normal;
use crate::nets::input::InputBatch;

/// A score no candidate reaches: what padded candidates get.
pub const MASKED: f32 = -1e9;

/// Weights under `encoder.*`, `words.weight` (the embedding), `facts.{forward,backward}.*`,
/// `retrieve.*`, `decoder.*_l0`, `generate.*`, `location.*`, `formation.*`, `target.*`.
#[derive(Clone, Debug)]
pub struct Coreqa {
    pub(super) encoder: Encoder,
    pub(super) embedding: Tensor,
    pub(super) facts: BiGru,
    pub(super) retrieve: Retrieve,
    pub(super) decoder: Gru,
    pub(super) generate: Linear,
    movement: MovementHeads,
    pub(super) config: CoreqaConfig,
}

/// What a batch decodes: the rows of `input` to decode, each with its database.
pub struct CoreqaBatch<'a> {
    pub input: &'a InputBatch,
    /// The distinct databases of the batch.
    pub databases: Vec<&'a DatabaseFacts>,
    /// Rows of `input` to decode (its real turns, usually).
    pub rows: Vec<usize>,
    /// `databases[row_database[i]]` is the database of `rows[i]`.
    pub row_database: Vec<usize>,
}

/// The movement heads' leaky-ReLU activations for every input row.
pub type Heads = Movement;

/// One entry of a selective read: decoder input `position` reads candidate slot `slot` with
/// `weight`.
pub(super) struct Read {
    pub position: u32,
    pub slot: u32,
    pub weight: f32,
}

/// Teacher-forced scores of every target step.
pub struct Teacher {
    pub heads: Heads,
    /// `(positions, H)`: the decoder state at every target step of every decoded row, row by
    /// row; the generate scores are the generate layer on them ([`Teacher::generate`]).
    pub states: Tensor,
    generate: Linear,
    /// `(positions, C)`: retrieve scores of the same positions ([`MASKED`] past a row's own
    /// candidates). A position's joint scores are `[generate; retrieve]`.
    pub retrieve: Tensor,
    /// `(positions, K)`: the entries of the joint scores that say the target word, each
    /// position's list padded to the longest (see `joint::allowed_index`).
    pub allowed_index: Tensor,
    /// `(positions, K)`: 0 for a listed entry, [`MASKED`] for padding.
    pub allowed_pad: Tensor,
    /// The allowed entries of each position (for accuracy).
    pub allowed_lists: Vec<Vec<u32>>,
    /// Target steps of each decoded row.
    pub steps: Vec<usize>,
}

impl Coreqa {
    pub fn new(net: &NetConfig, config: &CoreqaConfig, vb: VarBuilder) -> Result<Coreqa> {
        let enc = net.encoding_dim();
        let h = net.hidden;
        let f = config.fact_hidden;
        let facts = BiGru::new(config.embedding, f, net.gru, vb.pp("facts"))?;
        Ok(Coreqa {
            encoder: Encoder::new(net, vb.pp("encoder"))?,
            embedding: vb.get_with_hints(
                (config.words, config.embedding),
                "words.weight",
                he_normal(config.embedding),
            )?,
            facts,
            retrieve: Retrieve::new(2 * f, enc, h, vb.pp("retrieve"))?,
            decoder: gru(config.embedding + 2 * f + enc, h, 0, net.gru, vb.pp("decoder"))?,
            generate: dense(h, config.words, vb.pp("generate"))?,
            movement: MovementHeads::new(enc, net.leaky_slope, &vb)?,
            config: *config,
        })
    }

    pub fn config(&self) -> &CoreqaConfig {
        &self.config
    }

    /// The input encoding of every row and the heads on it.
    pub(super) fn encode(&self, input: &InputBatch) -> Result<(Tensor, Heads)> {
        let encoding = self.encoder.forward(input)?;
        let heads = self.movement.forward(&encoding)?;
        Ok((encoding, heads))
    }

    /// Teacher forcing: `targets[i]` are the utterance tokens of decoded row i (the end token
    /// is added; longer utterances are cut to `max_len − 1` tokens).
    pub fn teacher(
        &self,
        batch: &CoreqaBatch<'_>,
        targets: &[Vec<String>],
        words: &Words,
    ) -> Result<Teacher> {
        if targets.len() != batch.rows.len() {
            candle_core::bail!("{} targets for {} decoded rows", targets.len(), batch.rows.len());
        }
        let (encoding, heads) = self.encode(batch.input)?;
        let ctx = self.context(batch, &encoding, words)?;
        let device = encoding.device();
        let max_len = self.config.max_len.max(1);
        let steps: Vec<usize> = targets.iter().map(|t| t.len().min(max_len - 1) + 1).collect();
        let c = ctx.width;
        // The recurrence runs packed, the rows longest first (`layout.rs`): its steps hold only
        // the rows still running.
        let packing = Packing::longest_first(&steps);
        let mut input_ids = Vec::new();
        let mut reads = Vec::new();
        let mut allowed_lists = Vec::new();
        for (i, target) in targets.iter().enumerate() {
            let slot = batch.row_database[i];
            let facts = batch.databases[slot];
            let word = |t: usize| -> &str {
                if t + 1 < steps[i] { &target[t] } else { super::words::END }
            };
            for t in 0..steps[i] {
                let p = allowed_lists.len() as u32;
                if t == 0 {
                    input_ids.push(Words::END);
                } else {
                    let prev = word(t - 1);
                    input_ids.push(words.id_or_unk(prev));
                    selective_read(facts, prev, p, slot * c, &mut reads);
                }
                allowed_lists.push(allowed(facts, words, word(t)));
            }
        }
        let n = allowed_lists.len();
        let (allowed_index, allowed_pad) = allowed_index(&allowed_lists, MASKED, device)?;
        let gi = self.decoder_input(&self.decoder.input_weights()?.0, &input_ids, &reads, &ctx)?;
        let gi = lay_out(&gi, &ctx.encoding_input, &packing)?;
        let states = self.decoder.recur_packed(&gi, &packing.sorted_steps())?;
        // Back to row by row, the order of the scores, targets and `KeyedRows`.
        let at = Tensor::from_vec(packing.at, n, device)?;
        let packed = states.index_select(&at, 0)?;
        let rows = KeyedRows {
            steps: steps.clone(),
            counts: ctx.counts.clone(),
            row_slot: batch.row_database.clone(),
            width: c,
        };
        let retrieve = keyed_scores(&packed, &ctx.parts, &ctx.key_encoding, &rows)?;
        Ok(Teacher {
            heads,
            states: packed,
            generate: self.generate.clone(),
            retrieve,
            allowed_index,
            allowed_pad,
            allowed_lists,
            steps,
        })
    }
}

impl Teacher {
    /// The generate scores, `(positions, words)`.
    pub fn generate(&self) -> Result<Tensor> {
        linear(&self.generate, &self.states)
    }

    /// The joint scores `[generate; retrieve]`, `(positions, words + C)`.
    pub fn scores(&self) -> Result<Tensor> {
        Tensor::cat(&[&self.generate()?, &self.retrieve], 1)
    }

    /// The word loss over every target position, summed and divided by `n`
    /// ([`joint_nll`]; the generate layer runs inside it on the CPU), with each position's
    /// arg-max entry of the joint scores.
    pub fn word_loss(&self, n: usize) -> Result<JointLoss> {
        let (states, index, pad) = (&self.states, &self.allowed_index, &self.allowed_pad);
        let ones = Tensor::ones(states.dim(0)?, states.dtype(), states.device())?;
        joint_nll(states, &self.generate, &self.retrieve, index, pad, &ones, n)
    }
}

impl Coreqa {
    /// The decoder input's word and selective-read share, `(inputs, 3H)` (no bias): the
    /// embeddings of `ids` and, per input, the weighted token states of its `reads` (sparse:
    /// only inputs after a word some candidate says have any). Both are projected once per
    /// distinct word and per distinct read — the same word after the same database reads the
    /// same candidates — and gathered per input: a batch's inputs repeat both many times.
    pub(super) fn decoder_input(
        &self,
        w_ih: &Tensor,
        ids: &[u32],
        reads: &[Read],
        ctx: &Context,
    ) -> Result<Tensor> {
        let device = ctx.token_states.device();
        let e = self.config.embedding;
        let token_dim = self.facts.dim();
        let index = |at: Vec<u32>| -> Result<Tensor> {
            let n = at.len();
            Tensor::from_vec(at, n, device)
        };
        let (distinct, word_of) = distinct_keys(ids.iter().map(|&id| vec![id]));
        let distinct = distinct.into_iter().map(|key| key[0]).collect();
        let words = self.embedding.index_select(&index(distinct)?, 0)?;
        let words = words.matmul(&w_ih.narrow(1, 0, e)?.t()?)?;
        let mut gi = words.index_select(&index(word_of)?, 0)?;
        if !reads.is_empty() {
            // Each reading position's (slot, weight) list, in order of position.
            let mut positions: Vec<u32> = Vec::new();
            let mut lists: Vec<Vec<(u32, u32)>> = Vec::new();
            for r in reads {
                if positions.last() != Some(&r.position) {
                    positions.push(r.position);
                    lists.push(Vec::new());
                }
                lists.last_mut().expect("pushed above").push((r.slot, r.weight.to_bits()));
            }
            let (distinct, read_of) = distinct_keys(lists.into_iter());
            let (mut slots, mut weights, mut group) = (Vec::new(), Vec::new(), Vec::new());
            for (g, list) in distinct.iter().enumerate() {
                for &(slot, weight) in list {
                    slots.push(slot);
                    weights.push(f32::from_bits(weight));
                    group.push(g as u32);
                }
            }
            let m = weights.len();
            let w = Tensor::from_vec(weights, (m, 1), device)?;
            let states = ctx.token_states.index_select(&index(slots)?, 0)?.broadcast_mul(&w)?;
            let dtype = states.dtype();
            let read = Tensor::zeros((distinct.len(), token_dim), dtype, device)?
                .index_add(&index(group)?, &states, 0)?
                .matmul(&w_ih.narrow(1, e, token_dim)?.t()?)?;
            let read = read.index_select(&index(read_of)?, 0)?;
            gi = gi.index_add(&index(positions)?, &read, 0)?;
        }
        Ok(gi)
    }
}

/// The distinct keys in order of first appearance, and each key's place among them.
fn distinct_keys<K: Eq + std::hash::Hash + Clone>(
    keys: impl Iterator<Item = K>,
) -> (Vec<K>, Vec<u32>) {
    let (mut distinct, mut seen) = (Vec::new(), std::collections::HashMap::new());
    let of = keys
        .map(|key| {
            *seen.entry(key).or_insert_with_key(|key| {
                distinct.push(key.clone());
                distinct.len() as u32 - 1
            })
        })
        .collect();
    (distinct, of)
}

/// The selective read of decoder input `position`, whose previous word was `prev`: the
/// candidates that say it, uniformly weighted (none when no candidate says it). `offset` is
/// the row's database slot times the candidate width.
pub(super) fn selective_read(
    facts: &DatabaseFacts,
    prev: &str,
    position: u32,
    offset: usize,
    out: &mut Vec<Read>,
) {
    let hits: Vec<usize> = facts.candidates_of(prev).collect();
    for &h in &hits {
        out.push(Read { position, slot: (offset + h) as u32, weight: 1.0 / hits.len() as f32 });
    }
}

/// The entries of the joint distribution that say `word`: its vocabulary entry, every
/// candidate saying it (offset by the vocabulary size); the unknown word when there is none.
pub(super) fn allowed(facts: &DatabaseFacts, words: &Words, word: &str) -> Vec<u32> {
    let v = words.len() as u32;
    let mut out: Vec<u32> = words.id(word).into_iter().collect();
    out.extend(facts.candidates_of(word).map(|c| v + c as u32));
    if out.is_empty() {
        out.push(Words::UNK);
    }
    out
}

#[cfg(test)]
mod tests {

    use candle_core::Device;
    use candle_nn::Module;

    use super::super::facts::{attribute_tokens, camera_tokens};
    use super::*;
    use crate::nets::SeededInit;
    use crate::nets::input::Sequence;
    use crate::shop::{ATTRIBUTES, Attribute, CAMERAS};

    use crate::shop::first_camera_database as database;

    fn strings(words: &[&str]) -> Vec<String> {
        words.iter().map(|w| w.to_string()).collect()
    }

    /// The keys built from the parts' shares (each distinct camera, attribute and value
    /// projected once, values shared between databases encoded once) are §5.1's dense tanh
    /// layer over the whole [token state; camera; attribute; value; interaction encoding].
    #[test]
    fn keys_are_the_dense_layer_over_the_whole_candidate() {
        let device = Device::Cpu;
        let net = NetConfig { hidden: 8, ..NetConfig::paper(10, 1) };
        let words = Words::build(["it costs $350 .", "alpha one"]);
        let config = CoreqaConfig {
            words: words.len(),
            embedding: 6,
            fact_hidden: 5,
            max_len: 83,
            value_len: 0,
        };
        let model = Coreqa::new(&net, &config, SeededInit::new(3).var_builder(&device)).unwrap();
        let price = Attribute::Price.index();
        // b shares a's price cell, so that value is encoded once for both.
        let a = DatabaseFacts::new(&database(&[(price, "$350"), (1, "Alpha One")]));
        let b = DatabaseFacts::new(&database(&[(price, "$350")]));
        let has = vec![[1.0; ATTRIBUTES]; CAMERAS];
        let turns: Vec<&[u32]> = vec![&[0, 3], &[1]];
        let input = InputBatch::new(&[Sequence { turns: &turns, has: &has }], 10, &device).unwrap();
        let batch = CoreqaBatch {
            input: &input,
            databases: vec![&a, &b],
            rows: vec![0, 1],
            row_database: vec![0, 1],
        };
        let (encoding, _) = model.encode(&input).unwrap();
        let ctx = model.context(&batch, &encoding, &words).unwrap();
        let keys = super::super::retrieve::keys(&ctx.parts, &ctx.key_encoding, ctx.width, &[0, 1]);
        let keys = keys.unwrap().to_vec3::<f32>().unwrap();
        let ids = |t: &[String]| -> Vec<u32> { t.iter().map(|w| words.id_or_unk(w)).collect() };
        let layer = model.retrieve.layer();
        let encoding = encoding.to_vec2::<f32>().unwrap();
        for (row, facts) in [(0, &a), (1, &b)] {
            for (c, &(k, position)) in facts.candidates.iter().enumerate() {
                let cell = super::super::facts::cell_of(k);
                let parts = [
                    ids(&camera_tokens(cell.camera)),
                    ids(&attribute_tokens(cell.attribute)),
                    ids(&facts.values[k]),
                ];
                let encoded = model.facts.encode(&parts, &model.embedding).unwrap();
                let token = encoded.tokens.get(parts[0].len() + parts[1].len() + position);
                let token = token.unwrap();
                let whole = Tensor::cat(
                    &[
                        token,
                        encoded.sequences.flatten_all().unwrap(),
                        Tensor::new(encoding[row].as_slice(), &device).unwrap(),
                    ],
                    0,
                )
                .unwrap();
                let expected = layer.forward(&whole.unsqueeze(0).unwrap()).unwrap().tanh();
                let expected = expected.unwrap().flatten_all().unwrap().to_vec1::<f32>().unwrap();
                for (x, y) in keys[row][c].iter().zip(&expected) {
                    assert!((x - y).abs() < 1e-5, "row {row} candidate {c}: {x} vs {y}");
                }
            }
        }
    }

    /// Shapes, the candidate mask of a database with fewer candidates, the allowed entries of
    /// vocabulary, fact-only and unknown words, and that a step's scores never see later
    /// target words (teacher forcing is causal).
    #[test]
    fn teacher_shapes_masks_and_causality() {
        let device = Device::Cpu;
        let net = NetConfig { hidden: 8, ..NetConfig::paper(10, 1) };
        let words = Words::build(["it costs $350 .", "hello there"]);
        let config = CoreqaConfig {
            words: words.len(),
            embedding: 6,
            fact_hidden: 5,
            max_len: 83,
            value_len: 0,
        };
        let init = SeededInit::new(1);
        let model = Coreqa::new(&net, &config, init.var_builder(&device)).unwrap();
        let price = Attribute::Price.index();
        let a = DatabaseFacts::new(&database(&[(price, "$350"), (1, "Alpha One")]));
        let b = DatabaseFacts::new(&database(&[(price, "$99")]));
        // The three camera_ID values plus the cells: a has 3 + 2 + 2 candidates, b 3 + 2.
        assert_eq!((a.candidates.len(), b.candidates.len()), (7, 5));
        let has = vec![[1.0; ATTRIBUTES]; CAMERAS];
        let (first, second): (Vec<&[u32]>, Vec<&[u32]>) =
            (vec![&[0, 3], &[1], &[2, 9]], vec![&[4]]);
        let sequences =
            [Sequence { turns: &first, has: &has }, Sequence { turns: &second, has: &has }];
        let input = InputBatch::new(&sequences, 10, &device).unwrap();
        let batch = CoreqaBatch {
            input: &input,
            databases: vec![&a, &b],
            rows: vec![0, 1, 2, 3],
            row_database: vec![0, 0, 0, 1],
        };
        let mut targets = vec![
            strings(&["it", "costs", "$", "350", "."]),
            vec![],
            strings(&["hello", "zorki"]),
            strings(&["$", "99"]),
        ];
        let teacher = model.teacher(&batch, &targets, &words).unwrap();
        let (v, width) = (words.len(), 7);
        assert_eq!(teacher.steps, [6, 1, 3, 3]);
        assert_eq!(teacher.scores().unwrap().dims(), [13, v + width]);
        assert_eq!(teacher.allowed_index.dims(), [13, 2]);
        assert_eq!(teacher.heads.location.dims(), [6, 6], "every input row, padding included");
        let scores = teacher.scores().unwrap().to_vec2::<f32>().unwrap();
        let best = teacher.word_loss(1).unwrap().best;
        for (p, row) in scores.iter().enumerate() {
            let top = row.iter().copied().fold(f32::NEG_INFINITY, f32::max);
            assert_eq!(row[best[p] as usize], top, "position {p}: the joint arg-max");
        }
        let index = teacher.allowed_index.to_vec2::<u32>().unwrap();
        let pad = teacher.allowed_pad.to_vec2::<f32>().unwrap();
        for (p, (row, pad)) in index.iter().zip(&pad).enumerate() {
            let listed: Vec<u32> =
                row.iter().zip(pad).filter(|(_, m)| **m == 0.0).map(|(&i, _)| i).collect();
            assert_eq!(listed, teacher.allowed_lists[p], "position {p}");
            assert!(!listed.is_empty());
        }
        // "350" is a vocabulary word and candidate 4 of a (after the three camera ids and "$").
        let id = |w: &str| words.id(w).unwrap();
        assert_eq!(teacher.allowed_lists[3], [id("350"), (v + 4) as u32]);
        assert_eq!(teacher.allowed_lists[5], [Words::END], "the end token closes each row");
        assert_eq!(teacher.allowed_lists[8], [Words::UNK], "zorki is neither word nor fact");
        // Row 3 reads database b: "99" only from its fact; b's missing candidates masked.
        assert_eq!(teacher.allowed_lists[11], [(v + 2) as u32]);
        for (p, row) in scores.iter().enumerate().skip(10) {
            assert!(row[v + 5..].iter().all(|&x| x <= MASKED / 2.0), "position {p}");
            assert!(row[..v + 5].iter().all(|&x| x.abs() < 1e3));
        }
        assert!(scores[0][v..].iter().all(|&x| x.abs() < 1e3), "a has all 7");
        // Changing row 0's last word changes only the step after it.
        targets[0][4] = "there".to_owned();
        let changed =
            model.teacher(&batch, &targets, &words).unwrap().scores().unwrap().to_vec2::<f32>();
        let changed = changed.unwrap();
        for p in 0..13 {
            let same = scores[p].iter().zip(&changed[p]).all(|(x, y)| (x - y).abs() < 1e-6);
            assert_eq!(same, p != 5, "position {p}");
        }
        // Padding to the batch's longest utterance and widest database, and running the
        // recurrence longest row first, change nothing: each row scores as it does alone.
        let (offsets, _) = teacher.steps.iter().fold((vec![], 0), |(mut o, at), &s| {
            o.push(at);
            (o, at + s)
        });
        for i in 0..4 {
            let databases = vec![batch.databases[batch.row_database[i]]];
            let own = v + databases[0].candidates.len();
            let alone = CoreqaBatch {
                input: &input,
                databases,
                rows: vec![batch.rows[i]],
                row_database: vec![0],
            };
            let single = model.teacher(&alone, &targets[i..=i], &words).unwrap();
            let single = single.scores().unwrap().to_vec2::<f32>().unwrap();
            assert_eq!(single.len(), teacher.steps[i]);
            for (t, row) in single.iter().enumerate() {
                let batched = &changed[offsets[i] + t];
                let close = row[..own].iter().zip(batched).all(|(x, y)| (x - y).abs() < 1e-4);
                assert!(close, "row {i} step {t}");
            }
        }
        // Greedy decoding: one output per decoded row, never beyond max_len words.
        let short = CoreqaConfig { max_len: 3, ..config };
        let model = Coreqa { config: short, ..model };
        let (heads, generated) = model.greedy(&batch, &words).unwrap();
        assert_eq!(heads.target.dims(), [6, 4]);
        assert_eq!(generated.len(), 4);
        for g in &generated {
            assert!(g.words.len() <= 3 && g.words.len() == g.sources.len());
            assert!(g.ended || g.words.len() == 3);
        }
    }
}
