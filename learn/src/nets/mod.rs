//! The action predictors of paper §4.3 and §5.1 in candle: the *proposed* network, which
//! addresses the product database with camera and attribute indices, and the *baseline*, the same
//! network without them. Both read an abstract per-turn input (sparse indices into the input
//! layout of §4.2.2) and output the next shopkeeper action's heads. The third system, COREQA,
//! shares the input encoder and generates the utterance word by word instead: as the authors
//! built it (`coreqa_based`, system `coreqa`) and as He et al. describe the retrieve model
//! (`coreqa`, system `coreqa-retrieve`, an extension).
//!
//! A key design decision is that one forward pass runs each interaction through the GRU once:
//! the GRU is causal, so the hidden states at step t are exactly the encoding the paper's
//! per-prefix many-to-one formulation recomputes for the prefix ending at turn t. Padding is at
//! the end of each sequence, so it never reaches a real turn's encoding; masks only matter for
//! the losses.
//!
//! Where the paper and the authors' code (`learning4.py`) differ we follow the paper and say so:
//! the input encoding is the *concatenation* of both GRU layers' outputs (their code summed the
//! two final states); the whole interaction is the context (the paper's §4.1 "all actions since
//! the customer entered"; their code truncated to the last 10 turns, which a single causal pass
//! cannot do). As in their code, the four action heads apply leaky ReLU (slope 0.2, TensorFlow's
//! default) before the softmax, and the index heads are sigmoids.

pub mod affine;
pub mod baseline;
pub mod coreqa;
pub mod coreqa_based;
pub mod cpu;
pub mod decode;
pub mod dense;
pub mod encoder;
pub mod fused;
mod fused_tensorflow;
pub mod gru;
pub mod heads;
pub mod init;
pub mod input;
pub mod kernels;
pub mod proposed;

use candle_core::{Device, Tensor};
use candle_nn::VarBuilder;
use serde::{Deserialize, Serialize};

pub use gru::GruCell;

pub use baseline::Baseline;
pub use coreqa::{Coreqa, CoreqaConfig};
pub use coreqa_based::CoreqaBased;
pub use decode::{Decoded, fill_symbols};
pub use encoder::Encoder;
pub use gru::{Gru, GruStack};
pub use heads::ActionHeads;
pub use init::SeededInit;
pub use input::{InputBatch, Sequence};
pub use proposed::Proposed;

/// Which of the paper's systems a network is (§5.1), and the retrieve extension.
#[derive(Clone, Copy, Debug, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum System {
    Proposed,
    Baseline,
    /// COREQA as the authors built it for the paper (`coreqa_based`, `coreqa`).
    Coreqa,
    /// He et al.'s generation model with the retrieve mode, teacher forced (§5.1 read
    /// literally; `nets::coreqa`, `coreqa-retrieve`): an extension beside the reproduction.
    CoreqaRetrieve,
}

impl System {
    pub const ALL: [System; 4] =
        [System::Proposed, System::Baseline, System::Coreqa, System::CoreqaRetrieve];

    /// The paper's three systems: what `reproduce` trains unless told otherwise.
    pub const PAPER: [System; 3] = [System::Proposed, System::Baseline, System::Coreqa];

    /// The systems that output a speech cluster (proposed and baseline).
    pub const CLUSTERING: [System; 2] = [System::Proposed, System::Baseline];

    /// The name used on the command line and in files.
    pub fn name(self) -> &'static str {
        match self {
            System::Proposed => "proposed",
            System::Baseline => "baseline",
            System::Coreqa => "coreqa",
            System::CoreqaRetrieve => "coreqa-retrieve",
        }
    }

    /// Whether the system addresses the database with index heads, the has-information scalar
    /// and the copy step (the proposed system; COREQA reads it through its facts).
    pub fn uses_database(self) -> bool {
        self == System::Proposed
    }

    /// Whether the system says utterances word by word (both COREQAs) rather than a
    /// cluster's medoid.
    pub fn generates(self) -> bool {
        matches!(self, System::Coreqa | System::CoreqaRetrieve)
    }
}

