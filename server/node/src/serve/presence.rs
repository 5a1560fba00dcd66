//! Which clients are connected, from their liveliness tokens, and since when none has been.
//! `--exit-when-idle` reads it: the embedded server that the Python client starts is shared by
//! every process of the user, so no client stops it; it stops itself once nobody is left.

use std::collections::HashSet;
use std::sync::Mutex;
use std::time::{Duration, Instant};

use super::registry::lock;

/// The clients whose tokens are live.
pub struct Presence {
    state: Mutex<State>,
}

struct State {
    clients: HashSet<String>,
    /// When the last client left (or the server started); `None` while any is present.
    idle_since: Option<Instant>,
}

impl Presence {
    /// No client yet: idle since `now`, so a server nobody ever reaches stops too.
    pub fn new(now: Instant) -> Self {
        Self { state: Mutex::new(State { clients: HashSet::new(), idle_since: Some(now) }) }
    }

    /// A client's token appeared.
    pub fn arrived(&self, client: &str) {
        let mut s = lock(&self.state);
        s.clients.insert(client.to_string());
        s.idle_since = None;
    }

    /// A client's token went away at `now`.
    pub fn left(&self, client: &str, now: Instant) {
        let mut s = lock(&self.state);
        s.clients.remove(client);
        if s.clients.is_empty() && s.idle_since.is_none() {
            s.idle_since = Some(now);
        }
    }

    /// Clients present now.
    pub fn len(&self) -> usize {
        lock(&self.state).clients.len()
    }

    /// How long no client has been present at `now`; `None` while any is.
    pub fn idle_for(&self, now: Instant) -> Option<Duration> {
        lock(&self.state).idle_since.map(|since| now.saturating_duration_since(since))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn idle_only_when_the_last_client_has_left() {
        let t0 = Instant::now();
        let p = Presence::new(t0);
        let at = |s: u64| t0 + Duration::from_secs(s);
        assert_eq!(p.idle_for(at(5)), Some(Duration::from_secs(5)), "nobody came yet");
        p.arrived("a");
        p.arrived("b");
        assert_eq!(p.idle_for(at(10)), None);
        p.left("a", at(10));
        assert_eq!(p.idle_for(at(20)), None, "b is still there");
        p.left("b", at(20));
        assert_eq!(p.idle_for(at(23)), Some(Duration::from_secs(3)), "idle from the last departure");
        p.left("b", at(30));
        assert_eq!(p.idle_for(at(33)), Some(Duration::from_secs(13)), "a repeated leave does not restart the clock");
        p.arrived("c");
        assert_eq!((p.idle_for(at(40)), p.len()), (None, 1));
    }
}
