"""Short ngspice co-simulation checks: the FMU (current ports) with the paper's
harvesting circuit in ngspice against the fmpy + pure-Python diode-bridge co-simulation of the
same FMU and the same diode equations, and both against the model's built-in Shockley-diode
bridge run stand-alone (`piezoflag simulate`, same circuit: V_DC within 0.5 %). The FMI 3.0 FMU
of the same model in the same ngspice run gives the FMI 2.0 FMU's V_DC (to 1e-12 relative).

Usage: python tests/python/test_ngspice.py OUTDIR   (run by tests/python/run_ngspice.sh)
Prints one PASS/FAIL line per check with the numbers, and 'N passed, N failed'.
"""

import os
import sys
import time
import traceback

import numpy as np

HERE = os.path.dirname(os.path.abspath(__file__))
sys.path.insert(0, os.path.join(HERE, "..", "..", "examples"))
import ngspice_bridge as nb  # noqa: E402

OUT = sys.argv[1] if len(sys.argv) > 1 else os.path.join(nb.REPO, "target", "ngspice-test")
os.makedirs(OUT, exist_ok=True)
TOL = 0.02  # 2 % on the DC voltage
results = []
_fmus = {}


def check(name):
    def wrap(f):
        t0 = time.time()
        try:
            info = f()
            results.append(True)
            print(f"PASS {name} ({time.time() - t0:.1f} s): {info}")
        except Exception as e:  # noqa: BLE001 - report every failure
            results.append(False)
            print(f"FAIL {name}: {e}")
            traceback.print_exc()
        return f
    return wrap


def fmu(case):
    if case not in _fmus:
        _fmus[case] = nb.export_fmu(os.path.join(OUT, f"{case}_current.fmu"), nb.CASES[case]["sets"])
    return _fmus[case]


def both(case, ports, stop, tmax, force=None, u=None):
    c = nb.CASES[case]
    force = c["force"] if force is None else force
    u = c["u"] if u is None else u
    res = [c["ports"][p] for p in ports]
    flag = nb.Flag(fmu(case), ports, force, u, c["tip0"], "spice")
    sp = nb.run_ngspice(flag, ports, res, stop, tmax=tmax)
    flag.close()
    flag = nb.Flag(fmu(case), ports, force, u, c["tip0"], "py")
    py = nb.run_python_bridge(flag, res, stop)
    flag.close()
    # the same circuit as the model's built-in Shockley-diode bridge, stand-alone
    # (`piezoflag simulate`, voltage-port engine, no co-simulation)
    bi = nb.run_builtin(c["sets"], ports, res, force, u, c["tip0"], stop,
                        os.path.join(OUT, f"builtin_{case}_{len(_builtin)}.csv"))
    _builtin.append(bi)
    return sp, py, res


_builtin = []
_runs = {}  # ngspice runs kept for a later check
BUILTIN_TOL = 0.005  # built-in vs both co-simulations: same diode law (RS, gmin, shunts ~1e-4)


def compare(sp, py, ports, res):
    bi = _builtin[-1]
    out = {}
    for k, p in enumerate(ports):
        vs, vp, vb = float(sp["vdc"][-1, k]), float(py["vdc"][-1, k]), float(bi["vdc"][-1, k])
        assert np.isfinite(vs) and vs > 0.0 and vp > 0.0, (vs, vp)
        assert abs(bi["t"][-1] - sp["t"][-1]) < 1e-6, (bi["t"][-1], sp["t"][-1])
        rel = abs(vs / vp - 1.0)
        assert rel < TOL, f"{p}: ngspice V_DC {vs} V vs Python bridge {vp} V: {100 * rel:.3f} % > 2 %"
        for other, v in (("ngspice", vs), ("Python bridge", vp)):
            rb = abs(vb / v - 1.0)
            assert rb < BUILTIN_TOL, (f"{p}: built-in Shockley bridge V_DC {vb} V vs {other} {v} V: "
                                      f"{100 * rb:.3f} % > {100 * BUILTIN_TOL} %")
        out[p] = dict(vdc_ngspice_V=round(vs, 6), vdc_python_V=round(vp, 6),
                      vdc_builtin_V=round(vb, 6),
                      pdc_ngspice_W=float(f"{vs ** 2 / res[k]:.4e}"),
                      pdc_python_W=float(f"{vp ** 2 / res[k]:.4e}"), rel_diff=float(f"{rel:.2e}"),
                      builtin_rel_diff=float(f"{abs(vb / vs - 1.0):.2e}"))
    return out


@check("forced 14.4 N, film4 430 kOhm, 1.5 s: ngspice (tmax 50 us) vs Python bridge, V_DC within 2 %; built-in bridge within 0.5 %")
def _():
    sp, py, res = both("forced", ["film4"], 1.5, 5e-5)
    info = compare(sp, py, ["film4"], res)
    # C0 charges: the DC voltage grows over the run (sampled each 0.25 s) and stays below the
    # port's AC amplitude (the bridge can only pass what exceeds its diode drops)
    t, v = sp["t"], sp["vdc"][:, 0]
    samples = [v[np.searchsorted(t, s)] for s in (0.25, 0.5, 0.75, 1.0, 1.25)] + [v[-1]]
    assert all(b > a for a, b in zip(samples, samples[1:])), samples
    vac = 0.5 * np.ptp(sp["vac"][t > 1.0, 0])
    assert v[-1] < vac, (v[-1], vac)
    info["ngspice_points"] = len(t)
    info["vac_amplitude_V"] = round(float(vac), 4)
    return info


