//! The MAVLink command protocol for the daemon's own component (pure): every COMMAND_LONG or
//! COMMAND_INT addressed to us is acknowledged exactly once with a COMMAND_ACK.
//!
//! From the MAVLink command protocol (mavlink.io, "Command Protocol") and common.xml:
//! - COMMAND_LONG / COMMAND_INT `target_component` is "Component which should execute the
//!   command, 0 for all components"; `target_system` 0 is a broadcast to every system (MAVLink
//!   routing). A command is ours when `target_system` is our system or 0 and
//!   `target_component` is our component (191) or 0. A command for another component (the
//!   autopilot, component 1) is not ours: it is neither executed nor acknowledged here.
//! - The recipient answers with COMMAND_ACK: `command` = the command's id, `result` a
//!   MAV_RESULT, `progress` 0 and `result_param2` 0 (both only meaningful with
//!   MAV_RESULT_IN_PROGRESS / command-specific denial reasons, which we never send), and
//!   `target_system` / `target_component` = the sender of the command ("the ID of the system
//!   that sent the command for which this COMMAND_ACK is an acknowledgement").
//! - MAV_RESULT_ACCEPTED: "Command is valid (is supported and has valid parameters), and was
//!   executed"; MAV_RESULT_DENIED: supported, but a parameter value is not;
//!   MAV_RESULT_UNSUPPORTED: "Command is not supported (unknown)".
//!
//! Implemented: MAV_CMD_REQUEST_MESSAGE (512) for HEARTBEAT (message id 0): ACCEPTED, then
//! the HEARTBEAT is sent (the command's "ACK, then the requested message"); any other message
//! id is DENIED (the daemon emits no other message on request). Every other command is
//! UNSUPPORTED: the daemon's configuration is its file, not settable over MAVLink (its
//! parameters are read-only, see [`super::params`]).
//!
//! A command whose id is outside the `ardupilotmega` dialect cannot be decoded (the link
//! counts it as a decode error and drops it), so it cannot be acknowledged.

use shearguard_link::dialect::{COMMAND_ACK_DATA, MavCmd, MavResult};
use shearguard_link::{MavHeader, MavMessage};

/// HEARTBEAT's message id.
const HEARTBEAT_ID: f32 = 0.0;

/// What to do for a command addressed to us.
#[derive(Debug, Clone, PartialEq)]
pub struct CommandReply {
    /// The COMMAND_ACK to send (one per command received).
    pub ack: MavMessage,
    /// After the ACK: send our HEARTBEAT (MAV_CMD_REQUEST_MESSAGE for message 0).
    pub then_heartbeat: bool,
}

/// The command protocol of one component.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct CommandServer {
    system: u8,
    component: u8,
}

impl CommandServer {
    /// The server of component `component` of system `system`.
    pub fn new(system: u8, component: u8) -> Self {
        Self { system, component }
    }

    fn for_us(&self, sys: u8, comp: u8) -> bool {
        (sys == self.system || sys == 0) && (comp == self.component || comp == 0)
    }

    /// The reply to `msg` from `from`: `None` unless it is a COMMAND_LONG or COMMAND_INT
    /// addressed to us (see the module docs).
    pub fn answer(&self, from: &MavHeader, msg: &MavMessage) -> Option<CommandReply> {
        let (command, param1) = match msg {
            MavMessage::COMMAND_LONG(c) if self.for_us(c.target_system, c.target_component) => {
                (c.command, c.param1)
            }
            MavMessage::COMMAND_INT(c) if self.for_us(c.target_system, c.target_component) => {
                (c.command, c.param1)
            }
            _ => return None,
        };
        let (result, then_heartbeat) = match command {
            MavCmd::MAV_CMD_REQUEST_MESSAGE if param1 == HEARTBEAT_ID => {
                (MavResult::MAV_RESULT_ACCEPTED, true)
            }
            MavCmd::MAV_CMD_REQUEST_MESSAGE => (MavResult::MAV_RESULT_DENIED, false),
            _ => (MavResult::MAV_RESULT_UNSUPPORTED, false),
        };
        Some(CommandReply {
            ack: ack(command, result, from),
            then_heartbeat,
        })
    }
}

