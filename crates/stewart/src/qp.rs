//! Thin wrapper around a reusable clarabel solver for the limiter's QP.

pub(crate) struct BoxQp {}
