//! The daemon's commands fly the simulator endpoint as intended: RC_CHANNELS_OVERRIDE built by
//! `daemon::direct` and decoded by `vehicle::channels` give back the commanded SI controls on
//! every axis, within one microsecond of PWM resolution (regression: the throttle scales once
//! differed, agreeing only at full throttle).

use shearguard::daemon::config::{PwmRange, RcChannel, RcMap};
use shearguard::daemon::direct::{self, Target};
use shearguard::link::MavMessage;
use shearguard::sim::actuators::Controls;
use shearguard::sim::aircraft::Aircraft;
use shearguard::vehicle::channels::{Axis, RcInput, pwm_to_command};

#[test]
fn daemon_rc_override_round_trips_through_the_vehicle() {
    let profile = Aircraft::b737_800("paper").unwrap().profile;
    let ch = |channel| RcChannel {
        channel,
        pwm: PwmRange::default(),
    };
    let map = RcMap {
        aileron: ch(1),
        elevator: ch(2),
        throttle: ch(3),
        rudder: ch(4),
    };
    let deg = f64::to_radians;
    let mut checked = 0;
    for throttle in [0.1, 0.3, 0.55, 0.8, 1.0] {
        for elevator in [-15.0, -5.0, 0.0, 7.0, 15.0] {
            for (aileron, rudder) in [(-20.0, 8.0), (0.0, 0.0), (10.0, -20.0)] {
                let c = Controls {
                    throttle,
                    elevator_rad: deg(elevator),
                    aileron_rad: deg(aileron),
                    rudder_rad: deg(rudder),
                };
                let Some(MavMessage::RC_CHANNELS_OVERRIDE(m)) = direct::rc_override(
                    &c,
                    &map,
                    &profile,
                    Target {
                        system: 1,
                        component: 1,
                    },
                ) else {
                    panic!("no override for {c:?}")
                };
                let wide = RcInput {
                    min: 1000,
                    trim: 1500,
                    max: 2000,
                    reversed: false,
                };
                let back = |axis, channel| {
                    pwm_to_command(
                        axis,
                        direct::channel(&m, channel).expect("channel set"),
                        &wide,
                        &profile,
                    )
                };
                // One µs of PWM: 1/1000 of the lever, 1/500 of a surface's half travel.
                assert!(
                    (back(Axis::Throttle, 3) - throttle).abs() <= 1e-3,
                    "throttle {throttle}: {}",
                    back(Axis::Throttle, 3)
                );
                assert!(
                    (back(Axis::Elevator, 2) - c.elevator_rad).abs() <= deg(15.0) / 500.0,
                    "elevator {elevator}"
                );
                assert!(
                    (back(Axis::Aileron, 1) - c.aileron_rad).abs() <= deg(20.0) / 500.0,
                    "aileron {aileron}"
                );
                assert!(
                    (back(Axis::Rudder, 4) - c.rudder_rad).abs() <= deg(20.0) / 500.0,
                    "rudder {rudder}"
                );
                checked += 1;
            }
        }
    }
    assert_eq!(checked, 75);
}

/// ArduPilot's documented RC input convention ("Controlling Input Throw, Trim and Reversal",
/// ArduPlane docs, <https://ardupilot.org/plane/docs/rc-throw-trim.html>, "Meaning of
/// Reversed"): with `RCn_REVERSED = 0` larger PWM = roll right, pitch up, more throttle, yaw
/// right; with 1 each is the other way. Written here as literal expectations, not through
/// the code under test, so the daemon and the endpoint agreeing with each other is not enough.
#[test]
fn daemon_commands_follow_ardupilots_documented_rc_convention() {
    let profile = Aircraft::b737_800("paper").unwrap().profile;
    let target = Target {
        system: 1,
        component: 1,
    };
    // ArduPlane's default calibration (RC_Channel.cpp: MIN 1100, TRIM 1500, MAX 1900).
    let ardu = |reversed| PwmRange {
        min: 1100,
        trim: 1500,
        max: 1900,
        reversed,
    };
    let map = |rev2: bool| RcMap {
        aileron: RcChannel {
            channel: 1,
            pwm: ardu(false),
        },
        elevator: RcChannel {
            channel: 2,
            pwm: ardu(rev2),
        },
        throttle: RcChannel {
            channel: 3,
            pwm: ardu(false),
        },
        rudder: RcChannel {
            channel: 4,
            pwm: ardu(false),
        },
    };
    let send = |c: Controls, rev2: bool| match direct::rc_override(&c, &map(rev2), &profile, target)
    {
        Some(MavMessage::RC_CHANNELS_OVERRIDE(m)) => {
            [m.chan1_raw, m.chan2_raw, m.chan3_raw, m.chan4_raw]
        }
        other => panic!("{other:?}"),
    };
    let neutral = Controls {
        throttle: 0.5,
        elevator_rad: 0.0,
        aileron_rad: 0.0,
        rudder_rad: 0.0,
    };
    assert_eq!(send(neutral, false), [1500, 1500, 1500, 1500]);
    // A pull-up: the model's elevator trailing edge up (negative, docs/physics.md#frames-units-and-sign-conventions).
    let pull = Controls {
        elevator_rad: (-10f64).to_radians(),
        ..neutral
    };
    assert!(
        send(pull, false)[1] > 1500,
        "pull-up above trim with RC2_REVERSED = 0"
    );
    assert!(
        send(pull, true)[1] < 1500,
        "pull-up below trim with RC2_REVERSED = 1"
    );
    let push = Controls {
        elevator_rad: 5f64.to_radians(),
        ..neutral
    };
    assert!(send(push, false)[1] < 1500, "push-over below trim");
    // Right roll: positive aileron.
    let right_roll = Controls {
        aileron_rad: 10f64.to_radians(),
        ..neutral
    };
    assert!(send(right_roll, false)[0] > 1500, "right roll above trim");
    // Right yaw: nose right is a negative rudder (trailing edge right) in the model.
    let right_yaw = Controls {
        rudder_rad: (-10f64).to_radians(),
        ..neutral
    };
    assert!(send(right_yaw, false)[3] > 1500, "right yaw above trim");
    // More throttle: a larger PWM, from RC3_MIN at idle to RC3_MAX at full.
    let t = |throttle| {
        send(
            Controls {
                throttle,
                ..neutral
            },
            false,
        )[2]
    };
    assert!(t(0.9) > t(0.5) && t(0.5) > t(0.2));
    assert_eq!(t(1.0), 1900);

    // The endpoint reads the same documented sense: a PWM above trim on channel 2 is a pull
    // (negative elevator), on 1 a right roll, on 4 a right yaw (negative rudder).
    let d = RcInput::default();
    assert!(pwm_to_command(Axis::Elevator, 1700, &d, &profile) < 0.0);
    let r = RcInput {
        reversed: true,
        ..d
    };
    assert!(pwm_to_command(Axis::Elevator, 1700, &r, &profile) > 0.0);
    assert!(pwm_to_command(Axis::Aileron, 1700, &d, &profile) > 0.0);
    assert!(pwm_to_command(Axis::Rudder, 1700, &d, &profile) < 0.0);
    assert!(
        pwm_to_command(Axis::Throttle, 1800, &d, &profile)
            > pwm_to_command(Axis::Throttle, 1200, &d, &profile)
    );
}
