"""`opcount analyze` and `opcount derive` through click's CliRunner."""

import json
import os
import stat
import subprocess
import sys

import pandas as pd
import pytest


def test_json_schema_and_values(run):
    res = run("analyze", "--dof", "3", "--form", "paper", "--format", "json")
    assert res.exit_code == 0
    doc = json.loads(res.stdout)
    for key in ("dof", "form", "add_cost", "mul_cost", "joints", "centralized_cost", "max_joint_cost", "eta_d"):
        assert key in doc
    assert [(j["joint"], j["adds"], j["mults"], j["total_cost"]) for j in doc["joints"]] == [
        (1, 64, 104, 480), (2, 50, 78, 362), (3, 14, 22, 102)]
    assert doc["centralized_cost"] == 944 and round(doc["eta_d"], 2) == 0.66
    assert "paper" in res.stderr  # the one-line warning


def test_table_markdown_csv(run):
    res = run("analyze", "--dof", "3")
    assert res.exit_code == 0 and "124" in res.stdout and "194" in res.stdout
    md = run("analyze", "--dof", "3", "--format", "markdown").stdout
    assert md.startswith("| joint") and "| total" in md
    run("analyze", "--dof", "3", "--format", "csv", "--output", "out.csv")
    frame = pd.read_csv("out.csv", comment="#")
    assert list(frame["adds"]) == [124, 50, 14, 188]


def test_huge_counts_in_json_are_exact(run):
    doc = json.loads(run("analyze", "--dof", "40", "--format", "json").stdout)
    assert isinstance(doc["joints"][0]["adds"], int) and doc["joints"][0]["adds"] > 2**64


@pytest.mark.parametrize(
    "args",
    [["--dof", "0"], ["--dof", "-2"], ["--dof", "2.5"], ["--dof", "abc"], ["--dof", "100000"],
     ["--masses", "1,-2,3"], ["--masses", "1,nan,3"], ["--params", "missing.toml"],
     ["--dof", "3", "--add-cost", "-1"], ["--dof", "3", "--mul-cost", "x"],
     ["--dof", "2", "--masses", "1,2,3"], ["--dof", "3", "--output", "no/such/dir/out.json"],
     ["--dof", "3", "--output", "."]],
)
def test_bad_input_one_line_exit_2(run, args):
    res = run("analyze", *args)
    assert res.exit_code == 2
    lines = [ln for ln in res.stderr.splitlines() if ln.strip()]
    assert len(lines) == 1 and "Traceback" not in res.stderr
    assert res.stdout == ""


def test_malformed_params_file_and_unwritable_output(run):
    with open("bad.toml", "w") as fh:
        fh.write("masses = [1, 2\n")
    assert run("analyze", "--params", "bad.toml").exit_code == 2
    os.mkdir("ro")
    os.chmod("ro", 0o500)
    try:
        if os.access("ro", os.W_OK):  # root ignores permissions
            pytest.skip("running as root: permissions are not enforced")
        res = run("analyze", "--dof", "3", "--output", "ro/out.json")
        assert res.exit_code == 2 and not os.listdir("ro")
    finally:
        os.chmod("ro", 0o700)


def test_existing_output_is_replaced_atomically(run):
    with open("out.json", "w") as fh:
        fh.write("old")
    assert run("analyze", "--dof", "2", "--format", "json", "-o", "out.json").exit_code == 0
    assert json.load(open("out.json"))["dof"] == 2
    assert [f for f in os.listdir(".") if f.endswith(".tmp")] == []


def test_derive_prints_torques(run):
    res = run("derive", "--dof", "2")
    assert res.exit_code == 0 and sum(line.startswith("tau_") for line in res.stdout.splitlines()) == 2
    assert "\\tau_{1}" in run("derive", "--dof", "2", "--latex").stdout
    assert run("derive", "--dof", "30").exit_code == 2
    assert "omega_30" in run("derive", "--dof", "30", "--program").stdout


def test_output_never_replaces_a_device_or_pipe(run):
    os.mkfifo("pipe")
    for target in ("/dev/null", "pipe", "."):
        res = run("analyze", "--dof", "2", "--format", "json", "-o", target)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, target
    assert stat.S_ISCHR(os.stat("/dev/null").st_mode) and stat.S_ISFIFO(os.stat("pipe").st_mode)


