"""Generated agent programs: one C ``main`` per node, speaking the runtime's wire format.

`with_agents(code, arm, form)` adds to a generated folder (`opcount.codegen`) what runs each
node of the scheme as its own program, in place of a Python-hosted node
(`opcount.runtime.node`)::

    agent_<i>.c           K_i's loop: its actions in Plan order (`opcount.runtime.assignment`,
                          the same projection the Python node runs), each a call of opc_agent.h
                          or of the generated controller, values held in one array named per scalar
    agent_<i>.conf        a configuration to start from (loopback tcp addresses; edit for your hosts)
    opc_agent.h/.c        configuration, handshake, receives with deadlines, stamps, REPORT
    opc_transport.h       the transport's five calls (open, listen/dial, send, receive with a
                          deadline, close) and the wire format; opc_wire.c the header and payload
    opc_transport_zmq.c   the transport on libzmq
    agents.mk             ``make agents`` (the Makefile includes it), libzmq found by pkg-config

`opcount.runtime.agentbuild.build_agents` writes and builds such a folder (``make agents``);
`agent_config` writes the configuration the supervisor hands each program
(`opcount.runtime.supervisor.supervise`'s ``launch``); ``run_controller(..., agents=...)`` runs
them. `libzmq_missing` says why they cannot be built here (no pkg-config, no libzmq headers).
"""

from __future__ import annotations

import dataclasses
import os
import shutil
import struct
from dataclasses import dataclass
from pathlib import Path
from types import MappingProxyType

from ..codegen.build import run_child
from ..codegen.perjoint import MARKER, GeneratedCode
from ..codegen.templating import template_environment
from ..errors import InvalidInputError, OpcountError
from ..escaping import Escaped, c_comment, c_string
from ..version import __version__
from .assignment import sample_names

__all__ = ["AGENT_FORMS", "AGENT_FILES", "INSTALL_HINT", "AgentsUnavailable", "AgentPrograms", "agent_sources",
           "FAULT_SETTINGS", "agent_config", "agent_launcher", "with_agents", "check_agent_form", "libzmq_missing",
           "STRICT_AGENT_FLAGS", "SANITIZER_FLAGS"]

#: Schemes with generated agents: the generated folder's layout runs them (recursive: the split;
#: cse: the paper's per-joint controllers; central: node 1 computes every torque).
AGENT_FORMS = ("recursive", "cse", "central")
#: The files every agent folder shares (template, file).
AGENT_FILES = (("opc_transport.h.j2", "opc_transport.h"), ("opc_wire.c.j2", "opc_wire.c"),
               ("opc_transport_zmq.c.j2", "opc_transport_zmq.c"), ("opc_agent.h.j2", "opc_agent.h"),
               ("opc_agent.c.j2", "opc_agent.c"), ("agents.mk.j2", "agents.mk"))
INSTALL_HINT = ("libzmq not found by pkg-config: install it (Debian/Ubuntu: apt-get install libzmq3-dev) "
                "or point PKG_CONFIG_PATH at its libzmq.pc")
STRICT_AGENT_FLAGS = "-std=c99 -O2 -Wall -Wextra -Werror -pedantic"
SANITIZER_FLAGS = "-std=c99 -O1 -g -fno-omit-frame-pointer -fsanitize=address,undefined -fno-sanitize-recover=all " \
                  "-Wall -Wextra -Werror -pedantic"


class AgentsUnavailable(OpcountError):
    """The agents cannot be built here (no make, pkg-config or libzmq headers): the reason."""


def libzmq_missing() -> str | None:
    """Why ``make agents`` cannot work on this machine, or None."""
    if shutil.which("make") is None:
        return "make not found (the agents are built by make agents)"
    if shutil.which("pkg-config") is None:
        return "pkg-config not found: " + INSTALL_HINT
    try:
        done = run_child(["pkg-config", "--exists", "libzmq"])
    except OSError as exc:
        return f"pkg-config failed: {exc}"
    return None if done.returncode == 0 else INSTALL_HINT


# --- the generated C of one agent ----------------------------------------------------------------


def _struct_type(ctype: str) -> str:
    return ctype.removesuffix("*").strip()


class _Memory:
    """The agent's values, one double each, by scalar name (the Python node's memory dict)."""

    def __init__(self) -> None:
        self.index: dict[str, int] = {}

    def __getitem__(self, name: str) -> str:
        return f"m[{self.index.setdefault(name, len(self.index))}]"


