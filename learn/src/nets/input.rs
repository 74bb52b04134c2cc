//! The networks' abstract input: a batch of interactions, each a sequence of turns, each turn
//! the set indices of its sparse input vector (customer words, shopkeeper words, locations,
//! formation, target: `text::TurnLayout`), plus the has-information matrix `H` of the database
//! each interaction took place in. Sequences are padded at the end to the longest one.

use candle_core::{Device, Result, Tensor};

use crate::shop::{ATTRIBUTES, CAMERAS};

/// One interaction as the network sees it.
#[derive(Clone, Copy, Debug)]
pub struct Sequence<'a> {
    /// `turns[t]`: the set indices of turn t's input vector.
    pub turns: &'a [&'a [u32]],
    /// `H`: 1.0 where the database cell holds information (`Database::has_matrix`).
    pub has: &'a [[f32; ATTRIBUTES]],
}

/// A padded batch, rows numbered `b * steps + t`.
#[derive(Clone, Debug)]
pub struct InputBatch {
    pub batch: usize,
    pub steps: usize,
    /// Input indices of all turns, concatenated (`None` when there are none).
    pub indices: Option<Tensor>,
    /// The row each entry of `indices` belongs to.
    pub index_rows: Option<Tensor>,
    /// `H` of each row's database, `(rows, 3, 15)`.
    pub has_rows: Tensor,
    /// Number of real (unpadded) turns of each sequence.
    pub lengths: Vec<usize>,
}

impl InputBatch {
    /// Packs `sequences` (at least one, each with at least one turn) for a network with
    /// `input_dim` inputs.
    pub fn new(sequences: &[Sequence<'_>], input_dim: usize, device: &Device) -> Result<Self> {
        let batch = sequences.len();
        let steps = sequences.iter().map(|s| s.turns.len()).max().unwrap_or(0);
        if batch == 0 || steps == 0 {
            candle_core::bail!("a batch needs at least one sequence with at least one turn");
        }
        let mut indices = Vec::new();
        let mut index_rows = Vec::new();
        let mut has_rows = vec![0f32; batch * steps * CAMERAS * ATTRIBUTES];
        for (b, sequence) in sequences.iter().enumerate() {
            if sequence.has.len() != CAMERAS {
                candle_core::bail!(
                    "sequence {b}: the has-information matrix has {} camera rows, expected {CAMERAS}",
                    sequence.has.len()
                );
            }
            for (t, turn) in sequence.turns.iter().enumerate() {
                let row = b * steps + t;
                for &i in turn.iter() {
                    if i as usize >= input_dim {
                        candle_core::bail!(
                            "sequence {b}, turn {t}: input index {i} is out of range (expected below {input_dim})"
                        );
                    }
                    indices.push(i);
                    index_rows.push(row as u32);
                }
            }
            let flat: Vec<f32> = sequence.has.iter().flatten().copied().collect();
            for t in 0..steps {
                let start = (b * steps + t) * flat.len();
                has_rows[start..start + flat.len()].copy_from_slice(&flat);
            }
        }
        let (indices, index_rows) = if indices.is_empty() {
            (None, None)
        } else {
            let n = indices.len();
            (
                Some(Tensor::from_vec(indices, n, device)?),
                Some(Tensor::from_vec(index_rows, n, device)?),
            )
        };
        Ok(InputBatch {
            batch,
            steps,
            indices,
            index_rows,
            has_rows: Tensor::from_vec(has_rows, (batch * steps, CAMERAS, ATTRIBUTES), device)?,
            lengths: sequences.iter().map(|s| s.turns.len()).collect(),
        })
    }

    /// Rows of every output: `batch × steps`.
    pub fn rows(&self) -> usize {
        self.batch * self.steps
    }

    /// Whether row `b * steps + t` is a real turn.
    pub fn is_real(&self, row: usize) -> bool {
        let (b, t) = (row / self.steps, row % self.steps);
        t < self.lengths[b]
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn packs_padded_rows_and_refuses_bad_input() {
        let has = vec![[1.0; ATTRIBUTES]; CAMERAS];
        let (a, b): (Vec<&[u32]>, Vec<&[u32]>) = (vec![&[0, 3], &[], &[2]], vec![&[1]]);
        let sequences = [Sequence { turns: &a, has: &has }, Sequence { turns: &b, has: &has }];
        let batch = InputBatch::new(&sequences, 4, &Device::Cpu).unwrap();
        assert_eq!((batch.batch, batch.steps, batch.rows()), (2, 3, 6));
        assert_eq!(batch.indices.as_ref().unwrap().to_vec1::<u32>().unwrap(), [0, 3, 2, 1]);
        assert_eq!(batch.index_rows.as_ref().unwrap().to_vec1::<u32>().unwrap(), [0, 0, 2, 3]);
        let real: Vec<bool> = (0..6).map(|r| batch.is_real(r)).collect();
        assert_eq!(real, [true, true, true, true, false, false]);

        let err = InputBatch::new(&sequences, 3, &Device::Cpu).unwrap_err().to_string();
        assert!(
            err.contains("sequence 0, turn 0: input index 3 is out of range (expected below 3)"),
            "{err}"
        );
        assert!(InputBatch::new(&[], 4, &Device::Cpu).is_err());
        let short = vec![[1.0; ATTRIBUTES]; 2];
        let err = InputBatch::new(&[Sequence { turns: &b, has: &short }], 4, &Device::Cpu)
            .unwrap_err()
            .to_string();
        assert!(err.contains("has 2 camera rows, expected 3"), "{err}");
    }
}
