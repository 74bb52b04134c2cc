//! One simulated interaction (paper §3.1.2–3.1.5): alternating customer and
//! shopkeeper actions drawn from the [`Policy`], kept contextually appropriate by
//! if-then rules over the [`Memory`] (nothing is introduced or asked twice, an
//! empty cell gets NOT SURE), with utterances and ASR noise filled in as it goes.

use rand::seq::IndexedRandom;
use rand::{Rng, RngCore};

use crate::shop::{Attribute, CAMERAS, Cell, Database};
use crate::sim::action::{
    CustomerAction, Location, ShopkeeperAction, SpatialFormation, StateTarget,
};
use crate::sim::asr::{AsrModel, transcript};
use crate::sim::memory::Memory;
use crate::sim::policy::{Conversation, Policy};
use crate::sim::record::{Interaction, Step, Turn};
use crate::sim::utterances::UtteranceBank;
use crate::sim::voice::{Voicing, voice};

/// Walks a customer may take in one interaction before settling on a camera.
const MAX_WALKS: usize = 6;

/// The customer's decision for a turn.
#[derive(Clone, Copy, Debug)]
struct Choice {
    action: CustomerAction,
    /// The camera walked to.
    camera: Option<usize>,
    /// The attribute asked about.
    topic: Option<Attribute>,
}

impl Choice {
    fn plain(action: CustomerAction) -> Choice {
        Choice { action, camera: None, topic: None }
    }
}

/// A customer utterance as recognised: the transcript, what the recogniser did, what was meant.
pub type Speech = (String, Option<crate::sim::asr::AsrKind>, Option<String>);

/// The state of an interaction being simulated.
pub struct Episode<'a, R> {
    pub db: &'a Database,
    pub bank: &'a UtteranceBank,
    pub voicing: &'a Voicing,
    pub policy: &'a Policy,
    pub asr: &'a AsrModel,
    pub rng: R,
    memory: Memory,
    walks: usize,
}

impl<'a, R: RngCore> Episode<'a, R> {
    pub fn new(
        db: &'a Database,
        bank: &'a UtteranceBank,
        voicing: &'a Voicing,
        policy: &'a Policy,
        asr: &'a AsrModel,
        rng: R,
    ) -> Self {
        Episode { db, bank, voicing, policy, asr, rng, memory: Memory::default(), walks: 0 }
    }

    /// Simulates the interaction from the customer entering to leaving.
    pub fn run(mut self, id: usize) -> Interaction {
        let mut turns: Vec<Turn> = Vec::new();
        let mut previous: Option<(CustomerAction, ShopkeeperAction)> = None;
        loop {
            let choice = self.decide(previous);
            let customer = self.customer_step(choice, None);
            let shopkeeper = self.shopkeeper_step(choice);
            previous = Some((customer.action, shopkeeper.action));
            turns.push(Turn { index: turns.len(), customer, shopkeeper });
            if choice.action == CustomerAction::Leaves {
                break;
            }
        }
        Interaction { id, database: self.db.id.clone(), turns }
    }

    /// The simulator's shopkeeper answering a customer action chosen from outside (the live
    /// shop's person, `learn::converse`), with the memory, if-then rules and voicing of a
    /// simulated turn: `walk_to` is a walk's destination (a camera or the service counter),
    /// `topic` the attribute a question asks about, `heard`/`asr`/`said` the speech as the
    /// systems received it. Turn `index` of the interaction.
    pub fn respond(
        &mut self,
        index: usize,
        action: CustomerAction,
        walk_to: Option<Location>,
        topic: Option<Attribute>,
        speech: Speech,
    ) -> Turn {
        let camera = walk_to.and_then(Location::as_camera);
        let choice = Choice { action, camera, topic };
        let mut customer = self.customer_step(choice, Some(speech));
        if action == CustomerAction::WalksToCamera && camera.is_none() {
            // A walk to the service counter: no camera of conversation there.
            self.memory.customer = walk_to.unwrap_or(Location::ServiceCounter);
            customer.location = self.memory.customer;
        }
        let shopkeeper = self.shopkeeper_step(choice);
        Turn { index, customer, shopkeeper }
    }

