//! The three runs data/README.md gives per-run figures of the authors' NLP for (H = 5 s, the
//! NLP's settings): the SQP and the QP on each, with the fuel and the solve-time statistics.
//! cargo run --release --example paper_runs
use eco_core::*;

fn main() {
    // (vehicle, cycle, road, the authors' NLP L/100km, their QP L/100km)
    let runs = [
        ("truck", "HWFET", "steep", 17.43, 17.75),
        ("truck", "NYCTRUCK", "steep", 29.52, 29.96),
        ("sedan", "HWFET", "rolling", 5.14, 5.32),
    ];
    for (vehicle, cycle, road, nlp, qp_ref) in runs {
        let v = Vehicle::preset(vehicle).unwrap();
        let r = Road::preset(road).unwrap();
        let c = Cycle::standard(cycle).unwrap();
        for planner in ["sqp", "qp"] {
            let preset = settings::default_preset(planner, true);
            let cfg = SimConfig {
                window: Cycle::paper_window(cycle),
                controller: settings::preset(preset).unwrap(),
                ..Default::default()
            };
            let mut p = planner::by_name(planner).unwrap();
            let res = simulate(&v, &r, &c, &cfg, p.as_mut()).unwrap();
            let m = &res.ego;
            println!(
                "{vehicle} {cycle} {road} {planner}: {:.4} L/100km (authors' NLP {nlp}, QP {qp_ref}; leader {:.4}); \
                 violations {}, failures {}, softened {}, iteration limit {}, emergency {}, iterations/step {:.3} (QPs {:.3}), KKT max {:.1e}, \
                 solve p50 {:.3} p95 {:.3} p99 {:.3} max {:.3} ms",
                m.travel.l_per_100km,
                res.leader.travel.l_per_100km,
                m.acc_violations,
                m.planner_failures,
                m.softened_plans,
                m.iteration_limit_plans,
                m.emergency_steps,
                m.iterations_mean,
                m.qp_solves_mean,
                m.kkt_residual_max,
                m.solve_ms.p50,
                m.solve_ms.p95,
                m.solve_ms.p99,
                m.solve_ms.max
            );
        }
    }
}
