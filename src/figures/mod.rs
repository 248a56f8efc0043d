//! Pictures: the paper's Figs. 8 to 16 from a sampled cloud, and plots of a session's
//! tick log. PNG (drawn with plotters into memory, encoded with `png`) and SVG. Same input,
//! same bytes.
//!
//! Behind the `figures` cargo feature (on by default).

mod canvas;
mod paper;
mod session;

pub use canvas::{surface_colour, FIGURE_SIZE};
pub use paper::{paper_figures, FigureSet};
pub use session::{read_ticks_csv, session_plots, TickRow};
