"""Co-simulate the piezoflag FMU with ngspice (shared library, ctypes): the paper's harvesting
circuit (its Fig. 9) on chosen ports — a full-wave bridge of four DF04S-like diodes charging
C0 = 22 uF across the effective load R.

Usage (from the repository root; the venv comes from tests/python/setup_venv.sh, libngspice0 from
tests/python/setup_ngspice.sh):

    python examples/ngspice_bridge.py forced [--stop 30] [--force 14.4] [--out target/ngspice]
    python examples/ngspice_bridge.py lco    [--stop 30] [--u 23]       [--out target/ngspice]
    python examples/ngspice_bridge.py both   --compare     # also runs the pure-Python bridge
    python examples/ngspice_bridge.py forced --fmi 3       # the same on the FMI 3.0 FMU

Each case exports its FMU with `piezoflag export MODEL -o X.fmu --ports current [--fmi 3]` (the
binary $PIEZOFLAG_BIN, else through `cargo run --release`),
prints the port AC voltage amplitude, the DC voltage across C0 and the DC power V_DC^2/R, and writes
a PNG. `--fmi 2` (the default) and `--fmi 3` run the same model through the FMI 2.0 or the FMI 3.0
FMU (fmpy's FMU2Slave or FMU3Slave, the state calls of that version); `--derivatives` needs `--fmi 2`.

Design choices
--------------
* Port mode: **current ports** (the FMU outputs the piezo source current, input is the port
  voltage; the port capacitance C = port[k].C is in the netlist — a film's own C, or for a
  series-wired patch pair C_eq = C_sheet/2). The bridge with C0 is a stiff, switching
  network; with current ports every node voltage, the sheet's included, is an unknown that
  ngspice solves implicitly, and the FMU is a smooth current source. With voltage ports ngspice
  would need a voltage source straight across the diodes whose value lags by one step: an
  algebraic loop closed explicitly through diodes, large current spikes, rejected steps.
* Synchronisation: ngspice drives, in its own variable time steps, through EXTERNAL current
  sources (`ngSpice_Init_Sync` + `GetISRCData`). ngspice asks for the source current at a trial
  time t: the FMU is rolled back to the last *accepted* time t_a (`fmi2SetFMUstate`), stepped
  with `fmi2DoStep(t_a, t - t_a)` holding the port voltage accepted at t_a (zero-order hold of
  the back-coupling force, which is weak for these sheets), and the source current at t is
  returned; Newton iterations at the same t reuse it. ngspice reports each accepted time point
  through `SendData`; there the FMU state is saved (`fmi2GetFMUstate`, reusing one state
  buffer) with the accepted node voltages. A rejected step simply shows up as a request at a new
  t < the last trial time; the rollback handles it. The run is a foreground `run`, so every FMU
  call happens in the caller's thread, in order (no locking, deterministic). With `--fmi 3` the
  same calls are fmi3SetFMUState / fmi3DoStep / fmi3GetFMUState, and the port voltages and
  currents are the array variables `port.v` / `port.i` (element k-1 is FMI 2's `port[k].v`).
* Diode model, DF04S-like: `.model DF04S D(IS=14.11n N=1.984 RS=33.89m BV=400 IBV=5u)` — the
  widely used 1N4004 fit (the DF04S is a 1 A / 400 V glass-passivated bridge of such junctions:
  VF ~ 1.0-1.1 V at 1 A, IR ~ 5 uA at 400 V). At the uA currents of PVDF films it conducts with
  about 0.3-0.35 V per diode. Junction capacitance (CJO ~ 25 pF) and transit time are left out:
  at 9 Hz two junctions in series add ~ 0.2 % to a 7 nF film, and the pure-Python reference then
  solves exactly the same circuit (RS is negligible at these currents: < 1 uV).
"""

import argparse
import ctypes
import math
import os
import subprocess
import sys
import time
from ctypes import CFUNCTYPE, POINTER, byref, c_bool, c_char_p, c_double, c_int, c_void_p

import numpy as np

