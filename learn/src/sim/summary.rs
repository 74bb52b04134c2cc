//! Dataset statistics beside the paper's (§3.1.4, §3.2): how many interactions
//! and turns, turns per interaction, and the ASR outcome rates of customer speech.

use serde::{Deserialize, Serialize};

use crate::shop::Database;
use crate::sim::action::ShopkeeperAction;
use crate::sim::asr::AsrKind;
use crate::sim::record::Interaction;

/// Figures of a simulated dataset.
#[derive(Clone, Debug, PartialEq, Serialize, Deserialize)]
pub struct Summary {
    pub databases: usize,
    pub cameras: usize,
    pub interactions: usize,
    /// Customer–shopkeeper turns (a customer action and the response to it).
    pub turns: usize,
    pub turns_mean: f64,
    /// Sample standard deviation of turns per interaction.
    pub turns_sd: f64,
    pub turns_min: usize,
    pub turns_max: usize,
    /// Customer turns with speech, the denominator of the ASR rates.
    pub customer_utterances: usize,
    pub asr_correct: f64,
    pub asr_minor: f64,
    pub asr_nonsense: f64,
    pub shopkeeper_utterances: usize,
    /// Distinct workers whose templates were used.
    pub workers: usize,
    /// Shopkeeper turns that provide database information (§5.3's subset).
    pub provides_information: usize,
    /// Shopkeeper turns answering NOT SURE because the cell was empty.
    pub not_sure: usize,
}

/// The paper's figures for the same quantities.
pub struct Paper;

impl Paper {
    pub const DATABASES: usize = 11;
    pub const CAMERAS: usize = 33;
    pub const INTERACTIONS: usize = 2200;
    pub const TURNS: usize = 36_129;
    pub const TURNS_MEAN: f64 = 16.4;
    pub const TURNS_SD: f64 = 7.9;
    pub const ASR_CORRECT: f64 = 0.53;
    pub const ASR_MINOR: f64 = 0.30;
    pub const ASR_NONSENSE: f64 = 0.17;
    pub const SHOPKEEPER_WORKERS: usize = 24;
}

impl Summary {
    pub fn of(databases: &[Database], interactions: &[Interaction]) -> Summary {
        let lengths: Vec<usize> = interactions.iter().map(|i| i.turns.len()).collect();
        let n = lengths.len();
        let turns: usize = lengths.iter().sum();
        let mean = if n == 0 { 0.0 } else { turns as f64 / n as f64 };
        let variance = if n < 2 {
            0.0
        } else {
            lengths.iter().map(|&l| (l as f64 - mean).powi(2)).sum::<f64>() / (n - 1) as f64
        };
        let steps = interactions.iter().flat_map(|i| &i.turns);
        let mut asr = [0usize; 3];
        let (mut shopkeeper, mut informing, mut not_sure) = (0, 0, 0);
        let mut workers: Vec<&str> = Vec::new();
        for turn in steps {
            if let Some(kind) = turn.customer.asr {
                asr[kind.index()] += 1;
            }
            let s = &turn.shopkeeper;
            if !s.utterance.is_empty() {
                shopkeeper += 1;
            }
            informing += usize::from(s.action.provides_information());
            not_sure += usize::from(s.action == ShopkeeperAction::NotSure);
            if let Some(worker) = s.worker.as_deref()
                && !workers.contains(&worker)
            {
                workers.push(worker);
            }
        }
        let spoken: usize = asr.iter().sum();
        let rate = |kind: AsrKind| {
            if spoken == 0 { 0.0 } else { asr[kind.index()] as f64 / spoken as f64 }
        };
        Summary {
            databases: databases.len(),
            cameras: databases.iter().map(|db| db.rows.len()).sum(),
            interactions: n,
            turns,
            turns_mean: mean,
            turns_sd: variance.sqrt(),
            turns_min: lengths.iter().copied().min().unwrap_or(0),
            turns_max: lengths.iter().copied().max().unwrap_or(0),
            customer_utterances: spoken,
            asr_correct: rate(AsrKind::Correct),
            asr_minor: rate(AsrKind::Minor),
            asr_nonsense: rate(AsrKind::Nonsense),
            shopkeeper_utterances: shopkeeper,
            workers: workers.len(),
            provides_information: informing,
            not_sure,
        }
    }

    /// A plain-text table of these figures beside the paper's.
    pub fn table(&self) -> String {
        let pct = |x: f64| format!("{:.1} %", 100.0 * x);
        let rows = [
            ("databases", self.databases.to_string(), Paper::DATABASES.to_string()),
            ("cameras", self.cameras.to_string(), Paper::CAMERAS.to_string()),
            ("interactions", self.interactions.to_string(), Paper::INTERACTIONS.to_string()),
            ("turns", self.turns.to_string(), Paper::TURNS.to_string()),
            (
                "turns per interaction",
                format!("{:.1} ± {:.1}", self.turns_mean, self.turns_sd),
                format!("{} ± {}", Paper::TURNS_MEAN, Paper::TURNS_SD),
            ),
            ("ASR correct", pct(self.asr_correct), pct(Paper::ASR_CORRECT)),
            ("ASR minor errors", pct(self.asr_minor), pct(Paper::ASR_MINOR)),
            ("ASR nonsense", pct(self.asr_nonsense), pct(Paper::ASR_NONSENSE)),
            ("shopkeeper workers", self.workers.to_string(), Paper::SHOPKEEPER_WORKERS.to_string()),
            (
                "shopkeeper utterances",
                self.shopkeeper_utterances.to_string(),
                "20,534 crowd + human".to_owned(),
            ),
            ("provides information", self.provides_information.to_string(), "–".to_owned()),
            ("not sure (empty cell)", self.not_sure.to_string(), "–".to_owned()),
        ];
        let mut out = format!("{:<24} {:>14} {:>22}\n", "", "simulated", "paper (§3)");
        for (name, ours, paper) in rows {
            out.push_str(&format!("{name:<24} {ours:>14} {paper:>22}\n"));
        }
        out
    }
}
