"""Simulate an exported piezoflag FMU with fmpy (Co-Simulation) and print a summary.

Usage: python scripts/run_fmu.py FMU [--u 22] [--stop 10] [--step 1e-3] [--cubic [--inertia off|consistent|printed]]

FMU may be an FMI 2.0 or an FMI 3.0 export: in FMI 3 the port voltages are the one array
variable `port.v`, in FMI 2 the scalars `port[k].v`.

The default runs the FMU's own physics (the geometrically exact beam with the exact aerodynamic
coupling and cross-flow drag) just above the fully covered flag's flutter speed (20.7 m/s),
where the flag settles on a bounded limit cycle. `--cubic` switches the FMU to the cubic beam
for comparison (with the energy-consistent inertia term it has no bounded response above
flutter; `--inertia off` drops that term).
"""
import argparse
import sys

import numpy as np
from fmpy import read_model_description, simulate_fmu


def main() -> int:
    ap = argparse.ArgumentParser(description=__doc__)
    ap.add_argument("fmu")
    ap.add_argument("--u", type=float, default=22.0, help="flow speed U, m/s")
    ap.add_argument("--cubic", action="store_true",
                    help="use the cubic beam (FMU parameter structure.kinematics = 0) instead of the exact one")
    ap.add_argument("--inertia", choices=["off", "consistent", "printed"], default=None,
                    help="cubic beam only: nonlinear axial inertia variant (FMU parameter nonlinear.inertia)")
    ap.add_argument("--stop", type=float, default=10.0, help="stop time, s")
    ap.add_argument("--step", type=float, default=1e-3, help="communication step, s")
    a = ap.parse_args()
    if a.inertia and not a.cubic:
        ap.error("--inertia applies to the cubic beam: add --cubic")
    md = read_model_description(a.fmu)
    start = {"U": a.u}
    physics = "exact beam and coupling (the FMU's defaults)"
    if a.cubic:
        start["structure.kinematics"] = 0
        physics = "cubic beam"
        if a.inertia:
            start["nonlinear.inertia"] = {"off": 0, "consistent": 1, "printed": 2}[a.inertia]
            physics += f", nonlinear.inertia = {a.inertia}"
    fmi3 = md.fmiVersion.startswith("3.")
    if fmi3:
        dims = next(v.dimensions for v in md.modelVariables if v.name == "port.v")
        ports = [f"port[{k + 1}]" for k in range(int(dims[0].start))]
        voltages = ["port.v"]
    else:
        ports = sorted({v.name.split("]")[0] + "]" for v in md.modelVariables if v.name.startswith("port[")},
                       key=lambda s: int(s[5:-1]))
        voltages = [p + ".v" for p in ports]
    outputs = ["tip.deflection", "tip.acceleration", "lift", "P_total"] + voltages
    messages = []

    def logger(component, instance, status, category, message):
        messages.append(message.decode(errors="replace"))

    try:
        res = simulate_fmu(a.fmu, fmi_type="CoSimulation", stop_time=a.stop, output_interval=a.step,
                           start_values=start,
                           output=outputs, logger=logger, debug_logging=False)
    except Exception as e:  # the FMU refused a step: report what it logged (e.g. divergence)
        why = next((m for m in messages if "diverged" in m or "response" in m), messages[-1] if messages else str(e))
        print(f"{md.modelName} at U = {a.u} m/s ({physics}): the run stopped: {why}")
        return 0
    t = res["time"]
    tail = t >= t[-1] - 0.4 * (t[-1] - t[0])
    tip = res["tip.deflection"][tail]
    print(f"{md.modelName}: FMI {md.fmiVersion}, {len(md.modelVariables)} variables, {len(ports)} ports, fmpy co-simulation "
          f"to t = {t[-1]:.3f} s at U = {a.u} m/s (h = {a.step} s, {physics})")
    print(f"  tip deflection amplitude  {0.5 * (tip.max() - tip.min()):.5f} m over the last 40 %")
    print(f"  tip acceleration max      {np.abs(res['tip.acceleration'][tail]).max() / 9.80665:.4f} g")
    print(f"  mean total power          {res['P_total'][tail].mean():.4e} W")
    for k, p in enumerate(ports[:4]):
        v = res["port.v"][tail, k] if fmi3 else res[p + ".v"][tail]
        print(f"  {p}.v amplitude           {0.5 * (v.max() - v.min()):.5f} V")
    if len(ports) > 4:
        print(f"  ... ({len(ports) - 4} more ports)")
    return 0


if __name__ == "__main__":
    sys.exit(main())