REPO = os.path.dirname(os.path.dirname(os.path.abspath(__file__)))
sys.path.insert(0, os.path.join(REPO, "tests", "python"))
from fmu_slave import Slave  # noqa: E402  (the host wrapper shared with the FMU checks)

MODEL = os.path.join(REPO, "examples", "partly_covered.toml")

C0 = 22e-6
DIODE = dict(IS=14.11e-9, N=1.984, RS=33.89e-3, BV=400.0, IBV=5e-6)
DIODE_MODEL = ".model DF04S D(IS=14.11n N=1.984 RS=33.89m BV=400 IBV=5u)"
GMIN = 1e-12  # ngspice's default gmin across every junction
# A shunt conductance from every node to ground (ngspice `.options rshunt`): while all four
# diodes block, the port's two terminals are otherwise tied to ground only through 4 gmin, and
# ngspice then gave up ("timestep too small, trouble with node film8b") in the LCO run. At
# 1e10 Ohm it loads C0 || R by 1e-4 relative; the Python reference has the same shunts.
RSHUNT = 1e10
VT = 1.380649e-23 * 300.15 / 1.602176634e-19  # thermal voltage at TNOM = 27 C

# The two runs: the forced test (film #4 on 430 kOhm, shaker 8.6 Hz at 60 mm) and an LCO in the
# wind tunnel (750 kOhm) with the model's default physics (exact beam, exact coupling, drag).
# The patch pairs keep the model file's wiring: top and bottom in series, the bottom reversed so
# the two add. In current-port mode such a string is, seen from its terminals, a Norton source in
# parallel with C_eq = 1/sum(1/C_m) (C/2 for a pair), which is the port[k].C read below and put
# in the netlist; the FMU keeps each sheet's own voltage for the force on the structure.
CASES = {
    "forced": dict(sets=[], ports={"film4": 430e3}, force=14.4, u=0.0, tip0=0.0),
    "lco": dict(sets=[],
                ports={"film8": 750e3, "patch1": 750e3}, force=0.0, u=23.0, tip0=0.01),
}


# ----------------------------------------------------------------------------------- the FMU
def piezoflag_command():
    """The CLI: $PIEZOFLAG_BIN when set (a built binary), else `cargo run --release` (builds it
    when needed)."""
    binary = os.environ.get("PIEZOFLAG_BIN")
    return [binary] if binary else ["cargo", "run", "--release", "--quiet", "--"]


def export_fmu(path, sets, model=MODEL, fmi=2):
    """Export the current-port FMU (FMI 2.0 or, fmi = 3, FMI 3.0) with the CLI (see
    piezoflag_command)."""
    cmd = piezoflag_command() + ["export", model, "-o", path,
                                 "--ports", "current"] + (["--fmi", "3"] if fmi == 3 else [])
    for s in sets:
        cmd += ["--set", s]
    subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    return path


