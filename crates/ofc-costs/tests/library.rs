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
        lib.insert(&task, r.solution.u_nominal());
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
    lib.insert(&solved, r.solution.u_nominal());
    // A nearer entry whose controls are poor (zero torque: the arm falls).
    let near = task([0.53, 0.05, 0.27]);
    lib.insert(&near, &vec![0.0; r.solution.u_nominal().len()]);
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
