//! Model-predictive OFC driving a control loop of your own, with the
//! re-planner on a thread of its own beside it (docs/ofc-costs.md, "The MPC
//! controller"):
//! `cargo run --release -p ofc-costs --example mpc_loop -- configs/tasks/wam4_center.toml`
//!
//! The loop runs at the task's control period: it measures the state, hands
//! it to the re-planner, and commands u = clamp(ū + L(x − x̄)) of the newest
//! plan due ([`ofc_costs::PlanSwitch`]), never waiting for a re-plan. The
//! re-planner ([`ofc_costs::ReachMpc`]) solves from the newest measurement
//! into a buffer of its own and hands the plan over, applied from the tick
//! after it is ready. Here the "robot" is the planning model with a heavier
//! load on its torques (85 % of the command arrives); on a robot it is the
//! drivers' I/O.
use std::sync::atomic::{AtomicUsize, Ordering};
use std::sync::{mpsc, Arc, Mutex};
use std::time::{Duration, Instant};

use ilqg::Step;
use ofc_costs::{MpcController, Task};

fn main() {
    let path = std::env::args()
        .nth(1)
        .unwrap_or_else(|| "configs/tasks/wam4_center.toml".into());
    let task = Task::from_toml_file(&path).unwrap_or_else(|e| {
        eprintln!("error: {e}");
        std::process::exit(1)
    });
    let offline = task.solve(&mut ()).policy;
    let controller = MpcController::new(&task, &offline, task.config.mpc.clone(), 0)
        .unwrap_or_else(|e| {
            eprintln!("error: {e}");
            std::process::exit(1)
        });
    // The re-planner to its own thread; the plans stay with the loop.
    let (mut planner, switch) = controller.into_parts();
    let switch = Arc::new(Mutex::new(switch));
    let loop_tick = Arc::new(AtomicUsize::new(0));
    let (measured, inbox) = mpsc::channel::<(usize, Vec<f64>)>();
    let worker = {
        let (switch, loop_tick) = (Arc::clone(&switch), Arc::clone(&loop_tick));
        let mut spare = offline.clone();
        std::thread::spawn(move || {
            let (mut replans, mut worst) = (0, 0.0f64);
            while let Ok(mut m) = inbox.recv() {
                // Only the newest measurement matters.
                while let Ok(newer) = inbox.try_recv() {
                    m = newer;
                }
                let start = Instant::now();
                if planner.replan(m.0, &m.1, &mut spare) {
                    worst = worst.max(start.elapsed().as_secs_f64());
                    replans += 1;
                    let mut s = switch.lock().expect("the loop does not panic");
                    s.next_mut().copy_from(&spare);
                    let from = m.0.max(loop_tick.load(Ordering::Acquire)) + 1;
                    s.publish(from);
                }
            }
            (replans, worst)
        })
    };

    let dynamics = task.dynamics();
    let mut ws = dynamics.workspace();
    let n = task.nq();
    let (mut x, mut next, mut u) = (task.x0(), vec![0.0; 2 * n], vec![0.0; n]);
    let period = Duration::from_secs_f64(task.dt);
    let t0 = Instant::now();
    for k in 0..task.steps {
        loop_tick.store(k, Ordering::Release);
        measured.send((k, x.clone())).expect("the re-planner runs");
        switch
            .lock()
            .expect("the re-planner does not panic")
            .control(k, &x, &mut u);
        // The "robot": 85 % of the commanded torque arrives.
        u.iter_mut().for_each(|v| *v *= 0.85);
        dynamics.step(&mut ws, k, &x, &u, &mut next);
        std::mem::swap(&mut x, &mut next);
        // Hold the control period.
        let due = period * (k as u32 + 1);
        if let Some(wait) = due.checked_sub(t0.elapsed()) {
            std::thread::sleep(wait);
        }
    }
    drop(measured);
    let (replans, worst) = worker.join().expect("the re-planner does not panic");
    let mut data = wam_model::Data::new(&task.model);
    let mut error_mm = |x: &[f64]| {
        wam_model::forward_kinematics(&task.model, &mut data, &x[..n]);
        1e3 * wam_model::spatial::distance(data.tool_position(), task.target_position)
    };
    let error = error_mm(&x);
    // The plan planned once, on the same robot.
    let mut x = task.x0();
    for k in 0..task.steps {
        offline.control(k, &x, &mut u);
        u.iter_mut().for_each(|v| *v *= 0.85);
        dynamics.step(&mut ws, k, &x, &u, &mut next);
        std::mem::swap(&mut x, &mut next);
    }
    println!(
        "{path}: {replans} re-plans beside the loop (slowest {:.2} ms), {} plans applied; final error {error:.1} mm (the plan without re-planning: {:.1} mm)",
        1e3 * worst,
        switch.lock().expect("done").switched(),
        error_mm(&x)
    );
}
