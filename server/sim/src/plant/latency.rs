//! Effect (d): commands take effect `latency` seconds after they are sent.

use std::collections::VecDeque;

use crate::control::RateCommand;

/// Capacity the queue starts with; it doubles when full.
const INITIAL_CAPACITY: usize = 8;

/// Bytes the queue grows to for a `delay` (s) with a command sent every `1 / send_hz` s. A
/// command waits from its send until its due time, and is popped at the start of the first
/// physics step at or after that, so at most `delay * send_hz + 2` wait at once.
pub(crate) fn queue_bytes(delay: f64, send_hz: f64) -> usize {
    let waiting = (delay * send_hz).ceil().max(0.0) as usize + 2;
    waiting.next_power_of_two().max(INITIAL_CAPACITY) * std::mem::size_of::<(f64, RateCommand)>()
}

#[derive(Debug, Clone)]
pub(crate) struct Latency {
    delay: f64,
    pending: VecDeque<(f64, RateCommand)>,
    active: RateCommand,
}

impl Latency {
    pub fn new(delay: f64) -> Self {
        Self { delay, pending: VecDeque::with_capacity(INITIAL_CAPACITY), active: RateCommand::default() }
    }

    /// Forgets pending commands and makes `cmd` active at once.
    pub fn reset(&mut self, cmd: RateCommand) {
        self.pending.clear();
        self.active = cmd;
    }

    /// Queues `cmd`, sent at time `t`.
    pub fn send(&mut self, t: f64, cmd: RateCommand) {
        self.pending.push_back((t + self.delay, cmd));
    }

    /// The command in effect at time `t`.
    #[inline]
    pub fn active(&mut self, t: f64) -> RateCommand {
        // A tolerance so that a zero delay takes effect in the same tick despite rounding.
        while let Some((due, cmd)) = self.pending.front() {
            if *due > t + 1e-9 {
                break;
            }
            self.active = *cmd;
            self.pending.pop_front();
        }
        self.active
    }
}
