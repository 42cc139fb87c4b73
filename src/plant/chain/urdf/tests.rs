//! The URDF reader: one test per refusal, the built-in and vendored arms,
//! exact fixed-joint merging, and the round trip through [`to_urdf`].

use super::rigid::{matrix_to_rpy, rotate_tensor, rpy_to_matrix, IDENTITY};
use super::*;
use crate::plant::chain::{M3, V3};

/// A URDF text around some elements.
fn robot(body: &str) -> String {
    format!("<?xml version=\"1.0\"?>\n<robot name=\"test\">\n{body}\n</robot>\n")
}

/// A link with a unit point mass at its origin.
fn massive(name: &str) -> String {
    format!(
        "<link name=\"{name}\"><inertial><mass value=\"1\"/>\
         <inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0\" iyz=\"0\" izz=\"0\"/></inertial></link>"
    )
}

fn joint(name: &str, kind: &str, parent: &str, child: &str) -> String {
    let limit = if kind == "revolute" { "<limit lower=\"-1\" upper=\"1\" effort=\"1\" velocity=\"1\"/>" } else { "" };
    format!("<joint name=\"{name}\" type=\"{kind}\"><parent link=\"{parent}\"/><child link=\"{child}\"/>{limit}</joint>")
}

/// base → a (revolute j1) → b (continuous j2).
fn two_link() -> String {
    robot(
        &[
            "<link name=\"base\"/>".to_string(),
            massive("a"),
            massive("b"),
            joint("j1", "revolute", "base", "a"),
            joint("j2", "continuous", "a", "b"),
        ]
        .join("\n"),
    )
}

fn read(text: &str) -> Result<UrdfArm, UrdfError> {
    links_from_urdf(text)
}

fn total_mass(arm: &UrdfArm) -> f64 {
    arm.links.iter().map(|l| l.mass).sum()
}

#[test]
fn a_plain_chain_reads_with_defaults() {
    let arm = read(&two_link()).unwrap();
    assert_eq!(arm.name, "test");
    assert_eq!(arm.links.len(), 2);
    let [j1, j2] = [&arm.links[0], &arm.links[1]];
    assert_eq!((j1.joint.as_str(), j1.link.as_str()), ("j1", "a"));
    assert_eq!(j1.limits, Some((-1.0, 1.0)));
    assert_eq!(j2.limits, None, "continuous = revolute without limits");
    // Defaults of the spec: identity origin, axis (1, 0, 0).
    assert_eq!(j2.rotation, IDENTITY);
    assert_eq!(j2.translation, [0.0; 3]);
    assert_eq!(j2.axis, [1.0, 0.0, 0.0]);
    assert_eq!(j2.mass, 1.0);
}

#[test]
fn axes_are_normalized_and_rpy_is_z_y_x() {
    let text = robot(
        "<link name=\"base\"/><link name=\"a\"><inertial><mass value=\"2\"/>\
         <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\
         <joint name=\"j\" type=\"continuous\"><parent link=\"base\"/><child link=\"a\"/>\
         <origin xyz=\"1 2 3\" rpy=\"0.1 0.2 0.3\"/><axis xyz=\"0 3 4\"/></joint>",
    );
    let link = &read(&text).unwrap().links[0];
    assert_eq!(link.axis, [0.0, 0.6, 0.8]);
    assert_eq!(link.translation, [1.0, 2.0, 3.0]);
    // R = Rz(y) Ry(p) Rx(r), built from the elementary rotations.
    let rx = |a: f64| [[1.0, 0.0, 0.0], [0.0, a.cos(), -a.sin()], [0.0, a.sin(), a.cos()]];
    let ry = |a: f64| [[a.cos(), 0.0, a.sin()], [0.0, 1.0, 0.0], [-a.sin(), 0.0, a.cos()]];
    let rz = |a: f64| [[a.cos(), -a.sin(), 0.0], [a.sin(), a.cos(), 0.0], [0.0, 0.0, 1.0]];
    let expected = rigid::mat_mul(&rigid::mat_mul(&rz(0.3), &ry(0.2)), &rx(0.1));
    assert_close_m3(&link.rotation, &expected, 1e-15);
}

