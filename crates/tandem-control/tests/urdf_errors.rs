//! Every way a URDF can be unusable for a chain gives the right `UrdfError`, whose message names
//! the file and the element; mutated and truncated files never panic.

use proptest::prelude::*;
use tandem_control::urdf::PANDA_URDF;
use tandem_control::{Chain, UrdfError};

const GOOD_INERTIAL: &str = r#"<inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1"/>
  <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;

fn link(name: &str, inertial: &str) -> String {
    format!("<link name=\"{name}\">{inertial}</link>\n")
}

fn joint(name: &str, kind: &str, parent: &str, child: &str, axis: &str) -> String {
    format!(
        "<joint name=\"{name}\" type=\"{kind}\"><origin xyz=\"0 0 0.2\" rpy=\"0 0 0\"/>\
         <parent link=\"{parent}\"/><child link=\"{child}\"/><axis xyz=\"{axis}\"/>\
         <limit lower=\"-1\" upper=\"1\" effort=\"10\" velocity=\"1\"/></joint>\n"
    )
}

fn robot(parts: &[String]) -> String {
    format!(
        "<?xml version=\"1.0\"?>\n<robot name=\"test\">\n{}</robot>\n",
        parts.concat()
    )
}

/// base → a → b, two revolute joints, good inertias unless overridden.
fn two_link(inertial_b: &str, kind2: &str, axis2: &str) -> String {
    robot(&[
        link("base", ""),
        link("a", GOOD_INERTIAL),
        link("b", inertial_b),
        joint("j1", "revolute", "base", "a", "0 0 1"),
        joint("j2", kind2, "a", "b", axis2),
    ])
}

fn load(text: &str, root: &str, tip: &str) -> Result<Chain, UrdfError> {
    Chain::from_urdf_str(text, "test.urdf", root, tip)
}

fn assert_names(e: &UrdfError, element: &str) {
    let msg = e.to_string();
    assert!(
        msg.starts_with("test.urdf: "),
        "message does not name the file: {msg}"
    );
    assert!(
        msg.contains(element),
        "message does not name {element}: {msg}"
    );
}

#[test]
fn a_good_two_link_chain_loads() {
    let c = load(&two_link(GOOD_INERTIAL, "continuous", "0 2 0"), "base", "b").unwrap();
    assert_eq!(c.dof(), 2);
    assert_eq!(c.joints[1].axis, nalgebra::Vector3::y());
    assert!(c.joints[1].lower.is_infinite() && c.joints[1].upper.is_infinite());
    assert_eq!(c.joints[0].upper, 1.0);
    c.validate().unwrap();
}

#[test]
fn missing_link() {
    let text = robot(&[
        link("base", ""),
        link("a", GOOD_INERTIAL),
        joint("j1", "revolute", "base", "ghost", "0 0 1"),
    ]);
    let e = load(&text, "base", "a").unwrap_err();
    assert!(
        matches!(e, UrdfError::MissingLink { role: "child", .. }),
        "{e}"
    );
    assert_names(&e, "joint \"j1\"");
    assert_names(&e, "\"ghost\"");
}

