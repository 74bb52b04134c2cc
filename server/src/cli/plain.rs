//! `reproduce`'s progress as plain lines, for a run whose stderr is a log file or a pipe
//! (`nohup`, CI, a job scheduler), where the progress bars draw nothing and a fold of hours
//! would otherwise say nothing until it ends: a line when a run starts, at most one a minute
//! per run while it trains (always its first and last epoch), and one when a fold is kept,
//! predicted, and when the judging starts.

use std::collections::HashMap;
use std::time::{Duration, Instant};

use learn::nets::System;
use learn::reproduce::Event;
use learn::train::Event as TrainEvent;

/// What was last said about each run.
pub struct PlainLog {
    every: Duration,
    said: HashMap<(System, usize), Instant>,
}

impl PlainLog {
    /// Epoch lines at most once per `every` for each run.
    pub fn new(every: Duration) -> PlainLog {
        PlainLog { every, said: HashMap::new() }
    }

    /// The line `event` gives at `now`, if any; `epochs` is the epoch count of a system's runs.
    pub fn line(
        &mut self,
        event: &Event<'_>,
        epochs: impl Fn(System) -> usize,
        now: Instant,
    ) -> Option<String> {
        match event {
            Event::Simulating { done, total } => {
                (done == total).then(|| format!("simulated {total} interactions"))
            }
            Event::Training { system, fold, train: TrainEvent::Prepared(shape), .. } => {
                self.said.insert((*system, *fold), now);
                Some(format!(
                    "{system} fold {fold}: training, {} epochs ({} interactions, {})",
                    epochs(*system),
                    shape.training_interactions,
                    shape.outputs()
                ))
            }
            Event::Training { system, fold, train: TrainEvent::Epoch(report), .. } => {
                let total = epochs(*system);
                let last = self.said.get(&(*system, *fold));
                let due = last.is_none_or(|t| now.duration_since(*t) >= self.every);
                if !(report.epoch == 1 || report.epoch >= total || due) {
                    return None;
                }
                self.said.insert((*system, *fold), now);
                Some(format!(
                    "{system} fold {fold}: epoch {}/{total} ({:.1} s), validation loss {:.3}, \
                     speech accuracy {:.1} %",
                    report.epoch,
                    report.seconds,
                    report.validation.total(),
                    100.0 * report.validation_hits.speech_accuracy()
                ))
            }
            Event::Skipped { fold, what } => {
                Some(format!("fold {fold}: {what} already complete, kept"))
            }
            Event::Predicting { fold } => Some(format!("predicting fold {fold}")),
            Event::Judging => Some("judging".to_owned()),
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use learn::train::{EpochReport, Shape};

    fn epoch(epoch: usize) -> EpochReport {
        EpochReport {
            epoch,
            train: Default::default(),
            validation: Default::default(),
            validation_hits: Default::default(),
            seconds: 20.0,
            best: false,
        }
    }

    /// A run's start, its first and last epoch, and one epoch line a minute between them.
    #[test]
    fn a_run_says_its_start_and_an_epoch_a_minute() {
        let shape = Shape {
            training_interactions: 1800,
            training_turns: 30_000,
            mean_turns: 16.7,
            customer_words: 600,
            shopkeeper_words: 600,
            input_dim: 1192,
            speech_classes: 381,
            junk_classes: 1,
            output_words: Some(674),
            batch_size: 8,
            hidden: 100,
        };
        let mut log = PlainLog::new(Duration::from_secs(60));
        let start = Instant::now();
        let training = |train| Event::Training {
            system: System::CoreqaRetrieve,
            fold: 6,
            index: 0,
            of: 1,
            train,
        };
        let at = |s: u64| start + Duration::from_secs(s);
        let mut line = |event: Event<'_>, s| log.line(&event, |_| 300, at(s));
        let said = line(training(TrainEvent::Prepared(&shape)), 0).unwrap();
        assert_eq!(
            said,
            "coreqa-retrieve fold 6: training, 300 epochs (1800 interactions, 674 output words)"
        );
        // A network choosing speech classes says how many (a COREQA's only class is silence).
        assert_eq!(Shape { output_words: None, ..shape.clone() }.outputs(), "381 speech classes");
        let reports: Vec<EpochReport> = (1..=300).map(epoch).collect();
        // Epoch k ends at 20·k seconds: lines at epochs 1, 4 (60 s after 1), 7, …, 298 and 300.
        let lines: Vec<usize> = reports
            .iter()
            .filter(|r| line(training(TrainEvent::Epoch(r)), 20 * r.epoch as u64).is_some())
            .map(|r| r.epoch)
            .collect();
        assert_eq!(&lines[..4], [1, 4, 7, 10]);
        assert_eq!(lines.last(), Some(&300));
        assert_eq!(lines.len(), 101);
        let text = line(training(TrainEvent::Epoch(&reports[299])), 6000).unwrap();
        assert!(
            text.starts_with("coreqa-retrieve fold 6: epoch 300/300 (20.0 s), validation loss"),
            "{text}"
        );
        assert_eq!(line(Event::Judging, 6001).as_deref(), Some("judging"));
        let kept = Event::Skipped { fold: 2, what: "predictions (fold results)".to_owned() };
        assert_eq!(
            line(kept, 6002).unwrap(),
            "fold 2: predictions (fold results) already complete, kept"
        );
        assert_eq!(line(Event::Simulating { done: 3, total: 9 }, 6003), None);
    }
}
