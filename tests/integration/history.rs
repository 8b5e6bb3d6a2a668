//! Policies with an observation history (`observation_history`): the files without it fly as
//! they did (the shipped `ar-ppo-ops.onnx` and the `l20-daggermr-s1` run: every action is the
//! runtime's on the layout vector of the latest observation, bit for bit), the stack the
//! campaign's controller, the daemon's controller and the training environment carry is the
//! same (and is the stack an independent index computation gives), and a file that does not fit
//! is refused naming the file and the key.

use crate::onnx::runtime_or_skip;
use crate::util::temp_dir;
use shearguard::contract::{ControlInput, Controller, EpisodeContext};
use shearguard::control::onnx_policy::{NetPolicy, OnnxPolicy};
use shearguard::control::{self, rta::RtaMode};
use shearguard::episode::{self, WarningMode};
use shearguard::format::history::{self, ObsHistory};
use shearguard::format::obs::{ObsLayout, action_bounds, controls_of};
use shearguard::format::onnx::write_onnx;
use shearguard::format::policy::{PolicyNet, RandomSpec};
use shearguard::onnx_runtime::PolicySession;
use shearguard::sim::actuators::Controls;
use shearguard::sim::aircraft::Aircraft;
use std::path::{Path, PathBuf};
use std::sync::{Arc, Mutex};

/// Records what a controller is given and what it commands.
struct Recorder {
    inner: Box<dyn Controller>,
    seen: Arc<Mutex<Vec<(ControlInput, Controls)>>>,
}

impl Controller for Recorder {
    fn name(&self) -> String {
        self.inner.name()
    }
    fn reset(&mut self, ctx: &EpisodeContext) {
        self.inner.reset(ctx);
    }
    fn command(&mut self, i: &ControlInput) -> Controls {
        let c = self.inner.command(i);
        self.seen.lock().unwrap().push((*i, c));
        c
    }
}

/// The inputs and commands of `spec` flying `scenario` in a campaign's episode (detector
/// warning, seed 3), and the episode's context.
fn flown(spec: &str, scenario: &str) -> (Vec<(ControlInput, Controls)>, EpisodeContext) {
    let sc = shearguard::scenario::load(scenario).unwrap();
    let seen = Arc::new(Mutex::new(Vec::new()));
    let mut rec = Recorder {
        inner: control::build_for(spec, &sc).unwrap(),
        seen: seen.clone(),
    };
    let _ = episode::fly(&sc, &mut rec, WarningMode::Detector, Some(3));
    let mut ctx = episode::context(&sc, 3);
    ctx.wind_seed = Some(3);
    ctx.detector_warning = true;
    let v = seen.lock().unwrap().clone();
    (v, ctx)
}

/// A random policy over `layout` with `history`, its normaliser fitted to `rows` (layout
/// vectors of real observations) so that its inputs are not all clipped.
fn history_net(layout: ObsLayout, h: &ObsHistory, rows: &[Vec<f32>], seed: u64) -> PolicyNet {
    let (lo, hi) = action_bounds(&Aircraft::b737_800("paper").unwrap().profile);
    let fields = history::input_fields(layout, Some(h));
    let mut net = PolicyNet::random(
        &RandomSpec {
            layout: layout.name().into(),
            obs_names: fields.iter().map(|f| f.0.clone()).collect(),
            obs_units: fields.iter().map(|f| f.1.into()).collect(),
            hidden: vec![32],
            action_low: lo,
            action_high: hi,
        },
        seed,
    );
    let w = layout.len();
    let n = rows.len() as f32;
    let mean: Vec<f32> = (0..w)
        .map(|j| rows.iter().map(|r| r[j]).sum::<f32>() / n)
        .collect();
    let var: Vec<f32> = (0..w)
        .map(|j| rows.iter().map(|r| (r[j] - mean[j]).powi(2)).sum::<f32>() / n + 1e-4)
        .collect();
    net.obs_mean = (0..h.frames).flat_map(|_| mean.clone()).collect();
    net.obs_var = (0..h.frames).flat_map(|_| var.clone()).collect();
    let (k, v) = history::history_metadata(layout, h);
    net.metadata.insert(k, v);
    net
}

fn layout_rows(
    seen: &[(ControlInput, Controls)],
    layout: ObsLayout,
    heading: f64,
) -> Vec<Vec<f32>> {
    seen.iter()
        .filter(|(i, _)| i.warning_since_s.is_some())
        .map(|(i, _)| {
            let mut v = vec![0.0; layout.len()];
            layout.write(&i.obs, heading, &mut v);
            v
        })
        .collect()
}

