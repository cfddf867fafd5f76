//! MAASA and D2MAV-A in dfdx: the networks ([`net`]) on fused operations of
//! dfdx's tape ([`ops`], with their own forward and backward passes on gemm
//! and SIMD kernels), tape-free inference ([`infer`]), heterogeneous PPO
//! with GAE and the joint intent loss ([`ppo`]), kickstarting towards a
//! non-learned teacher ([`kickstart`]), parallel lockstep rollouts
//! ([`rollout`], [`Trainer`]), checkpoints ([`checkpoint`]) and a trained
//! model as an `agents::Policy` ([`LearnedPolicy`]).
//!
//! ```no_run
//! use learning::{Framework, TrainConfig, Trainer};
//! use scenarios::Scenario;
//!
//! let config = TrainConfig::new(Framework::Maasa, 100, 7);
//! let mut trainer = Trainer::new(Scenario::builtin("a")?, config)?;
//! while trainer.episode() < 100 {
//!     let report = trainer.step()?;
//!     for (episode, e) in &report.episodes {
//!         let _ = (episode, e.score);
//!     }
//! }
//! let bytes = trainer.checkpoint()?; // a safetensors file, to write where you like
//! # let _ = bytes;
//! # Ok::<(), Box<dyn std::error::Error>>(())
//! ```

pub mod arch;
pub mod batch;
pub mod checkpoint;
mod forward;
pub mod infer;
pub mod kickstart;
mod layers;
pub mod net;
pub mod ops;
pub mod params;
mod policy;
pub mod ppo;
pub mod program;
pub mod rollout;
pub mod run_folder;
mod train;

pub use arch::Framework;
pub use checkpoint::CheckpointError;
pub use kernels::{bf16_unit, vector_isa, with_precision, Precision, PrecisionUnavailable};
pub use net::Network;
pub use ops::Attention;
pub use policy::LearnedPolicy;
pub use ppo::{Init, PpoConfig, UpdateStats};
pub use train::{EpisodeSummary, Preset, TrainConfig, TrainError, Trainer, UpdateReport};
