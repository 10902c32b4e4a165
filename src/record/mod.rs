//! Recordings: reading them back (the recorder and the rerun logger join this module with the
//! demonstrations issue).

pub mod csv;
