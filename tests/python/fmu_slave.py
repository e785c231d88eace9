"""An FMU (FMI 2.0 or FMI 3.0 Co-Simulation) driven through fmpy's FMU2Slave or FMU3Slave as a
co-simulation host drives it: instantiated, experiment set up at t = 0 and left in initialisation
mode for the caller's parameters. Shared by check_fmu.py, bench_coupling.py and
examples/ngspice_bridge.py.

Variables are addressed by name through one interface for both versions:

* a scalar by its name (`U`, `tip.deflection`, `modes`, `nonlinear.stiffness`, ...);
* a per-port or per-mode quantity by its array name (`port.v`, `port.R`, `q`, `f`, ...): one array
  variable where the FMU declares one (FMI 3, the `arrays` port layout), else the indexed scalars
  `port[1].v` ... `port[P].v` (FMI 2, and the per-port quantities of the FMI 3 `scalars` port
  layout; the index removed from the name gives the array name), element k-1 being index k.

`get` returns a float/int/bool for a scalar and a NumPy array for an array; `set` takes the same.
`fmu`, `vr` and `refs` give the raw fmpy object and value references for version-specific calls.
"""
import re
from ctypes import byref

import numpy as np
from fmpy import extract, read_model_description
from fmpy.fmi2 import FMU2Slave, fmi2FMUstate
from fmpy.fmi3 import FMU3Slave, fmi3Float64, fmi3FMUState, fmi3Int32, fmi3ValueReference

_INDEXED = re.compile(r"^(.*?)\[(\d+)\](.*)$")

# fmpy accessor suffix per variable type (Enumerations go through Integer / Int64)
_ACCESSOR = {"Real": "Real", "Integer": "Integer", "Boolean": "Boolean", "Enumeration": "Integer"}
_ACCESSOR3 = {"Float64": "Float64", "Float32": "Float32", "Int32": "Int32", "Int64": "Int64",
              "Boolean": "Boolean", "Enumeration": "Int64", "UInt64": "UInt64", "Int8": "Int8",
              "UInt8": "UInt8", "Int16": "Int16", "UInt16": "UInt16", "UInt32": "UInt32"}


def fmi_version(md):
    return 3 if md.fmiVersion.startswith("3.") else 2


def indexed_groups(md):
    """Indexed scalars (FMI 2, or FMI 3 scalars) grouped as arrays: {array name: [variable, ...] by index 1..n}.
    Only complete groups (indices 1..n without gaps) are returned."""
    groups = {}
    for v in md.modelVariables:
        m = _INDEXED.match(v.name)
        if m:
            groups.setdefault(m.group(1) + m.group(3), {})[int(m.group(2))] = v
    out = {}
    for name, by_index in groups.items():
        n = len(by_index)
        if sorted(by_index) == list(range(1, n + 1)):
            out[name] = [by_index[k] for k in range(1, n + 1)]
    return out


