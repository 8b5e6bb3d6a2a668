//! The UDP and TCP sides of the link task: datagrams to and from peers, stream clients, reconnection.

use super::*;

pub(super) enum StreamEnd {
    /// The handle was dropped.
    Closed,
    /// The peer went away (EOF, read or write error).
    Lost,
}

/// Serve one connected byte stream (peer 0) until it ends.
pub(super) async fn run_stream<S: AsyncRead + AsyncWrite>(core: &mut Core, stream: S) -> StreamEnd {
    let (mut r, mut w) = tokio::io::split(stream);
    core.decoder = FrameDecoder::new();
    let mut buf = vec![0u8; 16 * 1024];
    let closed = core.incoming.clone();
    let mut flush = tokio::time::interval(TLOG_FLUSH_PERIOD);
    flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        let out: Ready = tokio::select! {
            _ = closed.closed() => return StreamEnd::Closed,
            n = r.read(&mut buf) => match n {
                Ok(0) => return StreamEnd::Lost,
                Ok(n) => {
                    core.decode(&buf[..n], false, 0);
                    if core.gone {
                        return StreamEnd::Closed;
                    }
                    None
                }
                Err(_) => {
                    inc(&core.counters.recv_errors);
                    return StreamEnd::Lost;
                }
            },
            m = core.out_rx.recv(), if core.out_open => core.own(m),
            m = core.route_rx.recv(), if core.route_open => core.routed(m),
            _ = flush.tick() => {
                core.flush();
                None
            }
        };
        if let Some((f, to)) = out {
            if !to.includes(0) {
                continue;
            }
            match w.write_all(&f).await {
                Ok(()) => {
                    core.sent(&f);
                    core.peer_sent(0, true);
                }
                Err(_) => {
                    inc(&core.counters.send_errors);
                    return StreamEnd::Lost;
                }
            }
        }
    }
}

#[derive(Debug, Clone, Copy)]
pub(super) enum UdpMode {
    In,
    Out(SocketAddr),
}

impl Core {
    /// The udpin peer for a datagram from `from` (added if new); `None` when the table is full.
    fn udp_peer(&self, from: SocketAddr) -> Option<PeerId> {
        let mut t = self.table();
        if let Some(id) = t.by_sock(from) {
            return Some(id);
        }
        if t.entries.len() >= MAX_UDP_PEERS {
            // Forget entries that have sent nothing (of any kind) for the time-out.
            let now = std::time::Instant::now();
            t.entries.retain(|_, e| {
                e.stats.active || now.duration_since(e.last_any) < self.peer_timeout
            });
            if t.entries.len() >= MAX_UDP_PEERS {
                return None;
            }
        }
        Some(t.add(from.to_string(), Some(from), false))
    }

    /// Activate peers heard within the time-out, expire the others; publish a change.
    fn udp_refresh(&self) {
        let now = std::time::Instant::now();
        let (changed, list) = {
            let mut t = self.table();
            let mut changed = 0u64;
            for e in t.entries.values_mut() {
                let live = e
                    .last_heard
                    .is_some_and(|h| now.duration_since(h) < self.peer_timeout);
                if live != e.stats.active {
                    e.stats.active = live;
                    changed += 1;
                }
            }
            (changed, t.active_list())
        };
        if changed > 0 {
            self.counters
                .peer_changes
                .fetch_add(changed, Ordering::Relaxed);
        }
        self.set_state(if list.is_empty() {
            LinkState::Connecting
        } else {
            LinkState::Connected { peer: list }
        });
    }

    fn udp_targets(&self, to: &Dest) -> Vec<(PeerId, SocketAddr)> {
        let now = std::time::Instant::now();
        self.table()
            .entries
            .iter()
            .filter(|(id, e)| {
                e.stats.active
                    && e.last_heard
                        .is_some_and(|h| now.duration_since(h) < self.peer_timeout)
                    && to.includes(**id)
            })
            .filter_map(|(id, e)| e.sock.map(|s| (*id, s)))
            .collect()
    }
}

