//! The policy reader on mutated copies of a policy written by `ofc solve`
//! (issue #15; the seed is `tests/fixtures/policies/wam4_center_k80.json`,
//! made by the script beside it): it never panics, a policy it accepts holds
//! only finite numbers in consistent shapes and runs, and a file in which a
//! number was made non-finite is refused.

#[path = "../../../tests/support/mutate.rs"]
mod mutate;

use mutate::{apply, mutation, no_panic, non_finite_numbers};
use ofc_policy::PolicyFile;
use proptest::prelude::*;

fn seed() -> &'static str {
    static SEED: std::sync::OnceLock<String> = std::sync::OnceLock::new();
    SEED.get_or_init(|| {
        std::fs::read_to_string(concat!(
            env!("CARGO_MANIFEST_DIR"),
            "/../../tests/fixtures/policies/wam4_center_k80.json"
        ))
        .unwrap()
    })
}

fn finite<'a>(what: &str, v: impl IntoIterator<Item = &'a f64>) -> Result<(), String> {
    match v.into_iter().find(|x| !x.is_finite()) {
        Some(x) => Err(format!("{what} holds {x}")),
        None => Ok(()),
    }
}

/// Every number finite, every shape consistent, and the law evaluates at
/// every knot to finite torques; the file written again reads back equal,
/// bit for bit.
fn runs(p: &PolicyFile) -> Result<(), String> {
    let n = p.meta.joint_names.len();
    finite("dt", [p.meta.dt].iter())?;
    let policy = p.policy();
    finite("x_nominal", policy.x_nominal())?;
    finite("u_nominal", policy.u_nominal())?;
    finite("feedback_gains", policy.feedback_gains())?;
    finite("target", p.meta.target_position.iter())?;
    if let Some(m) = &p.meta.planning_model {
        finite(
            "model",
            m.viscous.iter().chain(&m.coulomb).chain(&m.armature),
        )?;
        finite("gravity", m.gravity.iter())?;
    }
    let mut u = vec![0.0; n];
    for k in 0..p.horizon() {
        let x: Vec<f64> = policy.x(k).iter().map(|v| v + 1e-3).collect();
        policy.control(k, &x, &mut u);
        if u.iter().any(|v| v.is_nan()) {
            return Err(format!("u_{k} = {u:?}"));
        }
    }
    if p.q0().len() != n {
        return Err("q0".into());
    }
    let back = PolicyFile::from_json_str(&p.to_json(), "again").map_err(|e| e.to_string())?;
    let bits = |q: &PolicyFile| -> Vec<u64> {
        let l = q.policy();
        (l.x_nominal()
            .iter()
            .chain(l.u_nominal())
            .chain(l.feedback_gains()))
        .map(|v| v.to_bits())
        .collect()
    };
    if back != *p || bits(&back) != bits(p) {
        return Err("the file written again does not read back equal".into());
    }
    Ok(())
}

proptest! {
    #![proptest_config(ProptestConfig { cases: 200, ..ProptestConfig::default() })]

    #[test]
    fn mutated_policies_never_panic_and_accepted_ones_run(
        ms in proptest::collection::vec(mutation(), 1..4),
    ) {
        // The URDF inside is a JSON string: its numbers are the URDF test's.
        let text = apply(seed(), &ms, true, false);
        let parsed = no_panic(|| PolicyFile::from_json_str(&text, "p.json"));
        prop_assert!(parsed.is_ok(), "panicked: {:?} on {ms:?}", parsed.err());
        if let Ok(Ok(p)) = parsed {
            let ran = no_panic(|| runs(&p));
            prop_assert!(matches!(ran, Ok(Ok(()))), "{ran:?} after {ms:?}");
        }
    }

    #[test]
    fn a_non_finite_number_is_refused(ms in non_finite_numbers()) {
        let text = apply(seed(), &ms, true, false);
        let parsed = no_panic(|| PolicyFile::from_json_str(&text, "p.json"));
        prop_assert!(parsed.is_ok(), "panicked on {ms:?}");
        prop_assert!(parsed.unwrap().is_err(), "accepted {ms:?}");
    }
}

#[test]
fn the_seed_reads_and_runs() {
    runs(&PolicyFile::from_json_str(seed(), "seed").unwrap()).unwrap();
}