impl std::fmt::Display for System {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

impl std::str::FromStr for System {
    type Err = String;

    fn from_str(s: &str) -> Result<System, String> {
        match s {
            "proposed" => Ok(System::Proposed),
            "baseline" => Ok(System::Baseline),
            "coreqa" => Ok(System::Coreqa),
            "coreqa-retrieve" => Ok(System::CoreqaRetrieve),
            other => Err(format!(
                "unknown system {other:?} (expected proposed, baseline, coreqa or coreqa-retrieve)"
            )),
        }
    }
}

/// How the two GRU layers' states at a turn form its input encoding.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum Encoding {
    /// Concatenated, `2 × hidden` wide: what the paper says (§4.3.1).
    #[default]
    Concatenate,
    /// Summed, `hidden` wide: what the authors' code does (`input_encoding[0] +
    /// input_encoding[1]`, `learning4.py`).
    Sum,
}

impl Encoding {
    pub fn name(self) -> &'static str {
        match self {
            Encoding::Concatenate => "concatenate",
            Encoding::Sum => "sum",
        }
    }

    pub fn from_name(name: &str) -> Option<Encoding> {
        match name {
            "concatenate" | "concat" => Some(Encoding::Concatenate),
            "sum" => Some(Encoding::Sum),
            _ => None,
        }
    }
}

/// How the proposed network's has-information scalar weighs the database's filled cells.
#[derive(Clone, Copy, Debug, Default, PartialEq, Eq, Serialize, Deserialize)]
#[serde(rename_all = "snake_case")]
pub enum HasInformation {
    /// Equation (1): Σᵢ Σⱼ cᵢ aⱼ Hᵢⱼ, the camera index weighting each camera's row.
    #[default]
    Equation1,
    /// Σᵢ Σⱼ aⱼ Hᵢⱼ, no camera weighting: what the run behind the paper computed (a bug of
    /// `learning4.py` fixed in 2021, c296750; `PROPOSED_PRED_WEIGHTED_DB_CONTENT_SUM` of the
    /// authors' `predictions-458.csv` matches this sum, not Eq. 1).
    Unweighted,
}

impl HasInformation {
    pub fn name(self) -> &'static str {
        match self {
            HasInformation::Equation1 => "equation1",
            HasInformation::Unweighted => "unweighted",
        }
    }

    pub fn from_name(name: &str) -> Option<HasInformation> {
        match name {
            "equation1" => Some(HasInformation::Equation1),
            "unweighted" => Some(HasInformation::Unweighted),
            _ => None,
        }
    }
}

/// The shape of a network.
#[derive(Clone, Copy, Debug, PartialEq, Serialize, Deserialize)]
pub struct NetConfig {
    /// Width of the (sparse) per-turn input vector, 2,226 in the paper.
    pub input_dim: usize,
    /// Units of every hidden layer (100 in §5.2).
    pub hidden: usize,
    /// Output classes of the speech head: the speech clusters plus silence.
    pub speech_classes: usize,
    /// Negative slope of the leaky ReLUs.
    pub leaky_slope: f64,
    /// How the GRU layers' states combine (run directories from before this field
    /// concatenated).
    #[serde(default)]
    pub encoding: Encoding,
    /// The proposed network's has-information scalar (other systems ignore it).
    #[serde(default)]
    pub has_information: HasInformation,
    /// The input window: the encoder reads the last `window` turns, front-padded with empty
    /// turns (the authors' `inputSeqLen = 10`), one example per turn; `None` reads the whole
    /// interaction so far in one causal pass.
    #[serde(default, skip_serializing_if = "Option::is_none")]
    pub window: Option<usize>,
    /// The equations and initialisation of every GRU of the network (run directories from
    /// before this field used PyTorch's).
    #[serde(default, skip_serializing_if = "GruCell::is_torch")]
    pub gru: GruCell,
}

impl NetConfig {
    /// The paper's network for an input width and a number of speech classes.
    pub fn paper(input_dim: usize, speech_classes: usize) -> NetConfig {
        NetConfig {
            input_dim,
            hidden: 100,
            speech_classes,
            leaky_slope: 0.2,
            encoding: Encoding::Concatenate,
            has_information: HasInformation::Equation1,
            window: None,
            gru: GruCell::Torch,
        }
    }

