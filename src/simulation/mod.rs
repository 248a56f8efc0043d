//! Closed-loop simulation: a simulated operator's hand on the device, scripted sessions
//! into every limit surface (and, for an arm positioned by all of its joints, to the edge
//! of its reach and into each joint's limit), and the tick log as CSV.

mod log;
mod operator;
mod sessions;
mod whole;

pub use log::{tick_columns, write_ticks_csv, TICK_COLUMNS_HEAD};
pub use operator::Hand;
pub use sessions::{
    phase_target, run, scripts, session_stream, ClosedLoop, CommandMotion, Phase, Script,
    SessionSummary,
};
pub use whole::{
    active_label, label_words, limits_label, orientation_word, reach_along, run_whole,
    whole_scripts, whole_tick_columns, write_whole_ticks_csv, WholeClosedLoop, WholeScript,
    WholeSummary,
};
