//! The one error type of the library.

use std::path::PathBuf;

/// Everything that can go wrong in limen, each variant naming the problem and, where
/// there is one, what to do about it.
#[derive(Debug, thiserror::Error)]
#[non_exhaustive]
pub enum Error {
    /// A position or angle given to the library was NaN or infinite.
    #[error("{what} is not a finite number ({value}); pass finite coordinates in metres or angles in radians")]
    NonFinite {
        /// Which input was bad, e.g. `"command position x"`.
        what: &'static str,
        /// The offending value.
        value: f64,
    },

    /// An arm model field has a value that cannot describe a real arm.
    #[error("arm model field `{field}` {problem}")]
    InvalidArm {
        /// Dotted path of the field, as it is spelled in the TOML file.
        field: String,
        /// What is wrong with it.
        problem: String,
    },

    /// The sample spacing is not a positive finite length.
    #[error(
        "sample spacing must be a positive length in metres, got {spacing_m}; try 0.002 (2 mm)"
    )]
    InvalidSpacing {
        /// The spacing that was asked for, metres.
        spacing_m: f64,
    },

    /// Sampling at this spacing would need more memory than the budget allows.
    #[error(
        "spacing {spacing_m} m needs about {needed_mib} MiB for {points} points, more than the \
         {budget_mib} MiB available; use a larger spacing (memory grows as 1/w^2)"
    )]
    TooLarge {
        /// The spacing that was asked for, metres.
        spacing_m: f64,
        /// Upper bound on the number of samples.
        points: u64,
        /// Memory needed, MiB.
        needed_mib: u64,
        /// Memory budget, MiB.
        budget_mib: u64,
    },

    /// The samples of a surface leave a hole wider than the spacing, even on finer grids.
    #[error(
        "{surface}: a hole of {gap_mm:.3} mm ({ratio:.2} w) at ({x:.4}, {y:.4}, {z:.4}) m \
         remains after {rounds} finer grids; sample with a smaller spacing",
        x = at[0], y = at[1], z = at[2]
    )]
    Hole {
        /// The surface's label.
        surface: String,
        /// The gap, millimetres.
        gap_mm: f64,
        /// The gap over the spacing w.
        ratio: f64,
        /// Where, metres in the arm's frame.
        at: [f64; 3],
        /// How many finer grids were tried.
        rounds: usize,
    },

    /// A retrieval or rendering parameter is out of its range.
    #[error("parameter `{name}` {problem}")]
    InvalidParameter {
        /// Name of the parameter.
        name: &'static str,
        /// What is wrong with it.
        problem: String,
    },

    /// A URDF cannot describe the chain asked for.
    #[error("{file}: {element} {problem}")]
    Urdf {
        /// The URDF file (or what the text came from).
        file: String,
        /// The element at fault, as it is spelled in the URDF, e.g. `<joint name="elbow">`.
        element: String,
        /// What is wrong and what to do.
        problem: String,
    },

    /// A point-cloud or table file could not be parsed.
    #[error("{path}: {problem}", path = path.display())]
    Format {
        /// The file.
        path: PathBuf,
        /// What is wrong, with a line or byte position where known.
        problem: String,
    },

    /// A file could not be read or written.
    #[error("{path}: {cause}", path = path.display())]
    Io {
        /// The file.
        path: PathBuf,
        /// The operating system's error.
        cause: std::io::Error,
    },
}

/// `Result` with limen's [`Error`].
pub type Result<T, E = Error> = std::result::Result<T, E>;

impl Error {
    pub(crate) fn io(path: impl Into<PathBuf>, source: std::io::Error) -> Self {
        Error::Io {
            path: path.into(),
            cause: source,
        }
    }

    pub(crate) fn format(path: impl Into<PathBuf>, problem: impl Into<String>) -> Self {
        Error::Format {
            path: path.into(),
            problem: problem.into(),
        }
    }

    pub(crate) fn arm(field: impl Into<String>, problem: impl Into<String>) -> Self {
        Error::InvalidArm {
            field: field.into(),
            problem: problem.into(),
        }
    }
}
