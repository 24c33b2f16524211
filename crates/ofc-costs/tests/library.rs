//! The initialisation library finds the nearest stored task and its warm start
//! saves iterations on a target that is not in it.

use ofc_costs::{InitLibrary, Task};

fn task(target: [f64; 3]) -> Task {
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tasks");
    let text = std::fs::read_to_string(dir.join("wam4_center.toml"))
        .unwrap()
        .replace("steps = 800", "steps = 160")
        .replace(
            "position = [0.55, 0.0, 0.25]",
            &format!("position = [{}, {}, {}]", target[0], target[1], target[2]),
        );
    Task::from_toml_str(&text, &dir).unwrap()
}

#[test]
fn nearest_neighbour_warm_start_saves_iterations() {
    let mut lib = InitLibrary::default();
    for t in [[0.55, 0.3, 0.25], [0.55, 0.0, 0.25], [0.55, -0.3, 0.25]] {
        let task = task(t);
        let r = task.solve(&mut ());
        assert!(r.converged());
        lib.insert_result(&task, &r).unwrap();
    }
    let query = task([0.53, 0.05, 0.27]);
    let (entry, d) = lib.nearest(&query).unwrap();
    assert_eq!(
        &entry.key[4..],
        &[0.55, 0.0, 0.25],
        "the centre target is nearest"
    );
    assert!((d - (0.02f64.powi(2) * 2.0 + 0.05f64.powi(2)).sqrt()).abs() < 1e-12);
    let cold = query.solve(&mut ());
    let warm = query
        .solve_from(&lib.warm_start(&query).unwrap(), &mut ())
        .unwrap();
    assert!(cold.converged() && warm.converged());
    assert!((warm.cost.total - cold.cost.total).abs() < 1e-3 * cold.cost.total);
    assert!(
        warm.solution.iterations < cold.solution.iterations,
        "warm {} vs cold {}",
        warm.solution.iterations,
        cold.solution.iterations
    );
    // A task of another size finds nothing.
    let other = Task::from_toml_str(
        &std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs/tasks/wam7_center.toml"),
        )
        .unwrap(),
        &std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tasks"),
    )
    .unwrap();
    assert!(lib.nearest(&other).is_none());
}

#[test]
fn screening_passes_over_a_nearer_entry_that_costs_more() {
    let mut lib = InitLibrary::default();
    let solved = task([0.55, 0.0, 0.25]);
    let r = solved.solve(&mut ());
    lib.insert_result(&solved, &r).unwrap();
    // A nearer entry whose controls are poor (zero torque: the arm falls).
    let near = task([0.53, 0.05, 0.27]);
    lib.insert(&near, &vec![0.0; r.solution.u_nominal().len()])
        .unwrap();
    let query = task([0.535, 0.045, 0.265]);
    let (nearest, _) = lib.nearest(&query).unwrap();
    assert_eq!(&nearest.key[4..], &[0.53, 0.05, 0.27]);
    assert!(lib.warm_start(&query).unwrap().iter().all(|&u| u == 0.0));
    let two = lib.k_nearest(&query, 5);
    assert_eq!(two.len(), 2, "only two entries stored");
    assert!(two[0].1 <= two[1].1, "nearest first");
    let screened = lib.screened_warm_start(&query, 2).unwrap();
    assert_eq!(screened, r.solution.u_nominal(), "the solved entry wins");
    // With one candidate, screening is the nearest entry.
    assert!(lib
        .screened_warm_start(&query, 1)
        .unwrap()
        .iter()
        .all(|&u| u == 0.0));
}

/// A library of two entries of the 4-DoF task at K = 160 (controls not
/// solved: the format does not care what they are).
fn two_entry_library() -> (InitLibrary, Task) {
    let a = task([0.55, 0.0, 0.25]);
    let b = task([0.5, 0.1, 0.3]);
    let mut lib = InitLibrary::for_task(&a);
    let u: Vec<f64> = (0..a.steps * a.nq()).map(|i| (i as f64).sin()).collect();
    lib.insert_solved(&a, &u, 1.25, 80).unwrap();
    lib.insert_solved(&b, &a.gravity_compensation().repeat(a.steps), 2.5, 91)
        .unwrap();
    (lib, a)
}

