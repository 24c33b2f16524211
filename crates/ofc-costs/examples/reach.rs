//! Solves a task file and prints the iteration table and the result:
//! `cargo run --release -p ofc-costs --example reach -- configs/tasks/wam4_center.toml [w_pb]`
use ofc_costs::Task;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let path = args.get(1).expect("usage: reach TASK.toml [w_pb] [quiet]");
    let mut task = Task::from_toml_file(path).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    if let Some(w) = args.get(2) {
        task.config.weights.w_pb = w.parse().expect("w_pb");
    }
    let quiet = args.get(3).is_some();
    let t = std::time::Instant::now();
    let r = if quiet {
        task.solve(&mut ())
    } else {
        task.solve(&mut ilqg::TablePrinter::stderr())
    };
    println!(
        "{path}: {:?} after {} iterations in {:.1} ms; error {:.3} mm; max violation q {:.4} rad, qd {:.4} rad/s; cost {:.6} ({:?})",
        r.solution.status,
        r.solution.iterations,
        1e3 * t.elapsed().as_secs_f64(),
        r.error_mm,
        r.max_position_violation,
        r.max_velocity_violation,
        r.cost.total,
        r.cost
    );
}
