//! The nearest-neighbour chain's matrix (issue 24): a square copy of the condensed distances,
//! so that a nearest-neighbour search is one contiguous pass over a row. Three things keep it
//! cheap: it is kept symmetric lazily (a merge writes its new row only, and a row reads the
//! column entries it lacks when it is next read whole), it is compacted in place once half its
//! width has merged away (later passes read only live slots), and it asks Linux for huge pages.

use rayon::prelude::*;

use crate::clustering::distances::condensed_index;

/// Matrices narrower than this are not compacted (the copy costs more than it saves).
pub(super) const COMPACT_FROM: usize = 1024;

/// The w × w matrix over the live clusters and what the chain needs of each: its original
/// slot, size and liveness, and when its row last changed and was last made current.
pub(super) struct Square {
    m: Vec<f32>,
    w: usize,
    /// The original slot (0..u) of each index.
    slots: Vec<usize>,
    size: Vec<f64>,
    /// 0 for a live index, ∞ for one merged away: added to a row, it hides the dead ones.
    dead: Vec<f32>,
    live: usize,
    /// No index below it is live (indices only die until the next compaction).
    first: usize,
    /// Entry (a, c) of row a is current when row a was recomputed or brought up to date after
    /// row c last changed. `changed[c]`: the merge count (since the last compaction) when row
    /// c was last recomputed (0: never); `synced[a]`: when row a was last made current;
    /// `log[t]`: the row recomputed by merge t + 1.
    changed: Vec<u32>,
    synced: Vec<u32>,
    log: Vec<u32>,
}

impl Square {
    pub(super) fn new(condensed: &[f32], sizes: &[usize]) -> Square {
        let u = sizes.len();
        Square {
            m: square(condensed, u),
            w: u,
            slots: (0..u).collect(),
            size: sizes.iter().map(|&s| s as f64).collect(),
            dead: vec![0.0; u],
            live: u,
            first: 0,
            changed: vec![0; u],
            synced: vec![0; u],
            log: Vec::with_capacity(u),
        }
    }

    pub(super) fn slot(&self, a: usize) -> usize {
        self.slots[a]
    }

    /// The lowest live index.
    pub(super) fn first_live(&mut self) -> usize {
        while self.dead[self.first] != 0.0 {
            self.first += 1;
        }
        self.first
    }

    /// Row `a`, brought up to date, and the mask of dead indices.
    pub(super) fn current_row(&mut self, a: usize) -> (&[f32], &[f32]) {
        self.pull(a);
        (&self.m[a * self.w..(a + 1) * self.w], &self.dead)
    }

    /// Brings row `a` up to date: each live row that changed after `a` was last made current
    /// holds the distance to `a` (a column entry) that `a`'s row lacks — the rows of the log
    /// since `synced[a]`, each read at its latest change only.
    fn pull(&mut self, a: usize) {
        let (w, now) = (self.w, self.log.len() as u32);
        for t in self.synced[a]..now {
            let c = self.log[t as usize] as usize;
            if self.changed[c] == t + 1 && self.dead[c] == 0.0 && c != a {
                self.m[a * w + c] = self.m[c * w + a];
            }
        }
        self.synced[a] = now;
    }

    /// Merges clusters `a` and `b`: the merged cluster lives on at the higher index, its row
    /// the size-weighted mean of the two rows (∞ stays ∞ on the diagonal; dead entries are
    /// hidden by the mask); the lower index dies.
    pub(super) fn merge(&mut self, a: usize, b: usize) {
        let (gone, keep) = if a < b { (a, b) } else { (b, a) };
        let (sg, sk) = (self.size[gone], self.size[keep]);
        self.pull(gone);
        self.pull(keep);
        let w = self.w;
        let (low, high) = self.m.split_at_mut(keep * w);
        let (gone_row, keep_row) = (&low[gone * w..(gone + 1) * w], &mut high[..w]);
        for (k, &g) in keep_row.iter_mut().zip(gone_row) {
            *k = ((sg * f64::from(g) + sk * f64::from(*k)) / (sg + sk)) as f32;
        }
        keep_row[keep] = f32::INFINITY;
        self.log.push(keep as u32);
        let now = self.log.len() as u32;
        (self.changed[keep], self.synced[keep]) = (now, now);
        self.dead[gone] = f32::INFINITY;
        self.size[keep] = sg + sk;
        self.live -= 1;
    }

