//! P-256 arithmetic for ECDSA, in safe Rust: field ([`field`]), points
//! ([`point`]), fixed-base tables and wNAF ([`mul`]), and a variable-time
//! inversion ([`inv`]). p256 remains the reference (the tests compare
//! with it) and does keys, encodings and the scalar field's products.

pub(crate) mod ecdsa;
pub(crate) mod field;
pub(crate) mod inv;
pub(crate) mod mul;
pub(crate) mod point;
