//! ONNX Runtime for the policy files: finding the shared library, initialising `ort` once per
//! process, and running a policy session.
//!
//! The library is loaded at run time (`ort`'s `load-dynamic`), never linked or downloaded by the
//! build. It is the `libonnxruntime.so.1.31.1` of the pinned onnxruntime 1.31.1 wheel, which
//! [`SETUP_COMMAND`] installs (hash-checked) into `.venv/`. Search order:
//! 1. a path given with [`set_library_path`] (the CLI's `--ort-lib`);
//! 2. the environment variable `ORT_DYLIB_PATH`;
//! 3. `.venv/lib/python3*/site-packages/onnxruntime/capi/libonnxruntime.so*` under the current
//!    directory, the directories above the executable, and the crate's source directory.

use crate::format::policy::{N_ACTIONS, PolicyError};
use ort::environment::Environment;
use ort::session::Session;
use ort::value::TensorRef;
use std::collections::BTreeMap;
use std::path::{Path, PathBuf};
use std::sync::{Mutex, OnceLock};

/// The ONNX Runtime version the project pins (the wheel `onnxruntime==1.31.1`).
pub const ORT_VERSION: &str = "1.31.1";
/// The library file inside the wheel.
pub const LIBRARY_FILE: &str = "libonnxruntime.so.1.31.1";
/// The set-up command that installs the library (from the repository root).
pub const SETUP_COMMAND: &str = "bash scripts/setup-onnxruntime.sh";
/// The environment variable naming the library.
pub const ENV_VAR: &str = "ORT_DYLIB_PATH";

static OVERRIDE: Mutex<Option<PathBuf>> = Mutex::new(None);
static ENVIRONMENT: OnceLock<Result<(PathBuf, Environment), String>> = OnceLock::new();

fn runtime_err(reason: impl Into<String>) -> PolicyError {
    PolicyError::Runtime {
        reason: reason.into(),
    }
}

/// Use this library file (takes precedence over `ORT_DYLIB_PATH` and `.venv/`). Effective only
/// before the runtime is first initialised.
pub fn set_library_path(path: impl Into<PathBuf>) {
    *OVERRIDE.lock().unwrap_or_else(|e| e.into_inner()) = Some(path.into());
}

/// The library in `ROOT/.venv/lib/python3*/site-packages/onnxruntime/capi/` (the pinned version
/// first, else the newest `libonnxruntime.so*`).
pub fn find_in_venv(root: &Path) -> Option<PathBuf> {
    let lib = root.join(".venv").join("lib");
    let mut pythons: Vec<PathBuf> = std::fs::read_dir(&lib)
        .ok()?
        .filter_map(|e| e.ok())
        .filter(|e| e.file_name().to_string_lossy().starts_with("python3"))
        .map(|e| e.path())
        .collect();
    pythons.sort();
    for py in pythons.iter().rev() {
        let capi = py.join("site-packages/onnxruntime/capi");
        let exact = capi.join(LIBRARY_FILE);
        if exact.is_file() {
            return Some(exact);
        }
        let mut libs: Vec<PathBuf> = std::fs::read_dir(&capi)
            .into_iter()
            .flatten()
            .filter_map(|e| e.ok())
            .filter(|e| {
                e.file_name()
                    .to_string_lossy()
                    .starts_with("libonnxruntime.so")
            })
            .map(|e| e.path())
            .collect();
        libs.sort();
        if let Some(l) = libs.pop() {
            return Some(l);
        }
    }
    None
}

/// The directories searched for `.venv/`, in order.
fn search_roots() -> Vec<PathBuf> {
    let mut roots = Vec::new();
    if let Ok(cwd) = std::env::current_dir() {
        roots.push(cwd);
    }
    if let Ok(exe) = std::env::current_exe() {
        // target/release/shearguard, target/release/deps/integration-…: up to the checkout.
        roots.extend(exe.ancestors().skip(1).take(4).map(Path::to_path_buf));
    }
    roots.push(PathBuf::from(shearguard_core::host::SOURCE_ROOT));
    roots.dedup();
    roots
}

