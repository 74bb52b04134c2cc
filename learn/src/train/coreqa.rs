//! The COREQAs in the training loop: what a batch carries beyond the other systems' (each real
//! turn's utterance tokens and the facts of its database), and the loss — the word loss as
//! the speech term (per turn: the retrieve extension's joint generate/retrieve loss, teacher
//! forced; the authors' network's cross entropies of its free-running steps) beside the same
//! location, formation and target terms — and hits, where a turn's speech counts as right when
//! every target word is the arg-max (teacher forced for the extension: greedy decoding each
//! epoch would cost more than the epoch).

use std::sync::Arc;

use candle_core::{D, Result, Tensor};

use super::batch::Batch;
use super::examples::SequenceExample;
use super::loss::{Hits, Loss, LossTerms, weighted_cross_entropy};
use crate::nets::CoreqaBased;
use crate::nets::coreqa::{Coreqa, CoreqaBatch, CoreqaConfig, DatabaseFacts, JointLoss, Words};

/// What COREQA's training needs beside the examples.
#[derive(Clone)]
pub struct CoreqaData<'a> {
    pub config: CoreqaConfig,
    pub words: Arc<Words>,
    /// The facts of every database of the dataset, by position.
    pub facts: &'a [DatabaseFacts],
}

/// A batch's COREQA part.
#[derive(Clone, Debug)]
pub struct CoreqaTargets {
    pub words: Arc<Words>,
    /// The distinct databases of the batch.
    pub databases: Vec<DatabaseFacts>,
    /// The real rows of the batch's input, each with its database slot and utterance tokens.
    pub rows: Vec<usize>,
    pub row_database: Vec<usize>,
    pub targets: Vec<Vec<String>>,
}

impl CoreqaTargets {
    /// The COREQA part of a batch of `sequences` padded to `steps` turns.
    pub fn new(sequences: &[&SequenceExample], steps: usize, data: &CoreqaData<'_>) -> Self {
        let mut positions: Vec<usize> = Vec::new();
        let mut out = CoreqaTargets {
            words: data.words.clone(),
            databases: Vec::new(),
            rows: Vec::new(),
            row_database: Vec::new(),
            targets: Vec::new(),
        };
        for (b, s) in sequences.iter().enumerate() {
            let slot = match positions.iter().position(|&p| p == s.database) {
                Some(slot) => slot,
                None => {
                    positions.push(s.database);
                    out.databases.push(data.facts[s.database].clone());
                    positions.len() - 1
                }
            };
            for t in s.counted_from..s.turns.len() {
                out.rows.push(b * steps + t);
                out.row_database.push(slot);
                out.targets.push(s.words.get(t).cloned().unwrap_or_default());
            }
        }
        out
    }
}

/// Either COREQA network.
#[derive(Clone, Copy)]
pub enum CoreqaNet<'a> {
    /// The retrieve extension, teacher forced.
    Retrieve(&'a Coreqa),
    /// The authors' network, free-running.
    Authors(&'a CoreqaBased),
}

/// The loss (and hits) of a COREQA on a batch built with its COREQA part.
pub fn coreqa_loss(net: CoreqaNet<'_>, batch: &Batch) -> Result<(Loss, Hits)> {
    let Some(part) = &batch.coreqa else {
        candle_core::bail!("a coreqa batch needs its utterance tokens and facts");
    };
    let view = CoreqaBatch {
        input: &batch.input,
        databases: part.databases.iter().collect(),
        rows: part.rows.clone(),
        row_database: part.row_database.clone(),
    };
    let targets = &batch.targets;
    let n = targets.denominator;
    // Per decoded row: whether its whole utterance came out right.
    let (speech, heads, said) = match net {
        CoreqaNet::Retrieve(net) => {
            let teacher = net.teacher(&view, &part.targets, &part.words)?;
            let JointLoss { loss, best } = teacher.word_loss(n)?;
            let mut said = Vec::with_capacity(part.rows.len());
            let mut p = 0;
            for &steps in &teacher.steps {
                said.push((p..p + steps).all(|q| teacher.allowed_lists[q].contains(&best[q])));
                p += steps;
            }
            (loss, teacher.heads, said)
        }
        CoreqaNet::Authors(net) => {
            let run = net.loss(&view, &part.targets, &part.words, n)?;
            (run.loss, run.heads, run.right)
        }
    };
    let heads = &heads;
    let location = weighted_cross_entropy(&heads.location, &targets.location, &targets.mask, n)?;
    let formation = weighted_cross_entropy(&heads.formation, &targets.formation, &targets.mask, n)?;
    let target = weighted_cross_entropy(&heads.target, &targets.target, &targets.mask, n)?;
    let total = (((&speech + &location)? + &formation)? + &target)?;
    let zero = Tensor::zeros((), total.dtype(), total.device())?;
    let loss = Loss {
        total,
        terms: LossTerms {
            speech,
            location,
            formation,
            target,
            camera: zero.clone(),
            attribute: zero,
        },
    };
    // Hits: the heads' arg-max on real rows, and whole utterances right (teacher forced for
    // the retrieve extension, free-running for the authors' network).
    let right = |logits: &Tensor, y: &Tensor| -> Result<Vec<bool>> {
        let eq = logits.argmax(D::Minus1)?.eq(y)?.to_dtype(candle_core::DType::F32)?;
        Ok(eq.to_vec1::<f32>()?.into_iter().map(|x| x > 0.0).collect())
    };
    let l = right(&heads.location, &targets.location)?;
    let f = right(&heads.formation, &targets.formation)?;
    let t = right(&heads.target, &targets.target)?;
    let mut hits = Hits::default();
    for (&row, &s) in part.rows.iter().zip(&said) {
        hits.turns += 1;
        hits.speech_counted += 1;
        hits.location += usize::from(l[row]);
        hits.formation += usize::from(f[row]);
        hits.target += usize::from(t[row]);
        hits.speech += usize::from(s);
        hits.action += usize::from(s && l[row] && f[row] && t[row]);
    }
    Ok((loss, hits))
}
