//! The leader rows of the paper's Table I (Truck-L, Sedan-L): the leader's travel time,
//! distance and fuel summed over the 6 standard cycles (paper windows) x 3 roads, and each of
//! the 36 runs against the authors' code as run here (tests/fixtures/leader_runs.csv).
//!
//! The leader's metrics do not depend on the planner, so they are computed directly with
//! `LeaderMetrics::compute` on the cycle's `LeaderTrace`, with the window mapped to grid
//! indices exactly as `simulate` does (i0 = index_of(ts), steps = round((te - ts) / dt)).

use eco_core::cycle::STANDARD_CYCLES;
use eco_core::*;

const DT: f64 = 0.1;
const ROADS: [&str; 3] = ["flat", "rolling", "steep"];

/// Table I of the paper (data/README.md): (time s, distance m, fuel ml, L/100km, avg speed m/s).
const TRUCK_L: (f64, f64, f64, f64, f64) = (13477.20, 123177.83, 20525.89, 16.6636, 9.1397);
const SEDAN_L: (f64, f64, f64, f64, f64) = (13477.20, 123177.83, 8329.70, 6.7623, 9.1397);

struct Run {
    vehicle: &'static str,
    cycle: &'static str,
    road: &'static str,
    steps: usize,
    m: LeaderMetrics,
}

fn leader_run(vehicle: &'static str, cycle: &'static str, road: &'static str) -> Run {
    let veh = Vehicle::preset(vehicle).unwrap();
    let rd = Road::preset(road).unwrap();
    let cyc = Cycle::standard(cycle).unwrap();
    let (ts, te) = Cycle::paper_window(cycle).expect("a standard cycle has a paper window");
    let trace = LeaderTrace::from_cycle(&cyc, DT).unwrap();
    let i0 = trace.index_of(ts);
    let steps = ((te - ts) / DT).round() as usize;
    assert!(i0 + steps < trace.len(), "{cycle}: window {ts}..{te} beyond the trace");
    Run { vehicle, cycle, road, steps, m: LeaderMetrics::compute(&veh, &rd, &trace, i0, steps) }
}

fn all_runs(vehicle: &'static str) -> Vec<Run> {
    let mut out = Vec::new();
    for (cycle, _, _) in STANDARD_CYCLES {
        for road in ROADS {
            out.push(leader_run(vehicle, cycle, road));
        }
    }
    out
}

fn rel(a: f64, b: f64) -> f64 {
    (a - b).abs() / b.abs()
}

fn check_table_row(vehicle: &'static str, row: (f64, f64, f64, f64, f64)) {
    let runs = all_runs(vehicle);
    assert_eq!(runs.len(), 18);
    let time: f64 = runs.iter().map(|r| r.m.travel.travel_time_s).sum();
    let dist: f64 = runs.iter().map(|r| r.m.travel.distance_m).sum();
    let fuel: f64 = runs.iter().map(|r| r.m.travel.fuel_ml).sum();
    let l100 = 100.0 * fuel / dist;
    let speed = dist / time;
    let (pt, pd, pf, pl, ps) = row;
    eprintln!(
        "{vehicle}-L: time {time:.4} s (paper {pt}, rel {:.2e}), distance {dist:.4} m (paper {pd}, rel {:.2e}), \
         fuel {fuel:.4} ml (paper {pf}, rel {:.2e}), {l100:.5} L/100km (paper {pl}, rel {:.2e}), \
         {speed:.5} m/s (paper {ps}, rel {:.2e})",
        rel(time, pt),
        rel(dist, pd),
        rel(fuel, pf),
        rel(l100, pl),
        rel(speed, ps)
    );
    for (what, ours, paper) in
        [("time", time, pt), ("distance", dist, pd), ("fuel", fuel, pf), ("L/100km", l100, pl), ("speed", speed, ps)]
    {
        assert!(
            rel(ours, paper) <= 1e-3,
            "{vehicle}-L {what}: {ours} vs the paper's {paper} (rel {:.3e})",
            rel(ours, paper)
        );
    }
    // Time and distance come out to the printed digit. The fuel sums land within 5e-5
    // (relative) of the paper: guard that, so that a change of convention shows up here.
    assert!((time - pt).abs() < 0.005, "time {time} vs {pt}");
    assert!((dist - pd).abs() < 0.005, "distance {dist} vs {pd}");
    assert!(rel(fuel, pf) < 1e-4, "fuel {fuel} vs {pf}");
}

#[test]
fn truck_leader_row_of_table_1() {
    check_table_row("truck", TRUCK_L);
}

#[test]
fn sedan_leader_row_of_table_1() {
    check_table_row("sedan", SEDAN_L);
}