    fn weighted<const N: usize>(&mut self, weights: [f64; N]) -> Option<usize> {
        let total: f64 = weights.iter().sum();
        if total <= 0.0 {
            return None;
        }
        let mut draw = self.rng.random::<f64>() * total;
        for (i, w) in weights.iter().enumerate() {
            if draw < *w {
                return Some(i);
            }
            draw -= w;
        }
        weights.iter().rposition(|w| *w > 0.0)
    }

    /// Cameras the customer may walk to: not yet talked about, not where they stand.
    fn walk_targets(&self) -> Vec<usize> {
        (0..CAMERAS)
            .filter(|&c| !self.memory.talked_about(c) && Some(c) != self.memory.customer_camera())
            .collect()
    }

    fn walk(&mut self, targets: &[usize]) -> Choice {
        let camera = targets.choose(&mut self.rng).copied();
        Choice { action: CustomerAction::WalksToCamera, camera, topic: None }
    }

    /// Attributes the customer may still ask about at a camera, with weights.
    fn askable(&self, camera: usize) -> Vec<(Attribute, f64)> {
        Attribute::ALL
            .into_iter()
            .filter(|&a| !self.memory.discussed(camera, a))
            .filter(|&a| {
                !self.bank.customer(CustomerAction::QuestionAboutFeature, Some(a)).is_empty()
            })
            .filter(|&a| {
                let has = self.db.has(Cell { camera, attribute: a });
                let j = a.index();
                if has { self.voicing.answer[camera][j] } else { self.voicing.not_sure[camera][j] }
            })
            .map(|a| (a, self.policy.question_weights[a.index()]))
            .filter(|(_, w)| *w > 0.0)
            .collect()
    }

    fn question(&mut self, camera: usize) -> Option<Choice> {
        let askable = self.askable(camera);
        let (attribute, _) = *askable.choose_weighted(&mut self.rng, |(_, w)| *w).ok()?;
        Some(Choice {
            action: CustomerAction::QuestionAboutFeature,
            camera: None,
            topic: Some(attribute),
        })
    }

    /// The customer's next action, given the previous turn.
    fn decide(&mut self, previous: Option<(CustomerAction, ShopkeeperAction)>) -> Choice {
        use CustomerAction as C;
        use ShopkeeperAction as S;
        let Some((customer, shopkeeper)) = previous else {
            return Choice::plain(C::Enters);
        };
        let here = self.memory.customer_camera();
        match (customer, shopkeeper, here) {
            (C::Enters, ..) => {
                let all: Vec<usize> = (0..CAMERAS).collect();
                self.walk(&all)
            }
            (C::WalksToCamera, ..) => Choice::plain(C::ExaminesCamera),
            (C::ExaminesCamera, S::None, _) => {
                let targets = self.walk_targets();
                let browse = self.rng.random_bool(self.policy.browse_on);
                if browse && !targets.is_empty() && self.walks < MAX_WALKS {
                    self.walk(&targets)
                } else {
                    Choice::plain(C::Greets)
                }
            }
            (C::ExaminesCamera | C::Greets, S::Greets, Some(camera)) => self.opener(camera),
            (_, S::LetMeKnowIfYouNeedHelp, _) => {
                let targets = self.walk_targets();
                if !targets.is_empty() && self.rng.random_bool(self.policy.visit_another) {
                    self.walk(&targets)
                } else {
                    Choice::plain(C::Leaves)
                }
            }
            (_, after, Some(camera)) => match self.policy.conversation(after) {
                Some(weights) => self.converse(camera, weights),
                None => Choice::plain(C::Leaves),
            },
            _ => Choice::plain(C::Leaves),
        }
    }

    fn opener(&mut self, camera: usize) -> Choice {
        use CustomerAction as C;
        let can_ask = !self.askable(camera).is_empty();
        let pick = if self.memory.needs_told {
            let [q, s] = self.policy.later_opener;
            self.weighted([if can_ask { q } else { 0.0 }, s]).map(|i| i + 1)
        } else {
            let [l, q, s] = self.policy.first_opener;
            self.weighted([l, if can_ask { q } else { 0.0 }, s])
        };
        match pick {
            Some(0) => Choice::plain(C::LookingForACamera),
            Some(1) => self.question(camera).unwrap_or(Choice::plain(C::SilentOrBackchannel)),
            _ => Choice::plain(C::SilentOrBackchannel),
        }
    }