    /// Width of the input encoding: both GRU layers' outputs, concatenated or summed.
    pub fn encoding_dim(&self) -> usize {
        match self.encoding {
            Encoding::Concatenate => 2 * self.hidden,
            Encoding::Sum => self.hidden,
        }
    }
}

/// What a network outputs for every (interaction, turn) of a batch, rows in `b * steps + t`
/// order. The action heads hold leaky-ReLU activations, the softmax's inputs.
#[derive(Clone, Debug)]
pub struct Outputs {
    pub location: Tensor,
    pub formation: Tensor,
    pub target: Tensor,
    pub speech: Tensor,
    /// The proposed network's database addressing; `None` for the baseline.
    pub addressing: Option<Addressing>,
}

/// The proposed network's relevant-product selection (§4.3.2).
#[derive(Clone, Debug)]
pub struct Addressing {
    /// Camera index logits, `(rows, 3)`; the indices are their sigmoids.
    pub camera_logits: Tensor,
    /// Attribute index logits, `(rows, 15)`.
    pub attribute_logits: Tensor,
    /// Σᵢ Σⱼ cᵢ aⱼ Hᵢⱼ, `(rows, 1)`.
    pub has_information: Tensor,
}

/// Any system's network, as loaded from a run directory.
#[derive(Clone, Debug)]
pub enum Network {
    Proposed(Proposed),
    Baseline(Baseline),
    Coreqa(Box<Coreqa>),
    CoreqaBased(Box<CoreqaBased>),
}

impl Network {
    /// Builds the network of `system`, pulling its weights from `vb`. COREQA needs its decoder
    /// shape: use [`Network::build`].
    pub fn new(system: System, config: &NetConfig, vb: VarBuilder) -> candle_core::Result<Network> {
        Network::build(system, config, None, vb)
    }

    /// Builds any system's network; `coreqa` is required for COREQA and ignored otherwise.
    pub fn build(
        system: System,
        config: &NetConfig,
        coreqa: Option<&CoreqaConfig>,
        vb: VarBuilder,
    ) -> candle_core::Result<Network> {
        Ok(match system {
            System::Proposed => Network::Proposed(Proposed::new(config, vb)?),
            System::Baseline => Network::Baseline(Baseline::new(config, vb)?),
            System::CoreqaRetrieve => match coreqa {
                Some(c) => Network::Coreqa(Box::new(Coreqa::new(config, c, vb)?)),
                None => candle_core::bail!("coreqa-retrieve needs its decoder configuration"),
            },
            System::Coreqa => match coreqa {
                Some(c) => Network::CoreqaBased(Box::new(CoreqaBased::new(config, c, vb)?)),
                None => candle_core::bail!("coreqa needs its decoder configuration"),
            },
        })
    }

    pub fn system(&self) -> System {
        match self {
            Network::Proposed(_) => System::Proposed,
            Network::Baseline(_) => System::Baseline,
            Network::Coreqa(_) => System::CoreqaRetrieve,
            Network::CoreqaBased(_) => System::Coreqa,
        }
    }

    /// The speech-cluster systems' outputs. COREQA's depend on the database facts and the
    /// words said so far: see [`Coreqa::teacher`] and [`Coreqa::greedy`].
    pub fn forward(&self, batch: &InputBatch) -> candle_core::Result<Outputs> {
        match self {
            Network::Proposed(net) => net.forward(batch),
            Network::Baseline(net) => net.forward(batch),
            Network::Coreqa(_) | Network::CoreqaBased(_) => {
                candle_core::bail!("coreqa decodes with its database facts, not `forward`")
            }
        }
    }
}

/// The device the networks run on: CUDA when built with the `cuda` feature and a GPU is
/// present, otherwise the CPU.
pub fn default_device() -> Device {
    #[cfg(feature = "cuda")]
    {
        if let Ok(device) = Device::new_cuda(0) {
            return device;
        }
    }
    Device::Cpu
}