#[test]
fn cycles() {
    // A link with two parent joints.
    let text = robot(&[
        link("base", ""),
        link("a", GOOD_INERTIAL),
        link("b", GOOD_INERTIAL),
        joint("j1", "revolute", "base", "a", "0 0 1"),
        joint("j2", "revolute", "a", "b", "0 0 1"),
        joint("j3", "revolute", "base", "b", "0 0 1"),
    ]);
    let e = load(&text, "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::Cycle { .. }), "{e}");
    assert_names(&e, "link \"b\"");
    // A loop: a → b → a, each with one parent.
    let text = robot(&[
        link("base", ""),
        link("a", GOOD_INERTIAL),
        link("b", GOOD_INERTIAL),
        joint("j1", "revolute", "a", "b", "0 0 1"),
        joint("j2", "revolute", "b", "a", "0 0 1"),
    ]);
    let e = load(&text, "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::Cycle { .. }), "{e}");
    assert_names(&e, "link \"");
}

#[test]
fn zero_inertia_body() {
    let e = load(&two_link("", "revolute", "0 0 1"), "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::ZeroMass { .. }), "{e}");
    assert_names(&e, "link \"b\"");
    assert_names(&e, "joint \"j2\"");
    // Mass without rotational inertia (a point mass) is not positive definite either.
    let point = r#"<inertial><mass value="1"/><inertia ixx="0" ixy="0" ixz="0" iyy="0" iyz="0" izz="0"/></inertial>"#;
    let e = load(&two_link(point, "revolute", "0 0 1"), "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::NotPositiveDefinite { .. }), "{e}");
    assert_names(&e, "link \"b\"");
}

#[test]
fn non_positive_definite_inertia() {
    let bad = r#"<inertial><mass value="1"/><inertia ixx="0.01" ixy="0.05" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
    let e = load(&two_link(bad, "revolute", "0 0 1"), "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::NotPositiveDefinite { .. }), "{e}");
    assert_names(&e, "link \"b\"");
    let negative = r#"<inertial><mass value="-1"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
    let e = load(&two_link(negative, "revolute", "0 0 1"), "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::BadNumber { .. }), "{e}");
    assert_names(&e, "link \"b\"");
    let nan = r#"<inertial><mass value="NaN"/><inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.01"/></inertial>"#;
    let e = load(&two_link(nan, "revolute", "0 0 1"), "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::BadNumber { .. }), "{e}");
}

#[test]
fn unknown_joint_types() {
    for kind in ["floating", "banana", "planar"] {
        let e = load(&two_link(GOOD_INERTIAL, kind, "0 0 1"), "base", "b").unwrap_err();
        assert!(
            matches!(e, UrdfError::UnknownJointType { kind: ref k, .. } if k == kind),
            "{e}"
        );
        assert_names(&e, "joint \"j2\"");
        assert_names(&e, &format!("unknown joint type \"{kind}\""));
    }
}

#[test]
fn chain_does_not_connect() {
    // b is a sibling of a, not below it.
    let text = robot(&[
        link("base", ""),
        link("a", GOOD_INERTIAL),
        link("b", GOOD_INERTIAL),
        joint("j1", "revolute", "base", "a", "0 0 1"),
        joint("j2", "revolute", "base", "b", "0 0 1"),
    ]);
    let e = load(&text, "a", "b").unwrap_err();
    assert!(matches!(e, UrdfError::NotConnected { .. }), "{e}");
    assert_names(&e, "link \"b\"");
    assert_names(&e, "link \"a\"");
    // Reversed root and tip.
    let e = load(&two_link(GOOD_INERTIAL, "revolute", "0 0 1"), "b", "base").unwrap_err();
    assert!(matches!(e, UrdfError::NotConnected { .. }), "{e}");
    // Only fixed joints between root and tip.
    let e = load(&two_link(GOOD_INERTIAL, "fixed", "0 0 1"), "a", "b").unwrap_err();
    assert!(matches!(e, UrdfError::NoMovingJoint { .. }), "{e}");
}

#[test]
fn root_or_tip_not_found() {
    let text = two_link(GOOD_INERTIAL, "revolute", "0 0 1");
    let e = load(&text, "nowhere", "b").unwrap_err();
    assert!(
        matches!(e, UrdfError::LinkNotFound { role: "root", .. }),
        "{e}"
    );
    assert_names(&e, "link \"nowhere\"");
    let e = load(&text, "base", "nowhere").unwrap_err();
    assert!(
        matches!(e, UrdfError::LinkNotFound { role: "tip", .. }),
        "{e}"
    );
    assert_names(&e, "link \"nowhere\"");
}

#[test]
fn malformed_xml() {
    let text = two_link(GOOD_INERTIAL, "revolute", "0 0 1");
    for bad in [
        &text[..text.len() / 2],
        "<robot name=\"x\"><link name=\"a\"></robot>",
        "",
        "not xml at all",
    ] {
        let e = load(bad, "base", "b").unwrap_err();
        assert!(matches!(e, UrdfError::Xml { .. }), "{e}");
        assert_names(&e, "<robot>");
    }
}

#[test]
fn zero_axis() {
    let e = load(&two_link(GOOD_INERTIAL, "revolute", "0 0 0"), "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::ZeroAxis { .. }), "{e}");
    assert_names(&e, "joint \"j2\"");
    assert_names(&e, "zero axis");
}

#[test]
fn file_errors_name_the_path() {
    let e = Chain::from_urdf_file(std::path::Path::new("/nonexistent/robot.urdf"), "a", "b")
        .unwrap_err();
    assert!(matches!(e, UrdfError::Io { .. }));
    assert!(
        e.to_string().starts_with("/nonexistent/robot.urdf: "),
        "{e}"
    );
}

#[test]
fn the_example_message() {
    let text = PANDA_URDF.replacen(
        "<joint name=\"panda_joint3\" type=\"revolute\">",
        "<joint name=\"panda_joint3\" type=\"floating\">",
        1,
    );
    assert_ne!(text, PANDA_URDF, "the Panda file changed: update the test");
    let e = Chain::from_urdf_str(&text, "panda.urdf", "panda_link0", "panda_link8").unwrap_err();
    assert_eq!(
        e.to_string(),
        "panda.urdf: joint \"panda_joint3\": unknown joint type \"floating\""
    );
}

proptest! {
    #![proptest_config(ProptestConfig::with_cases(96))]

    /// Truncations never panic.
    #[test]
    fn truncated_panda_never_panics(cut in 0usize..PANDA_URDF.len()) {
        let mut cut = cut;
        while !PANDA_URDF.is_char_boundary(cut) {
            cut -= 1;
        }
        let _ = Chain::from_urdf_str(&PANDA_URDF[..cut], "panda.urdf", "panda_link0", "panda_link8");
    }

    /// Byte-level mutations (replacements by characters that matter to XML and numbers, deletions,
    /// insertions) never panic; any error names the file.
    #[test]
    fn mutated_panda_never_panics(
        edits in prop::collection::vec((0usize..PANDA_URDF.len(), 0usize..3, prop::sample::select(vec!["<", ">", "\"", "/", "0", "-", "e", "nan", "inf", " ", "=", "1e400", "9e307", "fixed", "floating"])), 1..6)
    ) {
        let mut text = PANDA_URDF.to_string();
        for (pos, op, s) in edits {
            let mut pos = pos.min(text.len());
            while !text.is_char_boundary(pos) {
                pos -= 1;
            }
            match op {
                0 => text.insert_str(pos, s),
                1 => {
                    let mut end = (pos + s.len()).min(text.len());
                    while !text.is_char_boundary(end) {
                        end += 1;
                    }
                    text.replace_range(pos..end, s);
                }
                _ => {
                    let mut end = (pos + 1).min(text.len());
                    while !text.is_char_boundary(end) {
                        end += 1;
                    }
                    text.replace_range(pos..end, "");
                }
            }
        }
        if let Err(e) = Chain::from_urdf_str(&text, "panda.urdf", "panda_link0", "panda_link8") {
            prop_assert!(e.to_string().starts_with("panda.urdf: "), "{e}");
        }
    }
}

#[test]
fn deeply_nested_xml_is_an_error_not_a_crash() {
    let depth = 200_000;
    let text = format!(
        "<robot name=\"x\">{}{}</robot>",
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    );
    let e = load(&text, "base", "b").unwrap_err();
    assert!(matches!(e, UrdfError::Xml { .. }), "{e}");
    assert_names(&e, "nested deeper");
    // Just under the limit: the parser copes (and finds no links).
    let depth = 250;
    let text = format!(
        "<robot name=\"x\">{}{}</robot>",
        "<a>".repeat(depth),
        "</a>".repeat(depth)
    );
    assert!(load(&text, "base", "b").is_err());
}
