//! The end-to-end tests, one module per subject, in one test binary: each binary links the
//! whole workspace, so one binary links once where a binary per file linked a dozen times.
//!
//! libtest runs the tests on parallel threads of this one process, so they share the machine
//! through [`common::shared_machine`] and [`common::whole_machine`] (see there).

mod common;

mod crashes;
mod doc_commands;
mod doc_facts;
mod docs;
mod hostile;
mod live;
mod load;
mod malformed;
mod offline;
mod process_graph;
mod python_controller;
mod replay;
mod shm;
mod soak;
mod sweep;
