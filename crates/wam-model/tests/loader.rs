//! URDF loading: any serial chain loads; everything else is an error naming the
//! offending joint or link.

use wam_model::{Data, JointKind, Model, ModelError};

const LINK: &str = r#"<inertial><origin xyz="0 0 0.1" rpy="0 0 0"/><mass value="1.0"/>
  <inertia ixx="0.01" ixy="0" ixz="0" iyy="0.01" iyz="0" izz="0.005"/></inertial>"#;

fn two_link(joint2: &str, extra: &str) -> String {
    format!(
        r#"<robot name="t">
  <link name="base"/>
  <link name="l1">{LINK}</link>
  <link name="l2">{LINK}</link>
  <link name="tip"/>
  <joint name="j1" type="revolute"><parent link="base"/><child link="l1"/>
    <axis xyz="0 0 1"/><limit lower="-1" upper="1" velocity="2" effort="10"/></joint>
  {joint2}
  <joint name="jt" type="fixed"><parent link="l2"/><child link="tip"/><origin xyz="0 0 0.3"/></joint>
  {extra}
</robot>"#
    )
}

const J2: &str = r#"<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2" rpy="1.5707963267948966 0 0"/><axis xyz="0 0 1"/>
    <limit lower="-1" upper="1" velocity="2" effort="10"/></joint>"#;

#[test]
fn a_plain_chain_loads() {
    let m = Model::from_urdf_str(&two_link(J2, ""), None, "tip").unwrap();
    assert_eq!(m.nq(), 2);
    assert_eq!(m.base_link, "base");
    assert_eq!(m.joint_names(), vec!["j1", "j2"]);
    assert!((m.total_mass() - 2.0).abs() < 1e-15);
}

#[test]
fn continuous_and_prismatic_joints_load() {
    let j2 = r#"<joint name="j2" type="continuous"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2"/><axis xyz="0 1 0"/></joint>"#;
    let m = Model::from_urdf_str(&two_link(j2, ""), None, "tip").unwrap();
    assert_eq!(m.q_min[1], f64::NEG_INFINITY);
    assert_eq!(m.q_max[1], f64::INFINITY);
    assert_eq!(m.qd_max[1], f64::INFINITY);
    let j2 = r#"<joint name="j2" type="prismatic"><parent link="l1"/><child link="l2"/>
    <origin xyz="0 0 0.2"/><axis xyz="1 0 0"/><limit lower="-0.3" upper="0.3" velocity="1" effort="50"/></joint>"#;
    let m = Model::from_urdf_str(&two_link(j2, ""), None, "tip").unwrap();
    assert_eq!(m.joints[1].kind, JointKind::Prismatic);
    let mut d = Data::new(&m);
    wam_model::forward_kinematics(&m, &mut d, &[0.0, 0.25]);
    let p = d.tool_position();
    assert!((p[0] - 0.25).abs() < 1e-15 && (p[2] - 0.5).abs() < 1e-15);
}

#[test]
fn fixed_side_links_are_merged_into_their_parent_body() {
    let extra = format!(
        r#"<link name="cam">{LINK}</link>
        <joint name="cam_mount" type="fixed"><parent link="l2"/><child link="cam"/><origin xyz="0.1 0 0"/></joint>"#
    );
    let m = Model::from_urdf_str(&two_link(J2, &extra), None, "tip").unwrap();
    assert!((m.joints[1].inertia.mass - 2.0).abs() < 1e-15);
    assert!((m.total_mass() - 3.0).abs() < 1e-15);
}

#[test]
fn the_chain_can_start_at_an_inner_link() {
    let m = Model::from_urdf_str(&two_link(J2, ""), Some("l1"), "tip").unwrap();
    assert_eq!(m.nq(), 1);
    assert_eq!(m.joint_names(), vec!["j2"]);
}