/// The error for a missing library: what was searched and how to install it.
fn missing(searched: &[PathBuf]) -> PolicyError {
    runtime_err(format!(
        "the ONNX Runtime {ORT_VERSION} library ({LIBRARY_FILE}) was not found (searched --ort-lib, \
         ${ENV_VAR}, and .venv/lib/python3*/site-packages/onnxruntime/capi/ under {}); install it \
         with `{SETUP_COMMAND}` in the shearguard checkout, or point --ort-lib or ${ENV_VAR} at it",
        searched
            .iter()
            .map(|p| p.display().to_string())
            .collect::<Vec<_>>()
            .join(", ")
    ))
}

/// Locate the library (see the module docs) without loading it.
///
/// # Errors
/// [`PolicyError::Runtime`] saying what was searched and how to install it; a path given by
/// `--ort-lib` or `ORT_DYLIB_PATH` that does not exist is an error too (no silent fallback).
pub fn locate() -> Result<PathBuf, PolicyError> {
    let given = OVERRIDE.lock().unwrap_or_else(|e| e.into_inner()).clone();
    if let Some(p) = given {
        return if p.is_file() {
            Ok(p)
        } else {
            Err(runtime_err(format!(
                "--ort-lib {}: no such file",
                p.display()
            )))
        };
    }
    if let Some(p) = std::env::var_os(ENV_VAR).filter(|v| !v.is_empty()) {
        let p = PathBuf::from(p);
        return if p.is_file() {
            Ok(p)
        } else {
            Err(runtime_err(format!(
                "{ENV_VAR}={}: no such file (unset it to search .venv/, or run `{SETUP_COMMAND}`)",
                p.display()
            )))
        };
    }
    let roots = search_roots();
    roots
        .iter()
        .find_map(|r| find_in_venv(r))
        .ok_or_else(|| missing(&roots))
}

/// Whether the library can be located (for tests that need it).
pub fn available() -> bool {
    locate().is_ok()
}

/// The process's ONNX Runtime environment (loading the library on first use).
///
/// # Errors
/// [`PolicyError::Runtime`] if the library is missing, does not load, or is too old.
pub fn environment() -> Result<&'static Environment, PolicyError> {
    let r = ENVIRONMENT.get_or_init(|| {
        let path = locate().map_err(|e| e.to_string())?;
        let builder = ort::init_from(&path).map_err(|e| {
            format!(
                "ONNX Runtime: loading {}: {e} (expected the onnxruntime {ORT_VERSION} wheel's \
                 {LIBRARY_FILE}; run `{SETUP_COMMAND}`)",
                path.display()
            )
        })?;
        // Telemetry off: Microsoft's builds enable it by default and write a device id and an
        // event database under ~/.cache (seen with strace); an avionics daemon must not.
        let env = builder
            .with_name("shearguard")
            .with_telemetry(false)
            .build()
            .map_err(|e| format!("ONNX Runtime: creating the environment: {e}"))?;
        Ok((path, env))
    });
    match r {
        Ok((_, env)) => Ok(env),
        // `locate` errors are already "ONNX Runtime: …"; keep one prefix.
        Err(e) => Err(runtime_err(
            e.strip_prefix("ONNX Runtime: ").unwrap_or(e).to_string(),
        )),
    }
}

/// The library the process loaded, once [`environment`] has succeeded.
pub fn loaded_library() -> Option<&'static Path> {
    match ENVIRONMENT.get() {
        Some(Ok((p, _))) => Some(p.as_path()),
        _ => None,
    }
}

