//! The one error type of speech clustering: what a caller can get wrong (parameters, matrix
//! sizes, trees) and the rare trees on which R's cutreeHybrid itself stops.

use std::path::PathBuf;

use thiserror::Error;

/// Why clustering, linkage or the tree cut could not run.
#[derive(Debug, Error, PartialEq)]
pub enum ClusteringError {
    /// A condensed matrix whose length is not n(n−1)/2.
    #[error(
        "condensed matrix holds {found} values but {observations} observations need {expected}"
    )]
    MatrixSize { observations: usize, expected: usize, found: usize },
    /// A dissimilarity that is NaN, infinite or negative.
    #[error(
        "dissimilarity at condensed index {index} is {value}, not a finite non-negative number"
    )]
    BadDissimilarity { index: usize, value: f64 },
    /// A merge matrix that does not describe a binary tree over the observations.
    #[error("merge {merge} of the tree is malformed: {reason}")]
    MalformedTree { merge: usize, reason: String },
    /// A tree-cut or clustering parameter outside its range.
    #[error("invalid parameter {name}: {reason}")]
    Parameter { name: &'static str, reason: String },
    /// More utterances than a condensed distance matrix can be allocated for.
    #[error(
        "{utterances} utterances need a {bytes}-byte distance matrix, which cannot be allocated"
    )]
    TooMany { utterances: usize, bytes: u128 },
    /// A problem whose distance matrices would not fit in the memory there is (checked before
    /// any matrix is allocated).
    #[error(
        "clustering {utterances} utterances ({distinct} distinct) needs about {needed_gib:.1} GiB \
         for its distance matrices, but only {available_gib:.1} GiB of memory is available{}",
        distinct_gib.map_or(String::new(), |g| format!(
            "; the linkage over distinct vectors (`shopkeeper cluster --linkage distinct`) needs {g:.2} GiB"
        ))
    )]
    Memory {
        utterances: usize,
        distinct: usize,
        needed_gib: f64,
        available_gib: f64,
        /// What [`crate::clustering::Linkage::Distinct`] would need, when it was not chosen.
        distinct_gib: Option<f64>,
    },
    /// A file that cannot be read or written.
    #[error("cannot {action} {}: {message}", path.display())]
    File { action: &'static str, path: PathBuf, message: String },
    /// A line of an input file that does not have the expected form.
    #[error("{}:{line}: {reason}", path.display())]
    Format { path: PathBuf, line: usize, reason: String },
    /// A tree on which R's cutreeHybrid stops with an error too (the port keeps R's behaviour).
    #[error("the tree cut cannot label this tree (R's cutreeHybrid stops too): {reason}")]
    Degenerate { reason: &'static str },
}
