//! Which shopkeeper utterance voices an action (paper §3.1.5: crowd utterances
//! "assigned based on action type, camera, and feature of conversation"): a
//! worker drawn uniformly among those with a fitting template, then one of that
//! worker's fitting templates, filled from the database.

use rand::Rng;
use rand::seq::SliceRandom;

use crate::shop::{ATTRIBUTES, Attribute, CAMERAS, Database};
use crate::sim::action::ShopkeeperAction;
use crate::sim::memory::Memory;
use crate::sim::utterances::{Rendered, Template, UtteranceBank};

/// Which shopkeeper actions can be voiced for which cells of one database,
/// computed once per database so the if-then rules never pick a dead end.
#[derive(Clone, Debug)]
pub struct Voicing {
    pub answer: [[bool; ATTRIBUTES]; CAMERAS],
    pub introduce: [[bool; ATTRIBUTES]; CAMERAS],
    pub not_sure: [[bool; ATTRIBUTES]; CAMERAS],
    pub introduce_camera: [bool; CAMERAS],
}

impl Voicing {
    pub fn new(db: &Database, bank: &UtteranceBank) -> Voicing {
        use ShopkeeperAction as S;
        let table = |action: S| -> [[bool; ATTRIBUTES]; CAMERAS] {
            std::array::from_fn(|camera| {
                std::array::from_fn(|j| {
                    candidates(bank, action, Some(Attribute::ALL[j]))
                        .iter()
                        .any(|t| t.render(db, camera).is_some())
                })
            })
        };
        Voicing {
            answer: table(S::AnswersQuestionAboutFeature),
            introduce: table(S::IntroducesFeature),
            not_sure: table(S::NotSure),
            introduce_camera: std::array::from_fn(|camera| {
                let templates = bank.templates(S::IntroducesCamera, None);
                templates.iter().any(|t| t.render(db, camera).is_some())
            }),
        }
    }
}

/// The templates that may voice an action about `topic`: NOT SURE may also
/// use the generic ones that name no attribute.
fn candidates(
    bank: &UtteranceBank,
    action: ShopkeeperAction,
    topic: Option<Attribute>,
) -> Vec<&Template> {
    let mut out: Vec<&Template> = bank.templates(action, topic).iter().collect();
    if action == ShopkeeperAction::NotSure && topic.is_some() {
        out.extend(bank.templates(action, None));
    }
    out
}

/// What the shopkeeper says for `action` about `topic` at `camera`, and whose
/// template it is. A template fits when its cells hold values its forms
/// accept and it brings up nothing already discussed (other than naming the
/// camera in passing); if none fits that strictly, any that can be filled will do.
pub fn voice<R: Rng>(
    bank: &UtteranceBank,
    db: &Database,
    memory: &Memory,
    action: ShopkeeperAction,
    topic: Option<Attribute>,
    camera: usize,
    rng: &mut R,
) -> Option<(Rendered, String)> {
    let candidates = candidates(bank, action, topic);
    let primary = match action {
        ShopkeeperAction::IntroducesCamera => Some(Attribute::CameraName),
        _ => topic,
    };
    let fresh = |t: &Template| {
        t.attributes().all(|a| {
            Some(a) == primary || a == Attribute::CameraName || !memory.discussed(camera, a)
        })
    };
    for strict in [true, false] {
        let mut workers: Vec<&str> = Vec::new();
        for t in &candidates {
            if !workers.contains(&t.worker.as_str()) {
                workers.push(&t.worker);
            }
        }
        // Drawing workers without replacement until one has a fitting template
        // picks uniformly among the workers that have one.
        while !workers.is_empty() {
            let worker = workers.swap_remove(rng.random_range(0..workers.len()));
            let mut own: Vec<&Template> =
                candidates.iter().copied().filter(|t| t.worker == worker).collect();
            own.shuffle(rng);
            for t in own {
                if strict && !fresh(t) {
                    continue;
                }
                if let Some(rendered) = t.render(db, camera) {
                    return Some((rendered, worker.to_owned()));
                }
            }
        }
    }
    None
}
