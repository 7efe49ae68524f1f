//! What the two MAVLink services (sensor-bridge's `--mavlink` input and downlink) share: how a
//! connection is spelled and the HEARTBEAT heliwind sends on every link.

use mavlink::dialects::ardupilotmega::{
    HEARTBEAT_DATA, MavAutopilot, MavMessage, MavModeFlag, MavState, MavType,
};

use crate::cli::BadInput;

/// The `mavlink` crate's address for a connection given on the command line (`option` names
/// the option in the error): `tcp:` is the common spelling of a TCP client, the crate calls it
/// `tcpout:`; everything else is passed as given, and checked.
pub fn connection_address(option: &str, connection: &str) -> Result<String, BadInput> {
    let address = match connection.strip_prefix("tcp:") {
        Some(rest) => format!("tcpout:{rest}"),
        None => connection.to_owned(),
    };
    mavlink::ConnectionAddress::parse_address(&address)
        .map_err(|e| BadInput(format!("{option} {connection}: {e}")))?;
    Ok(address)
}

/// heliwind's HEARTBEAT, once a second on every link: an onboard controller, active, of no
/// autopilot (a `udpout`/`tcp` peer learns from it where to send).
pub fn heartbeat() -> MavMessage {
    MavMessage::HEARTBEAT(HEARTBEAT_DATA {
        custom_mode: 0,
        mavtype: MavType::MAV_TYPE_ONBOARD_CONTROLLER,
        autopilot: MavAutopilot::MAV_AUTOPILOT_INVALID,
        base_mode: MavModeFlag::empty(),
        system_status: MavState::MAV_STATE_ACTIVE,
        mavlink_version: 3,
    })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn tcp_is_a_tcp_client_and_a_bad_address_names_the_option() {
        assert_eq!(
            connection_address("--to", "tcp:127.0.0.1:5760").unwrap(),
            "tcpout:127.0.0.1:5760"
        );
        assert_eq!(
            connection_address("--to", "udpin:0.0.0.0:14550").unwrap(),
            "udpin:0.0.0.0:14550"
        );
        let err = connection_address("--mavlink", "carrier-pigeon:1").unwrap_err();
        assert!(
            err.0.starts_with("--mavlink carrier-pigeon:1: "),
            "{}",
            err.0
        );
    }
}
