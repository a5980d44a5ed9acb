"""Compile generated C controllers with the system compiler and call them from Python.

The very files `opcount generate` writes are compiled into a shared library
(``cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -fPIC -shared *.c -lm``, run
with `subprocess`, never a shell) and loaded with cffi in ABI mode; the cffi
declarations are the generated headers themselves, preprocessed by the same
compiler (``cc -E -P``), so Python sees exactly the C prototypes.

API::

    from opcount.codegen import generate
    from opcount.cbuild import load_generated, load_folder, Gains, ControlInputs

    lib = load_generated(generate(3))             # or load_folder("out/") for a written folder
    lib.dof                                       # 3
    lib.inverse_dynamics(arm, q, qd, qdd)         # ndarray (N,): opc_inverse_dynamics
    gains = Gains(kp=[100] * 3, kv=[20] * 3)
    inputs = ControlInputs(q, qd, q_des, qd_des, qdd_des)
    lib.central_control(arm, gains, inputs)       # ndarray (N,): opc_central_control
    lib.joint_control(2, arm, gains, inputs)      # float: opc_joint_2_control (i = 1..N)
    lib.joint_controls(arm, gains, inputs)        # ndarray (N,): every opc_joint_<i>_control
    lib.ffi, lib.lib                              # raw cffi access (e.g. the message functions)

`arm` is anything with ``masses``, ``lengths`` and ``gravity`` (a `PlanarArm`);
for code generated with baked parameters it is passed but not read. Arrays are
converted with ``numpy.asarray(..., float)`` and must have N entries; gains must be
finite and >= 0 (checked when `Gains` is made). The library is built into a private
temporary folder that lives as long as the object. No compiler gives `CompilerNotFound`;
a failed compile, or a compiler that writes no library, gives `BuildError` with the
compiler's first lines of output. Both are `OpcountError`.

`load_folder` on a folder of ``opcount generate --form recursive`` returns an
`opcount.recursive_codegen.RecursiveLibrary` (``lib.torques(arm, kp, kv, q, qd, q_des,
qd_des, qdd_des)``): that form has its own chain of steps, not the functions above.
"""

from __future__ import annotations

import contextlib
import math
import operator
import os
import shlex
import shutil
import signal
import subprocess
import tempfile
import weakref
from collections.abc import Sequence
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..errors import InvalidInputError, OpcountError
from ..model.arm import check_vector

__all__ = [
    "CompilerNotFound",
    "BuildError",
    "STRICT_FLAGS",
    "Gains",
    "ControlInputs",
    "CompiledArm",
    "find_compiler",
    "compile_folder",
    "load_folder",
    "load_generated",
    "run_child",
]

#: The flags the generated code must compile clean under.
STRICT_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")

_HEADERS = ("opcount_arm.h", "messages.h")


class CompilerNotFound(OpcountError):
    """No C compiler: neither $CC nor cc, gcc or clang on the PATH."""


class BuildError(OpcountError):
    """The compiler rejected the generated code."""


def find_compiler(cc: str | Sequence[str] | None = None) -> list[str]:
    """The compiler command: `cc` if given, else $CC, else the first of cc, gcc, clang on the PATH."""
    if cc is None:
        cc = os.environ.get("CC") or next((c for c in ("cc", "gcc", "clang") if shutil.which(c)), None)
        if cc is None:
            raise CompilerNotFound("no C compiler found: install gcc or clang, or set CC")
    argv = shlex.split(cc) if isinstance(cc, str) else list(cc)
    if not argv or shutil.which(argv[0]) is None:
        raise CompilerNotFound(f"C compiler {argv[0] if argv else cc!r} not found")
    return argv


def run_child(argv: list[str], stdin: str | None = None) -> subprocess.CompletedProcess:
    """Run a compiler (never a shell) and capture its output; it ends with us.

    The child gets its own process group, and any exception here (KeyboardInterrupt from Ctrl-C or
    SIGTERM included) kills that whole group (the driver and its ``cc1``, ``as``, ``ld``) and waits
    for it, so no compiler outlives an interrupted opcount. Raises OSError if it cannot be started.
    """
    proc = subprocess.Popen(argv, stdin=subprocess.PIPE if stdin is not None else subprocess.DEVNULL,
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE, text=True, process_group=0)
    try:
        out, err = proc.communicate(stdin)
    except BaseException:
        try:
            os.killpg(proc.pid, signal.SIGKILL)
        except OSError:  # already gone
            pass
        proc.wait()
        raise
    return subprocess.CompletedProcess(argv, proc.returncode, out, err)