/// The shipped file and the candidate of the last learning round carry no history key: the
/// controller's every action in a campaign episode is the runtime's on the layout vector of the
/// observation of that decision alone, bit for bit (what the controller computed before the
/// history existed), and the Rust controller's is the Rust forward's on it.
#[test]
fn files_without_history_fly_exactly_as_before() {
    if !runtime_or_skip("files_without_history_fly_exactly_as_before") {
        return;
    }
    let root = Path::new(env!("CARGO_MANIFEST_DIR"));
    for file in [
        "policies/ar-ppo-ops.onnx",
        "policies/ops/runs/l20-daggermr-s1/policy.onnx",
    ] {
        let path = root.join(file);
        let p = OnnxPolicy::load(&path, None).unwrap();
        assert_eq!(p.history(), None, "{file}");
        let layout = p.layout();
        let spec = format!("onnx-bare:{}", path.display());
        let (seen, ctx) = flown(&spec, "paper-severe");
        let bytes = std::fs::read(&path).unwrap();
        let mut session = PolicySession::from_bytes(&bytes, layout.len()).unwrap();
        let net = shearguard::format::onnx::read_onnx(&path).unwrap();
        let mut rust = NetPolicy::new(net.clone(), None).unwrap();
        rust.reset(&ctx);
        let mut escape = 0;
        for (i, c) in &seen {
            let r = rust.command(i);
            let Some(_) = i.warning_since_s else {
                assert_eq!(*c, ctx.trim, "{file}: trim before the warning");
                continue;
            };
            escape += 1;
            let mut v = vec![0.0; layout.len()];
            layout.write(&i.obs, ctx.initial_heading_rad, &mut v);
            assert_eq!(*c, controls_of(&session.run(&v, 1).unwrap()[0]), "{file}");
            assert_eq!(
                r,
                controls_of(&net.forward(&v)),
                "{file}: the Rust controller"
            );
        }
        assert!(escape > 50, "{file}: {escape} decisions in the escape");
    }
}

/// The stack's frames against an index computation over the decisions of the escape, through
/// the runtime: the campaign's controller (`onnx-bare:`, built by `build_for`), the daemon's
/// (`monitored_policy` at the daemon's tick, the monitor off) and the Rust one give the same
/// actions for the same observations, a new warning starts a new stack, and the history
/// changes the actions (the test would see a controller that ignored it).
#[test]
fn the_campaign_the_daemon_and_the_reference_stack_alike() {
    if !runtime_or_skip("the_campaign_the_daemon_and_the_reference_stack_alike") {
        return;
    }
    let layout = ObsLayout::Operational;
    let h = ObsHistory::new(4, 0.3).unwrap();
    let (seen, ctx) = flown("procedure", "paper-severe");
    let heading = ctx.initial_heading_rad;
    let net = history_net(layout, &h, &layout_rows(&seen, layout, heading), 11);
    let dir = temp_dir("history-alike");
    let path = dir.join("h.onnx");
    write_onnx(&net, &path).unwrap();
    // The procedure's escape, then the warning cleared and raised again (a second escape).
    let mut inputs: Vec<ControlInput> = seen.iter().map(|(i, _)| *i).collect();
    let first = inputs
        .iter()
        .position(|i| i.warning_since_s.is_some())
        .unwrap();
    let n = inputs.len();
    let second = first + 140;
    let second_since = inputs[second].obs.t_s;
    for (k, i) in inputs.iter_mut().enumerate().skip(first + 120) {
        i.warning_since_s = (k >= second).then_some(second_since);
    }
    assert!(n > second + 60, "{n} decisions");

    let sc = shearguard::scenario::load("paper-severe").unwrap();
    let mut campaign = control::build_for(&format!("onnx-bare:{}", path.display()), &sc).unwrap();
    let profile = Aircraft::b737_800("paper").unwrap().profile;
    let daemon_period = shearguard::daemon::config::DETECTOR_SAMPLE_PERIOD_S;
    let mut daemon =
        control::monitored_policy(&path, &profile, RtaMode::Off, daemon_period).unwrap();
    let mut rust = NetPolicy::new(net.clone(), None).unwrap();
    for c in [
        &mut *campaign,
        &mut daemon as &mut dyn Controller,
        &mut rust,
    ] {
        c.reset(&ctx);
    }
    let bytes = std::fs::read(&path).unwrap();
    let mut session = PolicySession::from_bytes(&bytes, h.frames * layout.len()).unwrap();
    let every = 3; // 0.3 s at the 0.1 s control period
    let mut escape: Vec<Vec<f32>> = Vec::new();
    let mut differs = 0;
    for i in &inputs {
        let a = campaign.command(i);
        let b = daemon.command(i);
        let r = rust.command(i);
        let Some(_) = i.warning_since_s else {
            escape.clear();
            assert_eq!(a, ctx.trim);
            continue;
        };
        let mut v = vec![0.0; layout.len()];
        layout.write(&i.obs, heading, &mut v);
        escape.push(v.clone());
        let last = escape.len() - 1;
        let stacked: Vec<f32> = (0..h.frames)
            .flat_map(|k| escape[last.saturating_sub(k * every)].clone())
            .collect();
        let want = controls_of(&session.run(&stacked, 1).unwrap()[0]);
        assert_eq!(a, want, "campaign controller at t {}", i.obs.t_s);
        assert_eq!(b, want, "daemon controller at t {}", i.obs.t_s);
        let rf = controls_of(&net.forward(&stacked));
        assert_eq!(r, rf, "Rust controller at t {}", i.obs.t_s);
        let now_only: Vec<f32> = (0..h.frames).flat_map(|_| v.clone()).collect();
        if controls_of(&session.run(&now_only, 1).unwrap()[0]) != want {
            differs += 1;
        }
    }
    assert!(differs > 50, "the history changed only {differs} actions");
}

