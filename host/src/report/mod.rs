//! What several runs say together: `tsph compare` and `tsph sweep` ([`compare`]), their tables
//! and PNG plots ([`plot`]).

pub mod compare;
pub mod plot;
