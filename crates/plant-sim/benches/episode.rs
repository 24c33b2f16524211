//! One 1.6 s episode (800 control periods at 500 Hz, RK4 with 4 substeps) of the
//! 7-DoF WAM under the OFC law, on the default perturbed plant. `cargo bench -p plant-sim`.

use criterion::{criterion_group, criterion_main, Criterion};
use plant_sim::{run_episode, OfcController, Plant, PlantConfig};

fn bench(c: &mut Criterion) {
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../../configs/tasks/wam7_center.toml"
    );
    let task = ofc_costs::Task::from_toml_file(path).unwrap();
    let result = task.solve(&mut ());
    let cfg = PlantConfig {
        hold_before: 0.0,
        hold_after: 0.0,
        ..PlantConfig::default()
    };
    let mut plant = Plant::sample(&task.model, &cfg, 1);
    c.bench_function("episode_wam7_800_periods", |b| {
        b.iter(|| {
            let mut ctrl = OfcController {
                policy: &result.policy,
            };
            run_episode(
                &task.model,
                &mut plant,
                &mut ctrl,
                &task.q0,
                plant_sim::Phases {
                    hold_before: 0.0,
                    hold_after: 0.0,
                    ..cfg.phases(800)
                },
            )
            .final_error_mm(task.target_position)
        })
    });
}

criterion_group! {
    name = benches;
    config = Criterion::default().sample_size(20).warm_up_time(std::time::Duration::from_millis(500)).measurement_time(std::time::Duration::from_secs(3));
    targets = bench
}
criterion_main!(benches);
