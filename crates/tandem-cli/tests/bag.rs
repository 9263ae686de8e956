//! `tandem bag info`: a bag's topics, types, counts and span; bad files are exit 2 with the file
//! named, never a panic.

mod common;

use common::{TempDir, run_tandem};
use tandem_ros::bag::{BagWriter, Qos};
use tandem_ros::msg::{Header, JointState, StringMsg};

fn write_bag(path: &std::path::Path, finish: bool) {
    let mut b = BagWriter::create(path, false).unwrap();
    b.declare::<JointState>("/joint_states", Qos::SENSOR_DATA)
        .unwrap();
    for k in 0..30u64 {
        let js = JointState {
            header: Header::at(k as f64 * 0.01, ""),
            name: vec!["j".into()],
            position: vec![k as f64],
            ..JointState::default()
        };
        b.write("/joint_states", 1_000_000_000 + k * 10_000_000, &js)
            .unwrap();
    }
    b.write(
        "/tts/say",
        1_100_000_000,
        &StringMsg {
            data: "hello".into(),
        },
    )
    .unwrap();
    if finish {
        b.finish().unwrap();
    } else {
        b.flush().unwrap();
        // Keep the file as a killed process leaves it: no summary, no footer.
        std::mem::forget(b);
    }
}

#[test]
fn bag_info_lists_topics_types_counts_and_span() {
    let d = TempDir::new("bag_info");
    let bag = d.path("e.mcap");
    write_bag(&bag, true);
    let (code, out, err) = run_tandem(&d.0, ["bag", "info", "e.mcap"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.starts_with(
            "e.mcap: profile ros2, indexed, 31 messages, 0.290 s from 1.000 s to 1.290 s\n"
        ),
        "{out}"
    );
    let rows: Vec<Vec<&str>> = out
        .lines()
        .skip(2)
        .map(|l| l.split_whitespace().collect())
        .collect();
    assert_eq!(
        rows,
        [
            vec!["/joint_states", "sensor_msgs/msg/JointState", "30"],
            vec!["/tts/say", "std_msgs/msg/String", "1"],
        ]
    );
}

#[test]
fn bag_info_reads_an_unfinished_bag_and_refuses_bad_files() {
    let d = TempDir::new("bag_bad");
    let bag = d.path("killed.mcap");
    write_bag(&bag, false);
    let (code, out, err) = run_tandem(&d.0, ["bag", "info", "killed.mcap"]);
    assert_eq!(code, Some(0), "{err}");
    assert!(
        out.contains("no summary (unfinished; scanned), 31 messages"),
        "{out}"
    );

    d.write("junk.mcap", b"not a bag at all");
    let (code, _, err) = run_tandem(&d.0, ["bag", "info", "junk.mcap"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("junk.mcap: not an MCAP file"), "{err}");

    let (code, _, err) = run_tandem(&d.0, ["bag", "info", "missing.mcap"]);
    assert_eq!(code, Some(2));
    assert!(err.contains("missing.mcap"), "{err}");

    let (code, _, err) = run_tandem(
        &d.0,
        ["bag", "info", "killed.mcap", "--max-input-bytes", "64"],
    );
    assert_eq!(code, Some(2));
    assert!(
        err.contains("larger than the limit of 64 bytes; raise it with --max-input-bytes"),
        "{err}"
    );

    let (code, _, err) = run_tandem(&d.0, ["bag", "info", "."]);
    assert_eq!(code, Some(2));
    assert!(err.contains("not a regular file"), "{err}");

    // A finished bag cut in the middle of its chunk: what precedes the cut is listed, and the
    // cut is an error naming the file, exit 2.
    let done = d.path("done.mcap");
    write_bag(&done, true);
    let full = std::fs::read(&done).unwrap();
    d.write("cut.mcap", &full[..full.len() / 2]);
    let (code, out, err) = run_tandem(&d.0, ["bag", "info", "cut.mcap"]);
    assert_eq!(code, Some(2), "{out}{err}");
    assert!(
        out.starts_with("cut.mcap: profile ros2, no summary"),
        "{out}"
    );
    let listed: u64 = out
        .lines()
        .skip(2)
        .map(|l| l.split_whitespace().last().unwrap().parse::<u64>().unwrap())
        .sum();
    assert!(listed > 0 && listed < 31, "{out}");
    assert!(
        err.contains(&format!(
            "cut.mcap: no summary, and the scan stopped after {listed} messages: "
        )),
        "{err}"
    );
}
