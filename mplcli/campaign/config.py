"""Campaign configuration: PSO settings, target, cost weights and bound overrides.

The defaults live in ``mplcli/data/campaign.toml``; a user file given with ``--config``
(or a bundled name: ``seed`` is ``mplcli/data/campaign_seed.toml``, the seed's own PSO
variant and Appendix D weights) is merged over them key by key, then the command-line
options over that. Unknown keys are errors (a typo must not silently leave a default in
place). :class:`~mplcli.mission.cost.CostConfig`'s Python defaults are the seed's.
"""

from __future__ import annotations

import hashlib
import json
import math
import tomllib
from collections.abc import Mapping
from dataclasses import asdict, dataclass, field, fields
from importlib import resources
from pathlib import Path
from typing import Any

import numpy as np

from mplcli.environment.terrain.spec import parse_terrain
from mplcli.errors import MplcliError
from mplcli.mission.controls import DIMS, INTEGRATOR_CODES, ControlSpace, control_space
from mplcli.mission.cost import CostConfig
from mplcli.pso import PSOOptions

SECTIONS = ("pso", "target", "cost", "bounds", "flight", "polish")


@dataclass(frozen=True)
class FlightSettings:
    """How every trajectory of the campaign is integrated (see ``[flight]``)."""

    #: the decks' ``npc(2)``: 1, fixed-step RK4 at the deck's dt; 2-5, Dormand-Prince 5(4)
    #: with error control at relative tolerance 1e-9 ... 1e-6 per step
    integrator: int = 1
    #: the ground the decks land on, their ``terrain`` input (``docs/guide/terrain.md``; a
    #: file name relative to the current directory); None: the flat ground at altref
    terrain: str | None = None

    def __post_init__(self) -> None:
        if isinstance(self.integrator, bool) or self.integrator not in INTEGRATOR_CODES:
            raise MplcliError(
                f"[flight] integrator must be one of {', '.join(map(str, INTEGRATOR_CODES))} "
                f"(the deck's npc(2)), got {self.integrator!r}"
            )
        if self.terrain is not None:
            if not isinstance(self.terrain, str):
                raise MplcliError(
                    f"[flight] terrain must be a string (a deck's terrain input, e.g. "
                    f"'synthetic seed=3'), got {self.terrain!r}"
                )
            try:
                parse_terrain(self.terrain)
            except MplcliError as exc:
                raise MplcliError(f"[flight] terrain = {self.terrain!r}: {exc}") from None


@dataclass(frozen=True)
class SwarmSettings:
    """The PSO settings of every state's run (see ``[pso]`` in the config file)."""

    particles: int = 24
    epochs: int = 150
    variant: str = "common"
    boundary: str = "bounce"
    inertia_start: float = 0.9
    inertia_end: float = 0.4
    inertia_end_fraction: float = 0.75
    max_velocity_fraction: float = 0.2
    stall_epochs: int | None = 60
    restart_stall_epochs: int | None = None
    restart_improvement: float = 0.05
    restart_keep_best: bool = True
    #: velocity limit of restarted swarms (fraction of each range); None: as the first swarm.
    #: A warm start sets it to the cold limit: its slow swarm is for polishing the seeded
    #: centre, while a restart is a fresh, cold swarm.
    restart_velocity_fraction: float | None = None
    goal: float | None = 0.0
    track: bool = False

    def __post_init__(self) -> None:
        if not _is_int(self.particles) or self.particles < 2:
            raise MplcliError(f"[pso] particles must be an integer >= 2, got {self.particles}")
        if not _is_int(self.epochs) or self.epochs < 1:
            raise MplcliError(f"[pso] epochs must be an integer >= 1, got {self.epochs}")
        stall = self.stall_epochs
        if stall is not None and (not _is_int(stall) or stall < 1):
            raise MplcliError(f"[pso] stall_epochs must be an integer >= 1, got {stall}")
        if not 0 < self.inertia_end_fraction <= 1:
            raise MplcliError("[pso] inertia_end_fraction must be in (0, 1]")
        if not 0 < self.max_velocity_fraction <= 1:
            raise MplcliError("[pso] max_velocity_fraction must be in (0, 1]")
        r = self.restart_velocity_fraction
        if r is not None and not 0 < r <= 1:
            raise MplcliError("[pso] restart_velocity_fraction must be in (0, 1]")
        if self.restart_stall_epochs is not None and self.restart_stall_epochs < 0:
            raise MplcliError("[pso] restart_stall_epochs must be >= 0 (0: no restarts)")
        if not 0 <= self.restart_improvement < 1:
            raise MplcliError("[pso] restart_improvement must be in [0, 1)")

    def options(self, space: ControlSpace) -> PSOOptions:
        """The :class:`~mplcli.pso.PSOOptions` of one state's run over ``space``."""
        lower, upper = space.arrays()
        return PSOOptions(
            dims=DIMS,
            particles=self.particles,
            max_epochs=self.epochs,
            variant=self.variant,
            inertia_start=self.inertia_start,
            inertia_end=self.inertia_end,
            inertia_end_epoch=max(1, math.ceil(self.inertia_end_fraction * self.epochs)),
            lower=tuple(lower),
            upper=tuple(upper),
            max_velocity=tuple(self.max_velocity_fraction * (upper - lower)),
            goal=self.goal,
            stall_epochs=self.stall_epochs,
            stall_tol=0.0,
            boundary=self.boundary,
            track=self.track,
        )


