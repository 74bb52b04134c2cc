//! The authors' decoder cell (`copynet.CopyNetWrapper4.__call__`) rolled out free-running:
//! one step attends over the facts with tanh scores, blends them, reads selectively from the
//! blend, advances the GRU on `[previous output scores; selective read]`, and adds the copy
//! scores over the blended value to the generate scores. Training ([`CoreqaBased::loss`])
//! and prediction ([`CoreqaBased::greedy`]) run the same steps; training only knows when each
//! turn's utterance ends. See `mod.rs` for the equations and what is cheaper here.

use candle_core::{D, Device, Result, Tensor};

use super::copy::copy_scores;
use super::facts::{EncodedFacts, FactIds};
use super::shared::SharedRhs;
use super::{CoreqaBased, GO};
use crate::nets::coreqa::greedy::{Generated, Source};
use crate::nets::coreqa::words::{UNK, Words};
use crate::nets::coreqa::{CoreqaBatch, DatabaseFacts, FACTS, Heads};
use crate::nets::gru::GruSteps;

/// A database's products with the fixed weights, taken once before the steps; the tables the
/// fact weights blend at every step are shared between the steps' products (`shared.rs`).
struct Database {
    ids: FactIds,
    /// `(45, 8H)`, the fact encodings.
    facts: SharedRhs,
    /// `(45, L · 2H)`: the value states, blended by the fact weights into the blend's states.
    states: SharedRhs,
    /// `(45, L · (D + 8H))`: `value_f W_c`, blended into the copy keys' pre-activations.
    copy: SharedRhs,
    /// `(45, V)`: `fact_f W_g` (the generate layer's `c_KB` part).
    generate: SharedRhs,
    /// `(1, 45)`: the fact part of every fact's score.
    score: Tensor,
    /// `(45 · L)`: the vocabulary column of every value position, `V` for padding.
    columns: Tensor,
}

/// The weights a step reads, joined and sliced once per batch (a `loss` or `greedy` call,
/// shared by every database's rollout in it): a slice taken inside the
/// step is a graph node per step, whose gradient candle pads to the whole weight (zeros,
/// then the slice) and adds up at every step.
struct StepWeights<'a> {
    gru: GruSteps<'a>,
    /// `(D, 1)`: the decoder state's part of every fact's score.
    score_state: Tensor,
    /// `(V, 3D)` and `(2H, 3D)`: the GRU's input weights for the previous output scores and
    /// for the selective read.
    input_scores: SharedRhs,
    input_read: SharedRhs,
    /// `(D, V)`: the generate layer's decoder-output part.
    generate: SharedRhs,
}

impl CoreqaBased {
    fn step_weights(&self) -> Result<StepWeights<'_>> {
        let (v, width, d) = (self.config.words, self.facts.fact_width(), self.width);
        let two_h = width / 4;
        let gru = self.decoder.steps()?;
        let (w_ih, _) = gru.input_weights();
        let (input_scores, input_read) =
            (w_ih.narrow(1, 0, v)?.t()?, w_ih.narrow(1, v, two_h)?.t()?);
        Ok(StepWeights {
            score_state: self.score.weight().narrow(1, width + d, d)?.t()?,
            input_scores: SharedRhs::new(&input_scores)?,
            input_read: SharedRhs::new(&input_read)?,
            generate: SharedRhs::new(&self.projection.narrow(0, 0, d)?)?,
            gru,
        })
    }
}

/// The decoder's state over the rows still decoding.
struct State {
    /// `(n, D)`, the GRU state.
    h: Tensor,
    /// `(n, V)`, the previous step's output scores (the next input).
    x: Tensor,
    /// `(n, 8H)`, `Σ` of the `c_KB` so far.
    history: Tensor,
    /// `(n, L)`, the previous step's copy score of every blended position.
    copy: Tensor,
    /// The arg-max of the previous step's output scores (`None` before the first step).
    last: Vec<Option<u32>>,
}