    fn converse(&mut self, camera: usize, weights: Conversation) -> Choice {
        use CustomerAction as C;
        let can_ask = !self.askable(camera).is_empty();
        let question = if can_ask { weights.question } else { 0.0 };
        match self.weighted([question, weights.silent, weights.thank_you]) {
            Some(0) => self.question(camera).unwrap_or(Choice::plain(C::ThankYou)),
            Some(1) => Choice::plain(C::SilentOrBackchannel),
            _ => Choice::plain(C::ThankYou),
        }
    }

    /// `speech`: what was heard (the recogniser's transcript and kind, and what was meant), or
    /// `None` to draw it from the utterance bank and the ASR model.
    fn customer_step(&mut self, choice: Choice, speech: Option<Speech>) -> Step<CustomerAction> {
        use CustomerAction as C;
        let mut attributes = Vec::new();
        let mut has_information = None;
        match choice.action {
            C::Enters | C::Leaves => self.memory.customer = Location::Door,
            C::WalksToCamera => {
                let camera = choice.camera.unwrap_or(0);
                self.memory.customer = Location::camera(camera).unwrap_or(Location::Middle);
                self.memory.greeted_here = false;
                self.walks += 1;
            }
            C::LookingForACamera => self.memory.needs_told = true,
            C::QuestionAboutFeature => {
                if let (Some(camera), Some(topic)) = (self.memory.customer_camera(), choice.topic) {
                    self.memory.talk_about(camera);
                    self.memory.discuss(camera, topic);
                    attributes.push(topic);
                    has_information = Some(self.db.has(Cell { camera, attribute: topic }));
                }
            }
            C::ExaminesCamera | C::Greets | C::SilentOrBackchannel | C::ThankYou => {}
        }
        let (utterance, asr, intended) = match speech {
            Some(speech) => speech,
            None => self.customer_speech(choice),
        };
        Step {
            action: choice.action,
            location: self.memory.customer,
            formation: self.memory.formation,
            target: self.memory.target,
            utterance,
            camera: self.memory.current_camera,
            attributes,
            has_information,
            mentions: Vec::new(),
            asr,
            intended,
            worker: None,
        }
    }

    fn customer_speech(
        &mut self,
        choice: Choice,
    ) -> (String, Option<crate::sim::asr::AsrKind>, Option<String>) {
        let silent = choice.action == CustomerAction::SilentOrBackchannel
            && self.rng.random_bool(self.policy.silent_backchannel);
        if !choice.action.speaks() || silent {
            return (String::new(), None, None);
        }
        let Some(said) = self.bank.customer(choice.action, choice.topic).choose(&mut self.rng)
        else {
            return (String::new(), None, None);
        };
        let (heard, kind) = self.asr.transcribe(said, &mut self.rng);
        (heard, Some(kind), Some(transcript(said)))
    }

    /// Attributes the shopkeeper may introduce unasked at a camera, with weights.
    fn introducible(&self, camera: usize) -> Vec<(Attribute, f64)> {
        Attribute::ALL
            .into_iter()
            .filter(|&a| !self.memory.discussed(camera, a))
            .filter(|&a| self.voicing.introduce[camera][a.index()])
            .map(|a| (a, self.policy.introduction_weights[a.index()]))
            .filter(|(_, w)| *w > 0.0)
            .collect()
    }

    /// Introduces the camera, else a feature, else offers help from the counter.
    fn take_initiative(&mut self, camera: usize) -> (ShopkeeperAction, Option<Attribute>) {
        if !self.memory.introduced(camera) && self.voicing.introduce_camera[camera] {
            return (ShopkeeperAction::IntroducesCamera, None);
        }
        let options = self.introducible(camera);
        match options.choose_weighted(&mut self.rng, |(_, w)| *w) {
            Ok(&(attribute, _)) => (ShopkeeperAction::IntroducesFeature, Some(attribute)),
            Err(_) => (ShopkeeperAction::LetMeKnowIfYouNeedHelp, None),
        }
    }

