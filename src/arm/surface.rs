//! The labels of the joint-limit cloud: which limit surface a sample lies on, and the
//! table that names them.
//!
//! A [`Surface`] is a compact code (what PLY's `surface`, PCD's `label` and the tick logs
//! carry); what it means belongs to the arm. Every arm has a [`SurfaceTable`]: one entry
//! per code, named after the joint and its bound (`elbow_joint:max`) or, for the
//! singular surfaces where the positioning Jacobian loses rank, `workspace`; and a label
//! for display, which is the same name unless the arm file gives the joint a short name
//! (the youBot keeps the paper's `A1min` ... `A4max`).

use std::fmt;

/// Which side of a joint's range a limit is.
#[derive(Copy, Clone, Debug, PartialEq, Eq, Hash)]
pub enum Side {
    /// The lower end of the range: the joint value must stay `>=` the bound.
    Min,
    /// The upper end of the range: the joint value must stay `<=` the bound.
    Max,
}

impl Side {
    /// `min` or `max`.
    pub fn name(self) -> &'static str {
        match self {
            Side::Min => "min",
            Side::Max => "max",
        }
    }

    /// The other side.
    pub fn opposite(self) -> Side {
        match self {
            Side::Min => Side::Max,
            Side::Max => Side::Min,
        }
    }
}

/// A surface of the boundary of an arm's feasible command set: a joint held at one end of
/// its range, or a singular (workspace) surface. The code indexes the arm's
/// [`SurfaceTable`].
///
/// The associated constants are the codes of the youBot (the built-in arm and
/// [`LevelledArm`](super::LevelledArm)), in the paper's names:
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
pub struct Surface(u8);

#[allow(non_upper_case_globals)]
impl Surface {
    /// The most surfaces an arm may have (the width of [`SurfaceSet`]).
    pub const MAX: usize = 16;

    /// youBot: theta1 at its minimum.
    pub const A1Min: Surface = Surface(0);
    /// youBot: theta1 at its maximum.
    pub const A1Max: Surface = Surface(1);
    /// youBot: theta2 at its minimum.
    pub const A2Min: Surface = Surface(2);
    /// youBot: theta2 at its maximum.
    pub const A2Max: Surface = Surface(3);
    /// youBot: theta3 at its minimum.
    pub const A3Min: Surface = Surface(4);
    /// youBot: theta3 at its maximum.
    pub const A3Max: Surface = Surface(5);
    /// youBot: theta4 at its minimum.
    pub const A4Min: Surface = Surface(6);
    /// youBot: theta4 at its maximum.
    pub const A4Max: Surface = Surface(7);
    /// youBot: the workspace limit, the arm stretched out.
    pub const Workspace: Surface = Surface(8);

    /// The youBot's nine surfaces, in code order.
    pub const YOUBOT: [Surface; 9] = [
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

    /// The surface with this code, if it is below [`Surface::MAX`].
    pub const fn from_code(code: u8) -> Option<Surface> {
        if (code as usize) < Surface::MAX {
            Some(Surface(code))
        } else {
            None
        }
    }

    /// Every possible code, in order (an arm uses the first [`SurfaceTable::len`]).
    pub fn all() -> impl Iterator<Item = Surface> {
        (0..Surface::MAX as u8).map(Surface)
    }

    /// Compact numeric label.
    pub fn code(self) -> u8 {
        self.0
    }

    /// Index into per-surface arrays (same as the code).
    pub fn index(self) -> usize {
        usize::from(self.0)
    }
}

impl fmt::Display for Surface {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(f, "surface {}", self.0)
    }
}

/// What one surface is.
#[derive(Clone, Debug, PartialEq, Eq)]
pub enum SurfaceKind {
    /// A joint (positioning or coupled) held at one end of its range.
    Joint {
        /// The joint's name (the URDF joint for arms loaded from a URDF).
        joint: String,
        /// Which end.
        side: Side,
    },
    /// A singular surface: the positioning Jacobian loses rank (the arm stretched).
    Singular,
}

