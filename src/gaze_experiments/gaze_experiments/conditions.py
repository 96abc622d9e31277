"""Trial conditions as plain data: defaults (the paper's), parsing and validation. ROS-free.

Units are SI (REP-103): threshold in metres, fields of view in radians, times in
seconds. The command line and YAML files also accept ``fov: 60x40`` in degrees,
the way the paper names its conditions.
"""
import math
from dataclasses import asdict, dataclass, fields

from gaze_common import strategy_registry
from gaze_common.vocabulary import (
    CONDITION_RANGES,
    DECISION_TIME_MODES,
    DEFAULT_CONDITIONS,
    DEPTH_PLANES,
    SEARCHES,
    SEED_RANGE,
)

_D = DEFAULT_CONDITIONS


@dataclass(frozen=True)
class Conditions:
    seed: int = _D["seed"]
    threshold: float = _D["threshold"]              # m
    noise_factor: float = _D["noise_factor"]        # k
    fov_horizontal: float = _D["fov_horizontal"]    # rad
    fov_vertical: float = _D["fov_vertical"]        # rad
    trial_length: float = _D["trial_length"]        # s of sim time
    initial_objects: int = _D["initial_objects"]
    strategy: str = _D["strategy"]
    decision_time_mode: str = _D["decision_time_mode"]   # free | measured | fixed
    decision_time_s: float = _D["decision_time_s"]       # s charged per decision when fixed
    search: str = _D["search"]                           # raster (the paper's) | map
    depth_plane: str = _D["depth_plane"]            # table | mid_height (the camera's cast plane)

    @property
    def fov_deg(self):
        return (round(math.degrees(self.fov_horizontal), 3), round(math.degrees(self.fov_vertical), 3))

    def validate(self):
        """Raise ValueError naming the first invalid field."""
        for name, lo, hi in (*CONDITION_RANGES, ("seed", *SEED_RANGE)):
            value = getattr(self, name)
            if not (isinstance(value, (int, float)) and math.isfinite(value) and lo <= value <= hi):
                raise ValueError(f"{name} must be in [{lo}, {hi}], got {value!r}")
        strategy_registry.check(self.strategy)     # a registered gaze strategy, or the oracle
        if self.decision_time_mode not in DECISION_TIME_MODES:
            raise ValueError(f"decision_time_mode must be one of {', '.join(DECISION_TIME_MODES)}, "
                             f"got {self.decision_time_mode!r}")
        if self.search not in SEARCHES:
            raise ValueError(f"search must be one of {', '.join(SEARCHES)}, got {self.search!r}")
        if self.depth_plane not in DEPTH_PLANES:
            raise ValueError(f"depth_plane must be one of {', '.join(DEPTH_PLANES)}, got {self.depth_plane!r}")
        return self

    def as_dict(self):
        return asdict(self)

    def key(self):
        """A stable identity of the conditions (for resuming sweeps)."""
        d = self.as_dict()
        return tuple((k, round(v, 9) if isinstance(v, float) else v) for k, v in sorted(d.items()))


def parse_fov(text):
    """'60x40' (degrees) -> (h, v) in radians."""
    try:
        h, v = (float(x) for x in str(text).lower().split("x"))
    except ValueError:
        raise ValueError(f"fov must look like 60x40 (degrees), got {text!r}") from None
    return math.radians(h), math.radians(v)


def make_conditions(mapping=None, **overrides):
    """Conditions from a mapping (YAML) and keyword overrides; unknown keys are errors."""
    data = dict(mapping or {})
    data.update({k: v for k, v in overrides.items() if v is not None})
    if "fov" in data:
        data["fov_horizontal"], data["fov_vertical"] = parse_fov(data.pop("fov"))
    if "noise" in data:
        data["noise_factor"] = data.pop("noise")
    known = {f.name for f in fields(Conditions)}
    unknown = sorted(set(data) - known)
    if unknown:
        raise ValueError(f"unknown condition(s) {unknown}; known: {sorted(known | {'fov', 'noise'})}")
    for f in fields(Conditions):
        if f.name not in data or f.type not in ("float", float, "int", int):
            continue
        value = data[f.name]
        try:
            if isinstance(value, bool):
                raise TypeError
            number = float(value)
            if f.type in ("int", int):
                if not math.isfinite(number) or number != int(number):
                    raise ValueError(f"{f.name} must be an integer, got {value!r}")
                number = int(number)
        except (TypeError, OverflowError):
            raise ValueError(f"{f.name} must be a number, got {value!r}") from None
        except ValueError as err:
            if str(err).startswith(f.name):
                raise
            raise ValueError(f"{f.name} must be a number, got {value!r}") from None
        data[f.name] = number
    return Conditions(**data).validate()
