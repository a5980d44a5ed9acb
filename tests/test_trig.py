"""The batched sines and cosines of the generated C (opcount_trig.c, codegen.trig): the statements
a function opens with, and both builds of the unit (vector where the platform allows, scalar
everywhere) against libm's sin and cos, which Python's math module calls."""

from __future__ import annotations

import math
import platform
import shutil
import subprocess

import numpy as np
import pytest

from opcount.codegen.perjoint import generate
from opcount.codegen.trig import trig_lines

# --- the statements -----------------------------------------------------------------------------


def test_consecutive_angles_are_passed_in_place():
    lines = trig_lines([("s2", "q[1]"), ("s3", "q[2]")], [("c2", "q[1]"), ("c3", "q[2]")])
    assert lines == [
        "double opc_sin[2], opc_cos[2];",
        "opc_sincos_n(2, &q[1], opc_sin, opc_cos);",
        "const double s2 = opc_sin[0];", "const double c2 = opc_cos[0];",
        "const double s3 = opc_sin[1];", "const double c3 = opc_cos[1];",
    ]


def test_scattered_angles_are_gathered_and_lone_sines_and_cosines_batched_apart():
    lines = trig_lines([("s1", "own->q"), ("s3", "in->q3")], [("c1", "own->q"), ("c4", "q[3]")])
    assert lines == [
        "const double opc_sincos_x[1] = {own->q};",
        "double opc_sin[1], opc_cos[1];",
        "opc_sincos_n(1, opc_sincos_x, opc_sin, opc_cos);",
        "const double opc_sin_only_x[1] = {in->q3};",
        "double opc_sin_only[1];",
        "opc_sin_n(1, opc_sin_only_x, opc_sin_only);",
        "double opc_cos_only[1];",
        "opc_cos_n(1, &q[3], opc_cos_only);",
        "const double s1 = opc_sin[0];", "const double c1 = opc_cos[0];",
        "const double s3 = opc_sin_only[0];",
        "const double c4 = opc_cos_only[0];",
    ]


def test_no_trig_no_lines():
    assert trig_lines([], []) == []


def test_non_consecutive_elements_of_one_array_are_gathered():
    lines = trig_lines([("s1", "q[0]"), ("s3", "q[2]")], [("c1", "q[0]"), ("c3", "q[2]")])
    assert lines[0] == "const double opc_sincos_x[2] = {q[0], q[2]};"


# --- the compiled unit against libm ---------------------------------------------------------------

CC = shutil.which("cc") or shutil.which("gcc")


def _gcc(cc: str | None) -> bool:
    """Whether `cc` is GCC itself (clang defines __GNUC__ too)."""
    if cc is None:
        return False
    macros = subprocess.run([cc, "-dM", "-E", "-x", "c", "/dev/null"], capture_output=True, text=True).stdout
    return "__GNUC__" in macros and "__clang__" not in macros


# Where opcount_trig.c picks the vector build by itself (GCC, x86-64 Linux, glibc).
VECTOR_PLATFORM = (platform.system() == "Linux" and platform.machine() == "x86_64" and _gcc(CC)
                   and platform.libc_ver()[0] == "glibc")


def _angles() -> np.ndarray:
    rng = np.random.default_rng(7)
    near_pi = np.round(rng.uniform(-100, 100, 4000)) * math.pi + rng.uniform(-1e-9, 1e-9, 4000)
    return np.concatenate([
        rng.uniform(-4, 4, 20000), rng.uniform(-1e3, 1e3, 4000), rng.uniform(-1e-6, 1e-6, 2000), near_pi,
        [0.0, -0.0, math.pi, -math.pi, math.pi / 2, 1e-300, 5e-324, 1e5, -1e6],
    ])


# "sse2" forces the 2-wide path that a processor without AVX2 takes.
BUILD_FLAGS = {"default": [], "sse2": ["-DOPC_TRIG_NO_AVX2"], "scalar": ["-DOPC_TRIG_SCALAR"]}


def _write_trig_unit(folder):
    """opcount_trig.c and .h as generated, in `folder`."""
    files = generate(1).files
    for name in ("opcount_trig.c", "opcount_trig.h"):
        (folder / name).write_text(files[name])
    return folder


@pytest.fixture(scope="module", params=list(BUILD_FLAGS))
def trig_unit(request, tmp_path_factory):
    import cffi

    if CC is None:
        pytest.skip("no C compiler")
    work = _write_trig_unit(tmp_path_factory.mktemp(f"trig-{request.param}"))
    lib = work / "libtrig.so"
    flags = BUILD_FLAGS[request.param]
    subprocess.run([CC, "-std=c99", "-O2", "-Wall", "-Wextra", "-Werror", "-pedantic", "-fPIC", "-shared", *flags,
                    str(work / "opcount_trig.c"), "-o", str(lib), "-lm"], check=True)
    ffi = cffi.FFI()
    ffi.cdef("void opc_sincos_n(int, const double *, double *, double *);"
             "void opc_sin_n(int, const double *, double *); void opc_cos_n(int, const double *, double *);"
             "int opc_trig_vectorised(void);")
    return request.param, ffi, ffi.dlopen(str(lib)), lib


def _agree(got: np.ndarray, ref: np.ndarray) -> None:
    zero = ref == 0
    assert np.all(got[zero] == 0)
    rel = np.abs(got[~zero] - ref[~zero]) / np.abs(ref[~zero])
    assert np.all(rel <= 1e-15), rel.max()