impl State {
    fn first(&self, n: usize) -> Result<State> {
        Ok(State {
            h: self.h.narrow(0, 0, n)?,
            x: self.x.narrow(0, 0, n)?,
            history: self.history.narrow(0, 0, n)?,
            copy: self.copy.narrow(0, 0, n)?,
            last: self.last[..n].to_vec(),
        })
    }
}

/// What a free-running rollout of teacher-known lengths gives.
pub struct FreeRun {
    pub heads: Heads,
    /// `Σ` over decoded rows of their steps' cross entropies, divided by the denominator.
    pub loss: Tensor,
    /// Per decoded row: whether every step's arg-max was the target word.
    pub right: Vec<bool>,
}

/// The arg-max of every row of `scores (n, V)`.
fn argmax(scores: &Tensor) -> Result<Vec<u32>> {
    scores.argmax(D::Minus1)?.to_vec1::<u32>()
}

impl CoreqaBased {
    /// A database's products and the start of its rows (`group`, positions in `batch.rows`):
    /// what both rollouts set up per database.
    fn begin(
        &self,
        batch: &CoreqaBatch<'_>,
        facts: &DatabaseFacts,
        group: &[usize],
        encoding: &Tensor,
        words: &Words,
    ) -> Result<(Database, State, Tensor)> {
        let device = encoding.device();
        let db = self.prepare(FactIds::new(facts, words, self.config.value_len), device)?;
        let at: Vec<u32> = group.iter().map(|&i| batch.rows[i] as u32).collect();
        let rows = encoding.index_select(&Tensor::from_vec(at, group.len(), device)?, 0)?;
        let (state, fixed) = self.start(&db, &rows, words)?;
        Ok((db, state, fixed))
    }

    fn prepare(&self, ids: FactIds, device: &Device) -> Result<Database> {
        let EncodedFacts { facts, value_states } = self.facts.encode(&ids, device)?;
        let (len, width) = (ids.value_len, self.facts.fact_width());
        let d = self.width;
        let states = value_states.reshape((FACTS, len * value_states.dim(2)?))?;
        let copy = value_states
            .reshape((FACTS * len, value_states.dim(2)?))?
            .matmul(&self.copy)?
            .reshape((FACTS, len * (d + width)))?;
        let generate = facts.matmul(&self.projection.narrow(0, d, width)?)?;
        let w = self.score.weight();
        let score = facts.matmul(&w.narrow(1, 0, width)?.t()?)?.t()?.contiguous()?;
        let v = self.config.words as u32;
        let columns: Vec<u32> = ids.values.iter().map(|c| c.unwrap_or(v)).collect();
        let columns = Tensor::from_vec(columns, FACTS * len, device)?;
        let (facts, states) = (SharedRhs::new(&facts)?, SharedRhs::new(&states)?);
        let (copy, generate) = (SharedRhs::new(&copy)?, SharedRhs::new(&generate)?);
        Ok(Database { ids, facts, states, copy, generate, score, columns })
    }

    /// The start state of rows with input encodings `encoding (n, D)`, and their fixed score
    /// part `(n, 45)`: the fact part plus the interaction part and the bias.
    fn start(&self, db: &Database, encoding: &Tensor, words: &Words) -> Result<(State, Tensor)> {
        let (n, d) = encoding.dims2()?;
        let device = encoding.device();
        let (v, width, len) = (self.config.words, self.facts.fact_width(), db.ids.value_len);
        let w = self.score.weight();
        let mut part = encoding.matmul(&w.narrow(1, width, d)?.t()?)?;
        if let Some(b) = self.score.bias() {
            part = part.broadcast_add(b)?;
        }
        let fixed = part.broadcast_add(&db.score)?;
        let go = words.id(GO).ok_or_else(|| candle_core::Error::Msg(format!("no {GO} word")))?;
        let mut x = vec![0f32; n * v];
        for r in 0..n {
            x[r * v + go as usize] = 1.0;
        }
        let dtype = encoding.dtype();
        let state = State {
            h: encoding.clone(),
            x: Tensor::from_vec(x, (n, v), device)?,
            history: Tensor::zeros((n, width), dtype, device)?,
            copy: Tensor::zeros((n, len), dtype, device)?,
            last: vec![None; n],
        };
        Ok((state, fixed))
    }