/// The training environment stacks as the controllers do: a policy with history flown in the
/// environment (its vector to the Rust forward) commands what the Rust controller given the
/// environment's policy observation and warning commands, decision for decision.
#[test]
fn the_training_environment_stacks_as_the_controller_does() {
    let layout = ObsLayout::Operational;
    let h = ObsHistory::new(5, 0.5).unwrap();
    let sc = shearguard::scenario::load("paper-severe").unwrap();
    let mut cfg = shearguard::env::EnvConfig::operational(layout);
    cfg.history = Some(h);
    let mut env = shearguard::env::Env::new(&sc, cfg).unwrap();
    assert_eq!(env.obs_len(), 5 * layout.len());
    let (seen, ctx) = flown("procedure", "paper-severe");
    let net = history_net(
        layout,
        &h,
        &layout_rows(&seen, layout, ctx.initial_heading_rad),
        12,
    );
    let mut c = NetPolicy::new(net.clone(), Some(layout)).unwrap();
    for seed in [5, 6] {
        let mut obs = env.reset(seed).unwrap();
        c.reset(env.context());
        let since = Some(env.policy_observation().t_s);
        let mut steps = 0;
        while !env.done() {
            let want = controls_of(&net.forward(&obs));
            let got = c.command(&ControlInput {
                obs: *env.policy_observation(),
                warning_since_s: since,
            });
            assert_eq!(got, want, "seed {seed} step {steps}");
            env.step_controls(&got);
            obs = env.obs_vector();
            steps += 1;
        }
        assert!(steps > 20, "seed {seed}: {steps} steps");
    }
}

fn written(dir: &Path, name: &str, net: &PolicyNet) -> PathBuf {
    let p = dir.join(name);
    write_onnx(net, &p).unwrap();
    p
}

/// A stride that is not whole control periods is refused by the campaign (at the scenario's
/// period) and by the daemon (at its tick), naming the file and `observation_history.stride_s`;
/// a history key that does not fit the inputs, or of an unknown version, is refused at load.
#[test]
fn a_history_that_does_not_fit_is_refused_naming_the_file_and_key() {
    let layout = ObsLayout::Operational;
    let rows = vec![vec![1.0; layout.len()]; 4];
    let dir = temp_dir("history-refused");
    let odd = written(
        &dir,
        "odd-stride.onnx",
        &history_net(layout, &ObsHistory::new(3, 0.25).unwrap(), &rows, 1),
    );
    let sc = shearguard::scenario::load("paper-severe").unwrap();
    let e = control::build_for(&format!("onnx:{}", odd.display()), &sc)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("odd-stride.onnx") && e.contains("observation_history.stride_s"),
        "{e}"
    );
    let toml = format!(
        "[link]\naddress = \"udpin:127.0.0.1:1\"\n[guidance]\nmode = \"command\"\ncontroller = \"onnx:{}\"\n[command]\noutput = \"rc-override\"\nmodes = [\"MANUAL\"]\n",
        odd.display()
    );
    let cfg = shearguard::daemon::Config::from_toml(&toml, Path::new("d.toml")).unwrap();
    let e = shearguard::daemon::Guidance::load(cfg)
        .err()
        .expect("refused")
        .to_string();
    assert!(
        e.contains("guidance.controller")
            && e.contains("odd-stride.onnx")
            && e.contains("observation_history.stride_s")
            && e.contains("0.1 s"),
        "{e}"
    );
    // A history of 0.5 s strides flies at both periods.
    let good = history_net(layout, &ObsHistory::new(3, 0.5).unwrap(), &rows, 2);
    let ok = written(&dir, "good.onnx", &good);
    assert!(control::build_for(&format!("onnx:{}", ok.display()), &sc).is_ok());
    // The key says 4 frames, the inputs are 3.
    let mut bad = good.clone();
    let (k, v) = history::history_metadata(layout, &ObsHistory::new(4, 0.5).unwrap());
    bad.metadata.insert(k.clone(), v);
    let p = written(&dir, "frames.onnx", &bad);
    let e = NetPolicy::load(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("frames.onnx") && e.contains("observation_layout.fields"),
        "{e}"
    );
    // An unknown version.
    let mut bad = good.clone();
    let v = bad.metadata[&k].replace("\"version\":1", "\"version\":9");
    bad.metadata.insert(k.clone(), v);
    let p = written(&dir, "version.onnx", &bad);
    let e = NetPolicy::load(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("version.onnx") && e.contains("observation_history.version"),
        "{e}"
    );
    // Without the key the stacked inputs are not the layout's.
    let mut bad = good;
    bad.metadata.remove(&k);
    let p = written(&dir, "nokey.onnx", &bad);
    let e = NetPolicy::load(&p, None).unwrap_err().to_string();
    assert!(
        e.contains("nokey.onnx") && e.contains("observation_layout.fields"),
        "{e}"
    );
}