class Flag:
    """The FMU (current ports, FMI 2 or FMI 3) with the chosen ports' built-in loads removed,
    driven through the host wrapper of the FMU checks (tests/python/fmu_slave.py)."""

    def __init__(self, fmu_path, ports, force, u, tip0, name="flag"):
        names = self._port_names(fmu_path)
        self.index = np.array([names.index(p) for p in ports])  # 0-based FMU port elements
        self.s = s = Slave(fmu_path, name)
        self.version = s.version
        r = s.get("port.R")
        r[self.index] = 0.0
        s.set_all({"initial.tip_deflection": tip0, "shaker.amplitude": force, "port.R": r, "U": u})
        s.exit_init()
        # FMI 3 sets an array as a whole: the other ports keep their voltages (zero)
        self.v_all = s.get("port.v")
        self.cap = s.get("port.C")[self.index]
        self.state = None

    @staticmethod
    def _port_names(fmu_path):
        import tomllib
        import zipfile
        with zipfile.ZipFile(fmu_path) as z:
            d = tomllib.loads(z.read("resources/model.toml").decode())
        if d.get("ports"):
            return [p["name"] for p in d["ports"]]
        return [s["name"] for s in d["sheets"]]

    def source_current(self):
        return self.s.get("port.i")[self.index]

    def step(self, t, h, v, dv=None):
        self.v_all[self.index] = v
        self.s.set("port.v", self.v_all)
        if dv is not None:  # the port voltages ramp at dv (V/s) over the step
            self._fmi2_only("input derivatives")
            vr = [self.s.groups["port.v"][k].valueReference for k in self.index]
            self.s.fmu.setRealInputDerivatives(vr, [1] * len(dv), list(dv))
        self.s.step(t, h)

    def source_rate(self):
        """d(source current)/dt, A/s (fmi2GetRealOutputDerivatives)."""
        self._fmi2_only("output derivatives")
        vr = [self.s.groups["port.i"][k].valueReference for k in self.index]
        return np.array(self.s.fmu.getRealOutputDerivatives(vr, [1] * len(vr)))

    def _fmi2_only(self, what):
        if self.version != 2:
            raise RuntimeError(f"{what} are used through the FMI 2 FMU only (--fmi 2)")

    def save(self):
        # fmi2GetFMUstate / fmi3GetFMUState with a non-NULL state overwrite it (one buffer per run)
        self.state = self.s.get_state(self.state)

    def restore(self):
        self.s.set_state(self.state)

    def tip(self):
        return self.s.get("tip.deflection")

    def close(self):
        if self.state is not None:
            self.s.free_state(self.state)
        self.s.close()


# ------------------------------------------------------------------------------- ngspice API
class VecValues(ctypes.Structure):
    _fields_ = [("name", c_char_p), ("creal", c_double), ("cimag", c_double),
                ("is_scale", c_bool), ("is_complex", c_bool)]


class VecValuesAll(ctypes.Structure):
    _fields_ = [("veccount", c_int), ("vecindex", c_int), ("vecsa", POINTER(POINTER(VecValues)))]


SendChar = CFUNCTYPE(c_int, c_char_p, c_int, c_void_p)
SendStat = CFUNCTYPE(c_int, c_char_p, c_int, c_void_p)
ControlledExit = CFUNCTYPE(c_int, c_int, c_bool, c_bool, c_int, c_void_p)
SendData = CFUNCTYPE(c_int, POINTER(VecValuesAll), c_int, c_int, c_void_p)
SendInitData = CFUNCTYPE(c_int, c_void_p, c_int, c_void_p)
BGThreadRunning = CFUNCTYPE(c_int, c_bool, c_int, c_void_p)
GetSRCData = CFUNCTYPE(c_int, POINTER(c_double), c_double, c_char_p, c_int, c_void_p)
GetSyncData = CFUNCTYPE(c_int, c_double, POINTER(c_double), c_double, c_int, c_int, c_int,
                        c_void_p)

class NgSpice:
    """The ngspice shared library, initialised once per process (it is a process-wide singleton:
    a second ngSpice_Init, or callbacks freed while ngspice's printing thread still holds them,
    crash it). The callbacks stay alive with this object and forward to the current run."""

    _instance = None

    @classmethod
    def get(cls):
        if cls._instance is None:
            cls._instance = cls()
        return cls._instance

    def __init__(self):
        try:
            lib = ctypes.CDLL("libngspice.so.0")
        except OSError as e:
            raise SystemExit(f"libngspice.so.0 not found ({e}); run: bash tests/python/setup_ngspice.sh")
        lib.ngSpice_Command.argtypes = [c_char_p]
        lib.ngSpice_Circ.argtypes = [POINTER(c_char_p)]
        self.lib = lib
        self.run = None  # the current run's handler (set only while a transient runs)
        self.msgs = []

        @SendChar
        def send_char(text, ident, user):
            self.msgs.append(text.decode(errors="replace"))
            del self.msgs[:-200]
            return 0

        @SendStat
        def send_stat(text, ident, user):
            return 0

        @ControlledExit
        def controlled_exit(status, unload, quit_, ident, user):
            self.msgs.append(f"ngspice exit {status}")
            return 0

        @SendData
        def send_data(data, count, ident, user):
            if self.run is not None:
                self.run.send_data(data)
            return 0

        @SendInitData
        def send_init(data, ident, user):
            return 0

        @BGThreadRunning
        def bg(running, ident, user):
            return 0

        @GetSRCData
        def src(ret, t, name, ident, user):
            ret[0] = self.run.source(t, name) if self.run is not None else 0.0
            return 0

        # ngspice-39 crashes when some callback slots are NULL: give it every callback
        self._keep = (send_char, send_stat, controlled_exit, send_data, send_init, bg, src)
        lib.ngSpice_Init(send_char, send_stat, controlled_exit, send_data, send_init, bg, None)
        self.ident = c_int(0)
        lib.ngSpice_Init_Sync(src, src, None, byref(self.ident), None)

    def transient(self, lines, handler):
        arr = (c_char_p * (len(lines) + 1))(*[l.encode() for l in lines], None)
        self.msgs.clear()
        if self.lib.ngSpice_Circ(arr) != 0:
            raise RuntimeError("ngspice rejected the netlist:\n" + "\n".join(self.msgs[-20:]))
        self.run = handler
        try:
            self.lib.ngSpice_Command(b"run")
        finally:
            self.run = None
            self.lib.ngSpice_Command(b"destroy all")
            self.lib.ngSpice_Command(b"remcirc")
        return list(self.msgs)


