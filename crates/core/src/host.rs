//! The machine a measurement ran on, for the records of benchmarks, campaigns and
//! distillation runs.

/// The git revision this build came from (`git rev-parse --short=12 HEAD`, with `-dirty` when
/// tracked files differ from it), recorded by `build.rs` for provenance in every written file.
pub const GIT_REVISION: &str = env!("SHEARGUARD_GIT_REVISION");

/// The compiler that built this (`rustc --version`), recorded by `build.rs`.
pub const RUSTC_VERSION: &str = env!("SHEARGUARD_RUSTC_VERSION");

/// The workspace root of the source tree this was built from (where `policies/`, `scenarios/`
/// and `.venv/` are): a search root for the ONNX Runtime library and the shipped files in tests.
pub const SOURCE_ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// The CPU model from /proc/cpuinfo and the logical CPU count.
pub fn machine() -> String {
    let model = std::fs::read_to_string("/proc/cpuinfo")
        .ok()
        .and_then(|s| {
            s.lines()
                .find(|l| l.starts_with("model name"))
                .and_then(|l| l.split(':').nth(1))
                .map(|s| s.trim().to_string())
        })
        .unwrap_or_else(|| "unknown CPU".into());
    let n = std::thread::available_parallelism()
        .map(|n| n.get())
        .unwrap_or(1);
    format!(
        "{model}, {n} logical CPUs, {} {}",
        std::env::consts::OS,
        std::env::consts::ARCH
    )
}
