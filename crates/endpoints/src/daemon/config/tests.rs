use super::*;

const EXAMPLE: &str = include_str!("../../../../../systemd/shearguard.toml");

fn parse(text: &str) -> Result<Config, ConfigError> {
    Config::from_toml(text, Path::new("/etc/shearguard/shearguard.toml"))
}

#[test]
fn example_config_parses() {
    let c = parse(EXAMPLE).unwrap();
    assert_eq!(c.link.to_string(), "udpin:0.0.0.0:14550");
    assert_eq!(c.component_id, 191);
    assert_eq!(c.system_id, 1);
    assert_eq!(c.mode, Mode::Advisory);
    assert_eq!(c.controller, ControllerSpec::Procedure);
    assert_eq!(c.staleness_s, 0.5);
    assert!(matches!(c.command, CommandOutput::RcOverride(_)));
    // Signing ships off (a key path that exists only once installed would fail a start);
    // the commented line names the unit's credential path (docs/systemd.md).
    assert!(c.signing.is_none());
    assert!(
        EXAMPLE
            .contains("# signing_key_file = \"/run/credentials/shearguard.service/signing.key\"")
    );
    let signed = parse(&EXAMPLE.replace("# signing_key_file", "signing_key_file")).unwrap();
    assert!(signed.signing.is_some());
    assert!(c.tlog.is_some());
    let d = DetectorConfig::default();
    assert!((c.detector.armed_below_m - d.armed_below_m).abs() < 1e-9);
    // The 1-km mean's dead band is read by name (the example states the default, 0).
    assert!(EXAMPLE.contains("\nf_mean_noise_deadband = 0.0\n"));
    let banded = parse(&EXAMPLE.replace(
        "\nf_mean_noise_deadband = 0.0\n",
        "\nf_mean_noise_deadband = 0.03\n",
    ))
    .unwrap();
    assert_eq!(banded.detector.f_mean_noise_deadband, 0.03);
    assert_eq!(
        DetectorConfig {
            armed_below_m: d.armed_below_m,
            ..c.detector
        },
        d
    );
}

#[test]
fn rc_source_autopilot_by_default_and_config_states_everything() {
    let c = parse(EXAMPLE).unwrap();
    assert_eq!(c.rc_source, RcSource::Autopilot);
    // The example states nothing: every convention comes from the autopilot.
    assert_eq!(c.rc_stated, RcStated::default());
    let base = "[link]\naddress = \"udpin:127.0.0.1:1\"\n[command]\noutput = \"rc-override\"\n";
    let c = parse(&format!(
        "{base}gcs_sysid = 255\n[command.pwm.elevator]\nreversed = true\ntrim = 1520\n"
    ))
    .unwrap();
    assert_eq!(c.rc_stated.pwm[1].reversed, Some(true));
    assert_eq!(c.rc_stated.pwm[1].trim, Some(1520));
    assert_eq!(c.rc_stated.pwm[1].min, None);
    assert_eq!(c.rc_stated.gcs_sysid, Some(255));
    let e = parse(&format!("{base}source = \"guess\"\n")).unwrap_err();
    assert_eq!(e.field(), Some("command.source"));
    // source = "config" with the elevator's `reversed` left out: refused, naming it.
    let mut t = format!(
        "{base}source = \"config\"\n[command.channels]\naileron = 1\nelevator = 2\nthrottle = 3\nrudder = 4\n"
    );
    for a in ["aileron", "elevator", "throttle", "rudder"] {
        let rev = if a == "elevator" {
            ""
        } else {
            "reversed = false\n"
        };
        t += &format!("[command.pwm.{a}]\nmin = 1100\ntrim = 1500\nmax = 1900\n{rev}");
    }
    let e = parse(&t).unwrap_err();
    assert_eq!(e.field(), Some("command.pwm.elevator.reversed"), "{e}");
    let c = parse(&t.replace(
        "[command.pwm.elevator]\n",
        "[command.pwm.elevator]\nreversed = false\n",
    ))
    .unwrap();
    assert_eq!(c.rc_source, RcSource::Config);
}

