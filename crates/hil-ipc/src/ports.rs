//! The ports of a run's services: typed publishers and subscribers of fixed-size payloads
//! ([`Outbox`], [`Inbox`]) and of byte strings ([`SliceOutbox`], [`SliceInbox`]), and the
//! layout check of a connection's hello.

use std::cell::RefCell;
use std::mem::MaybeUninit;
use std::time::Duration;

use iceoryx2::port::listener::Listener;
use iceoryx2::port::notifier::Notifier;
use iceoryx2::port::publisher::Publisher;
use iceoryx2::port::subscriber::Subscriber;
use iceoryx2::prelude::*;
use iceoryx2::sample_mut_uninit::SampleMutUninit;

use crate::wire;
use crate::wire::LAYOUT_VERSION;
use crate::{IpcError, Peer, WaitStrategy};

pub(crate) fn ice<E: std::error::Error + Send + Sync + 'static>(
    what: impl Into<String>,
) -> impl FnOnce(E) -> IpcError {
    let what = what.into();
    move |e| IpcError::Iceoryx {
        what,
        source: Box::new(e),
    }
}

/// How many publishers and subscribers a publish-subscribe service has room for, and how many
/// messages each subscriber holds: its shared memory is `subscribers x buffer` messages.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub(crate) struct Shape {
    pub(crate) publishers: usize,
    pub(crate) subscribers: usize,
    pub(crate) buffer: usize,
}

impl Shape {
    /// A service that more than two processes share (the run's status): 8 publishers,
    /// 8 subscribers of 256 messages.
    pub(crate) const DEFAULT: Shape = Shape {
        publishers: 8,
        subscribers: 8,
        buffer: 256,
    };

    /// A channel between two processes: one publisher, one subscriber of `buffer` messages
    /// (its shared memory holds about `buffer` messages, not 8 x 256).
    pub(crate) fn pair(buffer: usize) -> Shape {
        Shape {
            publishers: 1,
            subscribers: 1,
            buffer: buffer.max(1),
        }
    }
}

/// A sample loaned from a publisher, not yet written.
type Loan<T> = SampleMutUninit<ipc::Service, MaybeUninit<T>, ()>;

/// The sending side of a service (and its event notifier with [`WaitStrategy::Event`]).
///
/// Every send writes into a sample loaned **ahead**, after the previous send (the payload has a
/// fixed size, so the loan does not wait for the value): the loan, about a tenth of a
/// microsecond, is off the path from a request to its reply (docs/PERFORMANCE.md, "Like for
/// like"). The port holds that one sample between sends; its `max_loaned_samples` (at least 1)
/// counts it. A loan ahead that fails is left to the next send, which loans again and reports
/// the failure.
pub struct Outbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    pub(crate) publisher: Publisher<ipc::Service, T, ()>,
    pub(crate) notifier: Option<Notifier<ipc::Service>>,
    pub(crate) name: String,
    /// The sample the next send writes into.
    pub(crate) ahead: RefCell<Option<Loan<T>>>,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Outbox<T> {
    /// Sends `value` (written into shared memory); the number of subscribers reached.
    pub fn send(&self, value: T) -> Result<usize, IpcError> {
        let n = self.publish(value)?;
        if let Some(n) = &self.notifier {
            n.notify()
                .map_err(ice(format!("notify on {}", self.name)))?;
        }
        self.loan_ahead();
        Ok(n)
    }

    /// Sends `value` without waking the receiver: it finds it at its next wake-up (a
    /// notification of a later [`Outbox::send`], or its wait's 1 ms timeout).
    pub fn send_quietly(&self, value: T) -> Result<usize, IpcError> {
        let n = self.publish(value)?;
        self.loan_ahead();
        Ok(n)
    }

    /// Writes `value` into the sample loaned ahead (or a fresh loan) and sends it.
    fn publish(&self, value: T) -> Result<usize, IpcError> {
        let sample = match self.ahead.borrow_mut().take() {
            Some(s) => s,
            None => self
                .publisher
                .loan_uninit()
                .map_err(ice(format!("loan on {}", self.name)))?,
        };
        sample
            .write_payload(value)
            .send()
            .map_err(ice(format!("send on {}", self.name)))
    }

    /// Loans the next send's sample now (see the type's docs).
    pub(crate) fn loan_ahead(&self) {
        *self.ahead.borrow_mut() = self.publisher.loan_uninit().ok();
    }
}

