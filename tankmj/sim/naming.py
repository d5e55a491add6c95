"""A run's name after its overrides: ``case4_T3`` run with ``--set tank=T1`` is ``case4_T1``, with
``fill=0.7`` ``case4_T3+fill=0.7`` (:func:`run_name`). :func:`tankmj.sim.scenario.load_scenario` and
:func:`tankmj.api.scenario_with` name their scenarios so, so the log, the summary, ``compare``'s labels and
the thesis's comparison (by case and tank) follow what was run."""

from __future__ import annotations

import json
from pathlib import Path


def _short(key: str, value) -> str:
    """How a scenario value reads in a run's name: a tank, vehicle or tyre file by its stem, T1..T5 as
    written, numbers as short as they stay exact."""
    from ..io import fmt_number

    if isinstance(value, str):
        v = value.strip()
        if key == "tank" and v.upper() in ("T1", "T2", "T3", "T4", "T5"):
            return v.upper()
        return Path(v).stem if key in ("tank", "vehicle", "tire_file") and v.lower().endswith((".toml", ".tir")) else v
    if isinstance(value, (int, float)) and not isinstance(value, bool):
        return fmt_number(value)
    return json.dumps(value, separators=(",", ":"))


def run_name(name: str, data: dict, overrides) -> str:
    """The name of a run of a scenario file named ``name`` (its ``name`` key or file stem) with ``data`` its
    table as written, after the ``--set KEY=VALUE`` ``overrides``: each override that changes a value
    replaces that value where the name carries it as a part between underscores (``case4_T3`` with
    ``tank=T1`` is ``case4_T1``; ``case2_T5_brake10`` with ``brake.pressure_psi=30`` is
    ``case2_T5_brake30``), else it is appended as ``+KEY=VALUE`` (``case4_T3+fill=0.7``). An explicit
    ``name=`` override is the name."""
    import tomllib

    def parse(text):  # as --set reads a value: TOML if it parses, else a bare string
        try:
            return tomllib.loads(f"v = {text}")["v"]
        except tomllib.TOMLDecodeError:
            return text.strip()

    parts = name.split("_")
    extra = []
    for item in overrides:
        if not isinstance(item, str) or "=" not in item:
            continue  # (load_scenario says what is wrong with it)
        key, text = (x.strip() for x in item.split("=", 1))
        new = parse(text)
        if key == "name":
            return str(new)
        node = data
        for k in key.split("."):
            node = node.get(k) if isinstance(node, dict) else None
        if node is not None and _short(key, node) == _short(key, new):
            continue  # set to what the file says: the same run
        old = None if node is None or isinstance(node, (dict, list)) else _short(key, node)
        hit = False
        if old:
            for i, part in enumerate(parts):
                # the value itself, or after a word naming it ("brake10", "steer0.5"); not inside a number
                if part == old or (part.endswith(old) and part[: -len(old)].isalpha()):
                    parts[i] = part[: len(part) - len(old)] + _short(key, new)
                    hit = True
        if not hit:
            extra.append(f"+{key}={_short(key, new)}")
    return "_".join(parts) + "".join(extra)