#[test]
fn defaults_and_happy_path() {
    let c = parse("[link]\naddress = \"serial:/dev/ttyAMA0:921600\"\n").unwrap();
    assert_eq!(
        c.link,
        LinkAddress::Serial {
            path: "/dev/ttyAMA0".into(),
            baud: 921_600
        }
    );
    assert_eq!((c.system_id, c.component_id), (1, 191));
    assert_eq!((c.target_system, c.target_component), (1, 1));
    assert_eq!(c.mode, Mode::Advisory);
    assert_eq!(c.command, CommandOutput::AttitudeTarget);
    assert_eq!(c.staleness_s, DEFAULT_STALENESS_S);
    assert_eq!(c.wind_staleness_s, DEFAULT_WIND_STALENESS_S);
    assert!(c.signing.is_none() && c.tlog.is_none());
    assert_eq!(c.aircraft_profile, "paper");
    assert!(c.stick_shaker_alpha_rad > 0.1);
    assert_eq!(c.controller, ControllerSpec::Procedure);
    assert_eq!(c.tick, TickMode::Telemetry);
    assert_eq!(c.stream_rate_hz, Some(DEFAULT_STREAM_RATE_HZ));
    assert!(c.sop.is_none());
    // The airborne gate and the command modes by default.
    assert_eq!(c.gate, GateConfig::default());
    assert!((c.gate.min_height_m - 15.24).abs() < 1e-9);
    assert_eq!(c.command_modes, vec![CommandMode::Guided]);
    assert!(!c.forced_escape);
    let r = parse("[link]\naddress = \"udpin:0.0.0.0:1\"\n[command]\noutput = \"rc-override\"\n[command.pwm.throttle]\nmin = 1000\ntrim = 1000\nmax = 2000\n").unwrap();
    assert_eq!(r.command_modes, vec![CommandMode::Fbwa]);
    // ArduPlane's stock RC3 (trim at min) is accepted for the throttle.
    let CommandOutput::RcOverride(m) = r.command else {
        panic!()
    };
    assert_eq!((m.throttle.pwm.min, m.throttle.pwm.trim), (1000, 1000));

    let c = parse(
        "[link]\naddress = \"udpout:127.0.0.1:14550\"\nstream_rate_hz = 0\n[guidance]\nmode = \"command\"\ncontroller = \"onnx:policies/ar-ppo.onnx\"\nsop = \"policies/sop.toml\"\ntick = \"interval\"\n[command]\noutput = \"rc-override\"\nmodes = [\"manual\"]\n",
    )
    .unwrap();
    assert_eq!(c.command_modes, vec![CommandMode::Manual]);
    assert_eq!(
        c.controller,
        ControllerSpec::Onnx("policies/ar-ppo.onnx".into())
    );
    assert_eq!(c.controller.to_string(), "onnx:policies/ar-ppo.onnx");
    assert_eq!(c.sop.as_deref(), Some(Path::new("policies/sop.toml")));
    assert_eq!(c.tick, TickMode::Interval);
    assert_eq!(c.stream_rate_hz, None);
    // A policy in advisory mode needs no RC map.
    assert!(
        parse("[link]\naddress = \"udpin:0.0.0.0:1\"\n[guidance]\ncontroller = \"onnx:a.onnx\"\n")
            .is_ok()
    );

    let c = parse(
        r#"
[link]
address = "tcpout:127.0.0.1:5760"
system_id = 255
[guidance]
mode = "command"
staleness_s = 0.3
[command]
output = "rc-override"
[command.channels]
aileron = 5
elevator = 6
throttle = 7
rudder = 8
[command.pwm.elevator]
min = 1100
trim = 1520
max = 1900
reversed = true
[detector]
airspeed_rate_below_mps2 = -1.5
"#,
    )
    .unwrap();
    assert_eq!(c.mode, Mode::Command);
    assert_eq!(c.system_id, 255);
    assert_eq!(c.staleness_s, 0.3);
    assert_eq!(c.detector.airspeed_rate_below_mps2, -1.5);
    let CommandOutput::RcOverride(m) = c.command else {
        panic!()
    };
    assert_eq!(m.aileron.channel, 5);
    assert_eq!(m.rudder.channel, 8);
    assert_eq!(
        m.elevator.pwm,
        PwmRange {
            min: 1100,
            trim: 1520,
            max: 1900,
            reversed: true
        }
    );
    for s in [
        "udpin:0.0.0.0:14550",
        "udpout:10.0.0.2:14550",
        "tcpin:[::]:5760",
        "tcpout:localhost:5760",
        "serial:/dev/ttyUSB0:57600",
    ] {
        assert_eq!(LinkAddress::parse(s).unwrap().to_string(), s);
    }
}

