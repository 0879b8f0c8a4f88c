"""Agent files: a learner's whole state as versioned JSON (format in docs/learning.md).

Loading never runs code from the file (no pickle): the JSON is validated with pydantic and
every error names the file and the field. Saving is atomic: the file is written next to
the target and moved over it with ``os.replace``, so a failed save overwrites nothing; the
file has mode 0600. A save first reads its own text back as a load would
(:func:`_learner`): what load would refuse is not written, so a file that was saved loads.
"""

from __future__ import annotations

import hashlib
import json
from collections.abc import Callable
from pathlib import Path
from typing import Annotated, Any, Literal

import numpy as np
from pydantic import BaseModel, ConfigDict, Field, ValidationError

from varauto.learning.patterns import PatternLearner, PatternSettings
from varauto.learning.qlearning import QLearner
from varauto.learning.settings import LearnSettings
from varauto.maps.errors import validation_reason
from varauto.maps.files import MIB, FileTooLarge, read_text
from varauto.outputs import write_output
from varauto.supervisor.graph import SMDPGraph

FORMAT = "varauto-agent"
VERSION = 1
MODE = 0o600
"""An agent file is readable by its owner only, whatever the umask (as the field cache): it
holds the user's commands and preferences."""


class AgentFileError(ValueError):
    """An agent file that cannot be read, is not an agent file, or does not fit the graph."""


def graph_fingerprint(graph: SMDPGraph) -> str:
    """``sha256:<hex>`` over the via points, the goal, the admissible sets and the run times."""
    tau = np.where(graph.admissible, np.round(np.where(graph.admissible, graph.tau, 0.0), 6), 0)
    blob = json.dumps({"names": list(graph.names), "goal": int(graph.goal),
                       "admissible": graph.admissible.astype(int).tolist(), "tau": tau.tolist()})
    return "sha256:" + hashlib.sha256(blob.encode()).hexdigest()


class _Strict(BaseModel):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False)


MAX_EPISODES = 10**12
"""Most episodes an agent file may count (a learner at 1M episodes a second for 11 days)."""
MAX_COUNT = 2**62
MAX_VALUE = 1e15
"""Largest magnitude of a Q-value or bias in a file (rewards are O(1): docs/model.md §2)."""
MAX_SEED = 2**63 - 1
MAX_BYTES = 256 * MIB
"""Largest agent file: S x S values of Q, bias, counts and the admissible sets take about
50 bytes per pair of via points, so 2,000 via points fit."""
Index = Annotated[int, Field(ge=0)]
Value = Annotated[float, Field(ge=-MAX_VALUE, le=MAX_VALUE)]
Count = Annotated[int, Field(ge=0, le=MAX_COUNT)]


class _Command(_Strict):
    episode: int = Field(ge=0, le=MAX_EPISODES)
    state: str
    action: str


class _PatternRow(_Strict):
    model_config = ConfigDict(extra="forbid", allow_inf_nan=False, populate_by_name=True)
    source: str = Field(alias="from")
    to: str
    values: dict[str, Value]


class _PCG64State(_Strict):
    state: int = Field(ge=0, lt=2**128)
    inc: int = Field(ge=0, lt=2**128)


class _RNGState(_Strict):
    """numpy's PCG64 ``bit_generator.state``."""

    bit_generator: Literal["PCG64"]
    state: _PCG64State
    has_uint32: int = Field(ge=0, le=1)
    uinteger: int = Field(ge=0, lt=2**32)


class _Patterns(_Strict):
    settings: dict[str, Any]
    seed: int = Field(ge=0, le=MAX_SEED)
    rng_state: _RNGState
    values: list[_PatternRow]


class _AgentFile(_Strict):
    format: Literal["varauto-agent"]
    version: Literal[1]
    names: list[str]
    start: Index
    goal: Index
    graph_fingerprint: str
    admissible: list[list[bool]]
    settings: dict[str, Any]
    seed: int = Field(ge=0, le=MAX_SEED)
    rng_state: _RNGState
    episodes: int = Field(ge=0, le=MAX_EPISODES)
    q: list[list[Value]]
    bias: list[list[Value]]
    counts: list[list[Count]]
    command_log: list[_Command]
    patterns: _Patterns | None = None