def test_output_through_a_symlink_keeps_the_link(run):
    with open("real.json", "w") as fh:
        fh.write("old")
    os.chmod("real.json", 0o600)
    os.symlink("real.json", "link.json")
    assert run("analyze", "--dof", "2", "--format", "json", "-o", "link.json").exit_code == 0
    assert os.path.islink("link.json") and json.load(open("real.json"))["dof"] == 2
    assert stat.S_IMODE(os.stat("real.json").st_mode) == 0o600  # the file's permissions survive


@pytest.mark.skipif(not os.path.isdir("/proc/self"), reason="needs Linux /proc")
def test_output_where_no_file_can_be_created(run):
    # /proc refuses new files even to root: the check passes os.access, the write itself fails.
    for args in (("analyze", "--dof", "2", "-o", "/proc/opcount-out.json"),
                 ("sweep", "--dof", "2..3", "--form", "cse", "--plot", "/proc/opcount-out.png")):
        res = run(*args)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, args
        assert "Traceback" not in res.stderr
    with open("plain", "w") as fh:
        fh.write("x")
    assert run("analyze", "--dof", "2", "-o", "plain/out.json").exit_code == 2


def test_dof_defaults_to_the_papers_case(run):
    # One rule: without --dof every command takes the paper's 3R arm (sweep and fit: N = 2..6).
    compare = json.loads(run("compare", "--form", "paper", "--format", "json").stdout)
    assert compare["dof"] == 3 and compare["forms"]["paper"]["centralized_cost"] == 944  # Table 2, N = 3
    swept = json.loads(run("sweep", "--form", "paper", "--format", "json").stdout)
    assert [(r["N"], r["centralized_cost"]) for r in swept["rows"]] == [
        (2, 208), (3, 944), (4, 3147), (5, 9015), (6, 23646)]  # the paper's Table 2
    derived = run("derive").stdout
    assert sum(line.startswith("tau_") for line in derived.splitlines()) == 3
    assert "[default: 2..6]" in run("sweep", "--help").stdout


BAD_PARAMS = {
    "latin1.toml": "masses = [1, 2] # caf\xe9\nlengths = [1, 2]\n".encode("latin-1"),
    "binary.toml": b"\xff\xfe",
    "bool.toml": b"masses = [true, 10]\nlengths = [1, 2]\n",
    "string.toml": b'masses = ["10", 10]\nlengths = [1, 2]\n',
    "gravity.toml": b'masses = [10, 10]\nlengths = [1, 2]\ngravity = "9.81"\n',
}


@pytest.mark.parametrize("name", sorted(BAD_PARAMS))
def test_bad_parameter_files(run, name):
    with open(name, "wb") as fh:
        fh.write(BAD_PARAMS[name])
    res = run("analyze", "--params", name)
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert name in res.stderr


@pytest.mark.parametrize("args, message", [
    (("--dof", "3", "--masses", ""), "--masses: no value given"),
    (("--dof", "3", "--gravity", ""), "--gravity: no value given"),
    (("--dof", "4", "--masses", "1,2,3"), "--masses has 3 values for 4 links"),
    (("--masses", "1,2", "--lengths", "1,2,3"), "--masses has 2 values but --lengths has 3"),
    (("--dof", "3", "--add-cost", "0", "--mul-cost", "0"), "both 0"),
    (("--dof", "3", "--add-cost", "1e308"), "at most"),
    (("--dof", "3", "--add-cost", "1_000"), "must be a number"),
    (("--dof", "1_0",), "not a whole number"),
    (("--dof", "3", "--latex"), "--latex applies to --terms"),
    (("--dof", "3", "--terms", "--control-law"), "--control-law does not apply"),
    (("--dof", "2", "-o", "out/"), "a file name is needed"),
    (("--dof", "2", "-o", "x" * 300), "File name too long"),
    (("--dof", "2", "-o", ""), "no file name given"),
])
def test_bad_analyze_options(run, args, message):
    res = run("analyze", *args)
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1, res.stderr
    assert message in res.stderr
    assert os.listdir(".") == []  # nothing written, not even a temporary


def test_leading_zero_and_long_legal_names(run):
    assert run("analyze", "--dof", "03", "--format", "json").exit_code == 0
    name = "y" * 250  # legal (<= 255): the temporary beside it must not push past the limit
    assert run("analyze", "--dof", "2", "--format", "json", "-o", name).exit_code == 0
    assert json.load(open(name))["dof"] == 2 and os.listdir(".") == [name]