    /// Once at most half of a matrix at least `from` wide is live: brings every live row up to
    /// date and moves the live rows and columns to the front, in their order, in place (so
    /// the lowest index at a minimum stays the lowest slot), renumbering `chain`.
    pub(super) fn compact(&mut self, chain: &mut [usize], from: usize) {
        if self.w < from || self.live * 2 > self.w {
            return;
        }
        let keep: Vec<usize> = (0..self.w).filter(|&a| self.dead[a] == 0.0).collect();
        for &a in &keep {
            self.pull(a);
        }
        let (w, n) = (self.w, keep.len());
        // New row i at [i n, i n + n) reads old row keep[i] at [keep[i] w, …): keep[i] ≥ i and
        // w ≥ n, so every read lies at or after the writes before it and no row is overwritten
        // before it is read.
        for (i, &si) in keep.iter().enumerate() {
            for (j, &sj) in keep.iter().enumerate() {
                self.m[i * n + j] = self.m[si * w + sj];
            }
        }
        self.m.truncate(n * n);
        let mut index = vec![usize::MAX; w];
        for (i, &a) in keep.iter().enumerate() {
            index[a] = i;
        }
        for c in chain.iter_mut() {
            *c = index[*c];
        }
        self.slots = keep.iter().map(|&a| self.slots[a]).collect();
        self.size = keep.iter().map(|&a| self.size[a]).collect();
        self.w = n;
        self.first = 0;
        self.dead = vec![0.0; n];
        self.changed = vec![0; n];
        self.synced = vec![0; n];
        self.log.clear();
    }
}

/// The u × u matrix of `condensed` (∞ on the diagonal), filled in blocks of rows in parallel.
/// Every write is to a contiguous run of a row: a row's entries past the diagonal are one run
/// of the condensed matrix, and those before it (column entries of the earlier rows) are read
/// in tiles of columns, so that the condensed lines a tile reads stay in cache across the
/// block's rows — scattering those entries into the rows' columns instead (one store per row
/// per earlier row) was 40 % of the linkage at 6–7k distinct vectors, stalled on the stores.
fn square(condensed: &[f32], u: usize) -> Vec<f32> {
    const BLOCK: usize = 64;
    const TILE: usize = 256;
    // condensed[offset[i] + j] is the pair (i, j) for i < j (wrapping: offset[0] is −1); the
    // last row has no pairs after it.
    let offset: Vec<usize> = (0..u.saturating_sub(1))
        .map(|i| condensed_index(u, i, i + 1).wrapping_sub(i + 1))
        .collect();
    let mut m = vec![0.0_f32; u * u];
    prefer_huge_pages(&mut m);
    m.par_chunks_mut(BLOCK * u).enumerate().for_each(|(b, rows)| {
        let first = b * BLOCK;
        let count = rows.len() / u;
        // Columns before the block's last row's diagonal.
        let columns = first + count - 1;
        for tile in (0..columns).step_by(TILE) {
            let offsets = &offset[tile..(tile + TILE).min(columns)];
            for (r, row) in rows.chunks_exact_mut(u).enumerate() {
                let j = first + r;
                let below = &mut row[tile..(tile + offsets.len()).min(j.max(tile))];
                for (entry, &o) in below.iter_mut().zip(offsets) {
                    *entry = condensed[o.wrapping_add(j)];
                }
            }
        }
        for (r, row) in rows.chunks_exact_mut(u).enumerate() {
            let i = first + r;
            row[i] = f32::INFINITY;
            if i + 1 < u {
                let from = offset[i].wrapping_add(i + 1);
                row[i + 1..].copy_from_slice(&condensed[from..from + u - i - 1]);
            }
        }
    });
    m
}

/// Asks Linux to back `buffer` — a fresh allocation, before its first write — with
/// transparent huge pages where this machine leaves them to `madvise`: the square copy is
/// hundreds of megabytes, and faulting it in 4 KiB pages was a third of the linkage's time.
#[cfg(target_os = "linux")]
fn prefer_huge_pages(buffer: &mut [f32]) {
    const HUGE: usize = 2 << 20;
    let start = buffer.as_mut_ptr() as usize;
    let end = start + std::mem::size_of_val(buffer);
    let aligned = start.next_multiple_of(HUGE);
    let length = end.saturating_sub(aligned) / HUGE * HUGE;
    if length > 0 {
        // SAFETY: [aligned, aligned + length) lies inside `buffer`, which is borrowed mutably
        // here; MADV_HUGEPAGE changes only how the kernel backs those pages, not their contents,
        // and a refusal (an error return) leaves them as they were.
        unsafe {
            libc::madvise(aligned as *mut libc::c_void, length, libc::MADV_HUGEPAGE);
        }
    }
}

#[cfg(not(target_os = "linux"))]
fn prefer_huge_pages(_: &mut [f32]) {}

#[cfg(test)]
mod tests {
    use crate::clustering::distances::{condensed_index, condensed_len};

    /// The square copy is the condensed matrix mirrored, ∞ on the diagonal, at sizes around
    /// the row blocks and column tiles.
    #[test]
    fn the_square_copy_mirrors_the_condensed_matrix() {
        for u in [1, 2, 3, 63, 64, 65, 255, 256, 257, 300, 600] {
            let condensed: Vec<f32> = (0..condensed_len(u)).map(|k| k as f32).collect();
            let m = super::square(&condensed, u);
            for a in 0..u {
                for c in 0..u {
                    let expected = match a.cmp(&c) {
                        std::cmp::Ordering::Equal => f32::INFINITY,
                        std::cmp::Ordering::Less => condensed[condensed_index(u, a, c)],
                        std::cmp::Ordering::Greater => condensed[condensed_index(u, c, a)],
                    };
                    assert_eq!(m[a * u + c], expected, "u = {u}, ({a}, {c})");
                }
            }
        }
    }
}
