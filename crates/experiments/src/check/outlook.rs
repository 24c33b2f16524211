//! The claims of the report's "Beyond reaching" sections (the paper's
//! outlook, Sec. V): via points, a hit, a throw and an obstacle.

use super::{finding, Finding, Report};

/// The claims of the "Beyond reaching" sections of the full report.
pub(super) fn claims(report: &Report) -> Vec<Finding> {
    let mut out = vec![];
    let h = |s: &str, k: &str| report.get(s, k).unwrap_or(f64::NAN);
    let mut claim =
        |what: &str, passed: bool, detail: String| out.push(finding(what, passed, detail));
    for t in ["wam7-t_center", "wam7-t_left", "wam7-t_right"] {
        let m = |k: &str| h("rest", &format!("{t}.mpc.heavy.{k}"));
        let fixed = h("rest", &format!("{t}.fixed-policy.heavy.error_at_t_mm"));
        let (at_t, speed_t) = (m("error_at_t_mm"), m("speed_at_t"));
        let (after, speed, violation) = (
            m("error_after_hold_mm"),
            m("speed_after_hold"),
            m("violation_in_hold"),
        );
        claim(
            &format!("MPC at rest, {t} on the heavy plant: the reach ends at most 0.2 rad/s per joint (mean of the trials) and nearer the target than the fixed policy"),
            speed_t <= 0.2 && at_t < fixed,
            format!("{speed_t} rad/s; {at_t} mm against {fixed} mm"),
        );
        claim(
            &format!("MPC at rest, {t}: after a 2 s receding hold the tool is within 1 mm, every joint at most 0.05 rad/s, inside the limits"),
            after <= 1.0 && speed <= 0.05 && violation <= 0.0,
            format!("{after} mm, {speed} rad/s, violation {violation} rad"),
        );
    }
    for arm in ["wam7", "wam4", "panda"] {
        let row = format!("{arm}, three via points");
        let plan: Vec<f64> = (0..3)
            .map(|i| h("via", &format!("{row}.via{i}.plan_mm")))
            .collect();
        let plant: Vec<f64> = (0..3)
            .map(|i| h("via", &format!("{row}.via{i}.plant_mm")))
            .collect();
        claim(
            &format!("Beyond reaching: the {arm} plan passes its three via points within 10 mm, and so does the plant within 15 mm"),
            plan.iter().all(|e| *e < 10.0) && plant.iter().all(|e| *e < 15.0),
            format!("plan {plan:?} mm, plant {plant:?} mm"),
        );
    }
    for arm in ["wam7", "wam4"] {
        let row = format!("{arm}, 1.5 m/s along +x");
        let (v, e) = (
            h("hit", &format!("{row}.velocity_error_m_s")),
            h("hit", &format!("{row}.error_mm")),
        );
        claim(
            &format!("Beyond reaching: the {arm} plant hits within 0.1 m/s and 15 mm"),
            v < 0.1 && e < 15.0,
            format!("{v} m/s, {e} mm"),
        );
    }
    for arm in ["wam7", "wam4"] {
        let row = format!("{arm}, 1.5 m in front");
        let (plan, plant) = (
            h("throw", &format!("{row}.plan.landing_error_mm")),
            h("throw", &format!("{row}.landing_error_mm")),
        );
        claim(
            &format!("Beyond reaching: the {arm} throw lands within 30 mm of its point, planned and on the plant (mean of the trials)"),
            plan < 30.0 && plant < 30.0,
            format!("plan {plan} mm, plant {plant} mm"),
        );
    }
    // The Panda's plain reach only grazes its sphere (docs/ofc-costs.md,
    // "Obstacles"): its claim is the margin, not the plain plan's depth.
    for (arm, row, through) in [
        ("wam7", "wam7, centre reach around a sphere", true),
        ("wam4", "wam4, centre reach around a sphere", true),
        ("panda", "panda, reach around a sphere", false),
    ] {
        let (plain, plan, worst) = (
            h("obstacle", &format!("{row}.plain.clearance_mm")),
            h("obstacle", &format!("{row}.plan.clearance_mm")),
            h("obstacle", &format!("{row}.clearance_worst_mm")),
        );
        let goes_through = if through {
            "the reach planned without the sphere goes through it; with it "
        } else {
            ""
        };
        claim(
            &format!("Beyond reaching: on the {arm} {goes_through}the plan keeps its 20 mm margin from the sphere and every plant trial stays clear"),
            (!through || plain < 0.0) && plan > 19.9 && worst > 0.0,
            format!("without {plain} mm, plan {plan} mm, worst trial {worst} mm"),
        );
    }
    // Under MPC (re-planned on the plant, timing-dependent: loose bounds).
    // The throw's release is re-planned on the coarse grid, as a correction
    // of the fine plan (`[mpc] coarse_correction`): the WAM7's lands within
    // 1 cm, the WAM4's 1.4 cm off (docs/ofc-costs.md, "Beyond reaching under
    // MPC"); the claim is the issue's 3 cm, on the WAM7.
    let mpc = [
        ("via", "wam7, three via points"),
        ("hit", "wam7, 1.5 m/s along +x"),
        ("obstacle", "wam7, centre reach around a sphere"),
        ("throw", "wam7, 1.5 m in front"),
    ];
    for (section, row) in mpc {
        let key = |k: &str| format!("{row}.mpc.{k}");
        let (what, passed, detail) = match section {
            "via" => {
                let e: Vec<f64> = (0..3)
                    .map(|i| h(section, &key(&format!("via{i}_mm"))))
                    .collect();
                (
                    "passes its via points within 15 mm",
                    e.iter().all(|e| *e < 15.0),
                    format!("{e:?} mm"),
                )
            }
            "throw" => {
                let l = h(section, &key("landing_error_mm"));
                ("lands within 3 cm", l < 30.0, format!("{l} mm"))
            }
            "hit" => {
                let v = h(section, &key("hit_velocity_error_m_s"));
                ("hits within 0.1 m/s", v < 0.1, format!("{v} m/s"))
            }
            _ => {
                let c = h(section, &key("clearance_worst_mm"));
                (
                    "stays clear of the sphere on every trial",
                    c > 0.0,
                    format!("worst trial {c} mm"),
                )
            }
        };
        claim(
            &format!("Beyond reaching under MPC: the wam7 {what}"),
            passed,
            detail,
        );
    }
    out.push(braking_hit(report));
    out
}

