//! `shearguard-daemon`: the onboard build of the advisory/command daemon. The same daemon as
//! `shearguard daemon`, without the simulator, learning, distillation or plotting:
//! `cargo build --release -p shearguard-endpoints --bin shearguard-daemon`.

use clap::Parser;
use shearguard_endpoints::daemon::cli::{self, DaemonArgs};
use std::process::ExitCode;

#[derive(Parser)]
#[command(
    name = "shearguard-daemon",
    version,
    about = "The shearguard windshear advisory/command daemon (MAVLink), onboard build"
)]
struct Cli {
    #[command(flatten)]
    daemon: DaemonArgs,
    /// The ONNX Runtime 1.31 library for a policy file (default: $ORT_DYLIB_PATH, else the
    /// .venv/ that `bash scripts/setup-onnxruntime.sh` fills).
    #[arg(long, value_name = "PATH")]
    ort_lib: Option<std::path::PathBuf>,
}

fn main() -> ExitCode {
    let c = Cli::parse();
    if let Some(p) = &c.ort_lib {
        shearguard_guidance::onnx_runtime::set_library_path(p);
    }
    match cli::run(c.daemon) {
        Ok(code) => code,
        Err(e) => {
            eprintln!("error: {e:#}");
            ExitCode::from(2)
        }
    }
}