#[test]
fn the_file_round_trips_bit_for_bit() {
    let (lib, _) = two_entry_library();
    let bytes = lib.to_bytes().unwrap();
    let back = InitLibrary::from_bytes(&bytes, "lib").unwrap();
    assert_eq!(back, lib);
    assert_eq!(back.to_bytes().unwrap(), bytes);
    // The size: a header, then (n + 5 + K n) f64 per entry, then 8 bytes.
    let record = 8 * (4 + 5 + 160 * 4);
    assert!(bytes.len() > 2 * record + 16 + 8);
    assert!(
        bytes.len() < 2 * record + 16 + 8 + 2048,
        "{} bytes",
        bytes.len()
    );
}

#[test]
fn a_damaged_or_foreign_file_is_refused_with_its_reason() {
    let (lib, a) = two_entry_library();
    let bytes = lib.to_bytes().unwrap();
    let msg = |b: &[u8]| {
        InitLibrary::from_bytes(b, "lib.ofclib")
            .unwrap_err()
            .to_string()
    };
    assert!(msg(&bytes[..bytes.len() - 1]).contains("checksum"));
    assert!(msg(&bytes[..100]).contains("checksum"));
    assert!(msg(b"{\"format\": \"ofc-policy/2\"}").contains("not an ofc-library/1 file"));
    let mut flipped = bytes.clone();
    flipped[bytes.len() / 2] ^= 1;
    assert!(msg(&flipped).contains("checksum"));
    // Another horizon, another arm: refused, naming the difference.
    let text = |name: &str| {
        std::fs::read_to_string(
            std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../../configs/tasks")
                .join(name),
        )
        .unwrap()
    };
    let dir = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join("../../configs/tasks");
    let k400 = a.variant(|c| c.horizon.steps = 400).unwrap();
    let e = lib.check_fits(&k400, "lib.ofclib").unwrap_err().to_string();
    assert!(e.contains("K = 160 in the library, 400 in the task"), "{e}");
    let wam7 = Task::from_toml_str(&text("wam7_center.toml"), &dir).unwrap();
    let e = lib.check_fits(&wam7, "lib.ofclib").unwrap_err().to_string();
    assert!(
        e.contains("another URDF") && e.contains("other joints"),
        "{e}"
    );
    let t2 = a.variant(|c| c.horizon.duration = 2.0).unwrap();
    let e = lib.check_fits(&t2, "lib.ofclib").unwrap_err().to_string();
    assert!(
        e.contains("another time step: dt = 0.01 s in the library"),
        "{e}"
    );
    // Other weights fit, and are reported.
    assert!(!lib.check_fits(&a, "lib").unwrap());
    let heavier = a.variant(|c| c.weights.w_p *= 2.0).unwrap();
    assert!(lib.check_fits(&heavier, "lib").unwrap());
    // A merge of libraries of different arms is refused; of the same, kept.
    let mut other = InitLibrary::for_task(&k400);
    let u = vec![0.0; 400 * 4];
    other.insert_solved(&k400, &u, 1.0, 1).unwrap();
    assert!(lib.clone().merge(other).is_err());
    let mut merged = lib.clone();
    merged.merge(lib.clone()).unwrap();
    assert_eq!(merged.entries.len(), 4);
    // An insert of another arm's plan is refused too.
    let mut l = lib.clone();
    assert!(l.insert_solved(&k400, &u, 1.0, 1).is_err());
}

proptest::proptest! {
    #![proptest_config(proptest::prelude::ProptestConfig::with_cases(64))]

    /// Arbitrary bytes never make the reader panic.
    #[test]
    fn the_reader_never_panics(bytes in proptest::collection::vec(proptest::prelude::any::<u8>(), 0..400)) {
        let _ = InitLibrary::from_bytes(&bytes, "fuzz");
        let mut with_magic = b"OFC-LIB\n\x01\0\0\0".to_vec();
        with_magic.extend_from_slice(&bytes);
        let _ = InitLibrary::from_bytes(&with_magic, "fuzz");
    }

    /// A valid file with any one byte changed, or cut anywhere, is refused,
    /// never read as another library.
    #[test]
    fn any_damage_is_refused(at in 0usize..100_000, bit in 0u8..8, cut in proptest::prelude::any::<bool>()) {
        let bytes = FILE.with(|b| b.clone());
        let at = at % bytes.len();
        let damaged = if cut {
            bytes[..at].to_vec()
        } else {
            let mut d = bytes.clone();
            d[at] ^= 1 << bit;
            d
        };
        proptest::prop_assert!(InitLibrary::from_bytes(&damaged, "damaged").is_err());
    }
}

thread_local! {
    static FILE: Vec<u8> = two_entry_library().0.to_bytes().unwrap();
}