def netlist(ports, caps, resistances, stop, tmax):
    lines = ["piezoflag harvesting circuit (paper Fig. 9): DF04S bridge, C0 = 22 uF, R"]
    save = []
    for p, c, r in zip(ports, caps, resistances):
        lines += [
            f"* port {p}: FMU source current into node {p}a, port capacitance {c:.6e} F",
            f"I{p} {p}b {p}a external",
            f"C{p} {p}a {p}b {c:.9e}",
            f"D1{p} {p}a {p}p DF04S",
            f"D2{p} {p}b {p}p DF04S",
            f"D3{p} 0 {p}a DF04S",
            f"D4{p} 0 {p}b DF04S",
            f"C0{p} {p}p 0 {C0:g}",
            f"RL{p} {p}p 0 {r:g}",
        ]
        save += [f"v({p}a)", f"v({p}b)", f"v({p}p)"]
    lines += [DIODE_MODEL, f".options reltol=1e-4 rshunt={RSHUNT:g}",
              f".save {' '.join(save)}", f".tran {tmax:g} {stop:g} 0 {tmax:g} uic", ".end"]
    return lines


class _Run:
    """One co-simulation: answers ngspice's source requests and records accepted points."""

    def __init__(self, flag, ports):
        n = len(ports)
        self.flag = flag
        self.ports = ports
        self.pos = {p.lower(): k for k, p in enumerate(ports)}
        self.t_acc, self.v_acc = 0.0, np.zeros(n)
        self.i_acc = flag.source_current()
        self.t_fmu, self.i_fmu = 0.0, self.i_acc
        self.rollbacks = self.steps = 0
        self.idx = None
        self.error = None
        self.t, self.vac, self.vdc = [], [], []
        flag.save()

    def at(self, t):
        """FMU source currents at trial time t (rolling back to the accepted point if needed)."""
        if t == self.t_fmu:
            return self.i_fmu
        if t == self.t_acc:
            return self.i_acc
        if t < self.t_acc:
            raise RuntimeError(f"ngspice asked for t = {t} before the accepted {self.t_acc}")
        if self.t_fmu != self.t_acc:
            self.flag.restore()  # roll back to the last accepted point
            self.rollbacks += 1
        self.flag.step(self.t_acc, t - self.t_acc, self.v_acc)
        self.t_fmu, self.i_fmu = t, self.flag.source_current()
        self.steps += 1
        return self.i_fmu

    def source(self, t, name):
        if self.error:
            return 0.0
        try:
            key = name.decode().lower()
            return float(self.at(t)[self.pos[key[1:] if key.startswith("i") else key]])
        except Exception as e:  # noqa: BLE001 - reported after the run
            self.error = f"GetISRCData({name!r}, t = {t}): {e!r}"
            return 0.0

    def send_data(self, data):
        if self.error:
            return
        try:
            d = data.contents
            if self.idx is None:
                names = [d.vecsa[i].contents.name.decode().lower() for i in range(d.veccount)]
                # node vectors come as "film4a" or "v(film4a)" depending on the version
                self.idx = {nm[2:-1] if nm.startswith("v(") else nm: i
                            for i, nm in enumerate(names)}
            ix = self.idx
            vals = [d.vecsa[i].contents.creal for i in range(d.veccount)]
            t = vals[ix["time"]]
            va = np.array([vals[ix[f"{p.lower()}a"]] - vals[ix[f"{p.lower()}b"]] for p in self.ports])
            vdc = np.array([vals[ix[f"{p.lower()}p"]] for p in self.ports])
            if t > self.t_acc:
                if t != self.t_fmu:
                    self.at(t)  # accepted a time the sources were not asked for: step there
                self.flag.save()
                self.t_acc, self.i_acc = t, self.i_fmu
            self.v_acc = va
            self.t.append(t)
            self.vac.append(va)
            self.vdc.append(vdc)
        except Exception as e:  # noqa: BLE001 - reported after the run
            self.error = f"SendData: {e!r} (vectors {sorted(self.idx or [])})"


