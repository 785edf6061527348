"""Scenario families: seeded random variations declared in the scenario files.

A scenario file may carry a ``[family]`` table (ignored by the simulator)::

    [family]
    variations = 50                      # default number in a sweep
    [family.ranges]                      # uniform [low, high] for keys of this file
    "ego.speed_kmh" = [15.0, 23.0]       # dotted paths; list entries by index
    "participants.0.behaviour.at" = [5.0, 8.0]
    [family.choices]                     # one of a list
    "participants.0.kind" = ["car", "truck"]
    [family.follow]                      # keys set from another key after sampling
    "annotations.t_f" = "participants.0.behaviour.at"
    "ego.speed_kmh" = ["participants.0.speed_kmh", 1.0]   # ... plus an offset

Variation ``i`` of family ``name`` under ``seed`` draws from a generator seeded with
(seed, i, crc32(name)), keys in sorted order, so every machine gets the same cases.
"""

from __future__ import annotations

import copy
import hashlib
import math
import zlib
from dataclasses import dataclass
from pathlib import Path

import numpy as np

from ..sim.scenario import (Scenario, ScenarioError, _Table, list_scenarios, read_scenario_file, scenario_from_data,
                            scenario_name)


@dataclass(frozen=True)
class Family:
    name: str
    variations: int
    ranges: dict
    choices: dict
    follow: dict
    data: dict  # the scenario file's table without [family]
    path: object


def _walk(data, dotted: str, family: str):
    parts = dotted.split(".")
    node = data
    missing = ScenarioError(f"{family}: family: key {dotted!r} does not exist in the scenario")
    for part in parts[:-1]:
        if isinstance(node, list):
            if not (part.isdigit() and int(part) < len(node)):
                raise missing
            node = node[int(part)]
        else:
            node = node.get(part) if isinstance(node, dict) else None
        if node is None:
            raise missing
    last = parts[-1]
    if isinstance(node, list):
        if not (last.isdigit() and int(last) < len(node)):
            raise missing
        return node, int(last)
    if not isinstance(node, dict):
        raise missing
    return node, last


def _set(data, dotted: str, value, family: str) -> None:
    node, key = _walk(data, dotted, family)
    if isinstance(node, dict) and key not in node and not dotted.startswith("annotations."):
        raise ScenarioError(f"{family}: family: key {dotted!r} does not exist in the scenario")
    node[key] = value


def _get(data, dotted: str, family: str):
    node, key = _walk(data, dotted, family)
    if isinstance(node, dict) and key not in node:
        raise ScenarioError(f"{family}: family: key {dotted!r} does not exist in the scenario")
    return node[key]


def _exists(data, dotted: str) -> bool:
    try:
        _get(data, dotted, "")
    except ScenarioError:
        return False
    return True


def scenario_sources(items) -> list[str]:
    """Each item as the scenarios it names: a shipped scenario's name stays a name, a
    ``.toml`` file is itself, a folder is its ``*.toml`` files in name order. A
    :class:`ScenarioError` names an item that is none of these."""
    shipped = set(list_scenarios())
    out = []
    for item in items:
        item = str(item).strip()
        path = Path(item)
        if item in shipped and not path.exists():
            out.append(item)
        elif path.is_dir():
            files = sorted(path.glob("*.toml"))
            if not files:
                raise ScenarioError(f"{item}: a folder with no .toml scenario files")
            out += [str(f) for f in files]
        elif path.is_file():
            if path.suffix != ".toml":
                raise ScenarioError(f"{item}: a scenario file must be a .toml file")
            out.append(item)
        else:
            raise ScenarioError(f"{item}: neither a shipped scenario ({', '.join(sorted(shipped))}) nor a file or "
                                "folder")
    return out


def content_digest(path: Path) -> str:
    """The first 16 hex digits of the SHA-256 of a scenario file's bytes."""
    return hashlib.sha256(Path(path).read_bytes()).hexdigest()[:16]


#: Most variations a family may declare or a sweep may ask for.
MAX_VARIATIONS = 100_000


