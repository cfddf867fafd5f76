//! The network's architecture in numbers: its widths, the slope of its
//! leaky ReLUs, and which of the two networks ([`Framework`]). The layer
//! table (`net.rs`) and the pass (`forward.rs`) both read them here.

use serde::{Deserialize, Serialize};

/// The leaky ReLU slope (the paper's Table I).
pub const LEAKY_SLOPE: f32 = 0.2;
/// Width of the preprocessing, intent and attention layers.
pub const HIDDEN: usize = 128;
/// Width of the two layers before the heads.
pub const TRUNK: usize = 256;
/// Number of actions.
pub const ACTIONS: usize = 3;

/// Which of the two networks.
#[derive(
    Debug,
    Clone,
    Copy,
    PartialEq,
    Eq,
    Hash,
    Serialize,
    Deserialize,
    strum::IntoStaticStr,
    strum::EnumString,
    strum::VariantArray,
)]
#[serde(rename_all = "kebab-case")]
#[strum(serialize_all = "kebab-case")]
pub enum Framework {
    /// With the intent head, trained jointly with the cross-entropy loss.
    Maasa,
    /// Without it (L_CE = 0).
    D2mavA,
}

impl Framework {
    /// Whether the network has and trains an intent head.
    pub fn has_intent(self) -> bool {
        self == Framework::Maasa
    }

    /// The command-line name.
    pub fn name(self) -> &'static str {
        self.into()
    }
}
