//! The flags of every `tuner` command, one module per command, each resolved once into the plain
//! request its command in tuner-core takes. Errors of resolution name `command line` and the
//! flag, or the file and field a flag pointed at.

pub mod compare;
pub mod fuzzy_eval;
pub mod gwo;
pub mod gwo_benchmark;
pub mod replay;
pub mod sim;
pub mod sweep;
pub mod table;
pub mod tuning;
pub mod uncertainty;
pub mod values;
