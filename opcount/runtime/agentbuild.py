"""The agent programs of a scheme on an arm, generated and built: ``make agents`` in a new folder.

`add_agents(code, arm)` is `opcount.runtime.agents.with_agents` with the node configurations of
`opcount.runtime.runner.prepare` (what ``opcount generate --agents`` writes); `build_agents`
generates the controllers and agents of a scheme into a folder, runs ``make agents`` there and
returns the programs, which ``run_controller(..., agents=...)`` runs in place of the Python nodes.
"""

from __future__ import annotations

import os
from pathlib import Path

from ..codegen.build import BuildError, run_child
from ..codegen.perjoint import GeneratedCode, write_generated
from ..errors import InvalidInputError
from .agents import (
    AGENT_FORMS,
    STRICT_AGENT_FLAGS,
    AgentPrograms,
    AgentsUnavailable,
    check_agent_form,
    libzmq_missing,
    with_agents,
)
from .library import _generated, layout_of
from .runner import prepare, resolve_arm

__all__ = ["add_agents", "build_agents"]


def add_agents(code: GeneratedCode, arm, form: str | None = None) -> GeneratedCode:
    """`code` (generated for `arm`: the planar arm's N, a `PlanarArm` or a `Chain`) plus its agents."""
    form = check_agent_form(code, form)
    return with_agents(code, prepare(arm, form).configs, form)


def build_agents(arm, form: str, folder: str | Path, cflags: str = STRICT_AGENT_FLAGS, ldflags: str = "",
                 jobs: int = 2) -> AgentPrograms:
    """Generate the controllers and agents of `form` on `arm` into the new folder `folder` and
    run ``make agents`` there with `cflags` (and `ldflags`, e.g. the sanitizers).

    Raises `AgentsUnavailable` (no make, pkg-config or libzmq) or `BuildError`.
    """
    if form not in AGENT_FORMS:
        raise InvalidInputError(f"agents are generated for the schemes {', '.join(AGENT_FORMS)}, not {form!r}")
    why = libzmq_missing()
    if why is not None:
        raise AgentsUnavailable(why)
    _, key = resolve_arm(arm)
    code = add_agents(_generated(key, layout_of(form)), arm, form)
    path = write_generated(code, folder)
    argv = ["make", "-s", "-C", str(path), f"-j{max(1, int(jobs))}", "agents", f"CFLAGS={cflags}",
            f"LDFLAGS={ldflags}"]
    try:
        done = run_child(argv)
    except OSError as exc:
        raise AgentsUnavailable(f"make could not be started: {exc}") from None
    if done.returncode != 0:
        raise BuildError(f"make agents failed in {path}: {(done.stderr or done.stdout).strip()[-2000:]}")
    programs = tuple(path / f"agent_{j}" for j in range(1, code.dof + 1))
    missing = [p.name for p in programs if not os.access(p, os.X_OK)]
    if missing:
        raise BuildError(f"make agents did not build {', '.join(missing)}")
    return AgentPrograms(path, form, programs, cflags)