#[test]
fn an_inertial_origin_rotates_the_tensor_and_moves_the_com() {
    // A rod along its own x, turned by yaw 90° into the link's y.
    let text = robot(
        "<link name=\"base\"/><link name=\"a\"><inertial><origin xyz=\"0.5 0 0\" rpy=\"0 0 1.5707963267948966\"/>\
         <mass value=\"3\"/><inertia ixx=\"0\" ixy=\"0\" ixz=\"0\" iyy=\"0.25\" iyz=\"0\" izz=\"0.25\"/></inertial></link>\
         <joint name=\"j\" type=\"continuous\"><parent link=\"base\"/><child link=\"a\"/></joint>",
    );
    let link = &read(&text).unwrap().links[0];
    assert_eq!(link.com, [0.5, 0.0, 0.0]);
    assert_close_m3(&link.inertia, &[[0.25, 0.0, 0.0], [0.0, 0.0, 0.0], [0.0, 0.0, 0.25]], 1e-16);
}

#[test]
fn fixed_joints_merge_exactly_like_one_link() {
    // One link: two bodies of 1 kg, inertia 0.5·1 each, at x = 0 and x = 1,
    // written as their sum (m = 2, com x = 0.5, I = diag(1, 1.5, 1.5)), the
    // next joint at x = 2.
    let one = robot(
        "<link name=\"base\"/>\
         <link name=\"a\"><inertial><origin xyz=\"0.5 0 0\"/><mass value=\"2\"/>\
         <inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1.5\" iyz=\"0\" izz=\"1.5\"/></inertial></link>\
         <link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\
         <joint name=\"j1\" type=\"continuous\"><parent link=\"base\"/><child link=\"a\"/><axis xyz=\"0 0 1\"/></joint>\
         <joint name=\"j2\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/><origin xyz=\"2 0 0\"/><axis xyz=\"0 0 1\"/></joint>",
    );
    // The same link split in two by a fixed joint at x = 1, turned by 90°
    // about z (so the next joint's origin and the second half's body are
    // written in a rotated frame), plus a massless leaf and a fixed root.
    let split = robot(
        "<link name=\"world\"/><link name=\"base\"/>\
         <joint name=\"world_joint\" type=\"fixed\"><parent link=\"world\"/><child link=\"base\"/></joint>\
         <link name=\"a\"><inertial><mass value=\"1\"/><inertia ixx=\"0.5\" ixy=\"0\" ixz=\"0\" iyy=\"0.5\" iyz=\"0\" izz=\"0.5\"/></inertial></link>\
         <link name=\"a_half\"><inertial><mass value=\"1\"/><inertia ixx=\"0.5\" ixy=\"0\" ixz=\"0\" iyy=\"0.5\" iyz=\"0\" izz=\"0.5\"/></inertial></link>\
         <link name=\"a_sensor\"/>\
         <link name=\"b\"><inertial><mass value=\"1\"/><inertia ixx=\"1\" ixy=\"0\" ixz=\"0\" iyy=\"1\" iyz=\"0\" izz=\"1\"/></inertial></link>\
         <joint name=\"j1\" type=\"continuous\"><parent link=\"base\"/><child link=\"a\"/><axis xyz=\"0 0 1\"/></joint>\
         <joint name=\"weld\" type=\"fixed\"><parent link=\"a\"/><child link=\"a_half\"/><origin xyz=\"1 0 0\" rpy=\"0 0 1.5707963267948966\"/></joint>\
         <joint name=\"sensor\" type=\"fixed\"><parent link=\"a\"/><child link=\"a_sensor\"/><origin xyz=\"0 0 1\"/></joint>\
         <joint name=\"j2\" type=\"continuous\"><parent link=\"a_half\"/><child link=\"b\"/>\
         <origin xyz=\"0 -1 0\" rpy=\"0 0 -1.5707963267948966\"/><axis xyz=\"0 0 1\"/></joint>",
    );
    let (one, split) = (read(&one).unwrap(), read(&split).unwrap());
    assert_eq!(one.links.len(), 2);
    assert_eq!(split.links.len(), 2);
    for (a, b) in one.links.iter().zip(&split.links) {
        assert_eq!(a.joint, b.joint);
        assert_eq!(a.link, b.link, "a merged group is named by its first link");
        assert_eq!(a.mass, b.mass);
        assert_close_v3(&a.com, &b.com, 1e-15);
        assert_close_m3(&a.inertia, &b.inertia, 1e-15);
        assert_close_m3(&a.rotation, &b.rotation, 1e-15);
        assert_close_v3(&a.translation, &b.translation, 1e-15);
        assert_eq!(a.axis, b.axis);
    }
}

