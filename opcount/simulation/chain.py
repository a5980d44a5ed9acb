"""A serial chain (URDF / DH) in the closed-loop simulation: its plant and its compiled laws.

Everything is the chain's generated C (`opcount.codegen.chain.generate_chain`, form ``cse``):

* the plant: ``opc_mass_matrix`` and ``opc_bias`` of central.c, with the planar plant's Cholesky
  solve and RK4 (`plant.solve_rk4_source`) in one more file, plant.c::

      qdd = M(q)^-1 (tau - h(q, qd))      h = C(q, qd) qd + G(q) (+ friction where modelled)

* ``central``: ``opc_central_control``; ``distributed``: ``opc_joint_<i>_control``, one call per
  joint (the joint files are compiled only when asked for);
* ``pid``: the planar arm's C loop (`pidloop.pid_loop_text`), compiled into plant.c;
* ``recursive``: ``opc_recursive_control`` of the form ``recursive`` folder
  (`generate_chain(chain, "recursive")`, forward 1..N then backward N..1), as for the planar arm.

The parameter struct is filled from the derivation's own values (`derive_chain(...).parameters`:
mass, first moments, inertia about the joint frame's origin, gravity). A library is built once per
chain and process, and kept in the plant's cache folder keyed by the generated text and the
compiler (a later run loads it). Only the C back-end exists for a chain: there is no Python plant.
"""

from __future__ import annotations

import hashlib
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

import numpy as np

from ..codegen.build import CompiledArm, RecursiveLibrary, find_compiler, load_generated
from ..codegen.chain import generate_chain
from ..codegen.printer import chain_parameter_names
from ..codegen.recursive import load_recursive
from ..dynamics.spatial import derive_chain
from ..errors import InvalidInputError, OpcountError
from ..model.chain import Chain
from .pidloop import pid_loop_cdef, pid_loop_text
from .plant import cache_dir, keep_in_cache, solve_rk4_source

__all__ = ["CHAIN_CONTROLLERS", "ChainPlant", "chain_library", "chain_recursive_library", "make_chain_plant",
           "chain_mass_matrix", "check_chain_backend"]

#: What a chain can be simulated under (``paper`` is the planar arm's).
CHAIN_CONTROLLERS = ("distributed", "central", "pid", "recursive")

_FILL = """    double Mf[N * N], L[N][N], b[N];
    int i, j, k;
    opc_mass_matrix(p, x, Mf);
    opc_bias(p, x, x + N, b);
    for (j = 0; j < N; ++j)
        for (i = j; i < N; ++i) L[i][j] = Mf[i * N + j];   /* lower triangle of M */
"""

_DECL = "const opc_arm_params *p"
_PLANT_CDEF = """
int opc_plant_accel(const opc_arm_params *p, const double *x, const double *tau, double *qdd);
int opc_plant_rk4(const opc_arm_params *p, double *x, const double *tau, double h, int nsteps, double *trace);
"""


def plant_source() -> str:
    """plant.c of a generated chain folder: M and h from central.c, the shared solve and RK4."""
    solve = solve_rk4_source(_DECL, "p", _FILL)
    return ("/* Plant of a generated chain: opc_mass_matrix, opc_bias, Cholesky solve, RK4, and the PID\n"
            "   closed loop on it (opcount.simulation.pidloop). */\n"
            '#include <math.h>\n#include <string.h>\n#include "opcount_arm.h"\n#define N OPC_DOF\n\n'
            + solve + pid_loop_text(_DECL, "p"))


def check_chain_backend(backend: str) -> None:
    """A chain runs generated C only: ``auto`` or ``c``."""
    if backend == "python":
        raise InvalidInputError("a chain's plant and controllers run its generated C only: "
                                "--backend python is for the planar arm")


@lru_cache(maxsize=8)
def _code(chain: Chain):
    return generate_chain(chain)


@lru_cache(maxsize=16)
def chain_library(chain: Chain, part: str) -> tuple[CompiledArm, Any]:
    """The compiled generated C of `chain` and a filled ``opc_arm_params``: ``part="central"``
    (central.c with the plant) or ``"joints"`` (the joint controllers). Raises `OpcountError`
    (no compiler, a build failure)."""
    if part not in ("central", "joints"):
        raise InvalidInputError(f"unknown part {part!r}; choose central or joints")
    code = _code(chain)
    cached = _cache_paths(code, part)
    if cached is not None and all(p.is_file() for p in cached):
        compiled = CompiledArm(cached[0], cached[1].read_text())
        return compiled, _parameters(compiled, chain)
    central = part == "central"
    compiled = load_generated(code, part=part, extra_files={"plant.c": plant_source()} if central else None,
                              extra_cdef=_PLANT_CDEF + pid_loop_cdef(_DECL, chain.dof) if central else "")
    if cached is not None:
        keep_in_cache(compiled.path, compiled.declarations, *cached)
    return compiled, _parameters(compiled, chain)


@lru_cache(maxsize=8)
def chain_recursive_library(chain: Chain) -> tuple[RecursiveLibrary, Any]:
    """The compiled recursive split of `chain` (`generate_chain(chain, "recursive")`) and a filled
    ``opc_arm_params``, once per chain and process. Raises `OpcountError` (no compiler, a build failure)."""
    lib = load_recursive(generate_chain(chain, "recursive"))
    return lib, _parameters(lib, chain)


