//! MAVLink routing (pure: no I/O, no tokio): which endpoints a message goes to, after the
//! MAVLink routing rules (mavlink.io, "Routing") as ArduPilot implements them
//! (`GCS_MAVLink/MAVLink_routing.cpp`, wiki "MAVLink Routing in ArduPilot").
//!
//! An **endpoint** is one peer of one link ([`Endpoint`]): a serial port, a TCP client, one
//! address heard on a `udpin` port. The table learns, from every accepted frame, that its
//! sender `(system, component)` is reachable through the endpoint it came from (never a route
//! to ourselves; at most [`MAX_ROUTES`] routes, the stalest forgotten first).
//!
//! A received message ([`RouteTable::inbound`]), with `target_system` / `target_component`
//! taken from its payload (none when it has no such fields):
//! - no target, or `target_system` 0 (broadcast): processed here, and forwarded to **every
//!   other endpoint** (never back to the one it came from);
//! - our system, no `target_component` field, or one of our components: processed here only;
//! - our system, `target_component` 0: processed here, and forwarded to every other endpoint
//!   where a component of our system has been seen;
//! - our system, another component: forwarded to the endpoints where that component has been
//!   seen; when it has been seen nowhere, processed here instead (ArduPilot's rule 1.5);
//! - another system: forwarded to the endpoints where that system has been seen (any
//!   component), not processed here; an unknown system's messages are not forwarded.
//!
//! A message of ours ([`RouteTable::outbound`]): broadcast (no target, system 0) to every
//! endpoint; addressed, to the endpoints where the target has been seen (as above), or to every
//! endpoint while it has been seen nowhere (so a first request reaches an autopilot not yet
//! heard, e.g. the daemon's stream requests at start).
//!
//! Signing is the links' business: a link accepts only what its own signing setup accepts, so
//! nothing rejected on one link is forwarded to another, and a signing link signs what it
//! forwards with its own key ([`super::framing::resign_frame`]).

/// One peer of one link: `(link index, peer id on that link)`.
pub type Endpoint = (usize, super::transport::PeerId);

/// The most routes kept (ArduPilot keeps 20).
pub const MAX_ROUTES: usize = 64;

/// Where a message goes.
#[derive(Debug, Clone, PartialEq, Eq)]
pub enum Forward {
    /// Nowhere else.
    None,
    /// Every endpoint but this one (broadcast; `None` inside: ours, to every endpoint).
    AllExcept(Option<Endpoint>),
    /// These endpoints.
    To(Vec<Endpoint>),
}

/// What to do with a received message.
#[derive(Debug, Clone, PartialEq, Eq)]
pub struct Decision {
    /// Process it here.
    pub local: bool,
    /// Forward it.
    pub forward: Forward,
}

#[derive(Debug, Clone, Copy, PartialEq)]
struct Route {
    system: u8,
    component: u8,
    endpoint: Endpoint,
    last_seen_s: f64,
}

/// The routing table of one MAVLink node (see the module docs).
#[derive(Debug, Clone)]
pub struct RouteTable {
    system: u8,
    components: Vec<u8>,
    routes: Vec<Route>,
}

impl RouteTable {
    /// The table of a node that is `system` with `components` (the vehicle: 1 and [1]; the
    /// daemon: 1 and [191]).
    pub fn new(system: u8, components: &[u8]) -> Self {
        Self {
            system,
            components: components.to_vec(),
            routes: Vec::new(),
        }
    }

    /// Our system id.
    pub fn system(&self) -> u8 {
        self.system
    }

    /// Learn that `(system, component)` sent a frame through `endpoint` at `now_s`.
    pub fn learn(&mut self, system: u8, component: u8, endpoint: Endpoint, now_s: f64) {
        if system == 0 || (system == self.system && self.components.contains(&component)) {
            // Never a route to ourselves (a loop, or someone using our ids).
            return;
        }
        if let Some(r) = self
            .routes
            .iter_mut()
            .find(|r| r.system == system && r.component == component && r.endpoint == endpoint)
        {
            r.last_seen_s = now_s;
            return;
        }
        if self.routes.len() >= MAX_ROUTES
            && let Some(i) = self
                .routes
                .iter()
                .enumerate()
                .min_by(|a, b| a.1.last_seen_s.total_cmp(&b.1.last_seen_s))
                .map(|(i, _)| i)
        {
            self.routes.swap_remove(i);
        }
        self.routes.push(Route {
            system,
            component,
            endpoint,
            last_seen_s: now_s,
        });
    }