pub(super) async fn run_udp(mut core: Core, sock: UdpSocket, mode: UdpMode) {
    match mode {
        UdpMode::Out(p) => {
            core.single_peer(p.to_string(), Some(p));
            core.set_state(LinkState::Connected {
                peer: p.to_string(),
            });
        }
        UdpMode::In => core.set_state(LinkState::Connecting),
    }
    let mut buf = vec![0u8; 65_536];
    let closed = core.incoming.clone();
    let mut flush = tokio::time::interval(TLOG_FLUSH_PERIOD);
    flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    loop {
        let out: Ready = tokio::select! {
            _ = closed.closed() => break,
            r = sock.recv_from(&mut buf) => match r {
                Ok((n, from)) => {
                    let peer = match mode {
                        UdpMode::Out(p) if from != p => {
                            inc(&core.counters.foreign_datagrams);
                            continue;
                        }
                        UdpMode::Out(_) => 0,
                        UdpMode::In => match core.udp_peer(from) {
                            Some(id) => id,
                            None => {
                                inc(&core.counters.peers_refused);
                                continue;
                            }
                        },
                    };
                    let accepted = core.decode(&buf[..n], true, peer);
                    if core.gone {
                        break;
                    }
                    if accepted > 0 && matches!(mode, UdpMode::In) {
                        let inactive = core
                            .table()
                            .entries
                            .get(&peer)
                            .is_some_and(|e| !e.stats.active);
                        if inactive {
                            core.udp_refresh();
                        }
                    }
                    None
                }
                Err(_) => {
                    // E.g. ECONNREFUSED from an ICMP unreachable; never fatal, never a spin.
                    inc(&core.counters.recv_errors);
                    if !core.idle(Duration::from_millis(10)).await {
                        break;
                    }
                    None
                }
            },
            m = core.out_rx.recv(), if core.out_open => core.own(m),
            m = core.route_rx.recv(), if core.route_open => core.routed(m),
            _ = flush.tick() => {
                core.flush();
                if matches!(mode, UdpMode::In) {
                    core.udp_refresh();
                }
                None
            }
        };
        let Some((f, to)) = out else { continue };
        let targets = match mode {
            UdpMode::Out(p) => {
                if to.includes(0) {
                    vec![(0, p)]
                } else {
                    continue;
                }
            }
            UdpMode::In => {
                let t = core.udp_targets(&to);
                if t.is_empty() {
                    // A frame forwarded back to its only peer has nobody else to go to: not a
                    // loss, nothing changed (a broadcast from that peer, e.g. every HEARTBEAT
                    // of a lone ground station, must not rebuild the peer list each time).
                    // Otherwise nobody (left) to send to: peers that timed out are published.
                    if !matches!(to, Dest::Except(_)) {
                        core.udp_refresh();
                        inc(&core.counters.no_peer);
                    }
                    continue;
                }
                t
            }
        };
        let mut any = false;
        for (id, a) in targets {
            match sock.send_to(&f, a).await {
                Ok(_) => {
                    any = true;
                    core.peer_sent(id, true);
                }
                Err(_) => inc(&core.counters.send_errors),
            }
        }
        if any {
            core.sent(&f);
        }
    }
    core.finish();
}

