//! The `--precision` flag of `train`, `eval`, `bench` and `reproduce`.

use clap::Args;
use learning::Precision;

/// The flag itself, flattened into each command's arguments.
#[derive(Args, Clone, Copy)]
pub struct Flag {
    /// Arithmetic of the network's matrix products: f32, bf16 (Intel AMX
    /// tiles or AVX512-BF16 dot products, f32 accumulation) or auto (bf16
    /// where this machine runs it).
    #[arg(long = "precision", value_name = "PRECISION", default_value = "f32", value_parser = parse)]
    pub value: Precision,
}

/// Parses `f32`, `bf16` or `auto` (bf16 where this machine runs it, else
/// f32); bf16 on a machine with neither unit is refused here, with why.
pub fn parse(s: &str) -> Result<Precision, String> {
    match s {
        "auto" => Ok(Precision::auto()),
        _ => s
            .parse::<Precision>()
            .ok()
            .ok_or_else(|| format!("`{s}` is not a precision: f32, bf16 or auto"))?
            .check()
            .map_err(|e| e.to_string()),
    }
}
