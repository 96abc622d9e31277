"""Declared, ranged and validated ROS parameters, as in ros2/demos.

Every node lists its parameters once as :class:`Param` specs. They are declared
with descriptors (description and ranges, so ``ros2 param describe`` shows them),
checked once at start (an invalid value stops the node with a message naming the
parameter and its allowed range) and checked again in a set-parameters callback
(a run-time change to an invalid value is refused with the same message). A value
given at start for a name the node does not declare (a typo in ``-p`` or in a
parameter file) stops the node too, with the list of the names it knows.

Run time: the dict :func:`declare_and_validate` returns is kept up to date by a
post-set callback, so a node that reads ``self.p[name]`` where it uses the value
sees every accepted change. A parameter that is read only at start (a timer period,
a model file, the layout of the table) is declared ``read_only``: rclpy then refuses
a run-time set with a reason naming it, instead of accepting a change that does
nothing.
"""
import difflib
import math
from dataclasses import dataclass, field
from typing import Any, Callable, Optional, Sequence

from gaze_common.rosnode import ParameterError

# Parameters rclpy itself declares (or may), and prefixes of those it declares with
# publishers: never unknown.
STANDARD_PARAMETERS = frozenset({"use_sim_time", "start_type_description_service"})
STANDARD_PREFIXES = ("qos_overrides.",)


@dataclass(frozen=True)
class Param:
    name: str
    default: Any
    description: str
    low: Optional[float] = None      # inclusive
    high: Optional[float] = None     # inclusive
    choices: Sequence[Any] = field(default_factory=tuple)
    read_only: bool = False
    check: Optional[Callable[[Any], Optional[str]]] = None  # returns a reason or None

    def allowed(self):
        if isinstance(self.default, bool):
            return "true or false"
        if self.choices:
            return "one of " + ", ".join(repr(c) for c in self.choices)
        if self.low is not None or self.high is not None:
            lo = "-inf" if self.low is None else repr(self.low)
            hi = "inf" if self.high is None else repr(self.high)
            return f"in [{lo}, {hi}]"
        return "any value of its type"

    def validate(self, value):
        """Return None if ``value`` is acceptable, else a message naming the parameter."""
        if isinstance(self.default, bool):
            if not isinstance(value, bool):
                return f"parameter '{self.name}' must be {self.allowed()}, got {value!r}"
        elif isinstance(self.default, str):
            if not isinstance(value, str):
                which = f", {self.allowed()}" if self.choices else ""
                return f"parameter '{self.name}' must be a string{which}, got {value!r}"
        elif isinstance(self.default, (int, float)):
            if isinstance(value, bool) or not isinstance(value, (int, float)):
                return f"parameter '{self.name}' must be a number {self.allowed()}, got {value!r}"
            if isinstance(self.default, int) and not isinstance(value, int):
                return f"parameter '{self.name}' must be an integer {self.allowed()}, got {value!r}"
            if not math.isfinite(value):
                return f"parameter '{self.name}' must be finite, {self.allowed()}; got {value!r}"
            if (self.low is not None and value < self.low) or (
                    self.high is not None and value > self.high):
                return f"parameter '{self.name}' must be {self.allowed()}, got {value!r}"
        if self.choices and value not in self.choices:
            return f"parameter '{self.name}' must be {self.allowed()}, got {value!r}"
        if self.check is not None:
            reason = self.check(value)
            if reason:
                return f"parameter '{self.name}': {reason}, got {value!r}"
        return None


def declare_and_validate(node, specs):
    """Declare ``specs`` on ``node``; return {name: value}; raise ParameterError if invalid,
    with one line for every invalid parameter (not only the first).

    Also installs the run-time validation callback. Every parameter is declared with
    dynamic typing so that a value of the wrong type reaches :meth:`Param.validate`,
    whose message names the parameter (rclpy's own type error does not).
    """
    from rcl_interfaces.msg import IntegerRange, ParameterDescriptor, SetParametersResult

    by_name = {spec.name: spec for spec in specs}
    values = {}
    reasons = []
    for spec in specs:
        desc = ParameterDescriptor(description=spec.description, read_only=spec.read_only,
                                   dynamic_typing=True)
        if spec.choices:
            desc.additional_constraints = "allowed: " + spec.allowed()
        elif isinstance(spec.default, bool):
            pass
        elif isinstance(spec.default, int) and (spec.low is not None or spec.high is not None):
            desc.integer_range = [IntegerRange(
                from_value=int(spec.low if spec.low is not None else -2**63),
                to_value=int(spec.high if spec.high is not None else 2**63 - 1), step=0)]
        elif isinstance(spec.default, float):
            # Dynamic typing also accepts `-p x:=2` for a float parameter (rclpy would
            # refuse the integer); the range is checked here, not by the descriptor.
            if spec.low is not None or spec.high is not None:
                desc.additional_constraints = spec.allowed()
        try:
            node.declare_parameter(spec.name, spec.default, desc,
                                   ignore_override=False)
        except Exception as err:  # rclpy's InvalidParameterValueException & co.
            reasons.append(f"parameter '{spec.name}' rejected: must be {spec.allowed()} ({err})")
            continue
        value = node.get_parameter(spec.name).value
        reason = spec.validate(value)
        if reason:
            reasons.append(reason)
            continue
        if isinstance(spec.default, float):
            value = float(value)
        values[spec.name] = value
    unknown = sorted(set(getattr(node, "_parameter_overrides", {})) - set(by_name) - set(values)
                     - set(node._parameters) - STANDARD_PARAMETERS)
    for name in unknown:
        if name.startswith(STANDARD_PREFIXES):
            continue
        close = difflib.get_close_matches(name, list(by_name), n=1)
        hint = f" (did you mean '{close[0]}'?)" if close else ""
        hint = _condition_hint(name) or _world_hint(name) or hint
        reasons.append(f"unknown parameter '{name}'{hint}; {node.get_name()} knows: "
                       + ", ".join(sorted(by_name)))
    if reasons:
        raise ParameterError("\n".join(reasons))

    def on_set(parameters):
        for param in parameters:
            spec = by_name.get(param.name)
            if spec is None:
                continue
            reason = spec.validate(param.value)
            if reason:
                node.get_logger().warning(f"refused: {reason}")
                return SetParametersResult(successful=False, reason=reason)
        return SetParametersResult(successful=True)

    def after_set(parameters):
        for param in parameters:
            spec = by_name.get(param.name)
            if spec is not None:
                values[param.name] = float(param.value) if isinstance(spec.default, float) \
                    else param.value

    node.add_on_set_parameters_callback(on_set)
    node.add_post_set_parameters_callback(after_set)
    return values


