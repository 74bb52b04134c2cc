//! Greedy decoding at prediction time: from the end token, each step takes the arg-max of the
//! joint distribution over the vocabulary and the candidates of the database given now, says
//! that word (a candidate says its token of the current database), and feeds it back with its
//! selective read, until the end token or `max_len` words. All rows of a batch step together:
//! one decoder step, one generate product and one retrieve product per step.

use candle_core::{D, Result, Tensor};

use super::facts::DatabaseFacts;
use super::model::{Coreqa, CoreqaBatch, Heads, Read, selective_read};
use super::retrieve::keys;
use super::scores::retrieve_scores;
use super::words::Words;
use crate::nets::affine::linear;

/// Where a generated word came from.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum Source {
    /// The generate mode, a vocabulary word.
    Vocabulary,
    /// The retrieve mode: fact `fact` (see `facts::cell_of`), token `position` of its value.
    Fact { fact: usize, position: usize },
}

/// One decoded row's words.
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct Generated {
    pub words: Vec<String>,
    pub sources: Vec<Source>,
    /// Whether the end token was reached (otherwise `max_len` words were said).
    pub ended: bool,
}

impl Coreqa {
    /// Decodes every row of `batch` greedily; returns the heads (all input rows) and the
    /// words of each decoded row.
    pub fn greedy(
        &self,
        batch: &CoreqaBatch<'_>,
        words: &Words,
    ) -> Result<(Heads, Vec<Generated>)> {
        let (encoding, heads) = self.encode(batch.input)?;
        let rows = batch.rows.len();
        if rows == 0 {
            return Ok((heads, Vec::new()));
        }
        let ctx = self.context(batch, &encoding, words)?;
        let device = encoding.device();
        let (v, c) = (words.len(), ctx.width);
        let one_step = vec![1; rows];
        let keys = keys(&ctx.parts, &ctx.key_encoding, c, &batch.row_database)?;
        let mut h = Tensor::zeros((rows, self.decoder.hidden()), encoding.dtype(), device)?;
        let decoder = self.decoder.steps()?;
        let (w_ih, _) = decoder.input_weights();
        let mut prev = vec![Words::END; rows];
        let mut reads: Vec<Read> = Vec::new();
        let mut out: Vec<Generated> =
            (0..rows).map(|_| Generated { words: vec![], sources: vec![], ended: false }).collect();
        for _ in 0..self.config.max_len {
            let gi = (self.decoder_input(w_ih, &prev, &reads, &ctx)? + &ctx.encoding_input)?;
            h = decoder.step_projected(&gi, &h)?;
            let generate = linear(&self.generate, &h)?;
            let retrieve = retrieve_scores(&h, &keys, &one_step, &ctx.counts)?;
            let joint = Tensor::cat(&[generate, retrieve], 1)?;
            let best = joint.argmax(D::Minus1)?.to_vec1::<u32>()?;
            reads.clear();
            let mut open = false;
            for (i, &b) in best.iter().enumerate() {
                let g = &mut out[i];
                if g.ended || g.words.len() >= self.config.max_len {
                    continue;
                }
                let slot = batch.row_database[i];
                let facts: &DatabaseFacts = batch.databases[slot];
                let (word, source) = if (b as usize) < v {
                    if b == Words::END {
                        g.ended = true;
                        continue;
                    }
                    (words.word(b).unwrap_or(super::words::UNK).to_owned(), Source::Vocabulary)
                } else {
                    let cand = b as usize - v;
                    let (fact, position) = facts.candidates[cand];
                    (facts.candidate_token(cand).to_owned(), Source::Fact { fact, position })
                };
                prev[i] = words.id_or_unk(&word);
                selective_read(facts, &word, i as u32, slot * c, &mut reads);
                g.words.push(word);
                g.sources.push(source);
                open = true;
            }
            if !open {
                break;
            }
        }
        Ok((heads, out))
    }
}
