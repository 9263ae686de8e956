//! A damaged bag is an error naming the file, never a panic: every truncation of a small bag,
//! and random byte corruptions (flips, overwritten lengths, spliced ranges), are opened and every
//! topic read to its end.

use proptest::prelude::*;
use std::path::PathBuf;
use std::sync::OnceLock;
use tandem_ros::bag::{BagError, BagReader, BagWriter, Qos};
use tandem_ros::msg::{
    Float64MultiArray, Header, JointState, Marker, MarkerArray, Path, PoseStamped, StringMsg,
    TFMessage, TransformStamped,
};

const ORIGIN: &str = "corrupt.mcap";

/// A small bag of three chunks with five types on five topics.
fn sample() -> &'static [u8] {
    static BYTES: OnceLock<Vec<u8>> = OnceLock::new();
    BYTES.get_or_init(|| {
        let dir = std::env::temp_dir().join(format!("tandem-ros-corrupt-{}", std::process::id()));
        std::fs::create_dir_all(&dir).unwrap();
        let p: PathBuf = dir.join("sample.mcap");
        let mut b = BagWriter::create(&p, true).unwrap();
        b.declare::<JointState>("/joint_states", Qos::SENSOR_DATA)
            .unwrap();
        for k in 0..24u64 {
            let t = k as f64 * 0.01;
            let js = JointState {
                header: Header::at(t, ""),
                name: vec!["a".into(), "b".into()],
                position: vec![t, -t],
                velocity: vec![1.0, 2.0],
                effort: vec![3.0, 4.0],
            };
            b.write("/joint_states", k * 10_000_000, &js).unwrap();
            if k.is_multiple_of(4) {
                let tf = TFMessage {
                    transforms: vec![TransformStamped {
                        header: Header::at(t, "base"),
                        child_frame_id: "link1".into(),
                        ..TransformStamped::default()
                    }],
                };
                b.write("/tf", k * 10_000_000, &tf).unwrap();
                let cmd = Float64MultiArray::vector("e", vec![t; 7]);
                b.write("/cmd", k * 10_000_000, &cmd).unwrap();
            }
            if k.is_multiple_of(8) {
                b.write(
                    "/say",
                    k * 10_000_000,
                    &StringMsg {
                        data: format!("k{k}"),
                    },
                )
                .unwrap();
                let m = MarkerArray {
                    markers: vec![Marker::default(); 2],
                };
                b.write("/markers", k * 10_000_000, &m).unwrap();
                let path = Path {
                    header: Header::at(t, "base"),
                    poses: vec![PoseStamped::default(); 3],
                };
                b.write("/path", k * 10_000_000, &path).unwrap();
                b.flush().unwrap();
            }
        }
        b.finish().unwrap();
        std::fs::read(&p).unwrap()
    })
}

/// Opens and reads every topic as its recorded type; returns the errors met.
fn read_everything(bytes: Vec<u8>) -> Vec<BagError> {
    let r = match BagReader::from_bytes(bytes, ORIGIN) {
        Ok(r) => r,
        Err(e) => return vec![e],
    };
    let mut errors = Vec::new();
    for t in r.topics().to_vec() {
        let res: Result<usize, BagError> = match t.type_name.as_str() {
            "sensor_msgs/msg/JointState" => r.read_all::<JointState>(&t.name).map(|v| v.len()),
            "tf2_msgs/msg/TFMessage" => r.read_all::<TFMessage>(&t.name).map(|v| v.len()),
            "std_msgs/msg/Float64MultiArray" => {
                r.read_all::<Float64MultiArray>(&t.name).map(|v| v.len())
            }
            "std_msgs/msg/String" => r.read_all::<StringMsg>(&t.name).map(|v| v.len()),
            "visualization_msgs/msg/MarkerArray" => {
                r.read_all::<MarkerArray>(&t.name).map(|v| v.len())
            }
            "nav_msgs/msg/Path" => r.read_all::<Path>(&t.name).map(|v| v.len()),
            // A corrupted type name: asking for any type is refused up front.
            _ => r.read_all::<StringMsg>(&t.name).map(|v| v.len()),
        };
        if let Err(e) = res {
            errors.push(e);
        }
    }
    errors
}

fn check_named(errors: &[BagError]) -> Result<(), TestCaseError> {
    for e in errors {
        let s = e.to_string();
        prop_assert!(s.starts_with(&format!("{ORIGIN}: ")), "{s}");
    }
    Ok(())
}

#[test]
fn the_sample_reads_cleanly() {
    let errors = read_everything(sample().to_vec());
    assert!(errors.is_empty(), "{errors:?}");
    let r = BagReader::from_bytes(sample().to_vec(), ORIGIN).unwrap();
    assert!(r.is_indexed());
    assert_eq!(r.topics().len(), 6);
    assert_eq!(r.message_count(), 24 + 6 + 6 + 3 * 3);
}

#[test]
fn every_truncation_is_an_error_or_a_readable_prefix() {
    let full = sample();
    for len in 0..full.len() {
        let errors = read_everything(full[..len].to_vec());
        for e in &errors {
            let s = e.to_string();
            assert!(s.starts_with("corrupt.mcap: "), "at {len}: {s}");
        }
        // A prefix without the summary is scanned: whatever it lists, it can read.
        if let Ok(r) = BagReader::from_bytes(full[..len].to_vec(), ORIGIN) {
            assert!(
                !r.is_indexed(),
                "a truncated file cannot have its summary ({len})"
            );
            assert!(r.message_count() <= 45);
        }
    }
}

#[derive(Clone, Debug)]
enum Damage {
    Flip { at: usize, mask: u8 },
    Length { at: usize, value: u64 },
    Splice { from: usize, to: usize, len: usize },
}

fn damage() -> impl Strategy<Value = Damage> {
    let n = sample().len();
    prop_oneof![
        (0..n, 1u8..=255).prop_map(|(at, mask)| Damage::Flip { at, mask }),
        (
            0..n,
            prop_oneof![
                Just(u64::MAX),
                Just(u32::MAX as u64),
                0u64..100_000,
                Just(0)
            ]
        )
            .prop_map(|(at, value)| Damage::Length { at, value }),
        (0..n, 0..n, 1usize..64).prop_map(|(from, to, len)| Damage::Splice { from, to, len }),
    ]
}

fn apply(bytes: &mut [u8], d: &Damage) {
    let n = bytes.len();
    match *d {
        Damage::Flip { at, mask } => bytes[at] ^= mask,
        Damage::Length { at, value } => {
            let b = value.to_le_bytes();
            let end = (at + 8).min(n);
            bytes[at..end].copy_from_slice(&b[..end - at]);
        }
        Damage::Splice { from, to, len } => {
            let len = len.min(n - from).min(n - to);
            bytes.copy_within(from..from + len, to);
        }
    }
}

proptest! {
    #![proptest_config(ProptestConfig {
        cases: 512,
        failure_persistence: None,
        ..ProptestConfig::default()
    })]

    #[test]
    fn damaged_bags_never_panic(ds in proptest::collection::vec(damage(), 1..4)) {
        let mut bytes = sample().to_vec();
        for d in &ds {
            apply(&mut bytes, d);
        }
        check_named(&read_everything(bytes))?;
    }
}