def test_batches_equal_libm_to_1e_15_relative(trig_unit):
    build, ffi, lib, _ = trig_unit
    x = _angles()
    n = len(x)
    s, c = np.empty(n), np.empty(n)
    xs = ffi.from_buffer("double[]", x)
    lib.opc_sincos_n(n, xs, ffi.from_buffer("double[]", s), ffi.from_buffer("double[]", c))
    ref_s, ref_c = np.array([math.sin(v) for v in x]), np.array([math.cos(v) for v in x])
    _agree(s, ref_s)
    _agree(c, ref_c)
    # every length from 0 to 20 (whole vectors, the overlapping last one, a padded one), from
    # every offset into the angles (unaligned loads), for each of the three batches
    for m in range(21):
        for start in (0, 1, 3):
            xm = ffi.from_buffer("double[]", x[start:start + m + 1])
            want_s, want_c = ref_s[start:start + m], ref_c[start:start + m]
            s1, c1 = np.full(m + 1, 7.0), np.full(m + 1, 7.0)
            lib.opc_sin_n(m, xm, ffi.from_buffer("double[]", s1))
            lib.opc_cos_n(m, xm, ffi.from_buffer("double[]", c1))
            _agree(s1[:m], want_s)
            _agree(c1[:m], want_c)
            assert s1[m] == 7.0 and c1[m] == 7.0  # nothing written past n
            s2, c2 = np.full(m + 1, 7.0), np.full(m + 1, 7.0)
            lib.opc_sincos_n(m, xm, ffi.from_buffer("double[]", s2), ffi.from_buffer("double[]", c2))
            _agree(s2[:m], want_s)
            _agree(c2[:m], want_c)
            assert s2[m] == 7.0 and c2[m] == 7.0
    if build == "scalar":
        assert np.array_equal(s, ref_s) and np.array_equal(c, ref_c)  # it is libm


def test_which_build(trig_unit):
    build, _, lib, path = trig_unit
    nm = shutil.which("nm")
    symbols = subprocess.run([nm, "-D", str(path)], capture_output=True, text=True).stdout if nm else ""
    if build == "scalar" or not VECTOR_PLATFORM:
        # forced, or a compiler/libc without libmvec: libm's scalar calls
        assert lib.opc_trig_vectorised() == 0
        assert "_ZGV" not in symbols
    else:
        # GCC on x86-64 glibc: libmvec's 2-wide sin and cos, and the 4- (AVX2) and 8-wide
        # (AVX-512F) ones unless forced off; which is called is chosen at load time.
        assert lib.opc_trig_vectorised() == 1
        if nm:
            wide = ("_ZGVdN4v_sin", "_ZGVdN4v_cos", "_ZGVeN8v_sin", "_ZGVeN8v_cos")
            for name in ("_ZGVbN2v_sin", "_ZGVbN2v_cos", *wide):
                assert (name in symbols) == (build == "default" or name not in wide), name


INSTRUMENTED = {
    "asan+ubsan": ["-O1", "-fsanitize=address,undefined", "-fno-sanitize-recover=all"],
    "tsan": ["-O2", "-fsanitize=thread"],
    "static, stack protector": ["-O2", "-static", "-fstack-protector-all"],
}


@pytest.mark.parametrize("build", list(INSTRUMENTED))
def test_instrumented_programs_start_and_agree(build, tmp_path):
    # The width is picked when the library loads; code that runs during relocation (an ifunc
    # resolver) crashed these builds before their runtimes were up.
    if CC is None:
        pytest.skip("no C compiler")
    _write_trig_unit(tmp_path)
    x = [0.1, -0.2, 0.3, 1e3, 0.5, -6.0, 7.0]
    (tmp_path / "main.c").write_text(
        '#include <stdio.h>\n#include "opcount_trig.h"\n'
        f"int main(void)\n{{\n    double x[7] = {{{', '.join(map(repr, x))}}}, s[7], c[7];\n"
        "    int k;\n    opc_sincos_n(7, x, s, c);\n"
        '    for (k = 0; k < 7; ++k)\n        printf("%.17g %.17g\\n", s[k], c[k]);\n    return 0;\n}\n')
    exe = tmp_path / "main"
    built = subprocess.run([CC, "-std=c99", *INSTRUMENTED[build], str(tmp_path / "main.c"),
                            str(tmp_path / "opcount_trig.c"), "-o", str(exe), "-lm"], capture_output=True, text=True)
    if built.returncode != 0:
        pytest.skip(f"this toolchain cannot build {build}: {built.stderr.strip().splitlines()[-1:]}")
    done = subprocess.run([str(exe)], capture_output=True, text=True, timeout=60)
    assert done.returncode == 0, done.stderr
    got = np.array([[float(v) for v in line.split()] for line in done.stdout.splitlines()])
    _agree(got[:, 0], np.array([math.sin(v) for v in x]))
    _agree(got[:, 1], np.array([math.cos(v) for v in x]))


def test_make_rebuilds_the_trig_unit_when_trig_changes(tmp_path):
    # make TRIG=scalar after a default build (and back) must not leave the other build linked.
    make, nm = shutil.which("make"), shutil.which("nm")
    if CC is None or make is None or nm is None:
        pytest.skip("needs a C compiler, make and nm")
    for name, text in generate(2).files.items():
        (tmp_path / name).write_text(text)

    def vector_calls(*args):
        subprocess.run([make, "-s", *args], cwd=tmp_path, check=True, capture_output=True)
        out = subprocess.run([nm, str(tmp_path / "libopcount_arm.a")], capture_output=True, text=True).stdout
        return "_ZGV" in out

    default = vector_calls()
    assert default == VECTOR_PLATFORM
    assert not vector_calls("TRIG=scalar")
    assert vector_calls() == default
