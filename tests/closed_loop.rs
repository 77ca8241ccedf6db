use eco_core::*;

#[test]
fn smoke() {
    let v = Vehicle::truck();
    let road = Road::steep();
    let cycle = Cycle::standard("HWFET").unwrap();
    let mut cfg = SimConfig::default();
    cfg.controller = settings::preset("qp").unwrap();
    cfg.window = Cycle::paper_window("HWFET");
    let mut p = QpPlanner::new(QpSettings::default()).unwrap();
    let t = std::time::Instant::now();
    let r = simulate(&v, &road, &cycle, &cfg, &mut p).unwrap();
    eprintln!("{:?}\n{:?}\n{:?}", r.ego, r.leader, t.elapsed());
}
