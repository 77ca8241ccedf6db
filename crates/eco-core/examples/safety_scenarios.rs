//! The safety scenario library (`eco_core::scenarios`) driven by one planner and
//! preset, one line of metrics each:
//! cargo run --release -p eco-core --example safety_scenarios -- PLANNER PRESET VEHICLE HORIZON
//! e.g. `-- qp paper-qp truck 5` against `-- qp qp truck 5` (RESULTS.md).
use eco_core::scenarios::safety_scenarios;
use eco_core::settings::preset;
use eco_core::*;

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let (planner, preset_name) = (arg(1, "sqp"), arg(2, "sqp"));
    let vehicle = Vehicle::preset(&arg(3, "truck")).unwrap();
    let horizon: f64 = arg(4, "5").parse().unwrap();
    for sc in safety_scenarios() {
        let cfg =
            SimConfig { horizon, d_init: sc.d_init, controller: preset(&preset_name).unwrap(), ..Default::default() };
        let mut p = planner::by_name(&planner).unwrap();
        let run = simulate(&vehicle, &Road::flat(), &sc.cycle, &cfg, p.as_mut()).unwrap();
        let e = &run.ego;
        let name = sc.name;
        println!(
            "{planner} {preset_name} {} H={horizon}, {name}: emergency {} steps / {} episodes, min gap {:.2} m, \
             max jerk {:.2} m/s^3, max decel {:.2} m/s^2, below d_min {}, failures {}",
            vehicle.name,
            e.emergency_steps,
            e.emergency_episodes,
            e.min_gap_m,
            e.max_jerk_m_s3,
            e.max_decel_m_s2,
            e.acc_violations_below,
            e.planner_failures
        );
        for failure in sc.failures(&run) {
            println!("    fails: {failure}");
        }
    }
}
