"""Compile generated C controllers with the system compiler and call them from Python.

The very files `opcount generate` writes are compiled into a shared library
(``cc -std=c99 -O2 -Wall -Wextra -Werror -pedantic -fPIC -c`` per file, as many at
once as there are processors, then ``cc -shared *.o -lm``; run with `subprocess`,
never a shell) and loaded with cffi in ABI mode; ``load_generated(code, part=...)``
compiles only the central controller or only the joint controllers (`part_sources`); the cffi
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
from collections.abc import Callable, Iterable, Mapping, Sequence
from concurrent.futures import ThreadPoolExecutor, as_completed
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..arguments import finite_result, instance, items, optional_callable, path_argument, real
from ..errors import InvalidInputError, OpcountError, shown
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
    "part_sources",
    "PARTS",
    "run_child",
]

#: The flags the generated code must compile clean under.
STRICT_FLAGS = ("-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic")

_HEADERS = ("opcount_arm.h", "messages.h")

#: What `load_generated` can build: everything, the central controller, the joint controllers.
PARTS = ("all", "central", "joints")
TRIG_SOURCE = "opcount_trig.c"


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
                   extra: Sequence[str] = (), sources: Sequence[str] | None = None, jobs: int | None = None,
                   progress: Callable[[Iterable, int], Iterable] | None = None) -> Path:
    """Compile the ``*.c`` of a generated `folder` (or only `sources`) into the shared library `output`.

    Each file is compiled to an object on its own, `jobs` at a time (default: one per processor),
    then the objects are linked with ``-lm``.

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
    sources : sequence of str, optional
        File names in `folder` to compile (default: every ``*.c``), e.g. from `part_sources`.
    jobs : int, optional
        Compilers run at once.
    progress : callable, optional
        ``progress(iterable, total)`` wraps the files as they finish (a progress bar).
    """
    folder = Path(folder)
    names = sorted(p.name for p in folder.glob("*.c")) if sources is None else list(sources)
    missing = [n for n in names if not (folder / n).is_file()]
    if not names or missing or not (folder / "opcount_arm.h").is_file():
        what = f" (missing: {', '.join(missing)})" if missing else ""
        raise BuildError(f"{folder} holds no generated controllers (opcount_arm.h and *.c){what}")
    compiler = find_compiler(cc)
    objects = Path(tempfile.mkdtemp(prefix=".objects-", dir=Path(output).parent))
    try:
        def one(name: str) -> str:
            obj = str(objects / (name[:-2] + ".o"))
            _run([*compiler, *flags, *extra, "-fPIC", "-I", str(folder), "-c", str(folder / name), "-o", obj],
                 f"compiling {name}")
            if not os.path.isfile(obj):  # e.g. CC="gcc -fsyntax-only": exit 0, nothing written
                raise BuildError(f"compiling the generated C: the compiler ({' '.join(compiler)}) exited 0 "
                                 f"but produced no library ({name} gave no object file)")
            return obj

        workers = max(1, min(len(names), jobs or os.cpu_count() or 1))
        with ThreadPoolExecutor(workers) as pool:
            futures = [pool.submit(one, n) for n in names]
            done = as_completed(futures)
            try:
                for future in (progress(done, len(names)) if progress else done):
                    future.result()
            except BaseException:
                for f in futures:
                    f.cancel()
                raise
        objs = [str(objects / (n[:-2] + ".o")) for n in names]
        _run([*compiler, *extra, "-shared", *objs, "-o", str(output), "-lm"], "linking the generated C")
    finally:
        shutil.rmtree(objects, ignore_errors=True)
    if not Path(output).is_file():  # e.g. CC="gcc -fsyntax-only": exit 0, nothing written
        raise BuildError(f"compiling the generated C: the compiler ({' '.join(compiler)}) exited 0 "
                         f"but produced no library")
    return Path(output)


def _declarations(folder: Path, cc=None) -> str:
    """The generated headers preprocessed into plain C declarations (what ffi.cdef reads)."""
    stub = "".join(f'#include "{h}"\n' for h in _HEADERS if (folder / h).is_file())
    return _run([*find_compiler(cc), "-E", "-P", "-I", str(folder), "-x", "c", "-"], "preprocessing", stub)


def _ffi_for(declarations: str):
    """A cffi FFI that knows the generated declarations; one line, not cffi's traceback, if it
    cannot read them (they are opcount's own, so that is a bug or a tampered folder)."""
    import cffi

    ffi = cffi.FFI()
    try:
        ffi.cdef(declarations)
    except (cffi.CDefError, cffi.FFIError) as exc:
        first = str(exc).strip().splitlines()[0] if str(exc).strip() else type(exc).__name__
        raise BuildError(f"the generated header holds declarations cffi cannot read: {first[:200]}") from None
    return ffi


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

    def __post_init__(self) -> None:
        # one finite number per joint, the same count in each; stored as tuples (a call checks the count)
        for name in ("q", "qd", "q_des", "qd_des", "qdd_des"):
            value = getattr(self, name)
            n = len(value) if hasattr(value, "__len__") and not isinstance(value, (str, bytes)) else 0
            object.__setattr__(self, name, tuple(check_vector(name, value, max(n, 1))))
        if len({len(getattr(self, name)) for name in ("q", "qd", "q_des", "qd_des", "qdd_des")}) != 1:
            raise InvalidInputError("q, qd, q_des, qd_des and qdd_des must have one entry per joint each, "
                                    "the same count")


_CAUSE = "the arm's masses and lengths, the rates, accelerations or gains"


class CompiledArm:
    """A loaded library of generated controllers (see the module docstring)."""

    def __init__(self, library: Path, declarations: str, workdir: tempfile.TemporaryDirectory | None = None):

        self.ffi = _ffi_for(declarations)
        self.declarations = declarations
        try:
            self.lib = self.ffi.dlopen(str(library))
        except OSError as exc:
            raise BuildError(f"cannot load the compiled library {library}: {exc}") from None
        self.path = Path(library)
        self._workdir = workdir  # keeps the temporary build folder alive with the object
        if workdir is not None:  # removed with the object (or at exit), explicitly: no ResourceWarning
            weakref.finalize(self, workdir.cleanup)
        self.dof = self.ffi.typeof("opc_inputs").fields[0][1].type.length
        self._joint_fns: list | None = None  # looked up on first use: a library may hold central.c only

    @property
    def joint_functions(self) -> list:
        """The cffi functions opc_joint_1_control .. opc_joint_N_control (looked up on first use)."""
        if self._joint_fns is None:
            try:
                self._joint_fns = [getattr(self.lib, f"opc_joint_{i}_control") for i in range(1, self.dof + 1)]
            except AttributeError:
                raise InvalidInputError(f"{self.path} was built without the joint controllers "
                                        "(it was loaded with part=\"central\")") from None
        return self._joint_fns

    def __repr__(self) -> str:
        return f"CompiledArm(dof={self.dof}, path={str(self.path)!r})"

    def _vec(self, name: str, x) -> list[float]:
        return check_vector(name, x, self.dof)

    def _params(self, arm):
        if not all(hasattr(arm, a) for a in ("masses", "lengths", "gravity")):  # duck-typed: see the module
            raise InvalidInputError(f"arm must be a PlanarArm (masses, lengths, gravity), got "
                                    f"{type(arm).__name__} {shown(arm)}")
        return self.ffi.new("opc_arm_params *", {
            "m": self._vec("masses", arm.masses), "l": self._vec("lengths", arm.lengths),
            "g": real("arm gravity", arm.gravity),
        })

    def _gains(self, gains: Gains):
        instance("gains", gains, Gains)
        return self.ffi.new("opc_gains *", {"kp": self._vec("kp", gains.kp), "kv": self._vec("kv", gains.kv)})

    def _inputs(self, inputs: ControlInputs):
        instance("inputs", inputs, ControlInputs)
        return self.ffi.new("opc_inputs *", {
            name: self._vec(name, getattr(inputs, name)) for name in ("q", "qd", "q_des", "qd_des", "qdd_des")
        })

    def inverse_dynamics(self, arm, q, qd, qdd) -> np.ndarray:
        """tau = M(q) qdd + C(q, qd) + G(q) by the compiled ``opc_inverse_dynamics``."""
        tau = self.ffi.new("double[]", self.dof)
        self.lib.opc_inverse_dynamics(
            self._params(arm), self._vec("q", q), self._vec("qd", qd), self._vec("qdd", qdd), tau
        )
        return finite_result("the torques", np.frombuffer(self.ffi.buffer(tau), dtype=float).copy(), _CAUSE)

    def central_control(self, arm, gains: Gains, inputs: ControlInputs) -> np.ndarray:
        """All torques of Eq. 4 by the compiled ``opc_central_control``."""
        tau = self.ffi.new("double[]", self.dof)
        self.lib.opc_central_control(self._params(arm), self._gains(gains), self._inputs(inputs), tau)
        return finite_result("the torques", np.frombuffer(self.ffi.buffer(tau), dtype=float).copy(), _CAUSE)

    def joint_control(self, i: int, arm, gains: Gains, inputs: ControlInputs) -> float:
        """tau_i of Eq. 4 by the compiled ``opc_joint_<i>_control`` (i = 1..N)."""
        try:
            k = None if isinstance(i, bool) else operator.index(i)  # an integer; not '1', 1.0 or True
        except TypeError:
            k = None
        if k is None or not 1 <= k <= self.dof:
            raise InvalidInputError(f"joint must be 1..{self.dof}, got {i!r}")
        tau = float(self.joint_functions[k - 1](self._params(arm), self._gains(gains), self._inputs(inputs)))
        return finite_result("the torque", tau, _CAUSE)

    def joint_controls(self, arm, gains: Gains, inputs: ControlInputs) -> np.ndarray:
        """Every joint controller's torque, each from its own function."""
        p, k, x = self._params(arm), self._gains(gains), self._inputs(inputs)
        return finite_result("the torques", np.array([float(f(p, k, x)) for f in self.joint_functions]), _CAUSE)


class RecursiveLibrary:
    """The generated recursive controllers, compiled and loaded through cffi.

    ``control(arm, kp, kv, q, qd, q_des, qd_des, qdd_des)`` runs ``opc_recursive_control``
    (the chain of forward and backward steps) and returns the N torques.
    """

    def __init__(self, folder: Path, workdir: tempfile.TemporaryDirectory) -> None:

        try:
            library = compile_folder(folder, Path(workdir.name) / "libopcount_recursive.so")
            done = run_child([*find_compiler(), "-E", "-P", "-I", str(folder), "-x", "c", "-"],
                             '#include "opcount_arm.h"\n')
        except BaseException:
            workdir.cleanup()  # now, not at exit
            raise
        if done.returncode != 0:
            raise BuildError(f"preprocessing opcount_arm.h failed: {done.stderr.strip()[:300]}")
        self.ffi = _ffi_for(done.stdout)
        self.lib = self.ffi.dlopen(str(library))
        self._workdir = workdir
        if workdir is not None:  # removed with the object (or at exit), explicitly: no ResourceWarning
            weakref.finalize(self, workdir.cleanup)
        self.dof = self.ffi.typeof("opc_gains").fields[0][1].type.length  # a chain's params may be baked
        self._state = self.ffi.new("opc_joint_state[]", self.dof)
        self._tau = self.ffi.new("double[]", self.dof)

    def params(self, arm, kp: Sequence[float], kv: Sequence[float]):
        p = self.ffi.new("opc_arm_params *", {"m": [float(x) for x in arm.masses],
                                              "l": [float(x) for x in arm.lengths], "g": float(arm.gravity)})
        k = self.ffi.new("opc_gains *", {"kp": [float(x) for x in kp], "kv": [float(x) for x in kv]})
        return p, k

    def control(self, p, k, q, qd, q_des, qd_des, qdd_des) -> list[float]:
        """tau_1..tau_N from the chain of steps; `p`, `k` from `params`."""
        st = self._state
        for j in range(self.dof):
            s = st[j]
            s.q, s.qd, s.q_des, s.qd_des, s.qdd_des = q[j], qd[j], q_des[j], qd_des[j], qdd_des[j]
        self.lib.opc_recursive_control(p, k, st, self._tau)
        return self.ffi.unpack(self._tau, self.dof)

    def torques(self, arm, kp, kv, q, qd, q_des, qd_des, qdd_des) -> np.ndarray:
        p, k = self.params(arm, kp, kv)
        return np.array(self.control(p, k, *(np.asarray(v, float).tolist() for v in (q, qd, q_des, qd_des, qdd_des))))


def _check_build_options(cc, extra) -> None:
    """`cc` None, a command line or a sequence of words; `extra` a sequence of flags (not one string,
    which would be split into letters)."""
    if cc is not None and (isinstance(cc, str) and not cc.strip()
                           or not isinstance(cc, str) and not all(isinstance(w, str) for w in items("cc", cc))):
        raise InvalidInputError(f"cc must be None, a compiler command or a list of its words, got {shown(cc)}")
    if not all(isinstance(f, str) for f in items("extra", extra)):
        raise InvalidInputError(f"extra must be a sequence of compiler flags (strings), got {shown(extra)}")


def load_folder(folder: str | Path, cc=None, extra: Sequence[str] = ()):
    """Compile a generated folder into a private temporary folder and load it: a `CompiledArm`,
    or for the ``recursive`` form (no ``opc_inputs``; ``opc_recursive_control``) an
    `opcount.recursive_codegen.RecursiveLibrary`, which is built with the default compiler."""
    folder = path_argument("folder", folder)
    if not (folder / "opcount_arm.h").is_file():
        raise InvalidInputError(f"folder {folder} holds no generated controllers (no opcount_arm.h): "
                                f"give a folder written by opcount generate")
    _check_build_options(cc, extra)
    declarations = _declarations(folder, cc)
    if declarations is not None and "opc_inputs" not in declarations:
        if "opc_recursive_control" not in declarations:
            raise InvalidInputError(f"{folder}/opcount_arm.h declares no opc_inputs: not generated controllers")
        if cc is not None or extra:
            raise InvalidInputError(f"{folder} holds the recursive form: it is built as a RecursiveLibrary with "
                                    f"the default compiler ($CC), so cc and extra do not apply")
        return RecursiveLibrary(folder, tempfile.TemporaryDirectory(prefix="opcount-recursive-"))
    work = tempfile.TemporaryDirectory(prefix="opcount-build-")
    with _removed_on_error(work):
        library = compile_folder(folder, Path(work.name) / "libopcount_arm.so", cc=cc, extra=extra)
        return CompiledArm(library, declarations, work)  # compile_folder refused a folder without the header


def part_sources(code, part: str = "all") -> list[str] | None:
    """The files of `code` (a `codegen.GeneratedCode` of the joints layout) one part needs:
    ``"all"`` (None: every file), ``"central"`` (opc_central_control, opc_inverse_dynamics) or
    ``"joints"`` (every opc_joint_<i>_control); the neighbour messages are in ``"all"`` only."""
    if part not in PARTS:
        raise InvalidInputError(f"unknown part {part!r}; choose from {', '.join(PARTS)}")
    if part == "all":
        return None
    if part == "central":
        return ["central.c", TRIG_SOURCE]
    return sorted((n for n in code.files if n.startswith("joint_") and n.endswith(".c")),
                  key=lambda n: int(n[6:-2])) + [TRIG_SOURCE]


def load_generated(code, cc=None, extra: Sequence[str] = (), part: str = "all", jobs: int | None = None,
                   progress: Callable[[Iterable, int], Iterable] | None = None,
                   extra_files: Mapping[str, str] | None = None, extra_cdef: str = "") -> CompiledArm:
    """Write a `codegen.GeneratedCode` to a temporary folder, compile it (or only `part`, see
    `part_sources`; `jobs` and `progress` as for `compile_folder`) and load it.

    `extra_files` (name -> C text) are written beside the generated files and compiled with the
    part (e.g. a simulation's plant.c); `extra_cdef` declares their functions to cffi."""
    if not isinstance(getattr(code, "files", None), Mapping):  # a GeneratedCode (not imported: it needs sympy)
        raise InvalidInputError(f"code must be a GeneratedCode (from opcount.codegen.perjoint.generate), "
                                f"got {type(code).__name__} {shown(code)}")
    _check_build_options(cc, extra)
    optional_callable("progress", progress)
    extra_files = dict(extra_files or {})
    sources = part_sources(code, part)
    if sources is not None:
        sources = sources + [n for n in extra_files if n.endswith(".c")]
    work = tempfile.TemporaryDirectory(prefix="opcount-build-")
    with _removed_on_error(work):
        src = Path(work.name) / "src"
        src.mkdir()
        for name, text in {**code.files, **extra_files}.items():
            (src / name).write_text(text, encoding="utf-8")
        library = compile_folder(src, Path(work.name) / "libopcount_arm.so", cc=cc, extra=extra, sources=sources,
                                 jobs=jobs, progress=progress)
        return CompiledArm(library, _declarations(src, cc) + extra_cdef, work)


@contextlib.contextmanager
def _removed_on_error(work: tempfile.TemporaryDirectory):
    """A build folder is removed at once when the build fails or is interrupted (not at exit)."""
    try:
        yield
    except BaseException:
        work.cleanup()
        raise