def _call_lines(step: int, action: list, memory: _Memory, statics: list) -> list[str]:
    _, task, fn, args, ret = action
    lines = ["t0 = opc_now();"]
    passed, after = [], []
    for k, spec in enumerate(args):
        kind = spec[0]
        var = f"s{step}_{k}"
        if kind == "param":
            passed.append("&params")
        elif kind == "gains":
            passed.append("&gains")
        elif kind == "keep":
            name = f"keep_{spec[2]}"
            if not any(s[1] == name for s in statics):
                statics.append((_struct_type(spec[1]), name))
            passed.append(f"&{name}")
        elif kind == "fill":
            lines.insert(0, f"{_struct_type(spec[1])} {var};")
            lines.append(f"nan_fill((double *)&{var}, sizeof {var} / sizeof(double)); /* never filled: NaN */")
            for field, idx, name in spec[2]:
                target = f"{var}.{field}" if idx < 0 else f"{var}.{field}[{idx}]"
                lines.append(f"{target} = {memory[name]}; /* {name} */")
            passed.append(f"&{var}")
        elif kind == "read":
            lines.insert(0, f"{_struct_type(spec[1])} {var};")
            after += [f"{memory[name]} = {var}.{field}; /* {name} */" for field, _, name in spec[2]]
            passed.append(f"&{var}")
        elif kind == "array":
            lines.insert(0, f"double {var}[{spec[1]}];")
            after += [f"{memory[name]} = {var}[{i}]; /* {name} */" for i, name in enumerate(spec[2])]
            passed.append(var)
        else:  # pragma: no cover - assignment writes only these
            raise OpcountError(f"unknown argument kind {kind!r} of {fn}")
    call = f"{fn}({', '.join(passed)});"
    lines.append(f"{memory[ret]} = {call} /* {ret} */" if ret is not None else call)
    lines += after
    lines.append("opc_agent_mark(a, t0, opc_now(), 0);")
    return lines


def _step_lines(step: int, action: list, memory: _Memory, links_in: list, links_out: list,
                statics: list, samples: list[str]) -> tuple[str, list[str]]:
    """(a comment naming the step, its C statements)."""
    op = action[0]
    check = ["if (rc != OPC_OK) {", "    return rc;", "}"]
    if op == "sample":
        return "sample: this cycle's q, qd, q_des, qd_des, qdd_des of the node's joint", [
            "rc = opc_agent_sample(a, v);", *check,
            *(f"{memory[name]} = v[{k}]; /* {name} */" for k, name in enumerate(samples))]
    if op == "recv":
        _, task, link, names = action
        return f"receive the Plan's message {task} on link {link}", [
            f"rc = opc_agent_receive(a, {links_in.index(link)}, {task}, {len(names)}, v);", *check,
            *(f"{memory[name]} = v[{k}]; /* {name} */" for k, name in enumerate(names))]
    if op == "send":
        _, task, link, names = action
        return f"send the Plan's message {task} on link {link}", [
            *(f"v[{k}] = {memory[name]}; /* {name} */" for k, name in enumerate(names)),
            f"rc = opc_agent_send(a, {links_out.index(link)}, {task}, {len(names)}, v);", *check]
    if op == "call":
        return f"compute {action[1]}: {action[2]}", _call_lines(step, action, memory, statics)
    if op == "actuate":
        return f"actuate: {action[1]} to the plant", [f"rc = opc_agent_actuate(a, {memory[action[1]]});", *check]
    raise OpcountError(f"unknown action {op!r}")  # pragma: no cover


def _printed(line: str) -> Escaped:
    """A statement opcount printed, its trailing comment (a scalar's name) escaped for a comment."""
    code, sep, comment = line.partition(" /* ")
    return Escaped(code + (f" /* {c_comment(comment.removesuffix(' */'))} */" if sep else ""))


def _c_strings(names) -> list[Escaped]:
    return [Escaped(f'"{c_string(n)}"') for n in names]


