//! Exact (reference) solutions the analyses compare runs against.

pub mod riemann;