@dataclass(frozen=True)
class PolishSettings:
    """Local targeting of a swarm's best particle (see ``[polish]`` and
    :mod:`mplcli.campaign.polish`). Off by default (the seed's PSO alone)."""

    enabled: bool = False
    #: attempts per state, each from the swarm's best at the time
    attempts: int = 6
    #: flights per attempt at most (a Jacobian costs one flight per control, plus one)
    flights: int = 400
    #: a new attempt once the swarm's best cost is below this fraction of the last start's
    improvement: float = 0.5
    #: an attempt whose start misses by more than this gives up after its first flight
    start_miss_m: float = 2000.0
    #: forward-difference step, as a fraction of each control's range
    step_fraction: float = 1e-4
    #: the touchdown's aimed vertical (down) speed, m/s; its horizontal speed aims at 0
    descent_mps: float = 0.5
    #: residual per degree of parafoil bank beyond the cost's limit (the miss: 1 per metre)
    bank_weight: float = 100.0

    def __post_init__(self) -> None:
        if not isinstance(self.enabled, bool):
            raise MplcliError(f"[polish] enabled must be true or false, got {self.enabled!r}")
        for name in ("attempts", "flights"):
            value = getattr(self, name)
            if not _is_int(value) or value < 1:
                raise MplcliError(f"[polish] {name} must be an integer >= 1, got {value!r}")
        if not 0.0 < self.improvement <= 1.0:
            raise MplcliError(f"[polish] improvement must be in (0, 1], got {self.improvement}")
        for name in ("start_miss_m", "step_fraction", "bank_weight"):
            value = getattr(self, name)
            if not (isinstance(value, int | float) and math.isfinite(value) and value > 0):
                raise MplcliError(f"[polish] {name} must be a number > 0, got {value!r}")
        if not 0.0 <= self.descent_mps:
            raise MplcliError(f"[polish] descent_mps must be >= 0, got {self.descent_mps}")


@dataclass(frozen=True)
class CampaignConfig:
    """Everything that decides a campaign's numbers (hashed into its manifest)."""

    swarm: SwarmSettings = field(default_factory=SwarmSettings)
    target: Mapping[str, float] = field(
        default_factory=lambda: {"lonref": 93.8023, "latrefgd": -15.8384, "altref": 2500.0}
    )
    cost: CostConfig = field(default_factory=CostConfig)
    bounds: Mapping[str, tuple[float, float]] = field(default_factory=dict)
    flight: FlightSettings = field(default_factory=FlightSettings)
    polish: PolishSettings = field(default_factory=PolishSettings)

    @property
    def space(self) -> ControlSpace:
        """The search box (the control table's bounds with the overrides)."""
        return control_space(self.bounds)

    def pso_options(self) -> PSOOptions:
        """The PSO options of each state's run."""
        return self.swarm.options(self.space)

    def to_dict(self) -> dict[str, Any]:
        """A JSON-able dict that :func:`config_from_dict` reads back."""
        cost = asdict(self.cost)
        weights = cost.pop("weights")
        if cost["constraint_excess_weight"] == 0.0:  # the flat barrier: same digest as before
            del cost["constraint_excess_weight"]
        pso = asdict(self.swarm)
        if pso["restart_velocity_fraction"] is None:  # absent before it existed: same digest
            del pso["restart_velocity_fraction"]
        out = {
            "pso": pso,
            "target": dict(self.target),
            "cost": {**cost, "weights": dict(weights)},
            "bounds": {k: list(v) for k, v in self.bounds.items()},
        }
        if self.flight != FlightSettings():  # the default flies as before: same digest
            flight = asdict(self.flight)
            if flight["terrain"] is None:  # absent before it existed: same digest
                del flight["terrain"]
            out["flight"] = flight
        if self.polish != PolishSettings():
            out["polish"] = asdict(self.polish)
        return out

    def digest(self) -> str:
        """SHA-256 of the canonical JSON of :meth:`to_dict` (a resume must match it)."""
        text = json.dumps(self.to_dict(), sort_keys=True, default=_json_default)
        return hashlib.sha256(text.encode()).hexdigest()