class _RunDerivatives(_Run):
    """The same co-simulation with the FMU's derivatives and no rollbacks: between accepted
    points the source currents are the FMU's first-order extrapolation i_a + (di/dt)_a (t - t_a)
    (fmi2GetRealOutputDerivatives at the accepted point t_a), so a trial time costs no FMU step;
    at each accepted time t the FMU steps once from t_a with the port voltages ramping linearly
    from their accepted values to ngspice's at t (fmi2SetRealInputDerivatives)."""

    def __init__(self, flag, ports):
        super().__init__(flag, ports)
        self.di = flag.source_rate()

    def at(self, t):
        if t < self.t_acc:
            raise RuntimeError(f"ngspice asked for t = {t} before the accepted {self.t_acc}")
        return self.i_acc + self.di * (t - self.t_acc)

    def send_data(self, data):
        if self.error:
            return
        try:
            d = data.contents
            if self.idx is None:
                names = [d.vecsa[i].contents.name.decode().lower() for i in range(d.veccount)]
                self.idx = {nm[2:-1] if nm.startswith("v(") else nm: i
                            for i, nm in enumerate(names)}
            ix = self.idx
            vals = [d.vecsa[i].contents.creal for i in range(d.veccount)]
            t = vals[ix["time"]]
            va = np.array([vals[ix[f"{p.lower()}a"]] - vals[ix[f"{p.lower()}b"]] for p in self.ports])
            vdc = np.array([vals[ix[f"{p.lower()}p"]] for p in self.ports])
            if t > self.t_acc:
                h = t - self.t_acc
                self.flag.step(self.t_acc, h, self.v_acc, (va - self.v_acc) / h)
                self.steps += 1
                self.t_acc, self.i_acc = t, self.flag.source_current()
                self.di = self.flag.source_rate()
            self.v_acc = va
            self.t.append(t)
            self.vac.append(va)
            self.vdc.append(vdc)
        except Exception as e:  # noqa: BLE001 - reported after the run
            self.error = f"SendData: {e!r} (vectors {sorted(self.idx or [])})"


def run_ngspice(flag, ports, resistances, stop, tmax=5e-5, derivatives=False):
    """March ngspice and the FMU together; returns dict of arrays (accepted points only).
    `derivatives`: extrapolate the sources with the FMU's output derivatives between accepted
    points instead of stepping (and rolling back) the FMU at every trial time."""
    ng = NgSpice.get()
    run = (_RunDerivatives if derivatives else _Run)(flag, ports)
    lines = netlist(ports, flag.cap, resistances, stop, tmax)
    t0 = time.time()
    msgs = ng.transient(lines, run)
    wall = time.time() - t0
    if run.error:
        raise RuntimeError(run.error)
    if not run.t or run.t[-1] < stop * (1 - 1e-9):
        raise RuntimeError(f"ngspice stopped at t = {run.t[-1] if run.t else 0}: " + "\n".join(msgs[-20:]))
    return dict(t=np.array(run.t), vac=np.array(run.vac), vdc=np.array(run.vdc),
                rollbacks=run.rollbacks, fmu_steps=run.steps, wall_s=wall, netlist=lines)