    /// Forget every route through `endpoint` (its peer has gone).
    pub fn forget(&mut self, endpoint: Endpoint) {
        self.routes.retain(|r| r.endpoint != endpoint);
    }

    /// The number of routes.
    pub fn len(&self) -> usize {
        self.routes.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.routes.is_empty()
    }

    /// The endpoints where `system` (and `component`, unless `None` = any) has been seen,
    /// without `except`, each once, in a stable order.
    fn endpoints(
        &self,
        system: u8,
        component: Option<u8>,
        except: Option<Endpoint>,
    ) -> Vec<Endpoint> {
        let mut v: Vec<Endpoint> = self
            .routes
            .iter()
            .filter(|r| r.system == system && component.is_none_or(|c| c == r.component))
            .map(|r| r.endpoint)
            .filter(|e| Some(*e) != except)
            .collect();
        v.sort_unstable();
        v.dedup();
        v
    }

    /// A message received through `from`, addressed to `target` = (`target_system`,
    /// `target_component`) as its payload has them (see the module docs).
    pub fn inbound(&self, from: Endpoint, target: (Option<u8>, Option<u8>)) -> Decision {
        let (ts, tc) = target;
        let to = |v: Vec<Endpoint>| {
            if v.is_empty() {
                Forward::None
            } else {
                Forward::To(v)
            }
        };
        match ts {
            None | Some(0) => Decision {
                local: true,
                forward: Forward::AllExcept(Some(from)),
            },
            Some(s) if s == self.system => match tc {
                None => Decision {
                    local: true,
                    forward: Forward::None,
                },
                Some(c) if self.components.contains(&c) => Decision {
                    local: true,
                    forward: Forward::None,
                },
                Some(0) => Decision {
                    local: true,
                    forward: to(self.endpoints(s, None, Some(from))),
                },
                Some(c) => {
                    let seen = self.endpoints(s, Some(c), None);
                    if seen.is_empty() {
                        Decision {
                            local: true,
                            forward: Forward::None,
                        }
                    } else {
                        Decision {
                            local: false,
                            forward: to(seen.into_iter().filter(|e| *e != from).collect()),
                        }
                    }
                }
            },
            Some(s) => Decision {
                local: false,
                forward: to(self.endpoints(s, None, Some(from))),
            },
        }
    }