#[test]
fn errors_name_what_is_wrong() {
    let err = |xml: &str, base: Option<&str>, tip: &str| {
        Model::from_urdf_str(xml, base, tip).unwrap_err()
    };

    let e = err(&two_link(J2, ""), None, "nope");
    assert!(
        matches!(&e, ModelError::MissingLink { link, .. } if link == "nope"),
        "{e}"
    );
    assert!(e.to_string().contains("nope") && e.to_string().contains("l1"));

    let e = err(&two_link(J2, ""), Some("tip"), "l1");
    assert!(matches!(e, ModelError::NotAChain { .. }), "{e}");

    let branch = format!(
        r#"<link name="finger">{LINK}</link>
        <joint name="finger_joint" type="prismatic"><parent link="l2"/><child link="finger"/>
        <axis xyz="1 0 0"/><limit lower="0" upper="0.04" velocity="1" effort="5"/></joint>"#
    );
    // A moving joint off the chain is frozen: its link is fixed mass.
    let with_finger = Model::from_urdf_str(&two_link(J2, &branch), None, "tip").unwrap();
    let without = Model::from_urdf_str(&two_link(J2, ""), None, "tip").unwrap();
    assert_eq!(with_finger.frozen_joints, vec!["finger_joint".to_string()]);
    assert_eq!(with_finger.nq(), without.nq());
    assert!(with_finger.total_mass() > without.total_mass());

    let two_parents =
        r#"<joint name="again" type="fixed"><parent link="l1"/><child link="l2"/></joint>"#;
    let e = err(&two_link(J2, two_parents), None, "tip");
    assert!(
        matches!(&e, ModelError::TwoParents { link, .. } if link == "l2"),
        "{e}"
    );

    let floating = J2.replace("revolute", "floating");
    let e = err(&two_link(&floating, ""), None, "tip");
    assert!(
        matches!(&e, ModelError::UnsupportedJoint { joint, .. } if joint == "j2"),
        "{e}"
    );

    let no_limit = r#"<joint name="j2" type="revolute"><parent link="l1"/><child link="l2"/><axis xyz="0 0 1"/></joint>"#;
    let e = err(&two_link(no_limit, ""), None, "tip");
    assert!(
        matches!(&e, ModelError::MissingLimit { joint, .. } if joint == "j2"),
        "{e}"
    );

    let reversed = J2.replace(r#"lower="-1" upper="1""#, r#"lower="1" upper="-1""#);
    let e = err(&two_link(&reversed, ""), None, "tip");
    assert!(
        matches!(&e, ModelError::InvalidLimit { joint, .. } if joint == "j2"),
        "{e}"
    );

    let zero_axis = J2.replace(r#"<axis xyz="0 0 1"/>"#, r#"<axis xyz="0 0 0"/>"#);
    let e = err(&two_link(&zero_axis, ""), None, "tip");
    assert!(
        matches!(&e, ModelError::InvalidAxis { joint, .. } if joint == "j2"),
        "{e}"
    );

    let neg_mass =
        two_link(J2, "").replacen(r#"<mass value="1.0"/>"#, r#"<mass value="-1.0"/>"#, 1);
    let e = err(&neg_mass, None, "tip");
    assert!(
        matches!(&e, ModelError::InvalidMass { link, .. } if link == "l1"),
        "{e}"
    );

    let bad_inertia = two_link(J2, "").replacen(r#"izz="0.005""#, r#"izz="0.05""#, 1);
    let e = err(&bad_inertia, None, "tip");
    assert!(
        matches!(&e, ModelError::InvalidInertia { link, .. } if link == "l1"),
        "{e}"
    );

    let not_psd = two_link(J2, "").replacen(r#"ixy="0""#, r#"ixy="0.02""#, 1);
    let e = err(&not_psd, None, "tip");
    assert!(
        matches!(&e, ModelError::InvalidInertia { link, .. } if link == "l1"),
        "{e}"
    );

    let two_parents = two_link(
        J2,
        r#"<joint name="again" type="fixed"><parent link="base"/><child link="l2"/></joint>"#,
    );
    let e = err(&two_parents, None, "tip");
    assert!(matches!(e, ModelError::TwoParents { .. }), "{e}");

    let massless = two_link(J2, "").replace(LINK, "");
    let e = err(&massless, None, "tip");
    assert!(matches!(e, ModelError::SingularMassMatrix { .. }), "{e}");

    let e = err("<robot name='x'><link name='a'/><joint", None, "a");
    assert!(matches!(e, ModelError::Parse { .. }), "{e}");

    let e = Model::from_urdf_file("/nonexistent/arm.urdf", None, "tool").unwrap_err();
    assert!(e.to_string().contains("/nonexistent/arm.urdf"), "{e}");
}
