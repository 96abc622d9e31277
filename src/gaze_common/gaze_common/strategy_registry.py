"""Gaze strategies as plugins: the registry of the Python entry points of group
``gaze_allocation.strategies`` (the packaging convention pytest plugins use). ROS-free.

A distribution registers a strategy class (a ``gaze_controller.strategies.GazeStrategy``)
under its name, in its setup.py::

    entry_points={"gaze_allocation.strategies": ["mine = my_package.module:MyStrategy"]}

gaze_controller registers the built-in six this way (docs/strategies.md: writing one's
own). :func:`names` lists the registered names from the distributions' metadata alone,
importing nothing, so every package can check a name without importing gaze_controller;
:func:`load` imports a strategy's class. ``oracle`` (vocabulary.ORACLE) is not a gaze
strategy but the task's upper bound: a reserved value of TrialConditions.strategy beside
the registered names, never registered.
"""
from __future__ import annotations

import importlib
import re
import sys
from functools import lru_cache
from importlib.metadata import distributions
from typing import NamedTuple, Optional

from gaze_common.vocabulary import ORACLE, PAPER_STRATEGIES

GROUP = "gaze_allocation.strategies"
#: the distribution of the built-in strategies: its entries come first
HOME = "gaze_controller"
#: a name is also the namespace of the strategy's arbiter parameters (``NAME.param``)
NAME_PATTERN = re.compile(r"[a-z][a-z0-9_]*\Z")


class UnknownStrategy(ValueError):
    """A strategy name no distribution registers (the message lists those that are)."""


class Entry(NamedTuple):
    name: str
    value: str            # "module:Class"
    distribution: str


@lru_cache(maxsize=8)
def _entries(path: tuple) -> tuple:
    found = {}
    for dist in distributions(path=list(path)):
        # a substring test of entry_points.txt before any parsing: parsing every one of a
        # venv's ~240 distributions' metadata cost 0.05-0.16 s at each node's start
        # (bench/startup.py), and only a few mention the group
        if GROUP not in (dist.read_text("entry_points.txt") or ""):
            continue
        dist_name = re.sub(r"[-_.]+", "_", dist.metadata["Name"] or "?").lower()   # as its package is named
        for ep in dist.entry_points:
            if ep.group != GROUP:
                continue
            e = Entry(ep.name, ep.value, dist_name)
            if not NAME_PATTERN.match(e.name) or e.name == ORACLE:
                raise ValueError(f"{dist_name} registers a gaze strategy named {e.name!r}: a name must match "
                                 f"{NAME_PATTERN.pattern} and not be {ORACLE!r} (reserved: the upper bound)")
            old = found.get(e.name)
            if old is not None and old.distribution != e.distribution:   # the same one twice on the path is one
                raise ValueError(f"gaze strategy {e.name!r} is registered twice: by {old.distribution} "
                                 f"({old.value}) and by {dist_name} ({e.value})")
            found.setdefault(e.name, e)
    # the paper's three in the paper's order, then the other built-ins, then every other
    # distribution's (setuptools writes entry points sorted by name: no order of their own)
    def key(e):
        paper = e.name in PAPER_STRATEGIES and e.distribution == HOME
        return (not paper, PAPER_STRATEGIES.index(e.name) if paper else 0, e.distribution != HOME,
                e.distribution, e.name)
    return tuple(sorted(found.values(), key=key))


def entries() -> tuple:
    """Every registered strategy as an :class:`Entry`. Read from the metadata on sys.path,
    cached per sys.path (a distribution put on the path later is found)."""
    return _entries(tuple(sys.path))


def names(distribution: Optional[str] = None) -> tuple:
    """The registered gaze strategies' names, in the order of fig3's tables and legends (the
    paper's three, the other built-ins, then the plugins', by name), or only those that
    ``distribution`` registers."""
    return tuple(e.name for e in entries() if distribution in (None, e.distribution))


def values() -> tuple:
    """Every value of TrialConditions.strategy: the registered names and the oracle bound."""
    return names() + (ORACLE,)


def reason(name) -> Optional[str]:
    """None if ``name`` is a value of TrialConditions.strategy, else why not, with the list."""
    if name in values():
        return None
    shown = name[:40] if isinstance(name, str) else name
    return f"strategy must be one of {', '.join(values())} (registered: {GROUP}), got {shown!r}"


def param_check(value) -> Optional[str]:
    """The ``check`` of a node's ``strategy`` parameter (gaze_common.params.Param): None,
    or why not, with the list (the Param's message adds the value)."""
    if value in values():
        return None
    return f"must be a registered gaze strategy or {ORACLE}: {', '.join(values())}"


def check(name) -> str:
    """``name`` itself, or UnknownStrategy naming every registered strategy."""
    why = reason(name)
    if why:
        raise UnknownStrategy(why)
    return name


def load(name: str):
    """The class registered as ``name`` (imported now); UnknownStrategy for another name
    (the oracle included: it is no class of its own), ValueError if the class does not
    declare that name."""
    for e in entries():
        if e.name == name:
            module, _, attr = e.value.partition(":")
            obj = importlib.import_module(module)
            for part in attr.split("."):
                obj = getattr(obj, part)
            if getattr(obj, "name", None) != name:
                raise ValueError(f"{e.distribution} registers {e.value} as gaze strategy {name!r}, but its "
                                 f"name is {getattr(obj, 'name', None)!r}")
            return obj
    raise UnknownStrategy(f"no gaze strategy {name!r} is registered; registered: {', '.join(names())} "
                          f"(entry point group {GROUP})")