# ------------------------------------------------------------ pure-Python bridge (reference)
def _diode(v):
    """Shockley diode with ngspice's gmin: current and conductance (exp limited for Newton)."""
    nvt = DIODE["N"] * VT
    x = v / nvt
    if x > 40.0:
        e = math.exp(40.0)
        i = DIODE["IS"] * (e * (1.0 + x - 40.0) - 1.0)
        g = DIODE["IS"] * e / nvt
    else:
        e = math.exp(x)
        i = DIODE["IS"] * (e - 1.0)
        g = DIODE["IS"] * e / nvt
    return i + GMIN * v, g + GMIN


def run_python_bridge(flag, resistances, stop, h=2e-5):
    """Fixed step h: the FMU steps t -> t+h holding the port voltage of t; the circuit (sheet C,
    four Shockley diodes, C0 || R, RSHUNT from each node to ground) is solved by backward Euler with Newton at t+h using the
    source current at t+h — the same coupling as the ngspice run, same diode equations."""
    n = len(resistances)
    x = np.zeros((n, 3))  # per port: va, vb, vp (ground = DC minus)
    t = 0.0
    nsteps = int(round(stop / h))
    ts, vac, vdc = [], [], []
    every = max(1, int(round(1e-3 / h)))
    for s in range(nsteps):
        v = x[:, 0] - x[:, 1]
        flag.step(t, h, v)
        t = (s + 1) * h
        isrc = flag.source_current()
        for k in range(n):
            c, r = flag.cap[k], resistances[k]
            xo = x[k].copy()
            xk = xo.copy()
            for it in range(60):
                va, vb, vp = xk
                i1, g1 = _diode(va - vp)
                i2, g2 = _diode(vb - vp)
                i3, g3 = _diode(-va)
                i4, g4 = _diode(-vb)
                ic = c * ((va - vb) - (xo[0] - xo[1])) / h
                gs = 1.0 / RSHUNT
                f = np.array([
                    -isrc[k] + ic + i1 - i3 + gs * va,
                    isrc[k] - ic + i2 - i4 + gs * vb,
                    -i1 - i2 + C0 * (vp - xo[2]) / h + vp / r + gs * vp,
                ])
                gc = c / h
                jac = np.array([
                    [gc + g1 + g3 + gs, -gc, -g1],
                    [-gc, gc + g2 + g4 + gs, -g2],
                    [-g1, -g2, g1 + g2 + C0 / h + 1.0 / r + gs],
                ])
                dx = np.linalg.solve(jac, -f)
                # limit the junction steps (like SPICE's pnjlim) to keep Newton in range
                lim = 2.0 * DIODE["N"] * VT
                dx = np.clip(dx, -max(lim, 0.1), max(lim, 0.1))
                xk = xk + dx
                if np.max(np.abs(dx)) < 1e-9:
                    break
            else:
                raise RuntimeError(f"Python bridge: Newton did not converge at t = {t}")
            x[k] = xk
        if (s + 1) % every == 0:
            ts.append(t)
            vac.append(x[:, 0] - x[:, 1])
            vdc.append(x[:, 2].copy())
    return dict(t=np.array(ts), vac=np.array(vac), vdc=np.array(vdc))


# ------------------------------------------------------- built-in Shockley bridge (stand-alone)
def shockley_load(resistance):
    """The model-file load for the same circuit (the same diode; the model file's defaults
    are the DF04S-like junction above, RS included): `kind = "shockley_bridge"`."""
    return ("{kind=\"shockley_bridge\",capacitance=%r,resistance=%r,saturation_current=%r,"
            "emission_coefficient=%r,series_resistance=%r}"
            % (C0, resistance, DIODE["IS"], DIODE["N"], DIODE["RS"]))


