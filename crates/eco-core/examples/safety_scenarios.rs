//! The leaders of the safety scenario library (`tests/safety.rs`) driven by one planner and
//! preset, one line of metrics each:
//! cargo run --release -p eco-core --example safety_scenarios -- PLANNER PRESET VEHICLE HORIZON
//! e.g. `-- qp paper-qp truck 5` against `-- qp qp truck 5` (RESULTS.md).
use eco_core::settings::preset;
use eco_core::*;

/// A leader of constant-acceleration segments (duration s, acceleration m/s^2), 0.1 s apart.
fn leader(name: &str, v0: f64, segments: &[(f64, f64)]) -> Cycle {
    let (mut time, mut speed) = (vec![0.0], vec![v0]);
    for &(duration, a) in segments {
        for _ in 0..(duration / 0.1).round() as usize {
            speed.push((speed[speed.len() - 1] + a * 0.1).max(0.0));
            time.push(time[time.len() - 1] + 0.1);
        }
    }
    Cycle::new(name, time, speed).unwrap()
}

fn main() {
    let args: Vec<String> = std::env::args().collect();
    let arg = |i: usize, default: &str| args.get(i).cloned().unwrap_or_else(|| default.to_string());
    let (planner, preset_name) = (arg(1, "sqp"), arg(2, "sqp"));
    let vehicle = Vehicle::preset(&arg(3, "truck")).unwrap();
    let horizon: f64 = arg(4, "5").parse().unwrap();
    let scenarios = [
        (
            "above v_max, then a stop at 1.5 m/s^2",
            leader("a", 25.0, &[(8.0, 1.0), (60.0, 0.0), (22.0, -1.5), (10.0, 0.0)]),
            60.0,
        ),
        ("braking at 3 m/s^2 from 30 m/s", leader("b", 30.0, &[(20.0, 0.0), (10.0, -3.0), (10.0, 0.0)]), 60.0),
        ("cut-in leaving 15 m", leader("c", 20.0, &[(40.0, 0.0)]), 15.0),
        (
            "stop-and-go at 2 m/s^2",
            leader(
                "d",
                0.0,
                &[(7.5, 2.0), (8.0, 0.0), (7.5, -2.0), (5.0, 0.0), (6.0, 2.0), (6.0, 0.0), (6.0, -2.0), (6.0, 0.0)],
            ),
            15.0,
        ),
        ("a stop at 8.5 m/s^2", leader("e", 20.0, &[(15.0, 0.0), (2.4, -8.5), (12.0, 0.0)]), 50.0),
    ];
    for (name, cycle, d_init) in scenarios {
        let cfg = SimConfig { horizon, d_init, controller: preset(&preset_name).unwrap(), ..Default::default() };
        let mut p = planner::by_name(&planner).unwrap();
        let e = simulate(&vehicle, &Road::flat(), &cycle, &cfg, p.as_mut()).unwrap().ego;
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
    }
}
