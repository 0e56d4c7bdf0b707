//! What several runs say together: `tsph compare` ([`compare`]) and `tsph sweep` ([`sweep`])
//! run variants and read their typed summaries back, `tsph collect` ([`collect`]) reads
//! finished runs; [`table`] holds the one table model and
//! its CSV and Markdown renderers, [`figures`] the comparison plots, [`plot`] the PNG drawing.

pub mod collect;
pub mod compare;
pub mod figures;
pub mod plot;
pub mod sweep;
pub mod table;