/// One entry of a [`SurfaceTable`].
#[derive(Clone, Debug, PartialEq, Eq)]
pub struct SurfaceEntry {
    /// Canonical name, as in file headers: `elbow_joint:max`, `workspace`.
    pub name: String,
    /// Display name, as in logs and plots: the same, or the arm file's short name
    /// (`A1min`).
    pub label: String,
    /// What the surface is.
    pub kind: SurfaceKind,
}

/// The names of an arm's surfaces, by code.
#[derive(Clone, Debug, PartialEq, Eq, Default)]
pub struct SurfaceTable {
    entries: Vec<SurfaceEntry>,
}

impl SurfaceTable {
    /// A table from its entries (code = position); None when there are more than
    /// [`Surface::MAX`] or two share a name or a label.
    pub fn new(entries: Vec<SurfaceEntry>) -> Option<SurfaceTable> {
        if entries.len() > Surface::MAX {
            return None;
        }
        for (i, a) in entries.iter().enumerate() {
            for b in &entries[i + 1..] {
                let same = |x: &str, y: &str| x.eq_ignore_ascii_case(y);
                if same(&a.name, &b.name) || same(&a.label, &b.label) {
                    return None;
                }
            }
        }
        Some(SurfaceTable { entries })
    }

    /// The youBot's table: paper labels, URDF joint names (`arm_joint_1` ...). The paper's
    /// theta1 runs against the URDF's first joint, so `A1min` is `arm_joint_1:max`.
    pub fn youbot() -> SurfaceTable {
        let joint = |label: &str, n: usize, side: Side| SurfaceEntry {
            name: format!("arm_joint_{n}:{}", side.name()),
            label: label.to_string(),
            kind: SurfaceKind::Joint {
                joint: format!("arm_joint_{n}"),
                side,
            },
        };
        let mut entries = vec![joint("A1min", 1, Side::Max), joint("A1max", 1, Side::Min)];
        for n in 2..=4 {
            entries.push(joint(&format!("A{n}min"), n, Side::Min));
            entries.push(joint(&format!("A{n}max"), n, Side::Max));
        }
        entries.push(SurfaceEntry {
            name: "workspace".into(),
            label: "workspace".into(),
            kind: SurfaceKind::Singular,
        });
        SurfaceTable { entries }
    }

    /// Number of surfaces.
    pub fn len(&self) -> usize {
        self.entries.len()
    }

    /// Whether there are none.
    pub fn is_empty(&self) -> bool {
        self.entries.is_empty()
    }