#[test]
fn root_fixed_links_fold_into_joint_0s_origin_and_their_mass_is_dropped() {
    let text = robot(
        &[
            "<link name=\"world\"/>".to_string(),
            massive("pedestal"),
            massive("a"),
            "<joint name=\"bolt\" type=\"fixed\"><parent link=\"world\"/><child link=\"pedestal\"/><origin xyz=\"0 0 0.5\"/></joint>"
                .to_string(),
            "<joint name=\"j\" type=\"continuous\"><parent link=\"pedestal\"/><child link=\"a\"/><origin xyz=\"0 0 0.25\"/></joint>"
                .to_string(),
        ]
        .join(""),
    );
    let arm = read(&text).unwrap();
    assert_eq!(arm.links[0].translation, [0.0, 0.0, 0.75]);
    assert_eq!(total_mass(&arm), 1.0);
}

#[test]
fn point_masses_with_zero_tensors_are_physical() {
    let arm = read(&two_link()).unwrap();
    assert!(arm.links.iter().all(|l| l.inertia == [[0.0; 3]; 3]));
}

// One test per refusal, each its own variant.

fn refusal(text: &str) -> UrdfError {
    match read(text) {
        Ok(arm) => panic!("expected a refusal, read {} links", arm.links.len()),
        Err(e) => e,
    }
}

#[test]
fn malformed_xml_gives_its_line() {
    let e = refusal("<robot name=\"x\">\n<link name=\"a\">\n</robot>");
    assert!(matches!(e, UrdfError::MalformedXml { line: 3, .. }), "{e:?}");
}

#[test]
fn a_root_other_than_robot_is_refused() {
    assert!(matches!(refusal("<sdf version=\"1.6\"/>"), UrdfError::NotARobot { .. }));
}

#[test]
fn unexpanded_xacro_is_refused() {
    let text = "<robot name=\"x\" xmlns:xacro=\"http://www.ros.org/wiki/xacro\">\n<xacro:property name=\"l\" value=\"1\"/>\n</robot>";
    let e = refusal(text);
    assert_eq!(e, UrdfError::UnexpandedXacro { line: 2, element: "xacro:property".to_string() });
}

#[test]
fn missing_attributes_and_elements_are_named() {
    let no_type = robot("<link name=\"a\"/><joint name=\"j\"><parent link=\"a\"/><child link=\"a\"/></joint>");
    assert!(matches!(refusal(&no_type), UrdfError::MissingAttribute { attribute: "type", .. }));
    let no_limit =
        robot("<link name=\"a\"/><link name=\"b\"/><joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/></joint>");
    assert!(matches!(refusal(&no_limit), UrdfError::MisplacedElement { problem: "has no", element: "limit", .. }));
    let two_axes = robot(&format!(
        "<link name=\"a\"/>{}<joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/>\
         <axis xyz=\"1 0 0\"/><axis xyz=\"0 1 0\"/></joint>",
        massive("b")
    ));
    assert!(matches!(refusal(&two_axes), UrdfError::MisplacedElement { problem: "has more than one", element: "axis", .. }));
}