def _is_int(value: object) -> bool:
    return isinstance(value, int | np.integer) and not isinstance(value, bool)


def _json_default(value: object) -> object:
    if isinstance(value, np.generic):
        return value.item()
    raise TypeError(f"not JSON-able: {value!r}")


def default_config_text() -> str:
    """The bundled ``campaign.toml``."""
    return (resources.files("mplcli") / "data" / "campaign.toml").read_text(encoding="utf-8")


def bundled_configs() -> list[str]:
    """Names ``--config`` accepts besides a path (``seed``: the seed's own settings)."""
    root = resources.files("mplcli") / "data"
    return sorted(
        p.name[len("campaign_") : -len(".toml")]
        for p in root.iterdir()
        if p.name.startswith("campaign_") and p.name.endswith(".toml")
    )


def _merge(base: dict[str, Any], extra: Mapping[str, Any], where: str) -> dict[str, Any]:
    out = dict(base)
    for key, value in extra.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping):
            out[key] = _merge(dict(out[key]), value, f"{where}.{key}")
        else:
            out[key] = value
    return out


def _build(section: str, cls: type, values: Mapping[str, Any], label: str) -> Any:
    known = {f.name for f in fields(cls)}
    unknown = sorted(set(values) - known)
    if unknown:
        raise MplcliError(
            f"{label}: unknown key(s) in [{section}]: {', '.join(unknown)}; "
            f"known: {', '.join(sorted(known))}"
        )
    try:
        return cls(**values)
    except TypeError as exc:
        raise MplcliError(f"{label}: [{section}]: {exc}") from None
    except MplcliError as exc:  # a value out of range: say which file holds it
        raise MplcliError(f"{label}: {exc}") from None


def config_from_dict(data: Mapping[str, Any], label: str = "configuration") -> CampaignConfig:
    """Build and validate a configuration from (merged) TOML-shaped data."""
    unknown = sorted(set(data) - set(SECTIONS))
    if unknown:
        raise MplcliError(
            f"{label}: unknown section(s) {', '.join(unknown)}; expected {', '.join(SECTIONS)}"
        )
    swarm = _build("pso", SwarmSettings, data.get("pso", {}), label)
    target = dict(data.get("target", {}))
    for key in ("lonref", "latrefgd", "altref"):
        if not isinstance(target.get(key), int | float):
            raise MplcliError(f"{label}: [target] needs a number {key}")
    if set(target) - {"lonref", "latrefgd", "altref"}:
        raise MplcliError(f"{label}: [target] takes only lonref, latrefgd, altref")
    cost = _build("cost", CostConfig, data.get("cost", {}), label)
    bounds: dict[str, tuple[float, float]] = {}
    for name, pair in data.get("bounds", {}).items():
        if not isinstance(pair, list | tuple) or len(pair) != 2:
            raise MplcliError(f"{label}: [bounds] {name} must be [lower, upper]")
        bounds[name] = (float(pair[0]), float(pair[1]))
    flight = _build("flight", FlightSettings, data.get("flight", {}), label)
    polish = _build("polish", PolishSettings, data.get("polish", {}), label)
    config = CampaignConfig(swarm, {k: float(v) for k, v in target.items()}, cost, bounds, flight,
                            polish)  # fmt: skip
    try:
        config.pso_options()  # validates the bounds and every PSO setting before a run
    except MplcliError as exc:
        raise MplcliError(f"{label}: {exc}") from None
    return config