def executor_param():
    """The read-only ``executor`` parameter :func:`gaze_common.rosnode.run_node` spins the
    node on: ``single`` (rclpy's SingleThreadedExecutor) or ``events`` (rclpy's
    ``experimental.EventsExecutor``: a C++ event queue, no wait set rebuilt per callback)."""
    from gaze_common.vocabulary import EXECUTORS

    return Param("executor", "single", "rclpy executor to spin on: single (SingleThreadedExecutor) or "
                                       "events (rclpy.experimental.EventsExecutor, fewer CPU s per "
                                       "callback)", choices=EXECUTORS, read_only=True)


def free_running_wait_param(what):
    """The ``free_running_wait_s`` parameter of a deciding node: how long a decision point of a
    free-running world (``DecisionPoint.lockstep`` false: nothing holds the clock) waits for
    ``what`` before the node decides on the latest inputs (gaze_common.point_inputs)."""
    from gaze_common.point_inputs import FREE_RUNNING_WAIT_S

    return Param("free_running_wait_s", FREE_RUNNING_WAIT_S,
                 f"wall s a free-running decision point (nothing holds the clock) waits for {what} before "
                 "the node decides on the latest inputs", 0.0, 10.0)


#: parameters the arbiter and the executives had before the world announced its layout
_WORLD_PARAMS = {"table_centre_x", "table_centre_y", "table_size_x", "table_size_y", "table_z", "spawn_x_min",
                 "spawn_x_max", "spawn_abs_y_min", "spawn_abs_y_max", "spawn_period_s", "spawn_per_placement",
                 "max_objects_on_table"}


def _world_hint(name):
    """Why a parameter of the world's layout is unknown to a node that is not the world."""
    if name not in _WORLD_PARAMS:
        return ""
    return (" (the world's layout, announced with every trial in TrialConditions.world: the "
            "world sets it, gaze_common/world_geometry.py; no other node keeps a copy)")


def _condition_hint(name):
    """Why a parameter named like a trial condition is unknown: the condition is the trial's
    (e.g. the diffusion law, once the visual memory's and reward_timed's parameters)."""
    from gaze_common import condition_table

    base = name.rsplit(".", 1)[-1]
    if base not in condition_table.names():
        return ""
    e = condition_table.entry(base)
    how = f" (run_trial and tools/trial: {e.flag})" if e.flag else ""
    return f" (a trial condition, not a parameter of this node: set {base} in the trial's conditions{how})"


def condition_param(name, **overrides):
    """The Param of trial condition ``name`` from its entry in gaze_common.condition_table:
    the paper's default, the range or the choices (the strategies': those registered at
    call time), the table's help and unit. ``overrides``: other Param fields."""
    from gaze_common import condition_table

    e = condition_table.entry(name)
    spec = {"default": e.default, "description": e.help + (f" ({e.unit})" if e.unit else "")}
    if e.ranged:
        spec.update(low=e.low, high=e.high)
    elif callable(e.choices):
        spec["check"] = lambda v: None if v in e.choice_values() else \
            "must be one of " + ", ".join(e.choice_values())
    elif e.choices:
        spec["choices"] = e.choice_values()
    spec.update(overrides)
    return Param(name, **spec)


def model_file_params(prefix="model_file"):
    """One parameter ``<prefix>_<plane>`` per depth plane: the observation model file of
    that plane ('' = the shipped one). The arbiter and the visual memory declare them."""
    from gaze_common.vocabulary import DEPTH_PLANES

    return [Param(f"{prefix}_{plane}", "", f"observation model JSON of the {plane} depth plane "
                                           "('' = the shipped one)", read_only=True)   # loaded at start
            for plane in DEPTH_PLANES]


def load_observation_models(values, prefix="model_file"):
    """{depth plane: observation model} from the parameters of ``model_file_params``
    (``values``: {name: value}), each file recording its plane, or a ParameterError
    naming the parameter whose file cannot be loaded: the arbiter and the visual memory
    load both planes' models at start and take a trial's by its depth_plane."""
    from gaze_common.observation_model import ObservationModel
    from gaze_common.vocabulary import DEPTH_PLANES

    models = {}
    for plane in DEPTH_PLANES:
        name = f"{prefix}_{plane}"
        try:
            models[plane] = ObservationModel.load(values.get(name) or None, depth_plane=plane)
        except (OSError, ValueError) as err:
            raise ParameterError(f"parameter '{name}': cannot load observation model: {err}") from err
    return models