@check("forced, ngspice with tmax 2 ms (rejected steps rolled back via fmi2SetFMUstate): V_DC within 2 %")
def _():
    sp, py, res = both("forced", ["film4"], 1.5, 2e-3)
    _runs["forced_2ms"] = sp
    assert sp["rollbacks"] > 0, "expected ngspice to reject some steps at this tmax"
    info = compare(sp, py, ["film4"], res)
    info["rollbacks"] = sp["rollbacks"]
    info["ngspice_points"] = len(sp["t"])
    return info


FMI3_TOL = 1e-12  # FMI 3 vs FMI 2 run: same model, same ngspice steps (relative to max |x|)


@check("FMI 3.0 FMU: forced, tmax 2 ms (rollbacks via fmi3SetFMUState): the FMI 2.0 FMU's ngspice run, V_DC to 1e-12 relative")
def _():
    c = nb.CASES["forced"]
    res = [c["ports"]["film4"]]
    ref = _runs.get("forced_2ms")
    if ref is None:  # the FMI 2 check above failed before its run was kept
        flag = nb.Flag(fmu("forced"), ["film4"], c["force"], c["u"], c["tip0"], "spice2")
        ref = nb.run_ngspice(flag, ["film4"], res, 1.5, tmax=2e-3)
        flag.close()
    path = nb.export_fmu(os.path.join(OUT, "forced_current_fmi3.fmu"), c["sets"], fmi=3)
    flag = nb.Flag(path, ["film4"], c["force"], c["u"], c["tip0"], "spice3")
    assert flag.version == 3, flag.version
    sp = nb.run_ngspice(flag, ["film4"], res, 1.5, tmax=2e-3)
    flag.close()
    assert len(sp["t"]) == len(ref["t"]), (len(sp["t"]), len(ref["t"]))
    assert (sp["rollbacks"], sp["fmu_steps"]) == (ref["rollbacks"], ref["fmu_steps"]), \
        ((sp["rollbacks"], sp["fmu_steps"]), (ref["rollbacks"], ref["fmu_steps"]))
    rel = {k: float(np.max(np.abs(sp[k] - ref[k])) / np.max(np.abs(ref[k]))) for k in ("t", "vac", "vdc")}
    assert max(rel.values()) <= FMI3_TOL, rel
    v3, v2 = float(sp["vdc"][-1, 0]), float(ref["vdc"][-1, 0])
    return {"vdc_fmi3_V": v3, "vdc_fmi2_V": v2, "vdc_final_rel_diff": abs(v3 / v2 - 1.0),
            "max_rel_diff": rel, "ngspice_points": len(sp["t"]), "rollbacks": sp["rollbacks"],
            "wall_s": [round(ref["wall_s"], 2), round(sp["wall_s"], 2)]}


@check("forced, tmax 2 ms, with the FMU's derivatives (sources extrapolated between accepted points, no rollbacks): V_DC within 2 % of the Python bridge")
def _():
    c = nb.CASES["forced"]
    res = [c["ports"]["film4"]]
    out = {}
    for d in (False, True):
        flag = nb.Flag(fmu("forced"), ["film4"], c["force"], c["u"], c["tip0"], f"spice{d}")
        out[d] = nb.run_ngspice(flag, ["film4"], res, 1.5, tmax=2e-3, derivatives=d)
        flag.close()
    flag = nb.Flag(fmu("forced"), ["film4"], c["force"], c["u"], c["tip0"], "py")
    vp = float(nb.run_python_bridge(flag, res, 1.5)["vdc"][-1, 0])
    flag.close()
    a, b = float(out[False]["vdc"][-1, 0]), float(out[True]["vdc"][-1, 0])
    d = out[True]
    assert d["rollbacks"] == 0 and d["fmu_steps"] <= len(d["t"]), (d["rollbacks"], d["fmu_steps"])
    rel = abs(b / vp - 1.0)
    assert rel < TOL, (b, vp, rel)
    return {"vdc_python_V": vp, "vdc_rollback_V": a, "vdc_derivatives_V": b,
            "rel_diff_rollback": float(f"{abs(a / vp - 1.0):.2e}"), "rel_diff_derivatives": float(f"{rel:.2e}"),
            "rollbacks": [out[False]["rollbacks"], d["rollbacks"]],
            "fmu_steps": [out[False]["fmu_steps"], d["fmu_steps"]],
            "wall_s": [round(out[False]["wall_s"], 2), round(d["wall_s"], 2)]}


@check("LCO U = 23 m/s (default physics), patch1 (series pair) and film8 on 750 kOhm, 1.5 s: V_DC within 2 %; built-in within 0.5 %")
def _():
    sp, py, res = both("lco", ["patch1", "film8"], 1.5, 5e-5)
    return compare(sp, py, ["patch1", "film8"], res)


npass = sum(results)
print(f"{npass} passed, {len(results) - npass} failed")
sys.exit(0 if npass == len(results) else 1)