    /// One step of `CopyNetWrapper4` for the rows of `state`: the output scores `(n, V)` and
    /// the next state.
    fn step(
        &self,
        w: &StepWeights<'_>,
        db: &Database,
        fixed: &Tensor,
        state: &State,
    ) -> Result<(Tensor, State)> {
        let n = state.h.dim(0)?;
        let device = state.h.device();
        let (v, width, len, d) =
            (self.config.words, self.facts.fact_width(), db.ids.value_len, self.width);
        let two_h = self.facts.fact_width() / 4;
        // The fact weights: tanh(w · [fact; encoding; decoder state] + b).
        let a = fixed.broadcast_add(&state.h.matmul(&w.score_state)?)?.tanh()?;
        let kb = db.facts.product(&a)?;
        let history = (&state.history + &kb)?;
        let blend = db.states.product(&a)?.reshape((n, len, two_h))?;
        // The copy keys' pre-activations; their tanh lives inside the copy scores' op.
        let keys = db.copy.product(&a)?.reshape((n, len, d + width))?;
        // Selective read: the blend's weight on the word just said at each position, over V,
        // times that position's previous copy score.
        let mut said = vec![0f32; n * FACTS * len];
        for (r, last) in state.last.iter().enumerate() {
            let Some(last) = last else { continue };
            for (k, id) in db.ids.values.iter().enumerate() {
                if *id == Some(*last) {
                    said[r * FACTS * len + k] = 1.0;
                }
            }
        }
        let said = Tensor::from_vec(said, (n, FACTS, len), device)?;
        let holds = (said.broadcast_mul(&a.unsqueeze(2)?)?.sum(1)? / v as f64)?;
        let rou = (holds * &state.copy)?;
        let read = rou.unsqueeze(1)?.matmul(&blend)?.squeeze(1)?;
        // The GRU on [previous output scores; selective read].
        let (_, b_ih) = w.gru.input_weights();
        let gi = (w.input_scores.product(&state.x)? + w.input_read.product(&read)?)?
            .broadcast_add(b_ih)?;
        let h = w.gru.step_projected(&gi, &state.h)?;
        // Generate: [output; c_KB] W_g, the c_KB part through the database's product.
        let generate = (w.generate.product(&h)? + db.generate.product(&a)?)?;
        // Copy: every blended position's key against [output; history], into the vocabulary
        // by the blend's one-hots.
        let query = Tensor::cat(&[&h, &history], 1)?;
        let copy = copy_scores(&keys, &query)?;
        let spread = a.unsqueeze(2)?.broadcast_mul(&copy.unsqueeze(1)?)?;
        let spread = spread.reshape((n, FACTS * len))?;
        let copied = Tensor::zeros((n, v + 1), spread.dtype(), device)?
            .index_add(&db.columns, &spread, 1)?
            .narrow(1, 0, v)?;
        let out = (copied + generate)?;
        let last = argmax(&out)?.into_iter().map(Some).collect();
        let next = State { h, x: out.clone(), history, copy, last };
        Ok((out, next))
    }