pub(super) async fn run_tcp_client(mut core: Core, target: String, backoff: Backoff) {
    let mut attempt = 0u32;
    let mut ever = false;
    loop {
        core.set_state(if ever || attempt > 0 {
            LinkState::Reconnecting {
                attempt: attempt.max(1),
            }
        } else {
            LinkState::Connecting
        });
        let Some(conn) = core.drain_until(TcpStream::connect(target.as_str())).await else {
            break;
        };
        if let Ok(s) = conn {
            let _ = s.set_nodelay(true);
            let peer_addr = s.peer_addr().ok();
            let peer = peer_addr.map_or_else(|| target.clone(), |a| a.to_string());
            if ever {
                inc(&core.counters.reconnects);
            }
            ever = true;
            attempt = 0;
            core.single_peer(peer.clone(), peer_addr);
            core.set_state(LinkState::Connected { peer });
            let end = run_stream(&mut core, s).await;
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
    }
    core.finish();
}

/// What a TCP client's reader task reports.
pub(super) enum ClientEvent {
    Data(PeerId, Vec<u8>),
    Closed(PeerId),
}

pub(super) struct Client {
    tx: mpsc::Sender<Vec<u8>>,
    decoder: FrameDecoder,
    reader: tokio::task::JoinHandle<()>,
}

pub(super) async fn client_reader(
    id: PeerId,
    mut r: tokio::net::tcp::OwnedReadHalf,
    ev: mpsc::Sender<ClientEvent>,
) {
    let mut buf = vec![0u8; 16 * 1024];
    loop {
        match r.read(&mut buf).await {
            Ok(0) | Err(_) => break,
            Ok(n) => {
                if ev
                    .send(ClientEvent::Data(id, buf[..n].to_vec()))
                    .await
                    .is_err()
                {
                    return;
                }
            }
        }
    }
    let _ = ev.send(ClientEvent::Closed(id)).await;
}

pub(super) async fn client_writer(
    mut w: tokio::net::tcp::OwnedWriteHalf,
    mut rx: mpsc::Receiver<Vec<u8>>,
) {
    while let Some(f) = rx.recv().await {
        if w.write_all(&f).await.is_err() {
            break;
        }
    }
    let _ = w.shutdown().await;
}

impl Core {
    fn tcp_state(&self) {
        let list = self.table().active_list();
        self.set_state(if list.is_empty() {
            LinkState::Connecting
        } else {
            LinkState::Connected { peer: list }
        });
    }
}

pub(super) async fn run_tcp_server(mut core: Core, listener: TcpListener, backoff: Backoff) {
    let mut served = 0u64;
    let (ev_tx, mut ev_rx) = mpsc::channel::<ClientEvent>(256);
    let mut clients: BTreeMap<PeerId, Client> = BTreeMap::new();
    let closed = core.incoming.clone();
    let mut flush = tokio::time::interval(TLOG_FLUSH_PERIOD);
    flush.set_missed_tick_behavior(tokio::time::MissedTickBehavior::Delay);
    core.set_state(LinkState::Connecting);
    loop {
        let out: Ready = tokio::select! {
            _ = closed.closed() => break,
            c = listener.accept() => {
                match c {
                    Ok((s, addr)) if clients.len() < MAX_TCP_CLIENTS => {
                        let _ = s.set_nodelay(true);
                        if served > 0 {
                            inc(&core.counters.reconnects);
                        }
                        served += 1;
                        let id = core.table().add(addr.to_string(), Some(addr), true);
                        let (r, w) = s.into_split();
                        let (tx, rx) = mpsc::channel(TCP_CLIENT_QUEUE);
                        tokio::spawn(client_writer(w, rx));
                        let reader = tokio::spawn(client_reader(id, r, ev_tx.clone()));
                        clients.insert(id, Client { tx, decoder: FrameDecoder::new(), reader });
                        core.tcp_state();
                    }
                    Ok((s, _)) => {
                        inc(&core.counters.rejected_clients);
                        drop(s);
                    }
                    Err(_) => {
                        // E.g. out of file descriptors: wait, never spin.
                        inc(&core.counters.recv_errors);
                        tokio::time::sleep(backoff.delay(1)).await;
                    }
                }
                None
            }
            e = ev_rx.recv() => {
                match e {
                    Some(ClientEvent::Data(id, bytes)) => {
                        if let Some(c) = clients.get_mut(&id) {
                            let mut d = std::mem::take(&mut c.decoder);
                            core.decode_with(&mut d, &bytes, false, id);
                            if let Some(c) = clients.get_mut(&id) {
                                c.decoder = d;
                            }
                            if core.gone {
                                break;
                            }
                        }
                    }
                    Some(ClientEvent::Closed(id)) => {
                        clients.remove(&id);
                        if let Some(e) = core.table().entries.get_mut(&id) {
                            e.stats.active = false;
                        }
                        core.tcp_state();
                    }
                    None => {}
                }
                None
            }
            m = core.out_rx.recv(), if core.out_open => core.own(m),
            m = core.route_rx.recv(), if core.route_open => core.routed(m),
            _ = flush.tick() => {
                core.flush();
                None
            }
        };
        let Some((f, to)) = out else { continue };
        if clients.is_empty() {
            inc(&core.counters.no_peer);
            continue;
        }
        let mut any = false;
        let mut gone = Vec::new();
        for (id, c) in &clients {
            if !to.includes(*id) {
                continue;
            }
            match c.tx.try_send(f.clone()) {
                Ok(()) => {
                    any = true;
                    core.peer_sent(*id, true);
                }
                Err(mpsc::error::TrySendError::Full(_)) => core.peer_sent(*id, false),
                Err(mpsc::error::TrySendError::Closed(_)) => gone.push(*id),
            }
        }
        for id in gone {
            if let Some(c) = clients.remove(&id) {
                c.reader.abort();
            }
            if let Some(e) = core.table().entries.get_mut(&id) {
                e.stats.active = false;
            }
            core.tcp_state();
        }
        if any {
            core.sent(&f);
        }
    }
    for (_, c) in clients {
        c.reader.abort();
    }
    core.finish();
}
