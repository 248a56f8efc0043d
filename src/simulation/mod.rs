//! Closed-loop simulation: a simulated operator's hand on the device, scripted sessions
//! into every limit surface, and the tick log as CSV.

mod log;
mod operator;
mod sessions;

pub use log::{tick_columns, write_ticks_csv, TICK_COLUMNS_HEAD};
pub use operator::Hand;
pub use sessions::{
    run, scripts, session_stream, ClosedLoop, CommandMotion, Phase, Script, SessionSummary,
};