#[derive(Debug, serde::Deserialize)]
struct RefRow {
    vehicle: String,
    cycle: String,
    road: String,
    steps: usize,
    travel_time_s: f64,
    distance_m: f64,
    fuel_ml: f64,
}

fn reference_rows() -> Vec<RefRow> {
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/../../tests/fixtures/leader_runs.csv");
    let mut rdr = csv::Reader::from_path(path).unwrap_or_else(|e| panic!("{path}: {e}"));
    rdr.deserialize().map(|r| r.expect("a well-formed reference row")).collect()
}

#[test]
fn each_leader_run_matches_the_authors_code() {
    let refs = reference_rows();
    assert_eq!(refs.len(), 36, "leader_runs.csv holds 2 vehicles x 6 cycles x 3 roads");
    let mut worst = (0.0f64, 0.0f64, 0.0f64);
    let mut ours = Vec::new();
    for v in ["sedan", "truck"] {
        ours.extend(all_runs(v));
    }
    for run in &ours {
        let r = refs
            .iter()
            .find(|r| r.vehicle == run.vehicle && r.cycle == run.cycle && r.road == run.road)
            .unwrap_or_else(|| panic!("no reference row for {} {} {}", run.vehicle, run.cycle, run.road));
        let tag = format!("{} {} {}", run.vehicle, run.cycle, run.road);
        assert_eq!(run.steps, r.steps, "{tag}: steps");
        // The fixture prints 4 decimals: time and distance agree to its rounding (5e-5)
        // plus float noise. The fuel agrees to a few 1e-4 (relative), not to the digit: the
        // authors' code differs from ours in some detail of the leader's fuel (see
        // tests/fixtures/README.md).
        let dt = (run.m.travel.travel_time_s - r.travel_time_s).abs();
        let dd = (run.m.travel.distance_m - r.distance_m).abs();
        let df = rel(run.m.travel.fuel_ml, r.fuel_ml);
        eprintln!(
            "{tag:28} fuel {:10.4} ml vs {:10.4} (diff {:+.4} ml, rel {:.1e}); distance diff {:.1e} m",
            run.m.travel.fuel_ml,
            r.fuel_ml,
            run.m.travel.fuel_ml - r.fuel_ml,
            df,
            dd
        );
        assert!(dt <= 1e-4, "{tag}: travel time {} vs {}", run.m.travel.travel_time_s, r.travel_time_s);
        assert!(dd <= 1e-4, "{tag}: distance {} vs {}", run.m.travel.distance_m, r.distance_m);
        assert!(df <= 5e-4, "{tag}: fuel {} vs {} (rel {df:.2e})", run.m.travel.fuel_ml, r.fuel_ml);
        worst = (worst.0.max(dt), worst.1.max(dd), worst.2.max(df));
        // Derived figures are consistent with the three measured ones.
        assert!((run.m.travel.l_per_100km - 100.0 * run.m.travel.fuel_ml / run.m.travel.distance_m).abs() < 1e-12);
        // The mean speed takes the distance over the span it was covered in, steps * dt (the
        // travel time is the paper's (steps - 1) * dt).
        assert!((run.m.travel.mean_speed_m_s - run.m.travel.distance_m / (run.steps as f64 * DT)).abs() < 1e-12);
        assert!((run.m.travel.fuel_rate_ml_s - run.m.travel.fuel_ml / (run.steps as f64 * DT)).abs() < 1e-12);
    }
    eprintln!(
        "36 leader runs vs the authors' code: worst |diff| time {:.2e} s, distance {:.2e} m, fuel rel {:.2e}",
        worst.0, worst.1, worst.2
    );
}

#[test]
fn leader_metrics_match_what_simulate_reports() {
    // The same window through the closed loop (a short one, so that it stays quick):
    // result.leader must be exactly what LeaderMetrics::compute gives.
    let veh = Vehicle::truck();
    let road = Road::steep();
    let cyc = Cycle::standard("NYCC").unwrap();
    let (ts, te) = (70.0, 90.0);
    let cfg = SimConfig { controller: settings::preset("qp").unwrap(), window: Some((ts, te)), ..Default::default() };
    let mut p = QpPlanner::new(QpSettings::default()).unwrap();
    let r = simulate(&veh, &road, &cyc, &cfg, &mut p).unwrap();
    let trace = LeaderTrace::from_cycle(&cyc, DT).unwrap();
    let m = LeaderMetrics::compute(&veh, &road, &trace, trace.index_of(ts), ((te - ts) / DT).round() as usize);
    assert_eq!(r.leader, m);
    assert_eq!(r.trajectory.time.len(), 200);
}
