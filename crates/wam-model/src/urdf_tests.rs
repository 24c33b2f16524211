//! The URDF loader's tests: refusals before and after parsing (XML nested too deep, too many joints, duplicate link or joint names, a mimic joint on the chain).

use crate::{Model, ModelError};

fn link(name: &str) -> String {
    format!(
        r#"<link name="{name}"><inertial><mass value="1"/><inertia ixx="0.1" ixy="0" ixz="0" iyy="0.1" iyz="0" izz="0.1"/></inertial></link>"#
    )
}

fn joint(name: &str, parent: &str, child: &str, extra: &str) -> String {
    format!(
        r#"<joint name="{name}" type="revolute"><parent link="{parent}"/><child link="{child}"/><axis xyz="0 0 1"/><limit lower="-1" upper="1" effort="10" velocity="1"/>{extra}</joint>"#
    )
}

/// A chain of `n` revolute joints, base `l0`, tip `l{n}`.
fn chain(n: usize) -> String {
    let mut x = String::from(r#"<robot name="r">"#);
    x += &link("l0");
    for i in 1..=n {
        x += &link(&format!("l{i}"));
        x += &joint(
            &format!("j{i}"),
            &format!("l{}", i - 1),
            &format!("l{i}"),
            "",
        );
    }
    x + "</robot>"
}

#[test]
fn deep_xml_is_refused_before_the_parser() {
    let deep = format!(
        r#"<robot name="r">{}{}</robot>"#,
        "<a>".repeat(100_000),
        "</a>".repeat(100_000)
    );
    let e = Model::from_urdf_str(&deep, None, "l0").unwrap_err();
    assert!(
        matches!(
            e,
            ModelError::TooLarge {
                what: "levels of XML nesting",
                ..
            }
        ),
        "{e}"
    );
    // Comments, quotes and self-closing tags do not count.
    let ok = chain(2).replace(
        "<robot name=\"r\">",
        "<robot name=\"r\"><!-- <a><a><a> --><x attr=\"<y>\"/>",
    );
    super::check_xml_depth(&ok).unwrap();
}

#[test]
fn too_many_joints_are_refused() {
    let e = Model::from_urdf_str(&chain(65), None, "l65").unwrap_err();
    assert!(matches!(e, ModelError::TooLarge { got: 65, .. }), "{e}");
    Model::from_urdf_str(&chain(7), None, "l7").unwrap();
}

#[test]
fn duplicate_names_are_refused() {
    let x = chain(2).replace("</robot>", &(link("l1") + "</robot>"));
    let e = Model::from_urdf_str(&x, None, "l2").unwrap_err();
    assert!(e.to_string().contains("two links named \"l1\""), "{e}");
    let x = chain(2).replace("name=\"j2\"", "name=\"j1\"");
    let e = Model::from_urdf_str(&x, None, "l2").unwrap_err();
    assert!(e.to_string().contains("two joints named \"j1\""), "{e}");
}

#[test]
fn a_mimic_joint_on_the_chain_is_refused() {
    let x = chain(2).replace(
        r#"<child link="l2"/>"#,
        r#"<child link="l2"/><mimic joint="j1" multiplier="1"/>"#,
    );
    let e = Model::from_urdf_str(&x, None, "l2").unwrap_err();
    assert!(e.to_string().contains("mimics joint \"j1\""), "{e}");
    // Off the chain it is frozen like any other moving joint.
    Model::from_urdf_str(&x, None, "l1").unwrap();
}