def _cache_paths(code, part: str) -> tuple[Path, Path] | None:
    """Where the library of (`code`, `part`) is kept in the plant's cache folder, keyed by the
    generated text, plant.c and the compiler; None if there is no usable cache (best effort)."""
    try:
        digest = hashlib.sha256(" ".join([part, *find_compiler()]).encode())
        for name in sorted(code.files):
            digest.update(name.encode() + b"\0" + code.files[name].encode() + b"\0")
        digest.update(plant_source().encode())
        stem = cache_dir() / f"chain-{part}-{code.dof}-{digest.hexdigest()[:16]}"
    except (OpcountError, OSError):
        return None
    return stem.with_suffix(".so"), stem.with_suffix(".cdef")


def _parameters(compiled: CompiledArm | RecursiveLibrary, chain: Chain):
    """``opc_arm_params`` with the chain's values (what is symbolic in the generated C)."""
    ffi = compiled.ffi
    params = ffi.new("opc_arm_params *")
    values = {}
    for control_law in (True, False):
        values.update(derive_chain(chain, control_law=control_law).parameters)
    names = chain_parameter_names(values)
    fields = {name for name, _ in ffi.typeof("opc_arm_params").fields}
    filled = set()
    for sym, c_name in names.items():
        stem, idx = c_name[3:-1].split("[")
        if stem in fields:  # a recursive folder's struct holds the control law's parameters only
            getattr(params, stem)[int(idx)] = float(values[sym])
            filled.add(stem)
    if "g" in fields and not any(s.name.startswith("g_") for s in values):
        params.g[0:3] = list(chain.gravity)
        filled.add("g")
    if fields - filled:  # a field left at 0 would simulate another robot without a word
        raise OpcountError(f"internal: no value for parameter field(s) {', '.join(sorted(fields - filled))} "
                           "of the generated struct")
    return params


@dataclass(frozen=True)
class ChainPlant:
    """The true dynamics of `chain` (its generated M and h), ready to integrate; the interface of
    `plant.ArmPlant` (``dof``, ``backend``, ``accel``, ``integrator``) plus ``mass_matrix``."""

    chain: Chain
    backend: str = "c"
    _handle: Any = field(default=None, repr=False, compare=False)
    fallback: str | None = field(default=None, compare=False)

    @property
    def dof(self) -> int:
        return self.chain.dof

    def pid_loop(self):
        """``(ffi, lib, (params,))`` for `pidloop.run_pid_loop`: the PID loop compiled with this plant."""
        compiled, params = self._handle
        return compiled.ffi, compiled.lib, (params,)

    def mass_matrix(self, q) -> np.ndarray:
        compiled, params = self._handle
        n = self.dof
        out = np.empty(n * n)
        q = np.ascontiguousarray(q, dtype=float).reshape(n)
        compiled.lib.opc_mass_matrix(params, compiled.ffi.from_buffer("double[]", q),
                                     compiled.ffi.from_buffer("double[]", out))
        return out.reshape(n, n)

    def accel(self, q, qd, tau) -> np.ndarray:
        """qdd = M(q)^-1 (tau - h(q, qd)); raises `OpcountError` if M is not positive definite."""
        compiled, params = self._handle
        ffi, n = compiled.ffi, self.dof
        x = np.concatenate([np.asarray(q, float).reshape(n), np.asarray(qd, float).reshape(n)])
        tau = np.ascontiguousarray(tau, dtype=float).reshape(n)
        out = np.empty(n)
        if compiled.lib.opc_plant_accel(params, ffi.from_buffer("double[]", x), ffi.from_buffer("double[]", tau),
                                        ffi.from_buffer("double[]", out)):
            raise OpcountError("mass matrix is not positive definite (state not finite?)")
        return out

    def integrator(self, x: np.ndarray, trace: np.ndarray):
        """As `plant.ArmPlant.integrator`: ``step(tau, h, nsteps, row) -> bad``, one C call."""
        n = self.dof
        if x.dtype != np.float64 or x.shape != (2 * n,) or not x.flags.c_contiguous:
            raise ValueError("x must be a contiguous float64 array of length 2N")
        if trace.dtype != np.float64 or trace.ndim != 2 or trace.shape[1] != 2 * n or not trace.flags.c_contiguous:
            raise ValueError("trace must be a contiguous float64 array of shape (rows, 2N)")
        compiled, params = self._handle
        ffi = compiled.ffi
        tau_buf = ffi.new("double[]", n)
        x_ptr = ffi.from_buffer("double[]", x)
        base = ffi.cast("double *", ffi.from_buffer("double[]", trace))
        rk4 = compiled.lib.opc_plant_rk4
        rows, width = trace.shape[0], 2 * n
        keep = (x, trace, compiled)

        def step(tau, h, nsteps, row, _keep=keep):
            if row + nsteps > rows:
                raise IndexError("trace is full")
            tau_buf[0:n] = tau
            return rk4(params, x_ptr, tau_buf, h, nsteps, base + row * width)

        return step


def make_chain_plant(chain: Chain, backend: str = "auto") -> ChainPlant:
    """The plant of `chain` (generated C; ``backend`` ``auto`` or ``c``)."""
    check_chain_backend(backend)
    return ChainPlant(chain, "c", chain_library(chain, "central"))


def chain_mass_matrix(chain: Chain, q) -> np.ndarray:
    """M(q) of `chain` by its generated ``opc_mass_matrix``."""
    return make_chain_plant(chain).mass_matrix(q)