#[test]
fn every_onboard_controller_spec_of_a_campaign_is_accepted() {
    let link = "[link]\naddress = \"udpin:0.0.0.0:1\"\n";
    for (spec, expected) in [
        ("procedure", ControllerSpec::Procedure),
        ("rta:procedure", ControllerSpec::Procedure),
        ("onnx:a.onnx", ControllerSpec::Onnx("a.onnx".into())),
        ("rta:onnx:a.onnx", ControllerSpec::Onnx("a.onnx".into())),
        ("alpha-hold:2", ControllerSpec::Spec("alpha-hold:2".into())),
        ("rta:sgg:1", ControllerSpec::Spec("sgg:1".into())),
        ("gamma:2:1", ControllerSpec::Spec("gamma:2:1".into())),
        ("altitude:0", ControllerSpec::Spec("altitude:0".into())),
        (
            "zhao-bryson:2:0.9",
            ControllerSpec::Spec("zhao-bryson:2:0.9".into()),
        ),
        (
            "toga-pitch:10",
            ControllerSpec::Spec("toga-pitch:10".into()),
        ),
        ("pid", ControllerSpec::Spec("pid".into())),
    ] {
        let c = parse(&format!("{link}[guidance]\ncontroller = \"{spec}\"\n"))
            .unwrap_or_else(|e| panic!("{spec}: {e}"));
        assert_eq!(c.controller, expected, "{spec}");
        // The procedure and the laws fly a pitch attitude; `pid` and a file that cannot be
        // read (`a.onnx`) command the surfaces.
        assert_eq!(
            c.controller.commands_surfaces(),
            spec == "pid" || spec.contains("a.onnx"),
            "{spec}"
        );
    }
    // A law flies a pitch attitude, so an attitude-flying autopilot may be given it (GUIDED,
    // FBWA); `pid` commands the surfaces and needs what a surface policy needs.
    let command = |controller: &str, command: &str| {
        parse(&format!(
            "{link}[guidance]\nmode = \"command\"\ncontroller = \"{controller}\"\n[command]\n{command}\n"
        ))
    };
    let fbwa = "output = \"rc-override\"\nmodes = [\"FBWA\"]";
    let guided = "output = \"attitude-target\"";
    for law in [
        "alpha-hold:2",
        "rta:toga-pitch:6",
        "guided:6:shaker:speed-0.9@150-450",
    ] {
        for output in [fbwa, guided] {
            assert!(command(law, output).is_ok(), "{law} {output}");
        }
    }
    // Policy files: the guidance space flies a pitch reference, the surface space does not.
    let root = concat!(env!("CARGO_MANIFEST_DIR"), "/../../policies");
    let guidance = format!("onnx:{root}/guidance-ops.onnx");
    let surfaces = format!("onnx:{root}/ar-ppo-ops.onnx");
    assert!(command(&guidance, fbwa).is_ok() && command(&guidance, guided).is_ok());
    let e = command(&surfaces, fbwa).unwrap_err().to_string();
    assert!(e.contains("command.modes") && e.contains("MANUAL"), "{e}");
    let e = command("pid", fbwa).unwrap_err().to_string();
    assert!(e.contains("command.modes") && e.contains("pid"), "{e}");
    let e = parse(&format!(
        "{link}[guidance]\nmode = \"command\"\ncontroller = \"pid\"\n[command]\noutput = \"attitude-target\"\n"
    ))
    .unwrap_err()
    .to_string();
    assert!(e.contains("command.output") && e.contains("pid"), "{e}");
}

