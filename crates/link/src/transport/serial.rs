//! The serial side: opening the port (no libudev) and the stream loop over it.

use super::*;

pub(super) fn open_serial(
    path: &str,
    baud: u32,
) -> Result<tokio_serial::SerialStream, tokio_serial::Error> {
    use tokio_serial::SerialPortBuilderExt;
    tokio_serial::new(path, baud)
        .data_bits(tokio_serial::DataBits::Eight)
        .parity(tokio_serial::Parity::None)
        .stop_bits(tokio_serial::StopBits::One)
        .flow_control(tokio_serial::FlowControl::None)
        .open_native_async()
}

pub(super) async fn run_serial(
    mut core: Core,
    first: tokio_serial::SerialStream,
    path: String,
    baud: u32,
    backoff: Backoff,
) {
    let mut port = Some(first);
    let mut attempt = 0u32;
    let mut ever = false;
    loop {
        if let Some(p) = port.take() {
            if ever {
                inc(&core.counters.reconnects);
            }
            ever = true;
            attempt = 0;
            core.single_peer(path.clone(), None);
            core.set_state(LinkState::Connected { peer: path.clone() });
            let end = run_stream(&mut core, p).await;
            core.single_peer_down();
            if let StreamEnd::Closed = end {
                break;
            }
        }
        attempt += 1;
        core.set_state(LinkState::Reconnecting { attempt });
        if !core.idle(backoff.delay(attempt)).await {
            break;
        }
        port = open_serial(&path, baud).ok();
    }
    core.finish();
}
