//! Exact (reference) solutions the analyses compare runs against.

pub mod lame;
pub mod riemann;
