//! The whole-window optimum at scale: wall time, iterations and fuel against the closed loops.
//! cargo run --release --example optimum_scale -- [truck|sedan] [CYCLE] [ROAD] [START END] [fuel|mpc]
//! DUMP=STEP[:FROM:TO] prints every STEP-th state of the result (FROM..TO: state indices); LOOPS=1 also runs the qp and sqp closed loops.
use eco_core::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, d: &str| args.get(i).cloned().unwrap_or_else(|| d.to_string());
    let veh = Vehicle::preset(&arg(1, "truck")).unwrap();
    let cycle_name = arg(2, "HWFET");
    let cycle = Cycle::standard(&cycle_name).unwrap();
    let road = Road::preset(&arg(3, "steep")).unwrap();
    let window = match (args.get(4), args.get(5)) {
        (Some(a), Some(b)) => Some((a.parse().unwrap(), b.parse().unwrap())),
        _ => Cycle::paper_window(&cycle_name),
    };
    let objective = OptimumObjective::parse(&arg(6, "fuel")).unwrap();
    let cfg = SimConfig { window, controller: settings::preset("sqp").unwrap(), ..Default::default() };
    let settings = OptimumSettings { objective, ..Default::default() };
    if std::env::var("LOOPS").is_ok() {
        for name in ["qp", "sqp"] {
            let mut c = cfg.clone();
            c.controller = settings::preset(name).unwrap();
            let mut pl = planner::by_name(name).unwrap();
            let res = simulate(&veh, &road, &cycle, &c, pl.as_mut()).unwrap();
            println!(
                "closed loop {name}: {:.3} ml, {:.4} L/100km over {:.1} m, violations {}",
                res.ego.travel.fuel_ml, res.ego.travel.l_per_100km, res.ego.travel.distance_m, res.ego.acc_violations
            );
        }
    }
    let r = optimum(&veh, &road, &cycle, &cfg, &settings).unwrap();
    if let Ok(step) = std::env::var("DUMP") {
        let t = &r.trajectory;
        let (step, from, to) = match step.split(':').map(|x| x.parse().unwrap()).collect::<Vec<usize>>()[..] {
            [s, a, b] => (s, a, b),
            [s] => (s, 0, t.time.len()),
            _ => (50, 0, t.time.len()),
        };
        for k in (from..to.min(t.time.len())).step_by(step.max(1)) {
            println!(
                "t {:.1} s {:.1} v {:.3} a {:.3} u {:.3} b {:.3} grade {:.4} rate {:.3} gap {:.2} vl {:.3}",
                t.time[k],
                t.s[k],
                t.v[k],
                t.a[k],
                t.u[k],
                t.b[k],
                t.grade[k],
                t.fuel_rate[k],
                t.headway_term[k],
                t.leader_v[k]
            );
        }
    }
    println!(
        "{} {cycle_name} {} {:?} N = {}: {} after {} iterations ({} QPs, {} IPM), KKT {:.2e}, violation {:.1e}; \
         SQP {:.2} s (warm start {:.2} s); fuel {:.3} ml (objective {:.4}), {:.4} L/100km over {:.1} m; warm start {:.3} ml; leader {:.4} L/100km",
        veh.name,
        road.name(),
        r.window,
        r.trajectory.time.len(),
        r.status.as_str(),
        r.iterations,
        r.qp_solves,
        r.qp_iterations,
        r.kkt_residual,
        r.max_violation,
        r.solve_s,
        r.warm_start_s,
        r.ego.travel.fuel_ml,
        r.objective_value,
        r.ego.travel.l_per_100km,
        r.ego.travel.distance_m,
        r.warm_start_fuel_ml,
        r.leader.travel.l_per_100km,
    );
}
