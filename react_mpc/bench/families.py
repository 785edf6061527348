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
import zlib
from dataclasses import dataclass

import numpy as np

from ..sim.scenario import Scenario, ScenarioError, read_scenario_file, scenario_from_data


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
    for part in parts[:-1]:
        node = node[int(part)] if isinstance(node, list) else node.get(part)
        if node is None:
            raise ScenarioError(f"{family}: family key {dotted!r} does not exist in the scenario")
    last = parts[-1]
    return node, (int(last) if isinstance(node, list) else last)


def _set(data, dotted: str, value, family: str) -> None:
    node, key = _walk(data, dotted, family)
    if isinstance(node, dict) and key not in node and not dotted.startswith("annotations."):
        raise ScenarioError(f"{family}: family key {dotted!r} does not exist in the scenario")
    node[key] = value


def _get(data, dotted: str, family: str):
    node, key = _walk(data, dotted, family)
    return node[key]


def load_family(name: str) -> Family:
    data, path = read_scenario_file(name)
    table = data.pop("family", {})
    ranges = {k: tuple(v) for k, v in table.get("ranges", {}).items()}
    for key, bounds in ranges.items():
        if len(bounds) != 2 or not bounds[0] <= bounds[1]:
            raise ScenarioError(f"{path.name}: family.ranges.{key}: must be [low, high], got {list(bounds)!r}")
    family = Family(name=data.get("name", name), variations=int(table.get("variations", 20)), ranges=ranges,
                    choices=dict(table.get("choices", {})), follow=dict(table.get("follow", {})), data=data, path=path)
    variation(family, 0, 0)  # every key must exist and every variation must validate
    return family


def variation(family: Family, index: int, seed: int) -> Scenario:
    """Variation ``index`` (0-based) of ``family`` under ``seed``."""
    rng = np.random.default_rng(np.random.SeedSequence([seed, index, zlib.crc32(family.name.encode())]))
    data = copy.deepcopy(family.data)
    for key in sorted(family.ranges):
        low, high = family.ranges[key]
        _set(data, key, float(rng.uniform(low, high)), family.name)
    for key in sorted(family.choices):
        options = family.choices[key]
        _set(data, key, options[int(rng.integers(len(options)))], family.name)
    for key in sorted(family.follow):
        source = family.follow[key]  # "other.key" or ["other.key", offset]
        other, offset = (source, 0.0) if isinstance(source, str) else (source[0], float(source[1]))
        value = _get(data, other, family.name)
        _set(data, key, value + offset if offset else value, family.name)
    data["name"] = family.name
    return scenario_from_data(data, family.path)