#[test]
fn malformed_numbers_are_refused() {
    for xyz in ["1 2", "1 2 3 4", "1 two 3", "1 2 nan", "1 2 inf", ""] {
        let text = robot(&format!(
            "<link name=\"a\"/>{}<joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/>\
             <origin xyz=\"{xyz}\"/></joint>",
            massive("b")
        ));
        let e = refusal(&text);
        assert!(matches!(&e, UrdfError::MalformedNumber { attribute: "xyz", value, .. } if value == xyz), "{xyz}: {e:?}");
    }
}

#[test]
fn duplicate_names_are_refused() {
    let text = robot("<link name=\"a\"/>\n<link name=\"a\"/>");
    assert_eq!(refusal(&text), UrdfError::DuplicateName { line: 4, kind: "link", name: "a".to_string(), first_line: 3 });
}

#[test]
fn an_undeclared_link_is_refused() {
    let text = robot(&format!("<link name=\"a\"/>{}", joint("j", "continuous", "a", "ghost")));
    assert!(matches!(refusal(&text), UrdfError::UnknownLink { role: "child", .. }));
}

#[test]
fn prismatic_floating_and_planar_joints_are_refused_by_name_and_type() {
    for kind in ["prismatic", "floating", "planar", "screw"] {
        let text = robot(&format!("<link name=\"a\"/>{}{}", massive("b"), joint("slide", kind, "a", "b")));
        let e = refusal(&text);
        assert_eq!(e, UrdfError::UnsupportedJoint { line: 3, joint: "slide".to_string(), kind: kind.to_string() });
        assert!(e.to_string().contains(&format!("joint `slide` is of type `{kind}`")), "{e}");
    }
}

#[test]
fn a_zero_axis_is_refused() {
    let text = robot(&format!(
        "<link name=\"a\"/>{}<joint name=\"j\" type=\"continuous\"><parent link=\"a\"/><child link=\"b\"/><axis xyz=\"0 0 0\"/></joint>",
        massive("b")
    ));
    assert!(matches!(refusal(&text), UrdfError::ZeroAxis { .. }));
}

#[test]
fn inverted_limits_are_refused() {
    let text = robot(&format!(
        "<link name=\"a\"/>{}<joint name=\"j\" type=\"revolute\"><parent link=\"a\"/><child link=\"b\"/>\
         <limit lower=\"1\" upper=\"-1\" effort=\"1\" velocity=\"1\"/></joint>",
        massive("b")
    ));
    assert!(matches!(refusal(&text), UrdfError::InvertedLimits { .. }));
}

#[test]
fn a_link_with_two_parents_is_refused() {
    let text = robot(&format!(
        "<link name=\"a\"/><link name=\"b\"/>{}{}{}",
        massive("c"),
        joint("j1", "continuous", "a", "c"),
        joint("j2", "continuous", "b", "c")
    ));
    assert_eq!(refusal(&text), UrdfError::MultipleParents { link: "c".to_string(), joints: vec!["j1".to_string(), "j2".to_string()] });
}

#[test]
fn a_loop_is_refused_with_its_links() {
    let text = robot(&format!(
        "<link name=\"root\"/>{}{}{}{}",
        massive("a"),
        massive("b"),
        joint("ab", "continuous", "a", "b"),
        joint("ba", "continuous", "b", "a")
    ));
    let e = refusal(&text);
    assert!(matches!(&e, UrdfError::Loop { links } if links.len() == 2), "{e:?}");
}

#[test]
fn separate_trees_are_refused() {
    let text = robot(&format!("<link name=\"a\"/><link name=\"island\"/>{}{}", massive("b"), joint("j", "continuous", "a", "b")));
    assert_eq!(refusal(&text), UrdfError::SeveralRoots { roots: vec!["a".to_string(), "island".to_string()] });
}