def agent_sources(configs: list[dict], context: dict) -> dict[str, str]:
    """``agent_<i>.c`` per node from the nodes' configurations (`opcount.runtime.runner.node_configs`)."""
    env = template_environment()
    template = env.get_template("agent.c.j2")
    dof = len(configs)
    files = {}
    for j, cfg in enumerate(configs, start=1):
        memory, statics, steps = _Memory(), [], []
        samples = cfg.get("sample_names") or sample_names(j)
        for s, action in enumerate(cfg["actions"]):
            comment, lines = _step_lines(s, action, memory, cfg["incoming"], cfg["outgoing"], statics, samples)
            steps.append({"comment": comment, "lines": [_printed(line) for line in lines]})
        widths = [len(a[3]) for a in cfg["actions"] if a[0] in ("recv", "send")]
        names = [a[0] if a[0] != "call" else f"call {a[2]}" for a in cfg["actions"]]
        name = f"agent_{j}.c"
        files[name] = template.render(
            context, file=name, node=j, dof=dof, steps=steps, statics=statics,
            memory=sorted(memory.index.items(), key=lambda kv: kv[1]), values=max([5, *widths]),
            links_in=_c_strings(cfg["incoming"]), links_out=_c_strings(cfg["outgoing"]),
            actions=_c_strings(names))
    return files


# --- configuration ---------------------------------------------------------------------------------


def _number(x: float) -> str:
    return repr(float(x))  # the shortest text that reads back to the same double


#: Settings of the degraded rule and fault injection an agent takes beyond the node configuration.
FAULT_SETTINGS = ("misses", "deadline", "drop")


def agent_config(cfg: dict, binds: dict[str, str], ts: float, header: str = "", settings: dict | None = None) -> str:
    """The text of ``agent_<i>.conf`` (see opc_agent.h) for the node configuration `cfg`.

    `binds` gives the addresses the agent listens at: ``"sample"`` and one per incoming link.
    """
    raw = bytes.fromhex(cfg["params"])
    if len(raw) % 8:
        raise InvalidInputError(f"opc_arm_params of {len(raw)} bytes is not whole float64 values")
    params = struct.unpack(f"<{len(raw) // 8}d", raw)
    lines = [f"# {MARKER} {__version__}: the configuration of agent_{cfg['node']} (see opc_agent.h)"]
    if header:
        lines += [f"# {line}" for line in header.splitlines()]
    lines += [f"node {cfg['node']}", f"control {cfg['control']}", f"torque {cfg['torque']}",
              f"sample {binds['sample']}"]
    lines += [f"in {link} {binds[link]}" for link in cfg["incoming"]]
    lines += [f"ts {_number(ts)}", f"timeout {_number(cfg['timeout'])}", f"startup {_number(cfg['startup'])}",
              "params " + " ".join(_number(v) for v in params),
              "kp " + " ".join(_number(v) for v in cfg["gains"]["kp"]),
              "kv " + " ".join(_number(v) for v in cfg["gains"]["kv"])]
    for key, value in (settings or {}).items():
        if key not in FAULT_SETTINGS:
            raise InvalidInputError(f"unknown agent setting {key!r}; choose from {', '.join(FAULT_SETTINGS)}")
        lines.append(f"{key} {value}")
    for line in lines:
        if any(ch in line for ch in "\n\r") or (not line.startswith("#") and "#" in line):
            raise InvalidInputError(f"an address or value would break the configuration: {line!r}")
    return "\n".join(lines) + "\n"


def _example_configs(configs: list[dict], ts: float = 1e-3, port: int = 47000) -> dict[str, str]:
    """Loopback tcp addresses for every node, to start from (the plant binds control and torque)."""
    out = {}
    link_port = {}
    for cfg in configs:
        for link in cfg["incoming"]:
            link_port[link] = port + 200 + len(link_port)
    for j, cfg in enumerate(configs, start=1):
        full = {**cfg, "node": j, "control": f"tcp://127.0.0.1:{port}", "torque": f"tcp://127.0.0.1:{port + j}",
                "timeout": 5.0, "startup": 60.0}
        binds = {"sample": f"tcp://127.0.0.1:{port + 100 + j}",
                 **{link: f"tcp://127.0.0.1:{link_port[link]}" for link in cfg["incoming"]}}
        out[f"agent_{j}.conf"] = agent_config(full, binds, ts, header=(
            "Addresses: loopback tcp, for one host; give each node its own host's address to spread them.\n"
            "opcount run --agents-c writes its own configuration (ipc or tcp in a private folder)."))
    return out


# --- the folder --------------------------------------------------------------------------------------