def agent_to_dict(learner: QLearner, patterns: PatternLearner | None = None) -> dict[str, Any]:
    """The learner (and optionally the pattern learner) as the agent file's JSON document."""
    names, adm = learner.graph.names, learner.tables.admissible
    data: dict[str, Any] = {
        "format": FORMAT, "version": VERSION, "names": list(names),
        "start": int(learner.graph.start), "goal": int(learner.graph.goal),
        "graph_fingerprint": graph_fingerprint(learner.graph), "admissible": adm.tolist(),
        "settings": learner.settings.to_dict(), "seed": learner.seed,
        "rng_state": learner.rng.bit_generator.state, "episodes": learner.episodes,
        "q": np.where(adm, learner.q, 0.0).tolist(), "bias": learner.bias.tolist(),
        "counts": learner.counts.tolist(),
        "command_log": [{"episode": e, "state": names[s], "action": names[a]}
                        for e, s, a in learner.command_log],
        "patterns": None if patterns is None else {
            "settings": {"alpha": patterns.settings.alpha, "epsilon": patterns.settings.epsilon,
                         "samples": patterns.settings.samples},
            "seed": patterns.seed, "rng_state": patterns.rng.bit_generator.state,
            "values": [{"from": a, "to": b, "values": dict(v)}
                       for (a, b), v in sorted(patterns.values.items())]},
    }
    return data


def save_agent(path: str | Path, learner: QLearner, *,
               patterns: PatternLearner | None = None) -> None:
    """Write the learner (and optionally the pattern learner) to ``path``, atomically.

    Raises:
        AgentFileError: naming the field when :func:`load_agent` would refuse the file, or
            if the learner holds a value that is not finite (nothing is written).
        OutputError: naming ``path`` and the OS's reason when it cannot be written.
    """
    data = agent_to_dict(learner, patterns)
    target = Path(path)
    try:
        text = json.dumps(data, allow_nan=False, indent=1)
    except ValueError:
        raise AgentFileError(f"{target}: the learner holds a value that is not finite; "
                             "nothing was written") from None
    blob = text.encode("utf-8")
    try:  # the checks of load_agent that need no graph, on the text as load reads it
        if len(blob) > MAX_BYTES:
            raise AgentFileError(f"{target}: {FileTooLarge.reason(MAX_BYTES, 'an agent file')}")
        doc = _validate(json.loads(text), str(target))
        _learner(doc, _failer(target))
        _patterns(doc, _failer(target))
    except AgentFileError as err:
        raise AgentFileError(f"{err} (load would refuse it; nothing was written)") from None
    write_output(target, blob, mode=MODE)


def load_agent(path: str | Path, graph: SMDPGraph, *,
               allow_graph_change: bool = False) -> QLearner:
    """The learner stored in ``path``, continuing exactly where it was saved.

    Args:
        path: The agent file.
        graph: The graph to learn on; it must have the file's via points (same order).
        allow_graph_change: Accept a graph whose admissible sets or run times differ from
            the file's (zones toggled): Q and bias are kept where still admissible, as in
            ``QLearner.set_graph``. Otherwise a different graph is an error.

    Raises:
        AgentFileError: naming the file and the field at fault.
    """
    return agent_from_dict(read_document(path), graph, source=str(path),
                           allow_graph_change=allow_graph_change)


def agent_from_dict(data: Any, graph: SMDPGraph, *, source: str = "<agent>",
                    allow_graph_change: bool = False) -> QLearner:
    """The learner of an agent document (see :func:`load_agent`); errors name ``source``."""
    doc = _validate(data, source)
    fail = _failer(source)
    if tuple(doc.names) != tuple(graph.names):
        raise fail("names", f"the agent knows via points {doc.names}, the graph has "
                            f"{list(graph.names)}")
    if doc.graph_fingerprint != graph_fingerprint(graph) and not allow_graph_change:
        raise fail("graph_fingerprint", "the agent was trained on a different graph (run "
                                        "times, admissible actions or goal changed)")
    learner = _learner(doc, fail)
    learner.set_graph(graph)
    return learner


