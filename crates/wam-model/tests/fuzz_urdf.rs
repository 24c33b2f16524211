//! The URDF loader on mutated copies of the shipped robots (issue #15): it
//! never panics, a model it accepts holds only finite numbers (±∞ only where
//! it means "no limit"), and a file in which a number the model reads was
//! made non-finite is refused.

#[path = "../../../tests/support/mutate.rs"]
mod mutate;

use mutate::{apply, mutation, no_panic, non_finite_numbers};
use proptest::prelude::*;
use wam_model::Model;

const ROOT: &str = concat!(env!("CARGO_MANIFEST_DIR"), "/../..");

/// `xml` without its comments and its declaration, whose numbers (a version,
/// "4-DoF") are not the robot's.
fn without_comments(xml: &str) -> String {
    let mut out = String::new();
    let mut rest = xml;
    while let Some(i) = rest.find("<!--").or_else(|| rest.find("<?")) {
        let i = [rest.find("<!--"), rest.find("<?")]
            .into_iter()
            .flatten()
            .min()
            .unwrap_or(i);
        out.push_str(&rest[..i]);
        let close = if rest[i..].starts_with("<!--") {
            "-->"
        } else {
            "?>"
        };
        match rest[i..].find(close) {
            Some(j) => rest = &rest[i + j + close.len()..],
            None => {
                rest = "";
            }
        }
    }
    out.push_str(rest);
    out
}

/// (text, tip link, whether every number in the file is read by the loader).
fn seeds() -> Vec<(String, &'static str, bool)> {
    let read = |p: &str| without_comments(&std::fs::read_to_string(format!("{ROOT}/{p}")).unwrap());
    vec![
        (read("configs/wam4.urdf"), "tool", true),
        (read("configs/wam7.urdf"), "tool", true),
        // Visual and collision geometry, which the dynamics do not read.
        (read("tests/fixtures/robots/xarm7.urdf"), "link_eef", false),
    ]
}

/// Every number the model holds is finite, except the limits a file may
/// leave open (continuous joints, zero velocity or effort), which are ±∞,
/// never NaN.
fn all_finite(m: &Model) -> Result<(), String> {
    let finite = |what: &str, v: &[f64]| match v.iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{what} holds {x}")),
        None => Ok(()),
    };
    for j in &m.joints {
        finite(&j.name, &j.placement.pos)?;
        finite(&j.name, j.placement.rot.as_flattened())?;
        finite(&j.name, &j.axis)?;
        finite(&j.name, &[j.inertia.mass])?;
        finite(&j.name, &j.inertia.h)?;
        finite(&j.name, j.inertia.i_o.as_flattened())?;
    }
    finite("tool", &m.tool.pos)?;
    finite("tool", m.tool.rot.as_flattened())?;
    finite("gravity", &m.gravity)?;
    finite("armature", &m.armature)?;
    finite("viscous", &m.friction.viscous)?;
    finite("coulomb", &m.friction.coulomb)?;
    finite("steepness", &[m.friction.steepness])?;
    for (what, v) in [
        ("q_min", &m.q_min),
        ("q_max", &m.q_max),
        ("qd_max", &m.qd_max),
        ("tau_max", &m.tau_max),
    ] {
        if v.iter().any(|x| x.is_nan()) {
            return Err(format!("{what} holds NaN"));
        }
    }
    Ok(())
}

fn seed() -> impl Strategy<Value = usize> {
    0..seeds().len()
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 300, ..ProptestConfig::default() })]

    #[test]
    fn mutated_urdfs_never_panic_and_load_only_finite_models(
        s in seed(),
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        let (text, tip, _) = &seeds()[s];
        let xml = apply(text, &ms, false, false);
        let loaded = no_panic(|| Model::from_urdf_str(&xml, None, tip));
        prop_assert!(loaded.is_ok(), "panicked: {:?} on {ms:?}", loaded.err());
        if let Ok(Ok(m)) = loaded {
            prop_assert!(all_finite(&m).is_ok(), "{:?} after {ms:?}", all_finite(&m));
        }
    }

    #[test]
    fn a_non_finite_number_the_model_reads_is_refused(
        s in 0..2usize,
        ms in non_finite_numbers(),
    ) {
        let (text, tip, every_number_read) = &seeds()[s];
        prop_assume!(*every_number_read);
        // Attribute values are quoted: numbers are looked for inside strings.
        let xml = apply(text, &ms, false, false);
        let loaded = no_panic(|| Model::from_urdf_str(&xml, None, tip));
        prop_assert!(loaded.is_ok(), "panicked on {ms:?}");
        prop_assert!(loaded.unwrap().is_err(), "accepted {ms:?}");
    }
}

#[test]
fn the_seeds_load_unmutated() {
    for (text, tip, _) in seeds() {
        let m = Model::from_urdf_str(&text, None, tip).unwrap();
        all_finite(&m).unwrap();
    }
}
