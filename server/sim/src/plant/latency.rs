//! Effect (d): commands take effect `latency` seconds after they are sent.

use std::collections::VecDeque;

use crate::control::RateCommand;

#[derive(Debug, Clone)]
pub(crate) struct Latency {
    delay: f64,
    pending: VecDeque<(f64, RateCommand)>,
    active: RateCommand,
}

impl Latency {
    pub fn new(delay: f64) -> Self {
        Self { delay, pending: VecDeque::with_capacity(8), active: RateCommand::default() }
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