#[test]
fn a_branch_is_refused_but_a_fixed_side_leaf_is_not() {
    let arms = [
        massive("left"),
        massive("right"),
        joint("left_joint", "continuous", "torso", "left"),
        joint("right_weld", "fixed", "torso", "right_mount"),
        "<link name=\"right_mount\"/>".to_string(),
        joint("right_joint", "continuous", "right_mount", "right"),
    ];
    let text = robot(&format!("<link name=\"torso\"/>{}", arms.join("")));
    assert_eq!(
        refusal(&text),
        UrdfError::Branch { link: "torso".to_string(), joints: vec!["left_joint".to_string(), "right_weld".to_string()] }
    );
    let leaf = robot(&format!(
        "<link name=\"torso\"/>{}{}{}{}",
        arms[0],
        arms[2],
        massive("camera"),
        joint("camera_mount", "fixed", "torso", "camera")
    ));
    assert_eq!(read(&leaf).unwrap().links.len(), 1);
}

#[test]
fn no_movable_joint_is_refused() {
    let text = robot(&format!("<link name=\"a\"/>{}{}", massive("b"), joint("weld", "fixed", "a", "b")));
    assert_eq!(refusal(&text), UrdfError::NoMovableJoint);
    assert_eq!(refusal(&robot("")), UrdfError::NoMovableJoint);
}

#[test]
fn more_than_max_joints_is_refused() {
    let mut body = vec!["<link name=\"l0\"/>".to_string()];
    for i in 1..=MAX_JOINTS + 1 {
        body.push(massive(&format!("l{i}")));
        body.push(joint(&format!("j{i}"), "continuous", &format!("l{}", i - 1), &format!("l{i}")));
    }
    let e = refusal(&robot(&body.join("")));
    assert!(matches!(&e, UrdfError::TooManyJoints { joints } if joints.len() == MAX_JOINTS + 1), "{e:?}");
}

#[test]
fn a_massless_moving_link_is_refused_by_name() {
    let text = robot(&format!(
        "<link name=\"a\"/><link name=\"ghost\"/><link name=\"ghost_tip\"/>{}{}",
        joint("j", "continuous", "a", "ghost"),
        joint("weld", "fixed", "ghost", "ghost_tip")
    ));
    assert_eq!(
        refusal(&text),
        UrdfError::Massless {
            joint: "j".to_string(),
            link: "ghost".to_string(),
            group: vec!["ghost".to_string(), "ghost_tip".to_string()]
        }
    );
}

#[test]
fn non_physical_inertials_are_refused() {
    let inertial = |mass: &str, ixx: &str, iyy: &str, izz: &str, ixy: &str| {
        robot(&format!(
            "<link name=\"a\"/><link name=\"b\">\n<inertial><mass value=\"{mass}\"/>\
             <inertia ixx=\"{ixx}\" ixy=\"{ixy}\" ixz=\"0\" iyy=\"{iyy}\" iyz=\"0\" izz=\"{izz}\"/></inertial></link>{}",
            joint("j", "continuous", "a", "b")
        ))
    };
    let cases = [
        ("negative mass", inertial("-1", "1", "1", "1", "0")),
        ("NaN mass", inertial("nan", "1", "1", "1", "0")),
        ("a NaN moment", inertial("1", "nan", "1", "1", "0")),
        ("a negative eigenvalue", inertial("1", "1", "1", "1", "2")),
        ("the triangle inequality", inertial("1", "0.1", "0.1", "1", "0")),
    ];
    for (what, text) in cases {
        let e = refusal(&text);
        assert!(matches!(&e, UrdfError::NonPhysicalInertia { line: 4, link, .. } if link == "b"), "{what}: {e:?}");
    }
    // On the triangle's edge (a thin disk) and within the tolerance: physical.
    assert!(read(&inertial("1", "0.5", "0.5", "1", "0")).is_ok());
    assert!(read(&inertial("1", "0.5", "0.5", "1.0000001", "0")).is_ok());
}

#[test]
fn messages_name_the_line_and_the_culprit() {
    let text = robot(&format!("<link name=\"a\"/>{}{}", massive("b"), joint("gripper", "prismatic", "a", "b")));
    assert_eq!(
        refusal(&text).to_string(),
        "line 3: joint `gripper` is of type `prismatic`: rled simulates revolute, continuous and fixed joints only"
    );
}

// The built-in and vendored arms.

