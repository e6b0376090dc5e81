//! Exact (reference) solutions the analyses compare runs against: the Riemann problem
//! ([`riemann`]) and the pressurised thick cylinder ([`lame`]).

pub mod lame;
pub mod riemann;
pub mod stiffened;