def _learner(doc: _AgentFile, fail: Callable[[str, str], AgentFileError]) -> QLearner:
    """The learner of a validated document on its own graph (its admissible sets, unit run
    times): every check of a load that needs no graph, which a save runs too."""
    n = len(doc.names)
    for field in ("start", "goal"):
        if getattr(doc, field) >= n:
            raise fail(field, f"must be the index of a via point (0..{n - 1}), "
                              f"got {getattr(doc, field)}")
    for field in ("admissible", "q", "bias", "counts"):
        rows = getattr(doc, field)
        if len(rows) != n or any(len(row) != n for row in rows):
            raise fail(field, f"must be {n} x {n}")
    try:
        settings = LearnSettings.from_saved(doc.settings)  # before max_detour: inf
    except (TypeError, ValueError) as err:
        raise fail("settings", str(err)) from None
    old_adm = np.array(doc.admissible, dtype=bool)
    old = SMDPGraph(tuple(doc.names), old_adm, np.where(old_adm, 1.0, np.inf),
                    np.where(old_adm, 1.0, np.inf), doc.start, doc.goal)
    learner = QLearner(old, settings, doc.seed)
    _set_rng(learner.rng, doc.rng_state.model_dump(), fail, "rng_state")
    learner.q = np.where(old_adm, np.array(doc.q, dtype=float), 0.0)
    learner.bias = np.array(doc.bias, dtype=float)
    learner.counts = np.array(doc.counts, dtype=np.int64)
    learner.episodes = doc.episodes
    index = {name: i for i, name in enumerate(doc.names)}
    for i, c in enumerate(doc.command_log):
        if c.state not in index or c.action not in index:
            raise fail(f"command_log.{i}", "unknown via point")
        learner.command_log.append((c.episode, index[c.state], index[c.action]))
    return learner


def load_patterns(path: str | Path) -> PatternLearner | None:
    """The pattern learner stored in an agent file, or ``None`` if it has none."""
    return patterns_from_dict(read_document(path), source=str(path))


def patterns_from_dict(data: Any, *, source: str = "<agent>") -> PatternLearner | None:
    """The pattern learner of an agent document, or ``None`` if it has none."""
    return _patterns(_validate(data, source), _failer(source))


def _patterns(doc: _AgentFile,
              fail: Callable[[str, str], AgentFileError]) -> PatternLearner | None:
    if doc.patterns is None:
        return None
    try:
        settings = PatternSettings(**doc.patterns.settings)
    except (TypeError, ValueError) as err:
        raise fail("patterns.settings", str(err)) from None
    learner = PatternLearner(settings, doc.patterns.seed)
    _set_rng(learner.rng, doc.patterns.rng_state.model_dump(), fail, "patterns.rng_state")
    learner.values = {(row.source, row.to): dict(row.values) for row in doc.patterns.values}
    return learner


def _failer(source: str | Path) -> Callable[[str, str], AgentFileError]:
    return lambda field, why: AgentFileError(f"{source}: field {field!r}: {why}")


def read_document(path: str | Path) -> Any:
    """The JSON document of an agent file, not yet validated (at most :data:`MAX_BYTES`,
    no ``NaN`` or ``Infinity``).

    Raises:
        AgentFileError: naming the file when it cannot be read or is not JSON.
    """
    def no_constants(name: str) -> None:
        raise ValueError(f"{name} is not allowed")

    try:
        text = read_text(path, MAX_BYTES, "an agent file")
        return json.loads(text, parse_constant=no_constants)
    except RecursionError:
        raise AgentFileError(f"{path}: not an agent file: nested too deeply") from None
    except OSError as err:
        raise AgentFileError(f"{path}: cannot read the agent file: {err.strerror}") from None
    except FileTooLarge as err:
        raise AgentFileError(f"{path}: cannot read the agent file: {err}") from None
    except (UnicodeDecodeError, ValueError) as err:
        raise AgentFileError(f"{path}: not a JSON agent file: {err}") from None


def _validate(raw: Any, path: str) -> _AgentFile:
    if not isinstance(raw, dict) or raw.get("format") != FORMAT:
        found = raw.get("format") if isinstance(raw, dict) else type(raw).__name__
        raise AgentFileError(f"{path}: field 'format': not a {FORMAT} file (found {found!r})")
    if raw.get("version") != VERSION:
        raise AgentFileError(f"{path}: field 'version': {raw.get('version')!r} is not "
                             f"supported (this varauto reads version {VERSION})")
    try:
        return _AgentFile.model_validate(raw)
    except ValidationError as err:
        first = err.errors()[0]
        field = ".".join(str(p) for p in first["loc"])
        raise AgentFileError(f"{path}: field {field!r}: {validation_reason(first)}") from None


def _set_rng(rng: np.random.Generator, state: dict[str, Any],
             fail: Callable[[str, str], AgentFileError], field: str) -> None:
    if state.get("bit_generator") != "PCG64":
        raise fail(field, "must be a PCG64 state")
    try:
        rng.bit_generator.state = state
    except (TypeError, ValueError, KeyError, OverflowError) as err:
        raise fail(field, f"invalid generator state ({err})") from None