def test_output_under_a_file_names_the_file(run):
    with open("plain", "w") as fh:
        fh.write("x")
    res = run("analyze", "--dof", "2", "-o", "plain/out.json")
    assert res.exit_code == 2 and "plain is a file, not a folder" in res.stderr


def test_derive_refuses_before_the_paper_note(run):
    res = run("derive", "--dof", "7", "--form", "paper")
    assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1


def test_terms_notes_for_one_link_and_for_shared_forms(run):
    res = run("analyze", "--dof", "1", "--terms", "--format", "json")
    assert res.exit_code == 0 and "nothing to eliminate" in " ".join(json.loads(res.stdout)["notes"])
    res = run("analyze", "--dof", "3", "--form", "cse", "--terms", "--format", "json")
    assert "inlined 'tree' torques" in " ".join(json.loads(res.stdout)["notes"])


def test_a_reader_that_stops_early_is_not_an_error():
    # `opcount derive --dof 6 | head -c 100`: the closed pipe ends the command quietly, status 0.
    proc = subprocess.Popen([sys.executable, "-m", "opcount", "derive", "--dof", "6"],
                            stdout=subprocess.PIPE, stderr=subprocess.PIPE)
    proc.stdout.read(100)
    proc.stdout.close()
    err = proc.stderr.read()
    assert proc.wait() == 0 and err == b""


def test_parameter_file_must_be_a_small_regular_file(run):
    os.mkfifo("fifo.toml")  # reading it would block forever
    for path, message in (("fifo.toml", "not a regular file"), ("/dev/zero", "not a regular file"),
                          ("", "no file name given")):
        res = run("analyze", "--params", path)
        assert res.exit_code == 2 and message in res.stderr, res.stderr
    with open("big.toml", "w") as fh:
        fh.write("# " + "x" * (1 << 20) + "\nmasses = [1]\nlengths = [1]\n")
    assert "larger than" in run("analyze", "--params", "big.toml").stderr
    with open("huge.toml", "w") as fh:
        fh.write(f"masses = [{'9' * 400}, 1]\nlengths = [1, 1]\n")
    res = run("analyze", "--params", "huge.toml")
    assert res.exit_code == 2 and len(res.stderr) < 300


@pytest.mark.parametrize("command", ["analyze", "sweep"])
def test_absurd_dof_strings(run, command):
    for text in ("9" * 5000, "\u0663"):  # int() refuses > 4300 digits; an Arabic-Indic three
        res = run(command, "--dof", text)
        assert res.exit_code == 2 and len(res.stderr.strip().splitlines()) == 1 and len(res.stderr) < 300


def test_two_outputs_on_one_file_are_refused(run):
    for args in (("sweep", "--dof", "2..3", "--plot", "a.png", "--eta-plot", "a.png"),
                 ("compare", "--dof", "3", "--hop-latency", "1", "--plot", "p.png", "-o", "p.png"),
                 ("fit", "--dof", "2..6", "--plot", "f.png", "-o", "./f.png")):
        res = run(*args)
        assert res.exit_code == 2 and "name the same file" in res.stderr
    assert os.listdir(".") == []


def test_options_that_need_fit_and_gravity_with_params(run):
    assert "--degree needs --fit" in run("sweep", "--dof", "2..3", "--degree", "2").stderr
    with open("arm.toml", "w") as fh:
        fh.write("masses = [1, 1]\nlengths = [1, 1]\n")
    assert "--gravity takes one number" in run("analyze", "--params", "arm.toml", "--gravity", "1,2").stderr
    res = run("compare", "--dof", "3", "--add-cost", "0", "--mul-cost", "0", "--hop-latency", "1")
    assert res.exit_code == 2 and "both 0" in res.stderr


def test_output_link_loop_is_refused(run):
    os.symlink("loop2", "loop1")
    os.symlink("loop1", "loop2")
    res = run("analyze", "--dof", "2", "-o", "loop1")
    assert res.exit_code == 2 and "loop" in res.stderr and os.path.islink("loop1")


@pytest.mark.skipif(not os.path.exists("/dev/full"), reason="needs /dev/full")
def test_stdout_on_a_full_device_is_one_line():
    with open("/dev/full", "w") as full:
        proc = subprocess.run([sys.executable, "-m", "opcount", "analyze", "--dof", "3"], stdout=full,
                              stderr=subprocess.PIPE, text=True)
    assert proc.returncode == 2 and proc.stderr.strip().splitlines() == [
        "opcount: error: cannot write to standard output: No space left on device"]