    fn shopkeeper_step(&mut self, choice: Choice) -> Step<ShopkeeperAction> {
        use CustomerAction as C;
        use ShopkeeperAction as S;
        let here = self.memory.customer_camera();
        let (action, topic) = match (choice.action, here) {
            (C::ExaminesCamera, Some(_))
                if !self.memory.greeted_here
                    && self.rng.random_bool(self.policy.shopkeeper_approaches) =>
            {
                (S::Greets, None)
            }
            (C::Greets, Some(_)) => (S::Greets, None),
            (C::LookingForACamera | C::SilentOrBackchannel, Some(camera)) => {
                self.take_initiative(camera)
            }
            (C::QuestionAboutFeature, Some(camera)) => {
                let topic = choice.topic.unwrap_or(Attribute::CameraName);
                if self.db.has(Cell { camera, attribute: topic }) {
                    (S::AnswersQuestionAboutFeature, Some(topic))
                } else {
                    (S::NotSure, Some(topic))
                }
            }
            (C::ThankYou, _) => (S::LetMeKnowIfYouNeedHelp, None),
            (C::Leaves, _) => (S::ReturnsToCounter, None),
            _ => (S::None, None),
        };
        self.act(action, topic, here.unwrap_or(0))
    }

    /// Carries out a shopkeeper action: movement, formation, memory and speech.
    fn act(
        &mut self,
        action: ShopkeeperAction,
        topic: Option<Attribute>,
        camera: usize,
    ) -> Step<ShopkeeperAction> {
        use ShopkeeperAction as S;
        let mut step = Step {
            action,
            location: self.memory.shopkeeper,
            formation: self.memory.formation,
            target: self.memory.target,
            utterance: String::new(),
            camera: None,
            attributes: Vec::new(),
            has_information: None,
            mentions: Vec::new(),
            asr: None,
            intended: None,
            worker: None,
        };
        let at_camera = Location::camera(camera).unwrap_or(Location::Middle);
        match action {
            S::None => {}
            S::Greets => {
                self.memory.greeted_here = true;
                self.place(at_camera, SpatialFormation::FaceToFace, StateTarget::None);
            }
            S::LetMeKnowIfYouNeedHelp | S::ReturnsToCounter => {
                self.memory.current_camera = None;
                self.place(Location::ServiceCounter, SpatialFormation::Waiting, StateTarget::None);
            }
            S::AnswersQuestionAboutFeature
            | S::IntroducesFeature
            | S::IntroducesCamera
            | S::NotSure => {
                self.memory.talk_about(camera);
                let target = StateTarget::camera(camera).unwrap_or(StateTarget::None);
                self.place(at_camera, SpatialFormation::PresentObject, target);
                let primary = topic.unwrap_or(Attribute::CameraName);
                step.attributes.push(primary);
                self.memory.discuss(camera, primary);
                step.has_information = Some(action != S::NotSure);
            }
        }
        let voiced = if action.speaks() {
            voice(self.bank, self.db, &self.memory, action, topic, camera, &mut self.rng)
        } else {
            None
        };
        if let Some((rendered, worker)) = voiced {
            for mention in &rendered.mentions {
                let attribute = mention.cell.attribute;
                self.memory.discuss(camera, attribute);
                let named_in_passing =
                    attribute == Attribute::CameraName && action != S::IntroducesCamera;
                if !named_in_passing && !step.attributes.contains(&attribute) {
                    step.attributes.push(attribute);
                }
            }
            step.utterance = rendered.text;
            step.mentions = rendered.mentions;
            step.worker = Some(worker);
        }
        step.location = self.memory.shopkeeper;
        step.formation = self.memory.formation;
        step.target = self.memory.target;
        step.camera = self.memory.current_camera;
        step
    }

    fn place(&mut self, location: Location, formation: SpatialFormation, target: StateTarget) {
        self.memory.shopkeeper = location;
        self.memory.formation = formation;
        self.memory.target = target;
    }
}
