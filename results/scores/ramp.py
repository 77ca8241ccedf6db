"""Trace misses and the frozen grade with FASTSim's shipped power ramp, on the leader's traces."""
import ecotraj
from ecotraj import scoring
from ecotraj.scoring import fastsim as fa
orig = fa.fastsim_vehicle
def with_ramp(vehicle, body="project"):
    d, name = orig(vehicle, body)
    import fastsim, warnings
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        shipped = fastsim.Vehicle.from_resource(fa.VEHICLES[vehicle.name]).to_pydict()
    d["pt_type"]["Conv"]["fc"]["pwr_out_max_init_watts"] = shipped["pt_type"]["Conv"]["fc"]["pwr_out_max_init_watts"]
    return d, name
for veh in ("sedan", "truck"):
    for cyc in ("HWFET", "INDIA_URBAN", "NYCC", "NYCTRUCK"):
        for road in ("flat", "steep"):
            lt = ecotraj._core.leader_trace(ecotraj.Cycle.standard(cyc), ecotraj.Road.preset(road), 0.1, *ecotraj.Cycle.standard(cyc).default_window)
            out = {}
            for label, fn in (("no ramp", orig), ("ramp", with_ramp)):
                fa.fastsim_vehicle = fn
                s = scoring.score_trace("fastsim-shipped", veh, lt)
                out[label] = (s["trace_misses"], s["grade_frozen_from_step"], round(s["fuel_ml"], 1))
            fa.fastsim_vehicle = orig
            print(veh, cyc, road, len(lt["time"]), out)
