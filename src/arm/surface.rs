//! The labels of the joint-limit cloud: which limit surface a sample lies on.

use std::fmt;

/// Which side of a joint's range a limit is.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// The lower end of the range: the joint value must stay `>=` the bound.
    Min,
    /// The upper end of the range: the joint value must stay `<=` the bound.
    Max,
}

/// A surface of the boundary of the feasible command set V: a joint held at one end of its
/// range, or the workspace limit (arm stretched).
///
/// The numeric [`code`](Surface::code) is the one written to PLY (`surface`), PCD
/// (`label`) and used everywhere a compact label is needed; the table is fixed:
///
/// | code | surface | meaning (paper convention) |
/// |---|---|---|
/// | 0 | A1min | theta1 at its minimum |
/// | 1 | A1max | theta1 at its maximum |
/// | 2 | A2min | theta2 at its minimum |
/// | 3 | A2max | theta2 at its maximum |
/// | 4 | A3min | theta3 at its minimum |
/// | 5 | A3max | theta3 at its maximum |
/// | 6 | A4min | theta4 (levelling joint) at its minimum |
/// | 7 | A4max | theta4 (levelling joint) at its maximum |
/// | 8 | workspace | arm stretched: distance from A2 equals L1 + L2 |
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash, PartialOrd, Ord)]
#[repr(u8)]
pub enum Surface {
    /// theta1 at its minimum.
    A1Min = 0,
    /// theta1 at its maximum.
    A1Max = 1,
    /// theta2 at its minimum.
    A2Min = 2,
    /// theta2 at its maximum.
    A2Max = 3,
    /// theta3 at its minimum.
    A3Min = 4,
    /// theta3 at its maximum.
    A3Max = 5,
    /// theta4 at its minimum.
    A4Min = 6,
    /// theta4 at its maximum.
    A4Max = 7,
    /// The workspace limit: the arm stretched out.
    Workspace = 8,
}

impl Surface {
    /// Number of surface labels.
    pub const COUNT: usize = 9;

    /// Every surface, in code order.
    pub const ALL: [Surface; Surface::COUNT] = [
        Surface::A1Min,
        Surface::A1Max,
        Surface::A2Min,
        Surface::A2Max,
        Surface::A3Min,
        Surface::A3Max,
        Surface::A4Min,
        Surface::A4Max,
        Surface::Workspace,
    ];

    /// The surface of joint `joint` (0-based: 0 is A1) at `side`, if there is such a label.
    pub fn of_joint(joint: usize, side: Side) -> Option<Surface> {
        let code = joint.checked_mul(2)? + usize::from(side == Side::Max);
        if joint < 4 {
            Surface::from_code(code as u8)
        } else {
            None
        }
    }

    /// Compact numeric label (see the table above).
    pub fn code(self) -> u8 {
        self as u8
    }

    /// Index into per-surface arrays (same as the code).
    pub fn index(self) -> usize {
        self as usize
    }

    /// The surface with this code, if any.
    pub fn from_code(code: u8) -> Option<Surface> {
        Surface::ALL.get(usize::from(code)).copied()
    }

    /// Short name as printed and written to CSV: `A1min` ... `A4max`, `workspace`.
    pub fn name(self) -> &'static str {
        match self {
            Surface::A1Min => "A1min",
            Surface::A1Max => "A1max",
            Surface::A2Min => "A2min",
            Surface::A2Max => "A2max",
            Surface::A3Min => "A3min",
            Surface::A3Max => "A3max",
            Surface::A4Min => "A4min",
            Surface::A4Max => "A4max",
            Surface::Workspace => "workspace",
        }
    }

    /// The surface with this [`name`](Surface::name) (case-insensitive).
    pub fn from_name(name: &str) -> Option<Surface> {
        Surface::ALL
            .into_iter()
            .find(|s| s.name().eq_ignore_ascii_case(name.trim()))
    }

    /// The code table as `"0 A1min, 1 A1max, ..."`, for file headers.
    pub fn code_table() -> String {
        Surface::ALL
            .iter()
            .map(|s| format!("{} {}", s.code(), s.name()))
            .collect::<Vec<_>>()
            .join(", ")
    }
}

/// A set of surfaces, as a bit mask (no allocation).
#[derive(Copy, Clone, Debug, PartialEq, Eq, Default, Hash)]
pub struct SurfaceSet(u16);

impl SurfaceSet {
    /// The empty set.
    pub const EMPTY: SurfaceSet = SurfaceSet(0);

    /// Add `s`.
    pub fn insert(&mut self, s: Surface) {
        self.0 |= 1 << s.code();
    }

    /// Whether `s` is in the set.
    pub fn contains(&self, s: Surface) -> bool {
        self.0 & (1 << s.code()) != 0
    }

    /// Whether the set is empty.
    pub fn is_empty(&self) -> bool {
        self.0 == 0
    }

    /// Number of surfaces in the set.
    pub fn len(&self) -> usize {
        self.0.count_ones() as usize
    }

    /// The surfaces, in code order.
    pub fn iter(&self) -> impl Iterator<Item = Surface> + '_ {
        Surface::ALL.into_iter().filter(|s| self.contains(*s))
    }

    /// The bit mask (bit `code` set for each surface).
    pub fn bits(&self) -> u16 {
        self.0
    }

    /// `A1max+workspace`, or `-` when empty.
    pub fn to_label(&self) -> String {
        if self.is_empty() {
            return "-".into();
        }
        self.iter().map(Surface::name).collect::<Vec<_>>().join("+")
    }
}

impl fmt::Display for Surface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn codes_names_and_joint_sides_agree() {
        for s in Surface::ALL {
            assert_eq!(Surface::from_code(s.code()), Some(s));
            assert_eq!(Surface::from_name(s.name()), Some(s));
        }
        assert_eq!(Surface::of_joint(0, Side::Min), Some(Surface::A1Min));
        assert_eq!(Surface::of_joint(3, Side::Max), Some(Surface::A4Max));
        assert_eq!(Surface::of_joint(4, Side::Min), None);
        assert_eq!(Surface::from_code(9), None);
    }
}
