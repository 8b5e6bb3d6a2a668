//! The daemon's commands fly the simulator endpoint as intended: RC_CHANNELS_OVERRIDE built by
//! `daemon::command` and decoded by `vehicle::channels` give back the commanded SI controls on
//! every axis, within one microsecond of PWM resolution (regression: the throttle scales once
//! differed, agreeing only at full throttle).

use shearguard::daemon::command::{self, Target};
use shearguard::daemon::config::{PwmRange, RcChannel, RcMap};
use shearguard::link::MavMessage;
use shearguard::sim::actuators::Controls;
use shearguard::sim::aircraft::Aircraft;
use shearguard::vehicle::channels::{Axis, pwm_to_command};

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
                let Some(MavMessage::RC_CHANNELS_OVERRIDE(m)) = command::rc_override(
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
                let back = |axis, channel| {
                    pwm_to_command(
                        axis,
                        command::channel(&m, channel).expect("channel set"),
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