#[test]
fn bad_configs_name_the_field() {
    let link = "[link]\naddress = \"udpin:0.0.0.0:14550\"\n";
    let cases: Vec<(String, &str, &str)> = vec![
        (
            "[link]\naddress = \"udp:0.0.0.0:14550\"\n".into(),
            "link.address",
            "unknown scheme",
        ),
        (
            "[link]\naddress = \"udpin:0.0.0.0:99999\"\n".into(),
            "link.address",
            "port",
        ),
        (
            "[link]\naddress = \"serial:/dev/ttyS0:fast\"\n".into(),
            "link.address",
            "baud",
        ),
        (
            "[link]\naddress = \"tcpout::5760\"\n".into(),
            "link.address",
            "empty host",
        ),
        (
            format!("{link}component_id = 300\n"),
            "link.component_id",
            "outside",
        ),
        (
            format!("{link}system_id = 0\n"),
            "link.system_id",
            "outside",
        ),
        (
            format!("{link}signing_link_id = 3\n"),
            "link.signing_link_id",
            "without",
        ),
        (
            format!("{link}[guidance]\nmode = \"autopilot\"\n"),
            "guidance.mode",
            "expected",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"fly\"\n"),
            "guidance.controller",
            "expected `procedure`",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"optimal\"\n"),
            "guidance.controller",
            "needs a scenario",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"rta:optimal:50\"\n"),
            "guidance.controller",
            "needs a scenario",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"pilot\"\n"),
            "guidance.controller",
            "not flown onboard",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"alpha-hold:9\"\n"),
            "guidance.controller",
            "margin_deg",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"sgg\"\n"),
            "guidance.controller",
            "missing",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"onnx-bare:p.onnx\"\n"),
            "guidance.controller",
            "guidance.rta",
        ),
        (
            format!("{link}[guidance]\ncontroller = \"onnx:\"\n"),
            "guidance.controller",
            "empty policy path",
        ),
        (
            format!(
                "{link}[guidance]\nmode = \"command\"\ncontroller = \"onnx:p.onnx\"\n[command]\noutput = \"attitude-target\"\n"
            ),
            "command.output",
            "use `rc-override`",
        ),
        (
            format!("{link}[guidance]\nsop = \"\"\n"),
            "guidance.sop",
            "empty path",
        ),
        (
            format!("{link}[guidance]\ntick = \"often\"\n"),
            "guidance.tick",
            "expected `telemetry`",
        ),
        (
            format!("{link}stream_rate_hz = 0.5\n"),
            "link.stream_rate_hz",
            "0 (do not ask)",
        ),
        (
            format!("{link}stream_rate_hz = 100.0\n"),
            "link.stream_rate_hz",
            "outside",
        ),
        (
            format!("{link}[guidance]\nstaleness_s = nan\n"),
            "guidance.staleness_s",
            "not finite",
        ),
        (
            format!("{link}[guidance]\nstaleness_s = -1.0\n"),
            "guidance.staleness_s",
            "outside",
        ),
        (
            format!("{link}[guidance]\nwind_staleness_s = 20.0\n"),
            "guidance.wind_staleness_s",
            "outside",
        ),
        (
            format!("{link}[guidance]\naircraft_profile = \"ufo\"\n"),
            "guidance.aircraft_profile",
            "",
        ),
        (
            format!("{link}[command.channels]\nelevator = 17\n"),
            "command.channels.elevator",
            "channel 17 outside 1..=16",
        ),
        (
            format!("{link}[command.channels]\nrudder = 1\n"),
            "command.channels.rudder",
            "already used by aileron",
        ),
        (
            format!("{link}[command.pwm.aileron]\nmin = 1600\n"),
            "command.pwm.aileron",
            "min < trim < max",
        ),
        (
            format!("{link}[command.pwm.throttle]\nmin = 1600\n"),
            "command.pwm.throttle",
            "min <= trim < max",
        ),
        (
            format!("{link}[command]\noutput = \"rc-override\"\nmodes = [\"AUTO\"]\n"),
            "command.modes[0]",
            "ignores the sticks",
        ),
        (
            format!("{link}[command]\noutput = \"rc-override\"\nmodes = [\"FBWA\", \"GUIDED\"]\n"),
            "command.modes[1]",
            "does not take",
        ),
        (
            format!("{link}[command]\noutput = \"rc-override\"\nmodes = []\n"),
            "command.modes",
            "empty",
        ),
        (
            format!(
                "{link}[guidance]\nmode = \"command\"\ncontroller = \"onnx:p.onnx\"\n[command]\noutput = \"rc-override\"\n"
            ),
            "command.modes",
            "MANUAL",
        ),
        (
            format!(
                "{link}[guidance]\nmode = \"command\"\ncontroller = \"onnx:p.onnx\"\n[command]\noutput = \"rc-override\"\nmodes = [\"FBWA\"]\n"
            ),
            "command.modes[0]",
            "attitude demands",
        ),
        (
            format!("{link}[command]\ndemand_rate_dps = 0.0\n"),
            "command.demand_rate_dps",
            "outside",
        ),
        (
            format!("{link}[gate]\nmin_height_m = -5.0\n"),
            "gate.min_height_m",
            "outside",
        ),
        (
            format!("{link}[gate]\nmin_airspeed_mps = nan\n"),
            "gate.min_airspeed_mps",
            "not finite",
        ),
        (
            format!("{link}[command.pwm.aileron]\nmax = 3000\n"),
            "command.pwm.aileron.max",
            "outside",
        ),
        (
            format!("{link}[command]\noutput = \"servo\"\n"),
            "command.output",
            "expected",
        ),
        (
            format!("{link}[detector]\nairspeed_rate_below_mps2 = inf\n"),
            "detector.airspeed_rate_below_mps2",
            "not finite",
        ),
        (
            format!("{link}[detector]\nclear_after_s = -2.0\n"),
            "detector.clear_after_s",
            "outside",
        ),
        (
            format!("{link}[detector]\nclear_after_s = 0.05\n"),
            "detector.clear_after_s",
            "shorter than the sample period 0.1 s",
        ),
        (
            format!("{link}[detector]\nenergy_hold_s = -1.0\n"),
            "detector.energy_hold_s",
            "cannot be negative",
        ),
        (
            format!("{link}[detector]\nf_instant_hold_s = nan\n"),
            "detector.f_instant_hold_s",
            "not finite",
        ),
        (
            format!("{link}[detector]\nf_noise_gain = -0.5\n"),
            "detector.f_noise_gain",
            "outside",
        ),
        (
            format!("{link}[detector]\nf_mean_hold_s = -1.0\n"),
            "detector.f_mean_hold_s",
            "outside",
        ),
        (
            format!("{link}[detector]\nf_mean_hold_s = nan\n"),
            "detector.f_mean_hold_s",
            "not finite",
        ),
        (
            format!("{link}[detector]\nf_mean_noise_gain = -0.2\n"),
            "detector.f_mean_noise_gain",
            "outside",
        ),
        (
            format!("{link}[detector]\nf_mean_noise_gain = nan\n"),
            "detector.f_mean_noise_gain",
            "not finite",
        ),
        (
            format!("{link}[detector]\nf_mean_noise_deadband = -0.01\n"),
            "detector.f_mean_noise_deadband",
            "outside",
        ),
        (
            format!("{link}[detector]\nf_mean_noise_deadband = nan\n"),
            "detector.f_mean_noise_deadband",
            "not finite",
        ),
        (
            format!(
                "{link}[detector]\nf_mean_noise_gain = 0.5\nf_noise_gain = 0.0\nf_noise_filter_s = 0.0\n"
            ),
            "detector.f_noise_filter_s",
            "needs a time constant above 0",
        ),
        (
            format!("{link}[detector]\nf_noise_filter_s = 0.0\n"),
            "detector.f_noise_filter_s",
            "needs a time constant above 0",
        ),
        (
            format!("{link}[f_factor]\nwarning = 0.2\nsevere = 0.1\n"),
            "f_factor.severe",
            "below",
        ),
        (
            format!("{link}[advisory]\nrate_hz = 0.0\n"),
            "advisory.rate_hz",
            "outside",
        ),
        (format!("{link}tlog = \"  \"\n"), "link.tlog", "empty"),
    ];
    for (text, field, why) in &cases {
        let e = parse(text).expect_err(text);
        assert_eq!(e.field(), Some(*field), "{text}: {e}");
        let msg = e.to_string();
        assert!(
            msg.starts_with("/etc/shearguard/shearguard.toml: ")
                && msg.contains(field)
                && msg.contains(why),
            "{msg}"
        );
    }
    // Unknown keys and wrong types: toml names the key.
    for (text, key) in [
        (format!("{link}[guidance]\nmood = \"x\"\n"), "mood"),
        (format!("{link}[detector]\nthreshold = 1.0\n"), "threshold"),
        (
            format!("{link}[detector]\nenergy_loss = \"guess\"\n"),
            "energy_loss",
        ),
        (format!("{link}[command.channels]\nflaps = 5\n"), "flaps"),
        ("[link]\naddress = 5\n".to_string(), "address"),
        ("[guidance]\nmode = \"advisory\"\n".to_string(), "link"),
    ] {
        let e = parse(&text).expect_err(&text);
        assert!(matches!(e, ConfigError::Parse { .. }), "{e}");
        assert!(e.to_string().contains(key), "{e}");
    }
}
