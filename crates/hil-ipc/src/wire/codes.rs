//! The wire's codes: `#[repr(u32)]` enums whose payload fields stay `u32` (any bit pattern is a
//! valid `u32`; an out-of-range enum in shared memory would not be), read through a checked
//! `TryFrom<u32>` and written with `code()`.

/// A code on the wire that no variant of its enum has: a peer of another build, or memory
/// that is not a payload of this layout.
#[derive(Debug, Clone, Copy, PartialEq, Eq, thiserror::Error)]
#[error("unknown `{field}` code {code} on the wire (valid: {valid})")]
pub struct UnknownCode {
    /// The payload field.
    pub field: &'static str,
    /// The code received.
    pub code: u32,
    /// The valid codes, as text.
    pub valid: &'static str,
}

/// A `#[repr(u32)]` enum of wire codes: the payload fields stay `u32` (any bit pattern is a
/// valid `u32`; an out-of-range enum in shared memory would not be), read through the checked
/// `TryFrom<u32>` and written with `code()`.
macro_rules! wire_code {
    ($(#[$doc:meta])* $name:ident, $field:literal, { $($(#[$vdoc:meta])* $v:ident = $c:literal,)* }) => {
        $(#[$doc])*
        #[derive(Debug, Clone, Copy, PartialEq, Eq)]
        #[repr(u32)]
        pub enum $name {
            $($(#[$vdoc])* $v = $c,)*
        }

        impl $name {
            /// Every variant, in code order.
            pub const ALL: &'static [$name] = &[$($name::$v),*];

            /// The code on the wire.
            pub fn code(self) -> u32 {
                self as u32
            }
        }

        impl TryFrom<u32> for $name {
            type Error = UnknownCode;

            fn try_from(code: u32) -> Result<Self, UnknownCode> {
                match code {
                    $($c => Ok($name::$v),)*
                    _ => Err(UnknownCode {
                        field: $field,
                        code,
                        valid: concat!($(stringify!($c), " (", stringify!($v), ") "),*),
                    }),
                }
            }
        }
    };
}

wire_code!(
    /// What a message is ([`Header::kind`](super::Header::kind)): a request's ask, or a plain message.
    Kind, "kind", {
        /// A message that asks for nothing: a status, a tick record, an acknowledgement.
        Message = 0,
        /// Connect: reply with the current state, start nothing.
        Hello = 1,
        /// Do one step (model: one model tick; bench: [`BenchRequest::ticks`](super::BenchRequest::ticks) base ticks, a
        /// frame after each).
        Step = 2,
        /// The run is over: end the process cleanly.
        Shutdown = 3,
    }
);

wire_code!(
    /// The bench's error of a step ([`BenchReply::error`](super::BenchReply::error); [`BenchReply::set_error`](super::BenchReply::set_error) and
    /// [`BenchReply::bench_error`](super::BenchReply::bench_error) translate [`transfer::BenchError`]).
    BenchErrorCode, "bench_error", {
        /// No error.
        None = 0,
        /// A command was not finite (`error_leg`, `error_value`).
        NonFiniteCommand = 1,
        /// The bench diverged.
        Diverged = 2,
        /// A hardware fault (or, behind the bench process, a lost bench).
        Hardware = 3,
    }
);

wire_code!(
    /// Where a process is ([`Status::state`](super::Status::state)).
    State, "state", {
        /// Nothing said yet (a status that is only an acknowledgement).
        Unset = 0,
        /// Ports created, waiting for the peers.
        Ready = 1,
        /// Running.
        Running = 2,
        /// Ended normally.
        Done = 3,
        /// Went to its safe state after a fault.
        Safe = 4,
        /// A fault was detected: `fault_process` died or stopped answering.
        Fault = 5,
    }
);

#[cfg(test)]
mod tests {
    use super::*;
    use crate::wire::Header;

    /// Every code of every wire enum reads back as its variant; the codes around them are
    /// refused, naming the field.
    #[test]
    fn wire_codes_round_trip() {
        fn check<T: Copy + PartialEq + std::fmt::Debug + TryFrom<u32, Error = UnknownCode>>(
            all: &[T],
            code: impl Fn(T) -> u32,
            field: &str,
        ) {
            for v in all {
                assert_eq!(T::try_from(code(*v)), Ok(*v));
            }
            let beyond = all.iter().map(|v| code(*v)).max().unwrap() + 1;
            for bad in [beyond, u32::MAX] {
                let e = T::try_from(bad).unwrap_err();
                assert_eq!((e.field, e.code), (field, bad));
                assert!(e.to_string().contains(field), "{e}");
            }
        }
        check(Kind::ALL, Kind::code, "kind");
        check(State::ALL, State::code, "state");
        check(BenchErrorCode::ALL, BenchErrorCode::code, "bench_error");
        assert_eq!(Kind::ALL.len(), 4);
        assert_eq!(State::ALL.len(), 6);
        assert_eq!(BenchErrorCode::ALL.len(), 4);
        let h = Header::new(Kind::Step, 7);
        assert_eq!((h.kind(), h.reply()), (Ok(Kind::Step), h));
    }
}