#[test]
fn the_built_in_arms_load_with_their_joint_counts_and_masses() {
    let expected = [("paper_2link", 2, 2.0), ("puma560", 6, 23.45), ("puma560_3axis", 3, 23.45)];
    for (arm, (name, joints, mass)) in BUILTIN_ARMS.iter().zip(expected) {
        assert_eq!(arm.name, name);
        let read = read(arm.urdf).unwrap_or_else(|e| panic!("{name}: {e}"));
        assert_eq!(read.name, name);
        assert_eq!(read.links.len(), joints, "{name}");
        assert!((total_mass(&read) - mass).abs() < 1e-12, "{name}: {}", total_mass(&read));
        let motors: toml::Table = arm.motors.parse().unwrap_or_else(|e| panic!("{name} motors: {e}"));
        let motors = motors["motor"].as_array().unwrap();
        assert_eq!(motors.len(), joints, "{name}: one motor per joint");
        for motor in motors {
            let keys = ["resistance", "inductance", "torque_constant", "gear_ratio", "rotor_inertia", "viscous", "coulomb"];
            let table = motor.as_table().unwrap();
            assert_eq!(table.len(), keys.len(), "{name}: {table:?}");
            for key in keys {
                let value = table[key].as_float().or_else(|| table[key].as_integer().map(|i| i as f64)).unwrap();
                assert!(value >= 0.0 && value.is_finite(), "{name}: {key} = {value}");
            }
        }
    }
}

#[test]
fn the_paper_arm_is_the_papers() {
    let arm = read(BUILTIN_ARMS[0].urdf).unwrap();
    for (i, link) in arm.links.iter().enumerate() {
        assert_eq!(link.axis, [0.0, -1.0, 0.0], "a positive q lifts the link against gravity (−z)");
        assert_eq!(link.com, [1.0, 0.0, 0.0], "the point mass at the tip of a 1 m link");
        assert_eq!(link.mass, 1.0);
        assert_eq!(link.translation, [if i == 0 { 0.0 } else { 1.0 }, 0.0, 0.0]);
        assert_eq!(link.limits, None);
    }
}

#[test]
fn the_three_axis_puma_lumps_its_wrist_into_link_3() {
    let six = read(BUILTIN_ARMS[1].urdf).unwrap();
    let three = read(BUILTIN_ARMS[2].urdf).unwrap();
    assert_eq!(three.links[..2], six.links[..2]);
    let wrist: f64 = six.links[3..].iter().map(|l| l.mass).sum();
    assert!((three.links[2].mass - (six.links[2].mass + wrist)).abs() < 1e-12);
}

fn vendored(path: &str) -> String {
    let full = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(path);
    std::fs::read_to_string(&full).unwrap_or_else(|e| panic!("{}: {e}", full.display()))
}

#[test]
fn the_ur5_loads_with_six_joints_and_its_moving_mass() {
    let arm = read(&vendored("tests/data/ur5/ur5_robot.urdf")).unwrap();
    assert_eq!(arm.name, "ur5");
    let joints: Vec<&str> = arm.links.iter().map(|l| l.joint.as_str()).collect();
    assert_eq!(joints, ["shoulder_pan_joint", "shoulder_lift_joint", "elbow_joint", "wrist_1_joint", "wrist_2_joint", "wrist_3_joint"]);
    // Every link's mass but base_link's (4 kg, fixed to the world).
    assert!((total_mass(&arm) - (3.7 + 8.393 + 2.275 + 1.219 + 1.219 + 0.1879)).abs() < 1e-12, "{}", total_mass(&arm));
}

#[test]
fn the_panda_is_refused_for_its_fingers_and_loads_without_them() {
    let text = vendored("tests/data/panda/panda.urdf");
    let e = refusal(&text);
    assert!(matches!(&e, UrdfError::UnsupportedJoint { joint, kind, .. } if joint == "panda_finger_joint1" && kind == "prismatic"), "{e}");
    let welded = text.replace("type=\"prismatic\"", "type=\"fixed\"");
    let arm = read(&welded).unwrap();
    assert_eq!(arm.links.len(), MAX_JOINTS);
    let hand_and_fingers = 0.73 + 0.015 + 0.015;
    assert!((arm.links[6].mass - (0.735522 + hand_and_fingers)).abs() < 1e-12, "{}", arm.links[6].mass);
}