/// The hit with a planned braking phase: the hit criteria (speed
/// 5 %, direction 3°, 5 mm), and after it the arm inside its angle limits and
/// within 0.1 rad/s of the 3 rad/s velocity cap the plan keeps (the plant's
/// fixed feedback law does not enforce the cap; the WAM's own limits are
/// 2.4–38 rad/s).
fn braking_hit(report: &Report) -> Finding {
    let row = "wam7, 1.5 m/s along +x, then braking to rest by 2.0 s";
    let k = |key: &str| {
        report
            .get("hit", &format!("{row}.{key}"))
            .unwrap_or(f64::NAN)
    };
    let (speed, angle, e) = (k("speed_error_m_s"), k("angle_rad"), k("error_mm"));
    let (qa, qv) = (
        k("after_hit_position_excursion_rad"),
        k("after_hit_velocity_excursion_rad_s"),
    );
    finding(
        "Beyond reaching: the wam7 plant hits on the way within 5 % of the speed, 3° and 5 mm, then brakes to rest inside its angle limits and within 0.1 rad/s of its velocity limits",
        speed.abs() < 0.05 * 1.5 && angle < 3f64.to_radians() && e < 5.0 && qa <= 0.0 && qv < 0.1,
        format!("speed {speed:+} m/s, {angle} rad, {e} mm; after the hit {qa} rad / {qv} rad/s"),
    )
}
