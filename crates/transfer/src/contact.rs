//! Contact detection from the measured load (README, "How the paper's gaps are resolved", item 4: the prosthetic leg's touch-down and
//! take-off follow the measured contact): a force threshold with hysteresis and a debounce.

use serde::{Deserialize, Serialize};

/// Settings of the contact detector.
#[derive(Debug, Clone, Copy, PartialEq, Serialize, Deserialize)]
#[serde(deny_unknown_fields)]
pub struct ContactConfig {
    /// Axial load (`-F_int,par`) above which the foot counts as loaded, N.
    pub on_threshold_n: f64,
    /// Axial load below which the foot counts as unloaded, N (below `on_threshold_n`:
    /// hysteresis).
    pub off_threshold_n: f64,
    /// Consecutive base ticks beyond a threshold before the decision changes (>= 1).
    pub debounce_ticks: u32,
    /// After a prosthetic touch-down the model's stance lasts at least this long, s, whatever
    /// the load does (absent: 0, none). A platform that lands the foot at the model's speed
    /// carries its own momentum into the foot and rebounds: measured against the command, the
    /// corrected load falls to nothing for a few milliseconds, which would otherwise end the
    /// model's stance in the tick it began (and its minimum swing would then hold the leg in
    /// the air).
    #[serde(default, skip_serializing_if = "is_zero")]
    pub min_stance_time_s: f64,
}

fn is_zero(v: &f64) -> bool {
    *v == 0.0
}

/// Hysteresis and debounce on the axial load.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ContactDetector {
    config: ContactConfig,
    contact: bool,
    run: u32,
}

impl ContactDetector {
    /// Starts out of contact.
    pub fn new(config: &ContactConfig) -> Self {
        Self {
            config: *config,
            contact: false,
            run: 0,
        }
    }

    /// Feeds one tick's axial load, N (positive: the foot pushed toward the hip); returns the
    /// decision. It changes only after `debounce_ticks` consecutive ticks beyond the other
    /// threshold.
    pub fn update(&mut self, load_n: f64) -> bool {
        let beyond = if self.contact {
            // NaN counts as "not loaded": a broken reading never keeps the foot on the ground.
            !(load_n >= self.config.off_threshold_n)
        } else {
            load_n > self.config.on_threshold_n
        };
        self.run = if beyond { self.run + 1 } else { 0 };
        if self.run >= self.config.debounce_ticks {
            self.contact = !self.contact;
            self.run = 0;
        }
        self.contact
    }

    /// The current decision.
    pub fn in_contact(&self) -> bool {
        self.contact
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn hysteresis_and_debounce() {
        let mut d = ContactDetector::new(&ContactConfig {
            min_stance_time_s: 0.0,
            on_threshold_n: 20.0,
            off_threshold_n: 10.0,
            debounce_ticks: 3,
        });
        // A two-tick spike above the threshold is not a contact.
        let seq = [25.0, 25.0, 5.0, 25.0, 25.0, 25.0];
        let out: Vec<bool> = seq.iter().map(|&f| d.update(f)).collect();
        assert_eq!(out, [false, false, false, false, false, true]);
        // Between the thresholds it stays in contact; below off for three ticks it lets go.
        let seq = [15.0, 15.0, 9.0, 9.0, 15.0, 9.0, 9.0, 9.0];
        let out: Vec<bool> = seq.iter().map(|&f| d.update(f)).collect();
        assert_eq!(out, [true, true, true, true, true, true, true, false]);
    }
}