/// The COMMAND_ACK of `command` with `result` to its sender `from`.
pub fn ack(command: MavCmd, result: MavResult, from: &MavHeader) -> MavMessage {
    MavMessage::COMMAND_ACK(COMMAND_ACK_DATA {
        command,
        result,
        progress: 0,
        result_param2: 0,
        // A MAVLink system id is a byte; a wider one (impossible on the wire) goes nowhere.
        target_system: u8::try_from(from.system_id).unwrap_or(0),
        target_component: from.component_id,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use shearguard_link::dialect::{COMMAND_INT_DATA, COMMAND_LONG_DATA, MavFrame};

    fn gcs() -> MavHeader {
        MavHeader {
            system_id: 255,
            component_id: 190,
            sequence: 7,
        }
    }

    fn long(sys: u8, comp: u8, command: MavCmd, param1: f32) -> MavMessage {
        MavMessage::COMMAND_LONG(COMMAND_LONG_DATA {
            target_system: sys,
            target_component: comp,
            command,
            confirmation: 0,
            param1,
            ..COMMAND_LONG_DATA::DEFAULT
        })
    }

    fn acked(r: Option<CommandReply>) -> (MavCmd, MavResult, u8, u8, bool) {
        let r = r.expect("acknowledged");
        let MavMessage::COMMAND_ACK(a) = r.ack else {
            panic!("{:?}", r.ack)
        };
        assert_eq!((a.progress, a.result_param2), (0, 0));
        (
            a.command,
            a.result,
            a.target_system,
            a.target_component,
            r.then_heartbeat,
        )
    }

    #[test]
    fn ours_are_acknowledged_to_the_sender_others_are_not() {
        let s = CommandServer::new(1, 191);
        let cmd = MavCmd::MAV_CMD_DO_SET_MODE;
        let unsupported = (cmd, MavResult::MAV_RESULT_UNSUPPORTED, 255, 190, false);
        for (sys, comp) in [(1, 191), (1, 0), (0, 191), (0, 0)] {
            assert_eq!(
                acked(s.answer(&gcs(), &long(sys, comp, cmd, 0.0))),
                unsupported,
                "{sys}/{comp}"
            );
        }
        for (sys, comp) in [(1, 1), (2, 191), (2, 0), (1, 190)] {
            assert_eq!(
                s.answer(&gcs(), &long(sys, comp, cmd, 0.0)),
                None,
                "{sys}/{comp}"
            );
        }
        // Not a command.
        let hb = MavMessage::HEARTBEAT(shearguard_link::dialect::HEARTBEAT_DATA::DEFAULT);
        assert_eq!(s.answer(&gcs(), &hb), None);
    }

    #[test]
    fn request_message_heartbeat_is_accepted_other_ids_denied() {
        let s = CommandServer::new(1, 191);
        let rq = MavCmd::MAV_CMD_REQUEST_MESSAGE;
        assert_eq!(
            acked(s.answer(&gcs(), &long(1, 191, rq, 0.0))),
            (rq, MavResult::MAV_RESULT_ACCEPTED, 255, 190, true)
        );
        assert_eq!(
            acked(s.answer(&gcs(), &long(1, 191, rq, 148.0))),
            (rq, MavResult::MAV_RESULT_DENIED, 255, 190, false)
        );
        // COMMAND_INT: the same protocol.
        let int = MavMessage::COMMAND_INT(COMMAND_INT_DATA {
            target_system: 1,
            target_component: 191,
            frame: MavFrame::MAV_FRAME_GLOBAL,
            command: MavCmd::MAV_CMD_DO_REPOSITION,
            ..COMMAND_INT_DATA::DEFAULT
        });
        assert_eq!(
            acked(s.answer(&gcs(), &int)),
            (
                MavCmd::MAV_CMD_DO_REPOSITION,
                MavResult::MAV_RESULT_UNSUPPORTED,
                255,
                190,
                false
            )
        );
    }
}