def _run(argv: list[str], what: str, stdin: str | None = None) -> str:
    try:
        done = run_child(argv, stdin)
    except FileNotFoundError:
        raise CompilerNotFound(f"C compiler {argv[0]!r} not found") from None
    if done.returncode != 0:
        lines = (done.stderr or done.stdout).strip().splitlines()[:12]
        raise BuildError(f"{what} failed ({' '.join(argv[:1])} exit {done.returncode}):\n" + "\n".join(lines))
    return done.stdout


def compile_folder(folder: str | Path, output: str | Path, cc=None, flags: Sequence[str] = STRICT_FLAGS,
                   extra: Sequence[str] = ()) -> Path:
    """Compile every ``*.c`` of a generated `folder` into the shared library `output`.

    Parameters
    ----------
    folder : path
        A folder written by `opcount generate` (or `codegen.write_generated`).
    output : path
        The ``.so`` to create.
    cc : str or list of str, optional
        Compiler command (default: `find_compiler`).
    flags : sequence of str
        Warning and language flags; the default treats every warning as an error.
    extra : sequence of str
        More flags (e.g. ``["-fsanitize=address,undefined"]``).
    """
    folder = Path(folder)
    sources = sorted(str(p) for p in folder.glob("*.c"))
    if not sources or not (folder / "opcount_arm.h").is_file():
        raise BuildError(f"{folder} holds no generated controllers (opcount_arm.h and *.c)")
    compiler = find_compiler(cc)
    argv = [*compiler, *flags, *extra, "-fPIC", "-shared", "-I", str(folder), *sources, "-o", str(output), "-lm"]
    _run(argv, "compiling the generated C")
    if not Path(output).is_file():  # e.g. CC="gcc -fsyntax-only": exit 0, nothing written
        raise BuildError(f"compiling the generated C: the compiler ({' '.join(compiler)}) exited 0 "
                         f"but produced no library")
    return Path(output)


def _declarations(folder: Path, cc=None) -> str:
    """The generated headers preprocessed into plain C declarations (what ffi.cdef reads)."""
    stub = "".join(f'#include "{h}"\n' for h in _HEADERS if (folder / h).is_file())
    return _run([*find_compiler(cc), "-E", "-P", "-I", str(folder), "-x", "c", "-"], "preprocessing", stub)


def _gains(name: str, values) -> tuple[float, ...]:
    try:
        out = None if isinstance(values, (str, bytes)) else tuple(float(v) for v in values)
    except (TypeError, ValueError, OverflowError):
        out = None
    if out is None:
        raise InvalidInputError(f"gains {name} must be a sequence of numbers, one per joint, got {values!r}")
    bad = [v for v in out if not (math.isfinite(v) and v >= 0)]
    if bad:
        raise InvalidInputError(f"gains {name} must be finite and >= 0, got {bad[0]:g}")
    return out


@dataclass(frozen=True)
class Gains:
    """Per-joint gains of the control law: kp (position), kv (velocity), each finite and >= 0
    (stored as tuples of floats; checked once here, so a call pays nothing for it)."""

    kp: Sequence[float]
    kv: Sequence[float]

    def __post_init__(self) -> None:
        object.__setattr__(self, "kp", _gains("kp", self.kp))
        object.__setattr__(self, "kv", _gains("kv", self.kv))


@dataclass(frozen=True)
class ControlInputs:
    """Measured state and desired trajectory of every joint."""

    q: Sequence[float]
    qd: Sequence[float]
    q_des: Sequence[float]
    qd_des: Sequence[float]
    qdd_des: Sequence[float]