/// The receiving side of a service.
pub struct Inbox<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> {
    pub(crate) subscriber: Subscriber<ipc::Service, T, ()>,
    pub(crate) listener: Option<Listener<ipc::Service>>,
    pub(crate) name: String,
}

impl<T: std::fmt::Debug + ZeroCopySend + Copy + 'static> Inbox<T> {
    /// The next message, if one is there (never blocks).
    pub fn try_receive(&self) -> Result<Option<T>, IpcError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(ice(format!("receive on {}", self.name)))?
            .map(|s| *s.payload()))
    }

    /// Waits a little for a message (the strategy's one wait), without returning it.
    pub(crate) fn idle(&self, wait: WaitStrategy, spins: &mut u32) {
        match wait {
            WaitStrategy::Spin => std::hint::spin_loop(),
            WaitStrategy::SpinThenYield => {
                *spins += 1;
                if *spins > 200 {
                    std::thread::yield_now();
                } else {
                    std::hint::spin_loop();
                }
            }
            WaitStrategy::Event => {
                if let Some(l) = &self.listener {
                    // Drain the notifications; a missed one only costs the 1 ms timeout.
                    let _ = l.timed_wait(|_| {}, Duration::from_millis(1));
                }
            }
        }
    }
}

/// Checks the layout version of a hello `header` from `peer`, received by `me`.
pub fn check_layout(me: Peer, peer: Peer, header: &wire::Header) -> Result<(), IpcError> {
    if header.layout_version != LAYOUT_VERSION {
        return Err(IpcError::LayoutMismatch {
            peer,
            me,
            theirs: header.layout_version,
            ours: LAYOUT_VERSION,
        });
    }
    Ok(())
}

/// `open_or_create` of a service, tried again for up to a second: when two processes create
/// the same service at the same moment, iceoryx2 can refuse the one that came second while
/// the first is still writing it (it "does not exist" yet, or is "being created").
pub(crate) fn retry_open<R, E: std::error::Error + Send + Sync + 'static>(
    topic: &str,
    mut open: impl FnMut() -> Result<R, E>,
) -> Result<R, IpcError> {
    let mut tries = 0;
    loop {
        match open() {
            Ok(r) => return Ok(r),
            Err(e) if tries >= 200 => return Err(ice(format!("open service {topic}"))(e)),
            Err(_) => {
                tries += 1;
                std::thread::sleep(Duration::from_millis(5));
            }
        }
    }
}

/// A publisher of byte strings (the run's summary JSON), up to [`MAX_SLICE_BYTES`].
pub struct SliceOutbox {
    pub(crate) publisher: Publisher<ipc::Service, [u8], ()>,
    pub(crate) name: String,
}

/// The largest byte string a [`SliceOutbox`] sends.
pub const MAX_SLICE_BYTES: usize = 4 << 20;

impl SliceOutbox {
    /// Sends `bytes`.
    pub fn send(&self, bytes: &[u8]) -> Result<usize, IpcError> {
        let sample = self
            .publisher
            .loan_slice_uninit(bytes.len())
            .map_err(ice(format!("loan on {}", self.name)))?;
        sample
            .write_from_slice(bytes)
            .send()
            .map_err(ice(format!("send on {}", self.name)))
    }
}

/// A subscriber of byte strings.
pub struct SliceInbox {
    pub(crate) subscriber: Subscriber<ipc::Service, [u8], ()>,
    pub(crate) name: String,
}

impl SliceInbox {
    /// The next byte string, if one is there.
    pub fn try_receive(&self) -> Result<Option<Vec<u8>>, IpcError> {
        Ok(self
            .subscriber
            .receive()
            .map_err(ice(format!("receive on {}", self.name)))?
            .map(|s| s.payload().to_vec()))
    }
}