    /// A message of ours addressed to `target` (see the module docs).
    pub fn outbound(&self, target: (Option<u8>, Option<u8>)) -> Forward {
        let (ts, tc) = target;
        let seen = match ts {
            None | Some(0) => return Forward::AllExcept(None),
            Some(s) if s == self.system => match tc {
                Some(c) if self.components.contains(&c) => return Forward::None,
                None | Some(0) => self.endpoints(s, None, None),
                Some(c) => self.endpoints(s, Some(c), None),
            },
            Some(s) => self.endpoints(s, None, None),
        };
        if seen.is_empty() {
            Forward::AllExcept(None)
        } else {
            Forward::To(seen)
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    const SERIAL: Endpoint = (0, 0);
    const GCS_A: Endpoint = (1, 0);
    const GCS_B: Endpoint = (1, 1);

    /// The vehicle (1/1) with the daemon (1/191) on a serial port and two ground stations
    /// (255/190 and 245/190) on one udpin port.
    fn vehicle() -> RouteTable {
        let mut t = RouteTable::new(1, &[1]);
        t.learn(1, 191, SERIAL, 0.0);
        t.learn(255, 190, GCS_A, 0.0);
        t.learn(245, 190, GCS_B, 0.0);
        t
    }

    #[test]
    fn broadcast_goes_everywhere_but_back() {
        let t = vehicle();
        // STATUSTEXT (no target) from the daemon: processed and forwarded to every other peer.
        let d = t.inbound(SERIAL, (None, None));
        assert!(d.local);
        assert_eq!(d.forward, Forward::AllExcept(Some(SERIAL)));
        // target_system 0 from a ground station: the same.
        assert_eq!(
            t.inbound(GCS_A, (Some(0), Some(0))).forward,
            Forward::AllExcept(Some(GCS_A))
        );
    }

    #[test]
    fn addressed_to_us_stays_here() {
        let t = vehicle();
        for tc in [None, Some(1)] {
            let d = t.inbound(GCS_A, (Some(1), tc));
            assert_eq!((d.local, d.forward), (true, Forward::None));
        }
        // Component 0 of our system: here and every other component of our system.
        let d = t.inbound(GCS_A, (Some(1), Some(0)));
        assert_eq!((d.local, d.forward), (true, Forward::To(vec![SERIAL])));
    }

    #[test]
    fn addressed_to_a_component_seen_elsewhere_is_forwarded_not_processed() {
        let t = vehicle();
        // PARAM_REQUEST_LIST to the daemon from a ground station.
        let d = t.inbound(GCS_A, (Some(1), Some(191)));
        assert_eq!((d.local, d.forward), (false, Forward::To(vec![SERIAL])));
        // A component never seen: processed here (ArduPilot), not forwarded.
        let d = t.inbound(GCS_A, (Some(1), Some(100)));
        assert_eq!((d.local, d.forward), (true, Forward::None));
    }

    #[test]
    fn other_systems_by_system_and_unknown_ones_nowhere() {
        let t = vehicle();
        // COMMAND_ACK from the daemon to ground station 255 (any component of 255).
        let d = t.inbound(SERIAL, (Some(255), Some(0)));
        assert_eq!((d.local, d.forward), (false, Forward::To(vec![GCS_A])));
        let d = t.inbound(SERIAL, (Some(255), Some(42)));
        assert_eq!(d.forward, Forward::To(vec![GCS_A]));
        // Never back where it came from.
        let d = t.inbound(GCS_A, (Some(255), Some(190)));
        assert_eq!((d.local, d.forward), (false, Forward::None));
        // Unknown system: dropped (mavlink.io: not resent if the addressee is not known).
        let d = t.inbound(SERIAL, (Some(77), None));
        assert_eq!((d.local, d.forward), (false, Forward::None));
    }

    #[test]
    fn own_messages() {
        let t = vehicle();
        assert_eq!(t.outbound((None, None)), Forward::AllExcept(None));
        assert_eq!(t.outbound((Some(245), Some(190))), Forward::To(vec![GCS_B]));
        assert_eq!(t.outbound((Some(1), Some(191))), Forward::To(vec![SERIAL]));
        assert_eq!(t.outbound((Some(1), Some(1))), Forward::None);
        // Not seen yet: everywhere.
        assert_eq!(t.outbound((Some(9), Some(1))), Forward::AllExcept(None));
    }

    #[test]
    fn no_routes_to_ourselves_bounded_table_and_forgetting() {
        let mut t = vehicle();
        t.learn(1, 1, GCS_A, 1.0);
        t.learn(0, 5, GCS_A, 1.0);
        assert_eq!(t.len(), 3);
        // Refreshing a route does not add one.
        t.learn(255, 190, GCS_A, 2.0);
        assert_eq!(t.len(), 3);
        for k in 0..(2 * MAX_ROUTES) {
            t.learn(100, (k % 250) as u8 + 2, (2, k as u32), 10.0 + k as f64);
        }
        assert_eq!(t.len(), MAX_ROUTES);
        // The stalest (the t = 0 ones) went first.
        assert_eq!(
            t.inbound(GCS_B, (Some(1), Some(191))).forward,
            Forward::None
        );
        let mut t = vehicle();
        t.forget(GCS_A);
        assert_eq!(t.inbound(SERIAL, (Some(255), None)).forward, Forward::None);
    }
}