/// The model must have exactly one `what` named `name`: float32 `[batch, width]`.
fn check_outlets(
    outlets: &[ort::value::Outlet],
    name: &str,
    width: usize,
    what: &str,
) -> Result<(), PolicyError> {
    let names: Vec<&str> = outlets.iter().map(|o| o.name()).collect();
    if names != [name] {
        return Err(PolicyError::Format {
            reason: format!("the model's {what}s are {names:?}, expected one `{name}`"),
        });
    }
    let ty = outlets[0].dtype();
    let ok_type = ty.tensor_type() == Some(ort::value::TensorElementType::Float32);
    let shape = ty.tensor_shape().map(|s| s.to_vec()).unwrap_or_default();
    // The batch dimension is dynamic (−1) or fixed; the channel dimension must match.
    if !ok_type || shape.len() != 2 || shape[1] != width as i64 {
        return Err(PolicyError::Format {
            reason: format!(
                "the model's {what} `{name}` is {ty:?}, expected float32 [batch, {width}]"
            ),
        });
    }
    Ok(())
}

/// A policy file running in ONNX Runtime: `obs [n, n_obs]` → `action [n, 4]`.
#[derive(Debug)]
pub struct PolicySession {
    session: Session,
    n_obs: usize,
}

impl PolicySession {
    /// A session over the bytes of a policy file whose input has `n_obs` channels (one intra-
    /// and inter-op thread: a policy is tiny, and campaigns run many in parallel).
    ///
    /// # Errors
    /// [`PolicyError::Runtime`] if the runtime is missing or refuses the model.
    pub fn from_bytes(bytes: &[u8], n_obs: usize) -> Result<Self, PolicyError> {
        let env = environment()?;
        let fail = |what: &str, e: &dyn std::fmt::Display| runtime_err(format!("{what}: {e}"));
        let session = Session::builder(env)
            .map_err(|e| fail("creating a session", &e))?
            .with_intra_threads(1)
            .map_err(|e| fail("setting the intra-op threads", &e))?
            .with_inter_threads(1)
            .map_err(|e| fail("setting the inter-op threads", &e))?
            .commit_from_memory(bytes)
            .map_err(|e| fail("loading the model", &e))?;
        check_outlets(session.inputs(), crate::format::onnx::INPUT, n_obs, "input")?;
        check_outlets(
            session.outputs(),
            crate::format::onnx::OUTPUT,
            N_ACTIONS,
            "output",
        )?;
        Ok(Self { session, n_obs })
    }

    /// Observation channels.
    pub fn n_obs(&self) -> usize {
        self.n_obs
    }

    /// Run `n` observations (row-major `n × n_obs`).
    ///
    /// # Errors
    /// [`PolicyError::Runtime`] on a size mismatch or a runtime failure.
    pub fn run(&mut self, obs: &[f32], n: usize) -> Result<Vec<[f32; N_ACTIONS]>, PolicyError> {
        if n == 0 || obs.len() != n * self.n_obs {
            return Err(runtime_err(format!(
                "a batch of {n} × {} observations needs {} numbers, got {}",
                self.n_obs,
                n * self.n_obs,
                obs.len()
            )));
        }
        let input = TensorRef::from_array_view(([n, self.n_obs], obs))
            .map_err(|e| runtime_err(format!("input tensor: {e}")))?;
        let out = self
            .session
            .run(ort::inputs![crate::format::onnx::INPUT => input])
            .map_err(|e| runtime_err(format!("running the policy: {e}")))?;
        let (shape, y) = out[crate::format::onnx::OUTPUT]
            .try_extract_tensor::<f32>()
            .map_err(|e| runtime_err(format!("reading `action`: {e}")))?;
        if shape.len() != 2 || shape[0] as usize != n || shape[1] as usize != N_ACTIONS {
            return Err(runtime_err(format!(
                "`action` has shape {shape:?}, expected [{n}, {N_ACTIONS}]"
            )));
        }
        Ok(y.chunks_exact(N_ACTIONS)
            .map(|c| [c[0], c[1], c[2], c[3]])
            .collect())
    }

