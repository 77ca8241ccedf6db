//! Scoring closed-loop runs: the polynomial scorer is the simulator's own accounting (ego and
//! leader), and the engine map scores the same runs from the same traces.

use eco_core::score::{scorer, EngineMapSettings, Trace};
use eco_core::*;

fn qp_run(vehicle: &Vehicle, cycle: &Cycle, road: &Road, window: (f64, f64)) -> SimResult {
    let cfg = SimConfig { controller: settings::preset("qp").unwrap(), window: Some(window), ..Default::default() };
    let mut planner = QpPlanner::new(QpSettings::default()).unwrap();
    simulate(vehicle, road, cycle, &cfg, &mut planner).unwrap()
}

fn close(a: f64, b: f64) -> bool {
    (a - b).abs() <= 1e-9 * b.abs().max(1.0)
}

/// Stop-and-go on a steep road, for both vehicles: the polynomial scorer gives the run's
/// fuel, L/100km and the leader's to rounding, step by step too.
#[test]
fn the_polynomial_scorer_is_the_simulators_accounting() {
    let (cycle, road) = (Cycle::standard("NYCC").unwrap(), Road::preset("steep").unwrap());
    for vehicle in [Vehicle::truck(), Vehicle::sedan()] {
        let run = qp_run(&vehicle, &cycle, &road, (70.0, 190.0));
        let poly = scorer("polynomial", &vehicle, &EngineMapSettings::default()).unwrap();
        let ego = poly.score(&Trace::ego(&run).unwrap()).unwrap();
        assert_eq!(ego.rate_ml_s, run.trajectory.fuel_rate);
        assert!(close(ego.fuel_ml, run.ego.travel.fuel_ml) && close(ego.l_per_100km, run.ego.travel.l_per_100km));
        let leader = poly.score(&Trace::leader_of(&run, &cycle, &road).unwrap()).unwrap();
        assert!(
            close(leader.fuel_ml, run.leader.travel.fuel_ml),
            "{} vs {}",
            leader.fuel_ml,
            run.leader.travel.fuel_ml
        );
        assert!(close(leader.l_per_100km, run.leader.travel.l_per_100km));
        assert!(leader.modes.idle > 0, "{}: the leader stops on NYCC", vehicle.name);
    }
}

/// On the same truck run the engine map charges the stops at the idle rate and cuts the
/// fuel on overrun, so it sees less fuel wherever the run stands or coasts.
#[test]
fn the_engine_map_scores_a_run() {
    let truck = Vehicle::truck();
    let (cycle, road) = (Cycle::standard("NYCC").unwrap(), Road::preset("flat").unwrap());
    let run = qp_run(&truck, &cycle, &road, (70.0, 190.0));
    let trace = Trace::ego(&run).unwrap();
    let map = scorer("engine-map", &truck, &EngineMapSettings::default()).unwrap().score(&trace).unwrap();
    let poly = scorer("polynomial", &truck, &EngineMapSettings::default()).unwrap().score(&trace).unwrap();
    assert_eq!(map.distance_m, run.ego.travel.distance_m);
    assert_eq!(map.traction_work_j, poly.traction_work_j);
    let t = &run.trajectory;
    for k in 0..trace.len() {
        if t.v[k] == 0.0 && t.a[k] <= 0.0 {
            assert_eq!(map.rate_ml_s[k], 0.058, "step {k} stands");
        } else if t.u[k] == 0.0 && t.v[k] > 2.0 {
            assert_eq!(map.rate_ml_s[k], 0.0, "step {k} coasts");
            assert!(poly.rate_ml_s[k] > 0.3);
        }
    }
    assert!(map.modes.idle > 0 && map.modes.overrun > 0 && map.modes.traction > 0);
    assert_eq!(
        map.modes.traction + map.modes.clutch_slip + map.modes.overrun + map.modes.idle + map.flagged_steps,
        trace.len()
    );
}