def load_family(name: str) -> Family:
    """The family of a scenario (by name or path); every problem is a
    :class:`ScenarioError` naming the file and the key."""
    data, path = read_scenario_file(name)
    table = _Table(data.pop("family", {}), path.name, "family")
    variations = table.integer("variations", 20, minimum=1, maximum=MAX_VARIATIONS)
    ranges_table = table.table("ranges", {})
    ranges = {}
    for key in list(ranges_table.data):
        bounds = ranges_table._get(key, None)
        ok = (isinstance(bounds, list) and len(bounds) == 2
              and all(isinstance(b, (int, float)) and not isinstance(b, bool) and math.isfinite(b) for b in bounds)
              and bounds[0] <= bounds[1])
        if not ok:
            ranges_table.fail(key, f"must be [low, high] of finite numbers, low <= high; got {bounds!r}")
        ranges[key] = (float(bounds[0]), float(bounds[1]))
    choices_table = table.table("choices", {})
    choices = {}
    for key in list(choices_table.data):
        options = choices_table._get(key, None)
        if not isinstance(options, list) or not options:
            choices_table.fail(key, f"must be a non-empty list of values, got {options!r}")
        choices[key] = options
    follow_table = table.table("follow", {})
    follow = {}
    for key in list(follow_table.data):
        source = follow_table._get(key, None)
        ok = isinstance(source, str) or (
            isinstance(source, list) and len(source) == 2 and isinstance(source[0], str)
            and isinstance(source[1], (int, float)) and not isinstance(source[1], bool) and math.isfinite(source[1]))
        if not ok:
            follow_table.fail(key, f"must be a key or [key, offset], got {source!r}")
        other = source if isinstance(source, str) else source[0]
        # Named here, not met as a KeyError while the first range's extremes are tried.
        if not (_exists(data, other) or other in ranges or other in choices or other in follow_table.data):
            follow_table.fail(key, f"takes its value from {other!r}, which is no key of the scenario "
                                   f"(a dotted path such as 'ego.speed_kmh'; list entries by index)")
        if not (_exists(data, key) or key.startswith("annotations.")):
            follow_table.fail(key, "is no key of the scenario (a dotted path such as 'ego.desired_kmh')")
        follow[key] = source
    table.done()
    scenario_name(_Table(data, path.name, ""))  # a bad name is the name's fault, not met as the first range's
    family = Family(name=data.get("name", name) if isinstance(data.get("name"), str) else str(name),
                    variations=variations, ranges=ranges, choices=choices, follow=follow, data=data, path=path)
    _check_extremes(family)  # first: a bad bound is named, not met as a bad sampled value
    variation(family, 0, 0)  # every key must exist and every variation must validate
    return family


def _check_extremes(family: Family) -> None:
    """Each range at both its bounds and each choice at every option (the other ranges at
    their midpoints, the other choices at their first option) must give a valid scenario:
    a bad range or option is refused when the family is loaded, naming its key, not found
    by the variations that happen to draw it."""
    middle = {k: (lo + hi) / 2 for k, (lo, hi) in family.ranges.items()}
    middle.update({k: options[0] for k, options in family.choices.items()})
    for table, values in (("ranges", family.ranges), ("choices", family.choices)):
        for key, options in values.items():
            for value in options:
                try:
                    _variation(family, 0, 0, override={**middle, key: value})
                except ScenarioError as error:
                    shown = list(options) if table == "choices" else [options[0], options[1]]
                    raise ScenarioError(f"{family.path.name}: family.{table} {key!r} = {shown!r}: at {value!r}: "
                                        f"{str(error).removeprefix(family.path.name + ': ')}") from None
                except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError) as error:
                    raise ScenarioError(f"{family.path.name}: family.{table} {key!r}: at {value!r}: "
                                        f"{type(error).__name__}: {error}") from None


def variation(family: Family, index: int, seed: int) -> Scenario:
    """Variation ``index`` (0-based) of ``family`` under ``seed``."""
    try:
        return _variation(family, index, seed)
    except ScenarioError:
        raise
    except (ValueError, TypeError, KeyError, IndexError, AttributeError, OverflowError) as error:
        raise ScenarioError(f"{family.path.name}: family: {type(error).__name__}: {error}") from None


def _variation(family: Family, index: int, seed: int, override: dict | None = None) -> Scenario:
    """Variation ``index``; ``override`` {key: value} sets range or choice keys instead of
    drawing them (the draws of the other keys are unchanged)."""
    override = override or {}
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, zlib.crc32(family.name.encode())]))
    data = copy.deepcopy(family.data)
    for key in sorted(family.ranges):
        low, high = family.ranges[key]
        drawn = float(rng.uniform(low, high))
        _set(data, key, float(override[key]) if key in override else drawn, family.path.name)
    for key in sorted(family.choices):
        options = family.choices[key]
        drawn = options[int(rng.integers(len(options)))]
        _set(data, key, override[key] if key in override else drawn, family.path.name)
    for key in sorted(family.follow):
        source = family.follow[key]  # "other.key" or ["other.key", offset]
        other, offset = (source, 0.0) if isinstance(source, str) else (source[0], float(source[1]))
        value = _get(data, other, family.path.name)
        _set(data, key, value + offset if offset else value, family.path.name)
    data["name"] = family.name
    return scenario_from_data(data, family.path)
