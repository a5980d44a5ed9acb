"""The generated C a node runs, compiled once and shared by every node process.

``controller_library(arm, form)`` generates the controllers of `form` (``recursive``: the
recursive split, `opcount.codegen.recursive`; every other scheme: the per-joint layout with
``joint_<i>.c`` and ``central.c``, `opcount.codegen.perjoint` / `opcount.codegen.chain`),
compiles the whole folder into one shared library and keeps it in the plant's cache folder
(`opcount.simulation.plant.cache_dir`) keyed by the generated text and the compiler, so a later
run loads it. The node processes ``dlopen`` that file with cffi and the same declarations (the
generated header preprocessed by the compiler); nothing is compiled per node.

The parameter struct ``opc_arm_params`` is filled here once (the planar arm's m, l, g; a chain's
derivation values) and handed to the nodes as its bytes, so every process calls the C with the
same numbers bit for bit.
"""

from __future__ import annotations

import hashlib
import shutil
import tempfile
from dataclasses import dataclass, field
from functools import lru_cache
from pathlib import Path
from typing import Any

from ..codegen.build import BuildError, compile_folder, find_compiler, run_child
from ..errors import OpcountError
from ..model.chain import Chain
from ..simulation.plant import cache_dir, keep_in_cache

__all__ = ["ControllerLibrary", "controller_library", "layout_of"]


def layout_of(form: str) -> str:
    """Which generated layout runs `form`: ``recursive`` or ``joints`` (cse, tree and central)."""
    return "recursive" if form == "recursive" else "joints"


@dataclass(frozen=True)
class ControllerLibrary:
    """A compiled controller library: its file, its cffi declarations and the loaded handle.

    Attributes
    ----------
    path : Path
        The shared library (in the cache folder, or a private temporary one).
    cdef : str
        The declarations cffi reads (the generated header, preprocessed).
    layout : {"recursive", "joints"}
    dof : int
    """

    path: Path
    cdef: str
    layout: str
    dof: int
    ffi: Any = field(repr=False, compare=False)
    lib: Any = field(repr=False, compare=False)
    _keep: Any = field(default=None, repr=False, compare=False)

    def struct_fields(self, ctype: str) -> list[tuple[str, int]]:
        """(field, array length or 0) of a struct type of the header, in order."""
        out = []
        for name, f in self.ffi.typeof(ctype).fields:
            out.append((name, f.type.length if f.type.kind == "array" else 0))
        return out


def _generated(arm, layout: str):
    if isinstance(arm, Chain):
        from ..codegen.chain import generate_chain

        return generate_chain(arm, "recursive" if layout == "recursive" else "cse")
    if layout == "recursive":
        from ..codegen.recursive import generate_recursive

        return generate_recursive(arm)
    from ..codegen.perjoint import generate

    return generate(arm, "cse")


def _preprocess(folder: Path) -> str:
    done = run_child([*find_compiler(), "-E", "-P", "-I", str(folder), "-x", "c", "-"], '#include "opcount_arm.h"\n')
    if done.returncode != 0:
        raise BuildError(f"preprocessing opcount_arm.h failed: {done.stderr.strip()[:300]}")
    return done.stdout


@lru_cache(maxsize=16)
def controller_library(arm: int | Chain, form: str) -> ControllerLibrary:
    """The compiled generated C that runs `form` on `arm` (planar N or a `Chain`), built once.

    Raises `opcount.codegen.build.CompilerNotFound` or `BuildError` (both `OpcountError`).
    """
    import cffi

    layout = layout_of(form)
    code = _generated(arm, layout)
    digest = hashlib.sha256(" ".join(["runtime", layout, *find_compiler()]).encode())
    for name in sorted(code.files):
        digest.update(name.encode() + b"\0" + code.files[name].encode() + b"\0")
    keep = None
    try:
        stem = cache_dir() / f"runtime-{layout}-{code.dof}-{digest.hexdigest()[:16]}"
        target, declarations = stem.with_suffix(".so"), stem.with_suffix(".cdef")
    except (OpcountError, OSError):
        target = declarations = None
    if target is not None and target.is_file() and declarations.is_file():
        path, cdef = target, declarations.read_text()
    else:
        work = tempfile.TemporaryDirectory(prefix="opcount-runtime-")
        try:
            src = Path(work.name) / "src"
            src.mkdir()
            for name, text in code.files.items():
                (src / name).write_text(text, encoding="utf-8")
            path = compile_folder(src, Path(work.name) / "libopcount_runtime.so")
            cdef = _preprocess(src)
            if target is not None:
                keep_in_cache(path, cdef, target, declarations)
            if target is not None and target.is_file() and declarations.is_file():
                path = target
                work.cleanup()
            else:  # no usable cache: the temporary build lives as long as this object
                keep = work
        except BaseException:
            work.cleanup()
            raise
        finally:
            shutil.rmtree(Path(work.name) / "src", ignore_errors=True)
    ffi = cffi.FFI()
    ffi.cdef(cdef)
    lib = ffi.dlopen(str(path))
    return ControllerLibrary(Path(path), cdef, layout, code.dof, ffi, lib, keep)