def run_builtin(sets, ports, resistances, force, u, tip0, stop, csv, model=MODEL):
    """`piezoflag simulate` with the built-in Shockley bridge on the chosen ports (voltage-port
    engine, no host): the stand-alone cross-check of the co-simulations. Returns the final DC
    voltages and the histories of the port and DC voltages."""
    cmd = piezoflag_command() + [
        "simulate", model, "--duration", str(stop), "--sample", "1e-3", "--csv", csv, "--json",
        "--set", f"shaker.amplitude={force}", "--set", f"initial.tip_deflection={tip0}",
        "--u", str(u)]
    for s in sets:
        cmd += ["--set", s]
    for p, r in zip(ports, resistances):
        cmd += ["--set", f"ports.{p}.load={shockley_load(r)}"]
    subprocess.run(cmd, cwd=REPO, check=True, stdout=subprocess.DEVNULL)
    data = np.genfromtxt(csv, delimiter=",", names=True)
    return dict(t=data["time_s"],
                vac=np.column_stack([data[f"{p}_voltage_v"] for p in ports]),
                vdc=np.column_stack([data[f"{p}_dc_voltage_v"] for p in ports]))


# ------------------------------------------------------------------------------- reporting
def summary(res, ports, resistances, tail=1.0):
    t = res["t"]
    sel = t >= t[-1] - min(tail, 0.5 * t[-1])
    rows = []
    for k, p in enumerate(ports):
        vac = res["vac"][sel, k]
        vdc = res["vdc"][-1, k]
        rows.append(dict(port=p, R_ohm=resistances[k], vac_amplitude_V=float(0.5 * (vac.max() - vac.min())),
                         vdc_V=float(vdc), pdc_W=float(vdc ** 2 / resistances[k]),
                         t_s=float(t[-1])))
    return rows


def plot(res, ports, resistances, title, path, ref=None):
    import matplotlib
    matplotlib.use("Agg")
    import matplotlib.pyplot as plt
    fig, ax = plt.subplots(3, 1, figsize=(9, 10), sharex=True)
    t = res["t"]
    for k, p in enumerate(ports):
        ax[0].plot(t, res["vac"][:, k], lw=0.4, label=f"{p} (ngspice)")
        ax[1].plot(t, res["vdc"][:, k], label=f"{p} (ngspice)")
        ax[2].plot(t, res["vdc"][:, k] ** 2 / resistances[k] * 1e6, label=f"{p} (ngspice)")
        if ref is not None:
            ax[1].plot(ref["t"], ref["vdc"][:, k], "--", label=f"{p} (Python bridge)")
            ax[2].plot(ref["t"], ref["vdc"][:, k] ** 2 / resistances[k] * 1e6, "--",
                       label=f"{p} (Python bridge)")
    ax[0].set_ylabel("port AC voltage (V)")
    ax[1].set_ylabel("DC voltage across C0 (V)")
    ax[2].set_ylabel("DC power V_DC²/R (µW)")
    ax[2].set_xlabel("time (s)")
    for a in ax:
        a.grid(alpha=0.3)
        a.legend(fontsize=8)
    ax[0].set_title(title)
    fig.tight_layout()
    fig.savefig(path, dpi=110)
    plt.close(fig)