def with_agents(code: GeneratedCode, configs: list[dict], form: str | None = None) -> GeneratedCode:
    """`code` plus the agent programs of `form` (default: the scheme of the generated form), from
    the node configurations of that scheme on the arm `code` was generated for
    (`opcount.runtime.runner.prepare(arm, form).configs`; `opcount.runtime.agentbuild.add_agents`
    does both)."""
    if not isinstance(code, GeneratedCode):
        raise InvalidInputError(f"code must be a GeneratedCode, got {type(code).__name__}")
    form = check_agent_form(code, form)
    if len(configs) != code.dof:
        raise InvalidInputError(f"the arm has {len(configs)} joints, the generated code {code.dof}")
    env = template_environment()
    command = next((line.split(": ", 1)[1] for line in code.files["opcount_arm.h"].splitlines()[:3]
                    if MARKER in line and ": " in line), f"with_agents(form={form!r})")
    context = {"marker": MARKER, "version": __version__, "command": command, "dof": code.dof, "form": form,
               "agents": [f"agent_{j}" for j in range(1, code.dof + 1)]}
    files = dict(code.files)
    for template, name in AGENT_FILES:
        files[name] = env.get_template(template).render(context, file=name)
    files.update(agent_sources(configs, context))
    files.update(_example_configs(configs))
    files["Makefile"] = code.files["Makefile"] + env.get_template("agents_include.mk.j2").render(context)
    notes = (*code.notes, f"agents: agent_<i>.c per node of scheme {form!r}; make agents builds them against libzmq")
    return dataclasses.replace(code, files=MappingProxyType(files), notes=notes)


def check_agent_form(code: GeneratedCode, form: str | None = None) -> str:
    """The scheme whose agents `code` can host (`form`, default the generated form's), or refuse."""
    form = form or code.form
    if code.form == "paper":
        raise InvalidInputError("agents run the runtime's schemes (recursive, cse, central), not form 'paper'")
    if form not in AGENT_FORMS:
        raise InvalidInputError(f"agents are generated for the schemes {', '.join(AGENT_FORMS)}, not {form!r}")
    if (form == "recursive") != (code.form == "recursive"):
        raise InvalidInputError(f"scheme {form!r} runs on the {'recursive' if form == 'recursive' else 'cse'} "
                                f"layout; this folder is form {code.form!r}")
    if code.to_dict()["baked"]:
        raise InvalidInputError("agents read the parameters at run time (their configuration): drop --bake-params")
    return form


@dataclass(frozen=True)
class AgentPrograms:
    """Built agent programs: ``programs[i - 1]`` runs node K_i of `form`."""

    folder: Path
    form: str
    programs: tuple[Path, ...]
    cflags: str


def agent_launcher(programs: AgentPrograms, ts: float, nodes=None, settings: dict | None = None):
    """``launch`` for `opcount.runtime.supervisor.supervise`: node j runs ``programs.programs[j - 1]``
    with an ``agent_<j>.conf`` written beside its JSON configuration. Over ipc the agent listens at
    the paths the Python node would bind; over tcp at 127.0.0.1 on a port the system chooses (its
    HELLO says which). With `nodes` (a set of indices) only those run as C agents, the others as
    Python-hosted nodes: the two speak one wire format and take each other's place. `settings`
    maps a node (or ``"all"``) to extra configuration (`FAULT_SETTINGS`: the degraded rule for late
    or lost messages, injected loss)."""
    from .supervisor import python_node

    def launch(j: int, cfg: dict, path: Path) -> list[str]:
        if nodes is not None and j not in nodes:
            return python_node(j, cfg, path)
        folder, transport = cfg["dir"], cfg["transport"]

        def bind(name: str) -> str:
            return f"ipc://{os.path.join(folder, name)}.sock" if transport == "ipc" else "tcp://127.0.0.1:*"

        binds = {"sample": bind(f"k{j}-sample"),
                 **{link: bind(f"link-{link.replace('>', '-')}") for link in cfg["incoming"]}}
        conf = Path(path).with_suffix(".conf")
        extra = {**(settings or {}).get("all", {}), **(settings or {}).get(j, {})}
        conf.write_text(agent_config(cfg, binds, ts, settings=extra), encoding="utf-8")
        return [str(programs.programs[j - 1]), str(conf)]

    return launch