    /// Every surface, in code order.
    pub fn surfaces(&self) -> impl Iterator<Item = Surface> + '_ {
        (0..self.entries.len() as u8).map(Surface)
    }

    /// The entry of `s`, if the table has it.
    pub fn entry(&self, s: Surface) -> Option<&SurfaceEntry> {
        self.entries.get(s.index())
    }

    /// The display label of `s` (`?` for a code the table does not have).
    pub fn label(&self, s: Surface) -> &str {
        self.entry(s).map_or("?", |e| e.label.as_str())
    }

    /// The canonical name of `s` (`?` for a code the table does not have).
    pub fn name(&self, s: Surface) -> &str {
        self.entry(s).map_or("?", |e| e.name.as_str())
    }

    /// The surface with this label, name or code number (case-insensitive).
    pub fn find(&self, text: &str) -> Option<Surface> {
        let t = text.trim();
        self.entries
            .iter()
            .position(|e| e.label.eq_ignore_ascii_case(t) || e.name.eq_ignore_ascii_case(t))
            .map(|k| Surface(k as u8))
            .or_else(|| {
                t.parse::<u8>()
                    .ok()
                    .filter(|&c| usize::from(c) < self.entries.len())
                    .map(Surface)
            })
    }

    /// The table as `"0 A1min (arm_joint_1:max), 1 A1max (...), ..."`, for file headers;
    /// an entry whose label is its name is written once.
    pub fn code_table(&self) -> String {
        self.entries
            .iter()
            .enumerate()
            .map(|(k, e)| {
                if e.label == e.name {
                    format!("{k} {}", e.name)
                } else {
                    format!("{k} {} ({})", e.label, e.name)
                }
            })
            .collect::<Vec<_>>()
            .join(", ")
    }

    /// Read back a [`code_table`](SurfaceTable::code_table) line (joint names and sides
    /// are recovered from the canonical names).
    pub fn from_code_table(text: &str) -> Option<SurfaceTable> {
        let mut entries = Vec::new();
        for (k, item) in text.split(", ").enumerate() {
            let mut words = item.trim().splitn(2, ' ');
            let code: usize = words.next()?.parse().ok()?;
            if code != k {
                return None;
            }
            let rest = words.next()?.trim();
            let (label, name) = match rest.split_once(" (") {
                Some((label, name)) => (label.to_string(), name.strip_suffix(')')?.to_string()),
                None => (rest.to_string(), rest.to_string()),
            };
            let kind = match name.rsplit_once(':') {
                Some((joint, "min")) => SurfaceKind::Joint {
                    joint: joint.into(),
                    side: Side::Min,
                },
                Some((joint, "max")) => SurfaceKind::Joint {
                    joint: joint.into(),
                    side: Side::Max,
                },
                _ => SurfaceKind::Singular,
            };
            entries.push(SurfaceEntry { name, label, kind });
        }
        SurfaceTable::new(entries)
    }

    /// `A1max+workspace`, or `-` for the empty set.
    pub fn set_label(&self, set: SurfaceSet) -> String {
        if set.is_empty() {
            return "-".into();
        }
        set.iter()
            .map(|s| self.label(s))
            .collect::<Vec<_>>()
            .join("+")
    }

    /// The set a [`set_label`](SurfaceTable::set_label) names; None when a part is not a
    /// surface of this table.
    pub fn parse_set(&self, label: &str) -> Option<SurfaceSet> {
        let mut set = SurfaceSet::EMPTY;
        let label = label.trim();
        if label == "-" || label.is_empty() {
            return Some(set);
        }
        for part in label.split('+') {
            set.insert(self.find(part)?);
        }
        Some(set)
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
        Surface::all().filter(|s| self.contains(*s))
    }

    /// The bit mask (bit `code` set for each surface).
    pub fn bits(&self) -> u16 {
        self.0
    }
}

impl FromIterator<Surface> for SurfaceSet {
    fn from_iter<I: IntoIterator<Item = Surface>>(iter: I) -> Self {
        let mut set = SurfaceSet::EMPTY;
        for s in iter {
            set.insert(s);
        }
        set
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn the_youbot_table_names_and_reads_back() {
        let t = SurfaceTable::youbot();
        assert_eq!(t.len(), 9);
        assert_eq!(t.label(Surface::A1Min), "A1min");
        assert_eq!(t.name(Surface::A1Min), "arm_joint_1:max");
        assert_eq!(t.find("a4MAX"), Some(Surface::A4Max));
        assert_eq!(t.find("arm_joint_1:min"), Some(Surface::A1Max));
        assert_eq!(t.find("8"), Some(Surface::Workspace));
        assert_eq!(t.find("9"), None);
        assert_eq!(
            SurfaceTable::from_code_table(&t.code_table()),
            Some(t.clone())
        );
        let mut set = SurfaceSet::EMPTY;
        set.insert(Surface::A1Max);
        set.insert(Surface::Workspace);
        assert_eq!(t.set_label(set), "A1max+workspace");
        assert_eq!(t.parse_set("A1max+workspace"), Some(set));
        assert_eq!(t.parse_set("A1max+elbow"), None);
        assert_eq!(Surface::from_code(16), None);
    }
}