// The round trip.

/// A small deterministic generator (splitmix64), so the random chains are
/// the same on every run.
struct Chains(u64);

impl Chains {
    fn uniform(&mut self, low: f64, high: f64) -> f64 {
        let z = crate::numeric::splitmix64(&mut self.0);
        low + (high - low) * ((z >> 11) as f64 / (1u64 << 53) as f64)
    }

    fn v3(&mut self, low: f64, high: f64) -> V3<f64> {
        [self.uniform(low, high), self.uniform(low, high), self.uniform(low, high)]
    }

    /// A physical tensor: principal moments from three positive "second
    /// moments" (a ≥ 0 per axis, I_x = b + c …), turned by a random rotation.
    fn inertia(&mut self) -> M3<f64> {
        let [a, b, c] = self.v3(0.0, 0.5);
        let principal = [[b + c, 0.0, 0.0], [0.0, a + c, 0.0], [0.0, 0.0, a + b]];
        rotate_tensor(&rpy_to_matrix(self.v3(-3.0, 3.0)), &principal)
    }

    fn chain(&mut self, n: usize) -> Vec<LinkSpec> {
        (0..n)
            .map(|i| {
                let axis = self.v3(-1.0, 1.0);
                let length = rigid::norm(&axis);
                let limits = (i % 2 == 0).then(|| (self.uniform(-3.0, 0.0), self.uniform(0.0, 3.0)));
                LinkSpec {
                    joint: format!("joint <{i}> & \"co\""),
                    link: format!("link{i}"),
                    rotation: rpy_to_matrix(self.v3(-3.0, 3.0)),
                    translation: self.v3(-1.0, 1.0),
                    axis: axis.map(|x| x / length),
                    mass: self.uniform(0.1, 10.0),
                    com: self.v3(-0.5, 0.5),
                    inertia: self.inertia(),
                    limits,
                }
            })
            .collect()
    }
}

#[test]
fn to_urdf_round_trips() {
    let mut chains = Chains(2024);
    for n in 1..=MAX_JOINTS {
        let links = chains.chain(n);
        let text = to_urdf("random & <chain>", &links);
        let back = read(&text).unwrap_or_else(|e| panic!("{e}\n{text}"));
        assert_eq!(back.name, "random & <chain>");
        assert_eq!(back.links.len(), n);
        for (a, b) in links.iter().zip(&back.links) {
            assert_eq!((&a.joint, &a.link, a.mass, a.com, a.inertia, a.limits), (&b.joint, &b.link, b.mass, b.com, b.inertia, b.limits));
            assert_eq!(a.translation, b.translation);
            assert_close_m3(&a.rotation, &b.rotation, 1e-14);
            assert_close_v3(&a.axis, &b.axis, 1e-15);
        }
    }
}

#[test]
fn rpy_round_trips_through_gimbal_lock() {
    for rpy in [[0.1, 0.2, 0.3], [-3.0, 1.5, 2.0], [0.4, std::f64::consts::FRAC_PI_2, 0.0], [0.4, -std::f64::consts::FRAC_PI_2, 0.0]] {
        let r = rpy_to_matrix(rpy);
        assert_close_m3(&rpy_to_matrix(matrix_to_rpy(&r)), &r, 1e-15);
    }
}

fn assert_close_v3(a: &V3<f64>, b: &V3<f64>, tolerance: f64) {
    assert!((0..3).all(|i| (a[i] - b[i]).abs() <= tolerance), "{a:?} vs {b:?}");
}

fn assert_close_m3(a: &M3<f64>, b: &M3<f64>, tolerance: f64) {
    assert!((0..3).all(|i| (0..3).all(|j| (a[i][j] - b[i][j]).abs() <= tolerance)), "{a:?} vs {b:?}");
}