def load_config(
    path: str | Path | None = None, overrides: Mapping[str, Any] | None = None
) -> CampaignConfig:
    """The bundled defaults, merged with the TOML file at ``path`` and then ``overrides``.

    ``overrides`` is TOML-shaped, e.g. ``{"pso": {"particles": 12}}``.
    """
    data = tomllib.loads(default_config_text())
    label = "mplcli/data/campaign.toml"
    if path is not None:
        p = Path(path)
        label = str(p)
        bundled = resources.files("mplcli") / "data" / f"campaign_{path}.toml"
        if not p.is_file() and bundled.is_file():
            text, label = bundled.read_text(encoding="utf-8"), f"mplcli/data/campaign_{path}.toml"
        elif not p.is_file():
            raise MplcliError(
                f"--config {p}: file not found (bundled configurations: "
                + ", ".join(bundled_configs())
                + ")"
            )
        else:
            text = p.read_text(encoding="utf-8")
        try:
            user = tomllib.loads(text)
        except tomllib.TOMLDecodeError as exc:
            raise MplcliError(f"--config {p}: invalid TOML: {exc}") from None
        data = _merge(data, user, label)
    if overrides:
        data = _merge(data, overrides, "options")
    return config_from_dict(data, label)


def command_config(
    path: str | Path | None, particles: int | None = None, epochs: int | None = None
) -> CampaignConfig:
    """:func:`load_config` with a command's ``--particles`` / ``--epochs`` (None: the file's).

    Raises
    ------
    MplcliError
        Naming the option, e.g. ``--epochs must be >= 1, got 0``, before anything runs.
    """
    if particles is not None and particles < 2:
        raise MplcliError(f"--particles must be >= 2, got {particles}")
    if epochs is not None and epochs < 1:
        raise MplcliError(f"--epochs must be >= 1, got {epochs}")
    pso = {k: v for k, v in (("particles", particles), ("epochs", epochs)) if v is not None}
    return load_config(path, {"pso": pso})


#: The configuration keys a command-line option sets: (section, key) -> option.
OPTION_KEYS: dict[tuple[str, str], str] = {("pso", "particles"): "--particles",
                                           ("pso", "epochs"): "--epochs"}  # fmt: skip


def _flatten(data: Mapping[str, Any], prefix: str = "") -> dict[str, Any]:
    out: dict[str, Any] = {}
    for key, value in data.items():
        name = f"{prefix}.{key}" if prefix else str(key)
        if isinstance(value, Mapping):
            out.update(_flatten(value, name))
        else:
            out[name] = value
    return out


def _show(value: Any) -> str:
    if value is None:
        return "none"
    if isinstance(value, float) and value == int(value) and abs(value) < 1e15:
        return str(int(value))
    if isinstance(value, list | tuple):
        return "[" + ", ".join(_show(v) for v in value) + "]"
    return str(value)


def config_changes(old: Mapping[str, Any], new: Mapping[str, Any]) -> list[str]:
    """How configuration ``new`` differs from ``old`` (both as :meth:`CampaignConfig.to_dict`
    gives them), in the words of the options a user typed.

    Parameters
    ----------
    old
        The stored configuration (a campaign manifest's ``config``).
    new
        The configuration of the command being run.

    Returns
    -------
    list of str
        One entry per differing key, e.g. ``"--epochs 600 there, 100 here"`` for a key an
        option sets, ``"[cost] weights.miss 1 there, 2 here (--config)"`` for the others.
    """
    a = _flatten(json.loads(json.dumps(old, default=_json_default)))
    b = _flatten(json.loads(json.dumps(new, default=_json_default)))
    changes = []
    for key in list(b) + [k for k in a if k not in b]:
        if a.get(key, _ABSENT) == b.get(key, _ABSENT):
            continue
        section, _, rest = key.partition(".")
        there = "unset" if key not in a else _show(a[key])
        here = "unset" if key not in b else _show(b[key])
        option = OPTION_KEYS.get((section, rest))
        if option is not None:
            changes.append(f"{option} {there} there, {here} here")
        else:
            changes.append(f"[{section}] {rest} {there} there, {here} here (--config)")
    return changes


_ABSENT = object()