class Slave:
    def __init__(self, path, name, unzip_dir=None, start_time=0.0):
        """path: the .fmu; name: the instance name; unzip_dir: an already extracted copy (several
        instances then share one loaded library)."""
        self._describe(read_model_description(path, validate=False))  # validation: check_fmu.py
        self.dir = unzip_dir or extract(path)
        cls = FMU3Slave if self.version == 3 else FMU2Slave
        self.fmu = cls(guid=self.md.guid, unzipDirectory=self.dir,
                       modelIdentifier=self.md.coSimulation.modelIdentifier, instanceName=name)
        self.fmu.instantiate()
        if self.version == 3:
            self.fmu.enterInitializationMode(startTime=start_time)
        else:
            self.fmu.setupExperiment(startTime=start_time)
            self.fmu.enterInitializationMode()

    def _describe(self, md):
        self.md = md
        self.version = fmi_version(md)
        self.vars = {v.name: v for v in md.modelVariables}
        self.vr = {v.name: v.valueReference for v in md.modelVariables}
        self.groups = indexed_groups(md)

    @classmethod
    def bind(cls, md, fmu):
        """The name-based access to an fmpy instance created elsewhere (e.g. by simulate_fmu)."""
        s = cls.__new__(cls)
        s._describe(md)
        s.fmu = fmu
        return s

    # ------------------------------------------------------------------ variables by name
    def refs(self, pattern, n):
        return [self.vr[pattern.format(k + 1)] for k in range(n)]

    def variable(self, name):
        """The model description's variable of a name (of an indexed group: its first element)."""
        v = self.vars.get(name)
        return v if v is not None else self.groups[name][0]

    def size(self, name):
        """Number of elements: 1 for a scalar, the array length otherwise."""
        v = self.vars.get(name)
        if v is not None:
            return int(np.prod(v.shape)) if v.shape else 1
        return len(self.groups[name])

    def _access(self, name):
        """(accessor suffix, value references, element count, is array) of a name."""
        v = self.vars.get(name)
        table = _ACCESSOR3 if self.version == 3 else _ACCESSOR
        if v is not None:
            if v.shape:
                return table[v.type], [v.valueReference], int(np.prod(v.shape)), True
            return table[v.type], [v.valueReference], 1, False
        if name in self.groups:
            vs = self.groups[name]
            return table[vs[0].type], [v.valueReference for v in vs], len(vs), True
        raise KeyError(f"{name!r}: no such variable or array in {self.md.modelName}")

    def get(self, name):
        kind, vrs, n, array = self._access(name)
        getter = getattr(self.fmu, "get" + kind)
        values = getter(vrs, n) if self.version == 3 else getter(vrs)
        return np.array(values) if array else values[0]

    def set(self, name, value):
        kind, vrs, n, array = self._access(name)
        values = np.broadcast_to(value, (n,)).tolist() if array else [value]
        getattr(self.fmu, "set" + kind)(vrs, values)

    def set_all(self, values):
        for name, value in values.items():
            self.set(name, value)

    def output_derivative(self, name, order=1):
        """The order-th time derivative of an output (a NumPy array for an array variable).
        FMI 3: fmi3GetOutputDerivatives with nValues = the element count (fmpy 0.3.32's
        FMU3Slave.getOutputDerivatives passes nValues = the number of value references, which
        the FMU refuses with fmi3Error for an array variable)."""
        kind, vrs, n, array = self._access(name)
        if self.version == 3:
            values = (fmi3Float64 * n)()
            self.fmu.fmi3GetOutputDerivatives(self.fmu.component, (fmi3ValueReference * len(vrs))(*vrs),
                                              len(vrs), (fmi3Int32 * len(vrs))(*[order] * len(vrs)),
                                              values, n)
            values = list(values)
        else:
            values = self.fmu.getRealOutputDerivatives(vrs, [order] * len(vrs))
        return np.array(values) if array else values[0]

    # ---------------------------------------------------------------------- life cycle
    def exit_init(self):
        self.fmu.exitInitializationMode()

    def step(self, t, h):
        """One communication step from t to t + h (raises on a status other than OK)."""
        if self.version == 3:
            _, terminate, _, _ = self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)
            if terminate:
                raise RuntimeError(f"fmi3DoStep({t}, {h}) asked to terminate the simulation")
        else:
            self.fmu.doStep(currentCommunicationPoint=t, communicationStepSize=h)

    # ---------------------------------------------------------------------- FMU state
    def get_state(self, state=None):
        """The FMU state; with `state` given, that state is overwritten (one buffer reused)."""
        if self.version == 3:
            state = fmi3FMUState() if state is None else state
            self.fmu.fmi3GetFMUState(self.fmu.component, byref(state))
        else:
            state = fmi2FMUstate() if state is None else state
            self.fmu.fmi2GetFMUstate(self.fmu.component, byref(state))
        return state

    # fmpy's FMU2Slave also answers to the FMI 3 names of these calls
    def set_state(self, state):
        self.fmu.setFMUState(state)

    def free_state(self, state):
        self.fmu.freeFMUState(state)

    def serialize(self, state):
        return self.fmu.serializeFMUState(state)

    def deserialize(self, data):
        return self.fmu.deserializeFMUState(data)

    def close(self):
        self.fmu.terminate()
        self.fmu.freeInstance()
