//! The machine a stage computed on, for reports and stage files: a seeded
//! run is bit for bit the same on one CPU kind, and another run on another
//! (ARCHITECTURE.md, "Determinism"), so a figure names where it was made.

/// `CPU, N threads, vector ISA[, bf16 unit]`, e.g.
/// `Intel(R) Xeon(R) Processor, 2 threads, AVX-512, AMX-BF16` or
/// `AMD EPYC, 2 threads, AVX-512, AVX512-BF16`.
pub fn describe() -> String {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get());
    let bf16 = learning::bf16_unit().map(|u| format!(", {u}")).unwrap_or_default();
    format!("{}, {threads} threads, {}{bf16}", cpu(), learning::vector_isa())
}

#[cfg(any(target_arch = "x86", target_arch = "x86_64"))]
fn cpu() -> String {
    raw_cpuid::CpuId::new()
        .get_processor_brand_string()
        .map(|b| b.as_str().trim().to_owned())
        .filter(|b| !b.is_empty())
        .unwrap_or_else(|| "x86 CPU without a brand string".to_owned())
}

#[cfg(not(any(target_arch = "x86", target_arch = "x86_64")))]
fn cpu() -> String {
    format!("{} CPU", std::env::consts::ARCH)
}

#[cfg(test)]
mod tests {
    #[test]
    fn a_machine_names_its_threads_and_vector_isa() {
        let m = super::describe();
        assert!(m.contains(" threads, "), "{m}");
        assert!(m.contains(learning::vector_isa()), "{m}");
    }
}
