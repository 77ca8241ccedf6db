"""Writes the motor efficiency maps the EV presets are fitted to (run from this folder with
FASTSim 3 installed: ``python make_maps.py``).

FASTSim's electric machines give efficiency as a function of the output-power fraction
|P| / P_max only (11 points). The map spans motor speed and torque within the peak torque
and power; its efficiency is FASTSim's motor efficiency at |T w| / P_max times FASTSim's
transmission efficiency (0.98 on the Bolt), the same in traction and regen.

- ``bolt_ev_motor_map.csv``: the 2020 Chevrolet Bolt EV's machine (FASTSim: 149.14 kW) with
  the manufacturer's 360 N m peak torque and 7.05:1 reduction (GM's published specification).
- ``e_transit_motor_map.csv``: the same efficiency curve on a 198 kW, 430 N m machine (the
  Ford E-Transit's published peak power and torque) with the 9.0:1 reduction assumed for the
  ``bev-van`` preset: FASTSim ships no van.
"""

import warnings

import numpy as np

import fastsim


def bolt_curve():
    with warnings.catch_warnings():
        warnings.simplefilter("ignore")
        d = fastsim.Vehicle.from_resource("2020 Chevrolet Bolt EV thrml.yaml").to_pydict()
    em = d["pt_type"]["BEV"]["em"]["eff_interp_achieved"]["data"]
    trans = d["pt_type"]["BEV"]["transmission"]["eff_interp"]
    return np.asarray(em["grid"][0]["data"]), np.asarray(em["values"]["data"]), float(trans)


def write(path, p_max, t_max, w_max, frac, eff, trans):
    rows = []
    for w in np.linspace(0.0, w_max, 30):
        for t in np.linspace(-t_max, t_max, 37):
            p = abs(t * w)
            if p > p_max:
                continue
            eta = float(np.interp(p / p_max, frac, eff)) * trans
            rows.append(f"{w:.4f},{t:.4f},{eta:.6f}")
    with open(path, "w") as f:
        f.write("speed_rad_s,torque_nm,efficiency\n" + "\n".join(rows) + "\n")


if __name__ == "__main__":
    frac, eff, trans = bolt_curve()
    # Motor speed at 40 m/s: v G / r_w.
    write("bolt_ev_motor_map.csv", 149_139.974, 360.0, 40.0 * 7.05 / 0.3234, frac, eff, trans)
    write("e_transit_motor_map.csv", 198_000.0, 430.0, 36.0 * 9.0 / 0.356, frac, eff, trans)