def run_case(name, stop, out, force=None, u=None, compare=False, ports=None, tmax=5e-5,
             derivatives=False, fmi=2):
    case = CASES[name]
    ports = ports or list(case["ports"])
    res_ohm = [case["ports"].get(p, 750e3) for p in ports]
    force = case["force"] if force is None else force
    u = case["u"] if u is None else u
    os.makedirs(out, exist_ok=True)
    fmu = export_fmu(os.path.join(out, f"{name}_current{'_fmi3' if fmi == 3 else ''}.fmu"), case["sets"],
                     fmi=fmi)
    flag = Flag(fmu, ports, force, u, case["tip0"], name)
    res = run_ngspice(flag, ports, res_ohm, stop, tmax=tmax, derivatives=derivatives)
    flag.close()
    ref = None
    if compare:
        flag = Flag(fmu, ports, force, u, case["tip0"], name + "_py")
        ref = run_python_bridge(flag, res_ohm, stop)
        flag.close()
    label = (f"forced: shaker {force} N at 8.6 Hz" if name == "forced" else
             f"LCO: U = {u} m/s (default physics)")
    png = os.path.join(out, f"ngspice_{name}{'_fmi3' if fmi == 3 else ''}.png")
    plot(res, ports, res_ohm, f"{label}; DF04S bridge, C0 = 22 µF", png, ref)
    print(f"== {label} (FMI {fmi}.0 FMU): {stop} s, {len(res['t'])} accepted ngspice points, "
          f"{res['fmu_steps']} FMU steps, {res['rollbacks']} rollbacks, {res['wall_s']:.1f} s wall")
    rows = summary(res, ports, res_ohm)
    ref_rows = summary(ref, ports, res_ohm) if ref else None
    builtin_rows = None
    if compare:
        bi = run_builtin(case["sets"], ports, res_ohm, force, u, case["tip0"], stop,
                         os.path.join(out, f"builtin_{name}.csv"))
        builtin_rows = summary(bi, ports, res_ohm)
    for k, r in enumerate(rows):
        line = (f"{r['port']:>8}  R = {r['R_ohm'] / 1e3:.0f} kOhm  V_AC ampl {r['vac_amplitude_V']:.4f} V"
                f"  V_DC {r['vdc_V']:.5f} V  P_DC {r['pdc_W'] * 1e6:.5f} uW")
        if ref_rows:
            q = ref_rows[k]
            line += (f" | Python bridge V_DC {q['vdc_V']:.5f} V  P_DC {q['pdc_W'] * 1e6:.5f} uW"
                     f"  (diff {100 * (r['vdc_V'] / q['vdc_V'] - 1):+.3f} %)")
        if builtin_rows:
            q = builtin_rows[k]
            line += (f" | built-in Shockley bridge V_DC {q['vdc_V']:.5f} V"
                     f"  (diff {100 * (r['vdc_V'] / q['vdc_V'] - 1):+.3f} %)")
        print(line)
    print(f"wrote {png}")
    return rows, ref_rows


def main():
    ap = argparse.ArgumentParser(description=__doc__.split("\n\n")[0])
    ap.add_argument("case", choices=["forced", "lco", "both"])
    ap.add_argument("--stop", type=float, default=30.0, help="simulated time, s")
    ap.add_argument("--force", type=float, help="shaker force amplitude F0, N (forced case)")
    ap.add_argument("--u", type=float, help="flow speed, m/s (lco case)")
    ap.add_argument("--ports", help="comma list of port names (default: the case's)")
    ap.add_argument("--tmax", type=float, default=5e-5, help="ngspice maximum time step, s")
    ap.add_argument("--compare", action="store_true", help="also run the pure-Python bridge")
    ap.add_argument("--derivatives", action="store_true",
                    help="extrapolate the FMU's source currents with its output derivatives between "
                         "accepted ngspice points (no rollbacks; default: step the FMU at every trial time)")
    ap.add_argument("--fmi", type=int, choices=[2, 3], default=2,
                    help="FMI version of the exported FMU (default 2; --derivatives needs 2)")
    ap.add_argument("--out", default=os.path.join(REPO, "target", "ngspice"))
    a = ap.parse_args()
    if a.derivatives and a.fmi != 2:
        ap.error("--derivatives uses fmi2SetRealInputDerivatives/fmi2GetRealOutputDerivatives: use --fmi 2")
    if not (a.stop > 0 and math.isfinite(a.stop)):
        ap.error(f"--stop {a.stop}: expected a time > 0 s")
    ports = a.ports.split(",") if a.ports else None
    for name in (["forced", "lco"] if a.case == "both" else [a.case]):
        run_case(name, a.stop, a.out, force=a.force, u=a.u if name == "lco" else None,
                 compare=a.compare, ports=ports, tmax=a.tmax, derivatives=a.derivatives, fmi=a.fmi)


if __name__ == "__main__":
    main()
