//! The arithmetic of the products, per thread ([`with_precision`]), and
//! what this machine runs them on ([`vector_isa`], [`bf16_unit`]).

use crate::bf16;
use serde::{Deserialize, Serialize};
use std::cell::Cell;

/// The arithmetic of the matrix products (forward and backward); biases,
/// activations, softmax, losses, the optimiser and the weights stay f32.
///
/// ```
/// use kernels::Precision;
/// assert_eq!("bf16".parse::<Precision>().ok(), Some(Precision::Bf16));
/// assert_eq!(Precision::default(), Precision::F32);
/// // `auto` is bf16 only where this machine runs it.
/// assert!(Precision::auto().supported());
/// ```
#[derive(strum::IntoStaticStr, strum::EnumString, strum::VariantArray)]
#[strum(serialize_all = "kebab-case")]
#[derive(Debug, Clone, Copy, Default, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "kebab-case")]
pub enum Precision {
    /// f32 throughout (gemm's AVX-512 / AVX2 kernels).
    #[default]
    F32,
    /// Inputs rounded to bf16 (to nearest, ties to even), products summed
    /// in f32, on Intel AMX tiles or else AVX512-BF16 dot products
    /// ([`bf16_unit`]): relative error about 2⁻⁸ per product against f32;
    /// subnormal inputs count as 0 (as both units read them). Needs a CPU
    /// with AMX-BF16 (and an OS that grants it) or AVX512-BF16.
    Bf16,
}

/// A precision this machine cannot run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("bf16 precision needs Intel AMX (amx_bf16 and amx_tile in /proc/cpuinfo, and Linux ≥ 5.16 granting tile data) or AVX512-BF16 (avx512_bf16 in /proc/cpuinfo); this machine has neither: use f32")]
pub struct PrecisionUnavailable;

impl Precision {
    /// The name used in flags and reports.
    pub fn name(self) -> &'static str {
        self.into()
    }

    /// Whether this machine runs it.
    pub fn supported(self) -> bool {
        self == Precision::F32 || bf16::available()
    }

    /// `Ok(self)` when this machine runs it.
    pub fn check(self) -> Result<Self, PrecisionUnavailable> {
        if self.supported() {
            Ok(self)
        } else {
            Err(PrecisionUnavailable)
        }
    }

    /// The fastest precision this machine runs: bf16 where it runs, else f32.
    pub fn auto() -> Self {
        if Precision::Bf16.supported() {
            Precision::Bf16
        } else {
            Precision::F32
        }
    }
}

/// The vector instructions this machine's f32 kernels run on, as they
/// pick them at run time (gemm's products with its `x86-v4` kernels, and
/// the element-wise kernels' `multiversion` targets): `"AVX-512"`,
/// `"AVX2+FMA"` or `"scalar"` on x86-64, the architecture's name elsewhere.
/// A seeded run is bit for bit the same on machines of one CPU kind; where
/// this (or the caches, which set gemm's blocking) differs, the products
/// can sum in another order and the run is another run.
///
/// ```
/// let isa = kernels::vector_isa();
/// assert!(["AVX-512", "AVX2+FMA", "scalar"].contains(&isa) || !cfg!(target_arch = "x86_64"));
/// ```
pub fn vector_isa() -> &'static str {
    #[cfg(target_arch = "x86_64")]
    {
        use std::arch::is_x86_feature_detected as has;
        if has!("avx512f") && has!("avx512bw") && has!("avx512vl") {
            "AVX-512"
        } else if has!("avx2") && has!("fma") {
            "AVX2+FMA"
        } else {
            "scalar"
        }
    }
    #[cfg(not(target_arch = "x86_64"))]
    {
        std::env::consts::ARCH
    }
}

/// The unit this machine runs bf16 products on, by name: `"AMX-BF16"`
/// (Intel AMX tiles, preferred), `"AVX512-BF16"` (dot products on vector
/// registers) or `None` (then [`Precision::Bf16`] is not supported).
///
/// ```
/// assert_eq!(kernels::bf16_unit().is_some(), kernels::Precision::Bf16.supported());
/// ```
pub fn bf16_unit() -> Option<&'static str> {
    bf16::unit().map(bf16::Unit::name)
}

thread_local! {
    static PRECISION: Cell<Precision> = const { Cell::new(Precision::F32) };
}

/// Runs `f` with the products of this thread in precision `p` (the
/// precision before is restored after, also on a panic). Work `f` hands to
/// other threads carries it explicitly.
pub fn with_precision<R>(p: Precision, f: impl FnOnce() -> R) -> R {
    struct Restore(Precision);
    impl Drop for Restore {
        fn drop(&mut self) {
            PRECISION.set(self.0);
        }
    }
    let _restore = Restore(PRECISION.replace(p));
    f()
}

/// The precision of this thread's products.
pub fn precision() -> Precision {
    PRECISION.get()
}