class CompiledArm:
    """A loaded library of generated controllers (see the module docstring)."""

    def __init__(self, library: Path, declarations: str, workdir: tempfile.TemporaryDirectory | None = None):
        import cffi

        self.ffi = cffi.FFI()
        self.ffi.cdef(declarations)
        try:
            self.lib = self.ffi.dlopen(str(library))
        except OSError as exc:
            raise BuildError(f"cannot load the compiled library {library}: {exc}") from None
        self.path = Path(library)
        self._workdir = workdir  # keeps the temporary build folder alive with the object
        if workdir is not None:  # removed with the object (or at exit), explicitly: no ResourceWarning
            weakref.finalize(self, workdir.cleanup)
        self.dof = self.ffi.typeof("opc_inputs").fields[0][1].type.length
        self._joints = [getattr(self.lib, f"opc_joint_{i}_control") for i in range(1, self.dof + 1)]

    def __repr__(self) -> str:
        return f"CompiledArm(dof={self.dof}, path={str(self.path)!r})"

    def _vec(self, name: str, x) -> list[float]:
        return check_vector(name, x, self.dof)

    def _params(self, arm):
        return self.ffi.new("opc_arm_params *", {
            "m": self._vec("masses", arm.masses), "l": self._vec("lengths", arm.lengths),
            "g": float(arm.gravity),
        })

    def _gains(self, gains: Gains):
        return self.ffi.new("opc_gains *", {"kp": self._vec("kp", gains.kp), "kv": self._vec("kv", gains.kv)})

    def _inputs(self, inputs: ControlInputs):
        return self.ffi.new("opc_inputs *", {
            name: self._vec(name, getattr(inputs, name)) for name in ("q", "qd", "q_des", "qd_des", "qdd_des")
        })

    def inverse_dynamics(self, arm, q, qd, qdd) -> np.ndarray:
        """tau = M(q) qdd + C(q, qd) + G(q) by the compiled ``opc_inverse_dynamics``."""
        tau = self.ffi.new("double[]", self.dof)
        self.lib.opc_inverse_dynamics(
            self._params(arm), self._vec("q", q), self._vec("qd", qd), self._vec("qdd", qdd), tau
        )
        return np.frombuffer(self.ffi.buffer(tau), dtype=float).copy()

    def central_control(self, arm, gains: Gains, inputs: ControlInputs) -> np.ndarray:
        """All torques of Eq. 4 by the compiled ``opc_central_control``."""
        tau = self.ffi.new("double[]", self.dof)
        self.lib.opc_central_control(self._params(arm), self._gains(gains), self._inputs(inputs), tau)
        return np.frombuffer(self.ffi.buffer(tau), dtype=float).copy()

    def joint_control(self, i: int, arm, gains: Gains, inputs: ControlInputs) -> float:
        """tau_i of Eq. 4 by the compiled ``opc_joint_<i>_control`` (i = 1..N)."""
        try:
            k = None if isinstance(i, bool) else operator.index(i)  # an integer; not '1', 1.0 or True
        except TypeError:
            k = None
        if k is None or not 1 <= k <= self.dof:
            raise InvalidInputError(f"joint must be 1..{self.dof}, got {i!r}")
        return float(self._joints[k - 1](self._params(arm), self._gains(gains), self._inputs(inputs)))

    def joint_controls(self, arm, gains: Gains, inputs: ControlInputs) -> np.ndarray:
        """Every joint controller's torque, each from its own function."""
        p, k, x = self._params(arm), self._gains(gains), self._inputs(inputs)
        return np.array([float(f(p, k, x)) for f in self._joints])


def load_folder(folder: str | Path, cc=None, extra: Sequence[str] = ()):
    """Compile a generated folder into a private temporary folder and load it: a `CompiledArm`,
    or for the ``recursive`` form (no ``opc_inputs``; ``opc_recursive_control``) an
    `opcount.recursive_codegen.RecursiveLibrary`, which is built with the default compiler."""
    folder = Path(folder)
    declarations = _declarations(folder, cc) if (folder / "opcount_arm.h").is_file() else None
    if declarations is not None and "opc_inputs" not in declarations:
        if "opc_recursive_control" not in declarations:
            raise InvalidInputError(f"{folder}/opcount_arm.h declares no opc_inputs: not generated controllers")
        if cc is not None or extra:
            raise InvalidInputError(f"{folder} holds the recursive form: it is built as a RecursiveLibrary with "
                                    f"the default compiler ($CC), so cc and extra do not apply")
        from .recursive import RecursiveLibrary

        return RecursiveLibrary(folder, tempfile.TemporaryDirectory(prefix="opcount-recursive-"))
    work = tempfile.TemporaryDirectory(prefix="opcount-build-")
    with _removed_on_error(work):
        library = compile_folder(folder, Path(work.name) / "libopcount_arm.so", cc=cc, extra=extra)
        return CompiledArm(library, declarations, work)  # compile_folder refused a folder without the header


def load_generated(code, cc=None, extra: Sequence[str] = ()) -> CompiledArm:
    """Write a `codegen.GeneratedCode` to a temporary folder, compile it and load it."""
    work = tempfile.TemporaryDirectory(prefix="opcount-build-")
    with _removed_on_error(work):
        src = Path(work.name) / "src"
        src.mkdir()
        for name, text in code.files.items():
            (src / name).write_text(text, encoding="utf-8")
        library = compile_folder(src, Path(work.name) / "libopcount_arm.so", cc=cc, extra=extra)
        return CompiledArm(library, _declarations(src, cc), work)


@contextlib.contextmanager
def _removed_on_error(work: tempfile.TemporaryDirectory):
    """A build folder is removed at once when the build fails or is interrupted (not at exit)."""
    try:
        yield
    except BaseException:
        work.cleanup()
        raise
