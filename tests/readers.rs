//! No input panics a reader: point clouds (PLY binary and ASCII, PCD binary and ASCII,
//! CSV), arm files and URDFs, from arbitrary bytes and from valid files mutated (bytes
//! flipped, cut short, numbers of the header or the file replaced by extreme ones). Each
//! gives its result or an error that names the problem. (The bridge's decoder has its own
//! property tests in `bridge::protocol`, and every reader a cargo-fuzz target in `fuzz/`.)

mod common;
use common::scratch;

use std::path::Path;
use std::sync::OnceLock;

use limen::arm::{Chain, LevelledArm, LoadedArm};
use limen::io::{parse_samples, read_samples, write_cloud, CloudFormat, Encoding};
use limen::sampling::sample_boundary;
use proptest::prelude::*;

/// Regression: a PCD header declaring `SIZE 18446744073709551615` overflowed the sum of
/// the sizes and then sliced out of range.
#[test]
fn a_pcd_size_of_2_to_the_64_minus_1_is_refused_not_a_panic() {
    let dir = scratch("pcd-size");
    let path = dir.join("huge.pcd");
    let text = "VERSION 0.7\nFIELDS x y z label\nSIZE 18446744073709551615 4 4 4\nTYPE F F F U\nCOUNT 1 1 1 1\nWIDTH 1\nHEIGHT 1\nPOINTS 1\nDATA binary\n0123456789abcdef";
    std::fs::write(&path, text).unwrap();
    let e = read_samples(&path).unwrap_err().to_string();
    assert!(e.contains("huge.pcd") && e.contains("SIZE"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

/// Valid files of a small cloud in every format and encoding, as bytes.
fn valid_files() -> &'static [(CloudFormat, Vec<u8>)] {
    static FILES: OnceLock<Vec<(CloudFormat, Vec<u8>)>> = OnceLock::new();
    FILES.get_or_init(|| {
        let arm = LevelledArm::youbot();
        let cloud = sample_boundary(&arm, 0.05).unwrap();
        let dir = scratch("readers");
        let mut out = Vec::new();
        for (name, format, encoding) in [
            ("c.ply", CloudFormat::Ply, Encoding::Binary),
            ("a.ply", CloudFormat::Ply, Encoding::Ascii),
            ("c.pcd", CloudFormat::Pcd, Encoding::Binary),
            ("a.pcd", CloudFormat::Pcd, Encoding::Ascii),
            ("c.csv", CloudFormat::Csv, Encoding::Ascii),
        ] {
            let path = dir.join(name);
            write_cloud(&path, &cloud, encoding).unwrap();
            let bytes = std::fs::read(&path).unwrap();
            // They read back, or the mutations below test nothing.
            assert!(!parse_samples(&bytes, format, &path).unwrap().is_empty());
            out.push((format, bytes));
        }
        std::fs::remove_dir_all(&dir).unwrap();
        out
    })
}

/// Numbers that break arithmetic on sizes and counts, or are not numbers at all.
const EXTREMES: [&str; 14] = [
    "0",
    "-1",
    "1",
    "255",
    "65536",
    "4294967295",
    "4294967296",
    "9223372036854775807",
    "18446744073709551615",
    "18446744073709551616",
    "1e308",
    "-1e308",
    "nan",
    "inf",
];

/// `text` with its `k`-th number (a run of digits, with a sign or a point) replaced by `by`.
fn replace_number(text: &str, k: usize, by: &str) -> String {
    let bytes = text.as_bytes();
    let mut spans = Vec::new();
    let mut i = 0;
    while i < bytes.len() {
        if bytes[i].is_ascii_digit() {
            let mut start = i;
            if start > 0 && matches!(bytes[start - 1], b'-' | b'+') {
                start -= 1;
            }
            while i < bytes.len()
                && (bytes[i].is_ascii_digit() || matches!(bytes[i], b'.' | b'e' | b'E' | b'-'))
            {
                i += 1;
            }
            spans.push((start, i));
        } else {
            i += 1;
        }
    }
    if spans.is_empty() {
        return text.to_string();
    }
    let (a, b) = spans[k % spans.len()];
    format!("{}{by}{}", &text[..a], &text[b..])
}

/// The header part of a cloud file (text up to the data), where the sizes and counts are.
fn header_len(bytes: &[u8]) -> usize {
    for marker in [&b"end_header\n"[..], &b"\nDATA "[..]] {
        if let Some(at) = bytes.windows(marker.len()).position(|w| w == marker) {
            return at + marker.len();
        }
    }
    bytes
        .iter()
        .position(|&b| b == b'\n')
        .map_or(bytes.len(), |p| p + 1)
}

fn check_refusal(result: limen::Result<impl Sized>) -> Result<(), TestCaseError> {
    if let Err(e) = result {
        prop_assert!(
            !e.to_string().trim().is_empty(),
            "an error without a message"
        );
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(600))]

    /// Arbitrary bytes, in every format.
    #[test]
    fn arbitrary_bytes_never_panic_a_cloud_reader(data in prop::collection::vec(any::<u8>(), 0..600), format in 0usize..3) {
        let format = [CloudFormat::Ply, CloudFormat::Pcd, CloudFormat::Csv][format];
        check_refusal(parse_samples(&data, format, Path::new("fuzz")))?;
    }

    /// Valid files with bytes flipped, cut short, or a number of the header replaced.
    #[test]
    fn mutated_cloud_files_never_panic(which in 0usize..5, flips in prop::collection::vec((any::<usize>(), any::<u8>()), 0..4), cut in any::<usize>(), number in any::<usize>(), extreme in 0usize..EXTREMES.len(), mode in 0u8..3) {
        let (format, valid) = &valid_files()[which];
        let mut bytes = valid.clone();
        match mode {
            0 => {
                for (at, x) in &flips {
                    let n = bytes.len();
                    bytes[at % n] ^= x | 1;
                }
            }
            1 => bytes.truncate(cut % (bytes.len() + 1)),
            _ => {
                let h = header_len(&bytes);
                let header = String::from_utf8_lossy(&bytes[..h]).into_owned();
                let mut changed = replace_number(&header, number, EXTREMES[extreme]).into_bytes();
                changed.extend_from_slice(&bytes[h..]);
                bytes = changed;
            }
        }
        check_refusal(parse_samples(&bytes, *format, Path::new("mutated")))?;
    }

    /// Arbitrary text as an arm file (with the youBot's URDF behind it).
    #[test]
    fn arbitrary_text_never_panics_the_arm_file_reader(text in "[ -~\n]{0,400}") {
        check_refusal(LoadedArm::from_str_with_urdf(&text, "fuzz.toml", limen::arm::YOUBOT_URDF))?;
    }

    /// URDFs with a number replaced (limits, origins, axes), cut short, or a byte flipped:
    /// the chain reads or is refused.
    #[test]
    fn mutated_urdfs_never_panic(number in any::<usize>(), extreme in 0usize..EXTREMES.len(), cut in any::<usize>(), mode in 0u8..3) {
        let urdf = include_str!("../arms/urdf/youbot_arm.urdf");
        let text = match mode {
            0 => replace_number(urdf, number, EXTREMES[extreme]),
            1 => urdf[..urdf.char_indices().nth(cut % urdf.len()).map_or(0, |(i, _)| i)].to_string(),
            _ => {
                let mut b = urdf.as_bytes().to_vec();
                let at = cut % b.len();
                b[at] = b"<>\"=/ 9-."[number % 9];
                String::from_utf8_lossy(&b).into_owned()
            }
        };
        check_refusal(Chain::from_urdf_str(&text, "mutated.urdf", "arm_link_0", "arm_link_5"))?;
    }
}

proptest! {
    // Each case writes two files and builds an arm: fewer cases.
    #![proptest_config(ProptestConfig::with_cases(150))]

    /// Arm files (and the URDF beside them) with a number replaced, cut short, or a line
    /// dropped: the arm loads, or the error names the file.
    #[test]
    fn mutated_arm_files_never_panic(which in 0usize..3, number in any::<usize>(), extreme in 0usize..EXTREMES.len(), cut in any::<usize>(), mode in 0u8..4) {
        let root = Path::new(env!("CARGO_MANIFEST_DIR")).join("arms");
        let name = ["ur5.toml", "so101.toml", "youbot.toml"][which];
        let text = std::fs::read_to_string(root.join(name)).unwrap();
        let urdf_name = text
            .lines()
            .find_map(|l| l.trim().strip_prefix("urdf = \"").and_then(|r| r.split('"').next()))
            .unwrap()
            .to_string();
        let mut urdf = std::fs::read_to_string(root.join(&urdf_name)).unwrap();
        let text = match mode {
            0 => replace_number(&text, number, EXTREMES[extreme]),
            1 => text[..cut % (text.len() + 1)].to_string(),
            2 => {
                let lines: Vec<&str> = text.lines().collect();
                let drop = cut % lines.len();
                lines.iter().enumerate().filter(|(i, _)| *i != drop).map(|(_, l)| *l).collect::<Vec<_>>().join("\n")
            }
            _ => {
                urdf = replace_number(&urdf, number, EXTREMES[extreme]);
                text
            }
        };
        let dir = scratch(&format!("arm-{}", std::thread::current().name().unwrap_or("t").replace("::", "-")));
        std::fs::create_dir_all(dir.join(Path::new(&urdf_name).parent().unwrap())).unwrap();
        std::fs::write(dir.join(&urdf_name), urdf).unwrap();
        let file = dir.join(name);
        std::fs::write(&file, text).unwrap();
        let loaded = LoadedArm::from_file(&file);
        if let Err(e) = &loaded {
            let message = e.to_string();
            prop_assert!(message.contains(name) || message.contains(".urdf"), "{message}");
        }
        std::fs::remove_dir_all(&dir).unwrap();
    }
}
