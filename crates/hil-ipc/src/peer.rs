//! The processes of a multi-process run, and their names.

use serde::Serialize;

/// The processes of a multi-process run.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Peer {
    /// The numerical model (`hil-cli model`).
    Model,
    /// The transfer system (`hil-cli transfer`).
    Transfer,
    /// The bench driver (`hil-cli bench-driver`, or a real bench's).
    Bench,
    /// The recorder (`hil-cli record`).
    Recorder,
    /// The run's supervisor (`hil-cli run`, which started the others).
    Supervisor,
}

impl Peer {
    /// Every process, in a fixed order (index = wire code).
    pub const ALL: [Peer; 5] = [
        Peer::Model,
        Peer::Transfer,
        Peer::Bench,
        Peer::Recorder,
        Peer::Supervisor,
    ];

    /// The process of `name` ([`Peer::name`]).
    pub fn of_name(name: &str) -> Option<Peer> {
        Peer::ALL.into_iter().find(|p| p.name() == name)
    }

    /// The process's name, as on the command line.
    pub fn name(self) -> &'static str {
        match self {
            Peer::Model => "model",
            Peer::Transfer => "transfer",
            Peer::Bench => "bench",
            Peer::Recorder => "recorder",
            Peer::Supervisor => "supervisor",
        }
    }
}

impl std::fmt::Display for Peer {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The transfer system names a lost bench as this enum names the bench's process.
    #[test]
    fn the_bench_is_named_as_transfer_names_it() {
        assert_eq!(Peer::Bench.name(), transfer::BENCH_PROCESS);
    }

    /// Every name belongs to one process.
    #[test]
    fn names_are_unique() {
        for p in Peer::ALL {
            assert_eq!(Peer::ALL.iter().filter(|q| q.name() == p.name()).count(), 1);
            assert_eq!(Peer::of_name(p.name()), Some(p));
        }
        assert_eq!(Peer::of_name("nobody"), None);
    }
}
