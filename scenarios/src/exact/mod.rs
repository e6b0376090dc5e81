//! Exact (reference) solutions the analyses compare runs against: the Riemann problem
//! ([`riemann`]), the pressurised thick cylinder ([`lame`]) and Stokes' first problem
//! ([`rayleigh`]).

pub mod lame;
pub mod rayleigh;
pub mod riemann;
pub mod stiffened;