    /// The model's custom metadata as ONNX Runtime reads it.
    ///
    /// # Errors
    /// [`PolicyError::Runtime`].
    pub fn custom_metadata(&self) -> Result<BTreeMap<String, String>, PolicyError> {
        let m = self
            .session
            .metadata()
            .map_err(|e| runtime_err(format!("metadata: {e}")))?;
        let keys = m
            .custom_keys()
            .map_err(|e| runtime_err(format!("metadata keys: {e}")))?;
        Ok(keys
            .into_iter()
            .filter_map(|k| m.custom(&k).map(|v| (k, v)))
            .collect())
    }
}

/// Inference timings of one policy file.
#[derive(Debug, Clone, serde::Serialize)]
pub struct InferenceBench {
    /// The file's size, bytes.
    pub file_bytes: usize,
    /// Observation channels.
    pub n_obs: usize,
    /// Hidden widths.
    pub hidden: Vec<usize>,
    /// Batch size of the batch timings.
    pub batch: usize,
    /// ONNX Runtime, one observation per run, µs (median of the repetitions).
    pub ort_single_us: f64,
    /// ONNX Runtime, one batch per run, µs.
    pub ort_batch_us: f64,
    /// The pure-Rust forward, one observation, µs.
    pub rust_single_us: f64,
    /// The pure-Rust forward, one batch, µs.
    pub rust_batch_us: f64,
    /// max |ORT − Rust| over the batch.
    pub max_abs_diff: f32,
    /// The library used.
    pub library: String,
}

/// Time single-sample and batch inference of a policy file in ONNX Runtime and in Rust
/// (benchmarks only; the median of `reps` repetitions of `iters` runs each).
///
/// # Errors
/// [`PolicyError`] if the file does not parse or the runtime fails.
pub fn bench(
    bytes: &[u8],
    batch: usize,
    iters: usize,
    reps: usize,
) -> Result<InferenceBench, PolicyError> {
    use rand::{Rng, SeedableRng};
    let net = crate::format::onnx::from_onnx_bytes(bytes)?;
    let d = net.n_obs();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(1);
    let obs: Vec<f32> = (0..batch.max(1) * d)
        .map(|i| net.obs_mean[i % d] + rng.random_range(-2.0f32..2.0) * net.obs_std()[i % d])
        .collect();
    let mut s = PolicySession::from_bytes(bytes, d)?;
    let iters = iters.max(1);
    let median = |mut f: Box<dyn FnMut() -> Result<(), PolicyError> + '_>| {
        let mut t = Vec::new();
        for _ in 0..reps.max(1) {
            let t0 = std::time::Instant::now();
            for _ in 0..iters {
                f()?;
            }
            t.push(t0.elapsed().as_secs_f64() * 1e6 / iters as f64);
        }
        t.sort_by(f64::total_cmp);
        Ok::<f64, PolicyError>(t[t.len() / 2])
    };
    let one = &obs[..d];
    let ort_single_us = median(Box::new(|| s.run(one, 1).map(drop)))?;
    let ort_batch_us = median(Box::new(|| s.run(&obs, batch).map(drop)))?;
    let rust_single_us = median(Box::new(|| {
        std::hint::black_box(net.forward(std::hint::black_box(one)));
        Ok(())
    }))?;
    let rust_batch_us = median(Box::new(|| {
        std::hint::black_box(net.forward_batch(std::hint::black_box(&obs), batch));
        Ok(())
    }))?;
    let a = s.run(&obs, batch)?;
    let b = net.forward_batch(&obs, batch);
    let max_abs_diff = a
        .iter()
        .flatten()
        .zip(b.iter().flatten())
        .map(|(x, y)| (x - y).abs())
        .fold(0.0f32, f32::max);
    Ok(InferenceBench {
        file_bytes: bytes.len(),
        n_obs: d,
        hidden: net.hidden.iter().map(|h| h.n_out).collect(),
        batch,
        ort_single_us,
        ort_batch_us,
        rust_single_us,
        rust_batch_us,
        max_abs_diff,
        library: loaded_library()
            .map(|p| p.display().to_string())
            .unwrap_or_default(),
    })
}