    /// Rolls every decoded row out free-running for as many steps as its target (its tokens
    /// cut to `max_len − 1`, then the end token): the summed cross entropies over
    /// `denominator`, and which rows said their target exactly.
    pub fn loss(
        &self,
        batch: &CoreqaBatch<'_>,
        targets: &[Vec<String>],
        words: &Words,
        denominator: usize,
    ) -> Result<FreeRun> {
        if targets.len() != batch.rows.len() {
            candle_core::bail!("{} targets for {} decoded rows", targets.len(), batch.rows.len());
        }
        let (encoding, heads) = self.encode(batch.input)?;
        let device = encoding.device();
        let max_len = self.config.max_len.max(1);
        let ids: Vec<Vec<u32>> = targets
            .iter()
            .map(|t| {
                let said = t.len().min(max_len - 1);
                let mut ids: Vec<u32> = t[..said].iter().map(|w| words.id_or_unk(w)).collect();
                ids.push(Words::END);
                ids
            })
            .collect();
        let weights = self.step_weights()?;
        let mut total = Tensor::zeros((), encoding.dtype(), device)?;
        let mut right = vec![true; batch.rows.len()];
        for (slot, facts) in batch.databases.iter().enumerate() {
            let mut group: Vec<usize> =
                (0..batch.rows.len()).filter(|&i| batch.row_database[i] == slot).collect();
            if group.is_empty() {
                continue;
            }
            // Longest first: the rows still decoding at a step are a prefix.
            group.sort_by_key(|&i| std::cmp::Reverse(ids[i].len()));
            let (db, mut state, fixed) = self.begin(batch, facts, &group, &encoding, words)?;
            for t in 0..ids[group[0]].len() {
                let n = group.iter().take_while(|&&i| ids[i].len() > t).count();
                let current = state.first(n)?;
                let (out, next) = self.step(&weights, &db, &fixed.narrow(0, 0, n)?, &current)?;
                let y: Vec<u32> = group[..n].iter().map(|&i| ids[i][t]).collect();
                for (k, &i) in group[..n].iter().enumerate() {
                    right[i] &= next.last[k] == Some(y[k]);
                }
                let y = Tensor::from_vec(y, (n, 1), device)?;
                let nll = candle_nn::ops::log_softmax(&out, D::Minus1)?.gather(&y, 1)?;
                total = (total - nll.sum_all()?)?;
                state = next;
            }
        }
        let loss = (total / denominator.max(1) as f64)?;
        Ok(FreeRun { heads, loss, right })
    }

    /// Decodes every row of `batch` from `<go>` for `max_len` steps or until every row has
    /// said the end token; each row's words up to its first end token.
    pub fn greedy(
        &self,
        batch: &CoreqaBatch<'_>,
        words: &Words,
    ) -> Result<(Heads, Vec<Generated>)> {
        let (encoding, heads) = self.encode(batch.input)?;
        let weights = self.step_weights()?;
        let mut out: Vec<Option<Generated>> = vec![None; batch.rows.len()];
        for (slot, facts) in batch.databases.iter().enumerate() {
            let group: Vec<usize> =
                (0..batch.rows.len()).filter(|&i| batch.row_database[i] == slot).collect();
            if group.is_empty() {
                continue;
            }
            let (db, mut state, fixed) = self.begin(batch, facts, &group, &encoding, words)?;
            let mut said: Vec<Vec<u32>> = vec![Vec::new(); group.len()];
            let mut ended = vec![false; group.len()];
            for _ in 0..self.config.max_len.max(1) {
                let (_, next) = self.step(&weights, &db, &fixed, &state)?;
                for (k, last) in next.last.iter().enumerate() {
                    match last {
                        _ if ended[k] => {}
                        Some(Words::END) => ended[k] = true,
                        Some(id) => said[k].push(*id),
                        None => {}
                    }
                }
                state = next;
                if ended.iter().all(|&e| e) {
                    break;
                }
            }
            for (k, &i) in group.iter().enumerate() {
                let spoken: Vec<String> = said[k]
                    .iter()
                    .filter_map(|&id| words.word(id))
                    .filter(|w| *w != GO && *w != UNK)
                    .map(str::to_owned)
                    .collect();
                let sources = vec![Source::Vocabulary; spoken.len()];
                out[i] = Some(Generated { words: spoken, sources, ended: ended[k] });
            }
        }
        let generated = out
            .into_iter()
            .map(|g| g.ok_or_else(|| candle_core::Error::Msg("a row without a database".into())))
            .collect::<Result<Vec<_>>>()?;
        Ok((heads, generated))
    }
}
