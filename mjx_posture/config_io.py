"""Reading and writing configs: YAML files, ``--set`` overrides, plain dicts.

:func:`from_dict` builds a config dataclass of :mod:`mjx_posture.config` from a mapping,
checking and converting every value against its annotation (a number or a mapping for
a :class:`~mjx_posture.config.Dist`) and then its ranges (:func:`~mjx_posture.config.validate`);
:func:`to_dict` is the inverse. :func:`replace` and :func:`apply_overrides` derive new
configs, :func:`load` reads a YAML file (or a shipped config by name), :func:`dump`
writes one. :mod:`mjx_posture.config` re-exports all of it; import it from there (this
module imports that one's dataclasses, and that one imports this at its end).
"""

from __future__ import annotations

import dataclasses
import functools
import os
import types
import typing
from pathlib import Path
from typing import Any, Literal, Mapping, Sequence

import yaml

from mjx_posture.config import ConfigError, Dist, StageConfig, TrainConfig, fixed, validate


# ----------------------------------------------------------------- distributions
def _parse_dist(value, where: str) -> Dist:
    if isinstance(value, Dist):
        return value
    if isinstance(value, bool):
        raise ConfigError(f"{where}: expected a number or a distribution, got {value!r}")
    if isinstance(value, (int, float)):
        return fixed(value)
    if isinstance(value, Mapping):
        keys = set(value)
        kinds = keys & {"uniform", "normal", "choice", "fixed"}
        extra = keys - {"uniform", "normal", "choice", "fixed", "clip"}
        if len(kinds) != 1 or extra:
            raise ConfigError(
                f"{where}: a distribution is one of {{uniform: [lo, hi]}}, "
                f"{{normal: [mean, std], clip: [lo, hi]}}, {{choice: [...]}} or a number; "
                f"got keys {sorted(keys)}")
        kind = kinds.pop()
        arg = value[kind]
        clip = value.get("clip")
        if clip is not None:
            clip = _pair(clip, f"{where}.clip")
            if clip[0] > clip[1]:
                raise ConfigError(f"{where}.clip: low {clip[0]} > high {clip[1]}")
        if kind == "fixed":
            return Dist("fixed", _num(arg, where), clip=clip)
        if kind == "choice":
            if not isinstance(arg, Sequence) or isinstance(arg, str) or not arg:
                raise ConfigError(f"{where}.choice: expected a non-empty list of numbers")
            return Dist("choice", clip=clip, values=tuple(_num(v, where) for v in arg))
        lo, hi = _pair(arg, f"{where}.{kind}")
        if kind == "uniform" and lo > hi:
            raise ConfigError(f"{where}.uniform: low {lo} > high {hi}")
        if kind == "normal" and hi < 0:
            raise ConfigError(f"{where}.normal: std must be >= 0, got {hi}")
        return Dist(kind, lo, hi, clip)
    raise ConfigError(f"{where}: expected a number or a distribution, got {value!r}")


def _num(v, where) -> float:
    if isinstance(v, str):
        # YAML 1.1 reads 1e-4 (no dot) as a string: accept what Python reads as a number.
        try:
            return float(v)
        except ValueError:
            pass
    if isinstance(v, bool) or not isinstance(v, (int, float)):
        raise ConfigError(f"{where}: expected a number, got {v!r}")
    return float(v)


def _pair(v, where) -> tuple[float, float]:
    if not isinstance(v, Sequence) or isinstance(v, str) or len(v) != 2:
        raise ConfigError(f"{where}: expected [low, high], got {v!r}")
    return _num(v[0], where), _num(v[1], where)


# ------------------------------------------------------------------ (de)serialising
def _type_name(tp) -> str:
    return getattr(tp, "__name__", str(tp))


def _coerce(value, tp, where: str):
    """Check and convert ``value`` to the annotated type ``tp``."""
    origin = typing.get_origin(tp)
    if tp is Dist:
        return _parse_dist(value, where)
    if dataclasses.is_dataclass(tp):
        if isinstance(value, tp):
            return value
        if not isinstance(value, Mapping):
            raise ConfigError(f"{where}: expected a mapping of {_type_name(tp)} fields, got {value!r}")
        return from_dict(tp, value, where)
    if origin is Literal:
        allowed = typing.get_args(tp)
        if value not in allowed:
            raise ConfigError(f"{where}: {value!r} is not one of {list(allowed)}")
        return value
    if origin in (types.UnionType, typing.Union):
        args = typing.get_args(tp)
        if value is None and type(None) in args:
            return None
        for a in args:
            if a is type(None):
                continue
            try:
                return _coerce(value, a, where)
            except ConfigError:
                pass
        raise ConfigError(f"{where}: {value!r} does not fit {tp}")
    if tp is bool:
        if not isinstance(value, bool):
            raise ConfigError(f"{where}: expected true/false, got {value!r}")
        return value
    if tp is int:
        if isinstance(value, bool) or not isinstance(value, int):
            if isinstance(value, float) and value.is_integer():
                return int(value)
            raise ConfigError(f"{where}: expected an integer, got {value!r}")
        return value
    if tp is float:
        return _num(value, where)
    if tp is str:
        if not isinstance(value, str):
            raise ConfigError(f"{where}: expected a string, got {value!r}")
        return value
    if tp is tuple or origin is tuple:
        if isinstance(value, (str, bytes)) or not isinstance(value, Sequence):
            raise ConfigError(f"{where}: expected a list, got {value!r}")
        return tuple(value)
    return value


def _hints(cls):
    return typing.get_type_hints(cls)


def from_dict(cls, data: Mapping[str, Any], where: str = ""):
    """Build dataclass ``cls`` from a mapping; unknown keys are errors."""
    hints = _hints(cls)
    names = [f.name for f in dataclasses.fields(cls)]
    unknown = sorted(set(data) - set(names))
    if unknown:
        raise ConfigError(f"{where or cls.__name__}: unknown key(s) {unknown}; allowed: {names}")
    kwargs = {}
    for name in names:
        if name not in data:
            continue
        sub = f"{where}.{name}" if where else name
        if cls is TrainConfig and name == "stages":
            seq = data[name]
            if not isinstance(seq, Sequence) or isinstance(seq, str) or not seq:
                raise ConfigError(f"{sub}: expected a non-empty list of stages")
            kwargs[name] = tuple(_coerce(s, StageConfig, f"{sub}[{i}]") for i, s in enumerate(seq))
        elif cls is TrainConfig and name == "sweep":
            kwargs[name] = _parse_sweep(data[name], sub)
        else:
            kwargs[name] = _coerce(data[name], hints[name], sub)
    obj = cls(**kwargs)
    validate(obj, where)
    return obj


def _parse_sweep(value, where: str) -> tuple:
    """A sweep from YAML ({key: [values]}) or pairs ([(key, [values])])."""
    from mjx_posture import sweep as sw

    if value is None:
        return ()
    if isinstance(value, Mapping):
        value = list(value.items())
    if isinstance(value, (str, bytes)) or not isinstance(value, Sequence) or \
            not all(isinstance(p, Sequence) and not isinstance(p, str) and len(p) == 2 for p in value):
        raise ConfigError(f"{where}: expected a mapping {{key: [values]}}, e.g. "
                          f"{{ddpg.actor_lr: [1e-4, 3e-4]}}; got {value!r}")
    pairs = []
    for key, vals in value:
        if isinstance(vals, (str, bytes)) or not isinstance(vals, Sequence):
            raise ConfigError(f"{where}.{key}: expected a list of values, got {vals!r}")
        pairs.append((key, [_num(v, f"{where}.{key}") if isinstance(v, str) else v for v in vals]))
    return sw.check(pairs, where)


def to_dict(obj) -> Any:
    """Plain-YAML view of a config (round-trips through :func:`from_dict`)."""
    if isinstance(obj, Dist):
        return obj.to_yaml()
    if isinstance(obj, TrainConfig):
        out = {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
        out["sweep"] = {k: list(v) for k, v in obj.sweep}
        return out
    if dataclasses.is_dataclass(obj):
        return {f.name: to_dict(getattr(obj, f.name)) for f in dataclasses.fields(obj)}
    if isinstance(obj, tuple):
        return [to_dict(v) for v in obj]
    return obj


def replace(obj, **changes):
    """``dataclasses.replace`` with type coercion and validation of the result."""
    hints = _hints(type(obj))
    names = [f.name for f in dataclasses.fields(obj)]
    unknown = sorted(set(changes) - set(names))
    if unknown:
        raise ConfigError(f"{type(obj).__name__}: unknown key(s) {unknown}; allowed: {names}")
    coerced = {k: (_parse_sweep(v, k) if isinstance(obj, TrainConfig) and k == "sweep"
                   else _coerce(v, hints[k], k)) for k, v in changes.items()}
    new = dataclasses.replace(obj, **coerced)
    validate(new)
    return new


def apply_overrides(cfg, overrides: Sequence[str]):
    """Apply ``key.sub=value`` strings (values parsed as YAML) to a config."""
    data = to_dict(cfg)
    for item in overrides:
        if "=" not in item:
            raise ConfigError(f"--set {item!r}: expected key=value (e.g. ddpg.batch_size=256)")
        key, raw = item.split("=", 1)
        value = yaml.safe_load(raw)
        node = data
        parts = key.strip().split(".")
        for i, part in enumerate(parts[:-1]):
            if isinstance(node, list):
                try:
                    node = node[int(part)]
                    continue
                except (ValueError, IndexError):
                    raise ConfigError(f"--set {key}: {'.'.join(parts[:i + 1])} is a list; "
                                      f"use an index 0..{len(node) - 1}") from None
            if not isinstance(node, dict) or part not in node:
                allowed = sorted(node) if isinstance(node, dict) else []
                raise ConfigError(f"--set {key}: unknown key {'.'.join(parts[:i + 1])!r}; "
                                  f"allowed: {allowed}")
            node = node[part]
        last = parts[-1]
        if isinstance(node, list):
            try:
                node[int(last)] = value
            except (ValueError, IndexError):
                raise ConfigError(f"--set {key}: use an index 0..{len(node) - 1}") from None
        else:
            if not isinstance(node, dict) or last not in node:
                allowed = sorted(node) if isinstance(node, dict) else []
                raise ConfigError(f"--set {key}: unknown key {key!r}; allowed here: {allowed}")
            node[last] = value
    return from_dict(type(cfg), data)


BUILTIN_CONFIGS = Path(__file__).resolve().parent / "configs"  # the repo's configs/, shipped


def builtin_configs() -> list[str]:
    """Names of the configs shipped with the package (``configs/*.yaml``)."""
    return sorted(p.stem for p in BUILTIN_CONFIGS.glob("*.yaml"))


def _yaml_name(name: str) -> str:
    """A config's file name: ``name`` as it is if it ends in .yaml or .yml, else with .yaml."""
    return name if name.endswith((".yaml", ".yml")) else name + ".yaml"


def config_path(path: str | Path) -> Path:
    """``path`` if it is a file; else the shipped config of that name (``smoke``,
    ``smoke.yaml`` and ``configs/smoke.yaml`` all name it), so the README's commands
    work from any directory after ``pip install``."""
    path = Path(path)
    if path.is_file():
        return path
    shipped = BUILTIN_CONFIGS / _yaml_name(path.name)
    if path.parent in (Path("."), Path("configs")) and shipped.is_file():
        return shipped
    raise ConfigError(f"config file {str(path)!r} does not exist; built-in configs: "
                      f"{', '.join(builtin_configs()) or 'none'}")


def load(path: str | Path, overrides: Sequence[str] = ()) -> TrainConfig:
    """Load a TrainConfig from YAML (missing keys take defaults), then overrides.

    ``path`` may name a shipped config (:func:`config_path`). A file may start from
    another with ``base: NAME`` (a file beside it or a shipped config) and state only
    what it changes: its sections (``env``, ``ddpg``, ...) merge key by key into the
    base's, a mapping of ``stages`` patches the base's stages by index
    (``stages: {1: {cycle_every: 250}}``), and every other value (a list of stages, a
    distribution, a sweep) replaces the base's. :func:`dump` writes the whole result,
    so a run's ``config.yaml`` never depends on its base."""
    data = read_with_base(config_path(path), config_path, functools.partial(_merge, TrainConfig),
                          builtin_configs, what="TrainConfig fields")
    # Keys that earlier versions wrote into a run's config.yaml and that meant nothing:
    # dropped, so that those runs still load for evaluation.
    data = {k: v for k, v in data.items() if k not in RETIRED_KEYS}
    cfg = from_dict(TrainConfig, data)
    return apply_overrides(cfg, overrides) if overrides else cfg


def read_with_base(path: Path, resolve, merge, names, what: str, chain: tuple[Path, ...] = ()) -> dict:
    """``path``'s YAML mapping, merged onto the one its ``base: NAME`` names, recursively.

    NAME is a file beside ``path`` or what ``resolve(NAME)`` finds (a shipped config);
    ``merge(base, child, where)`` combines two raw mappings; ``names()`` lists the
    shipped configs for the error messages; ``what`` says what the top level holds.
    Shared by the DDPG configs and the PPO ones (:mod:`mjx_posture.learn.ppo`)."""
    data = yaml.safe_load(path.read_text()) or {}
    if not isinstance(data, Mapping):
        raise ConfigError(f"{path}: the top level must be a mapping of {what}")
    data = dict(data)
    if "base" not in data:
        return data
    name = data.pop("base")
    if not isinstance(name, str) or not name:
        raise ConfigError(f"{path}: base: expected the name of a config file or of a built-in "
                          f"config ({', '.join(names())}), got {name!r}")
    beside = path.parent / _yaml_name(name)
    try:
        base = beside if beside.is_file() else resolve(name)
    except ConfigError as e:
        raise ConfigError(f"{path}: base: {e}") from None
    chain = chain + (path.resolve(),)
    if base.resolve() in chain:
        raise ConfigError(f"{path}: base: {name!r} leads back to itself "
                          f"({' -> '.join(p.name for p in chain + (base.resolve(),))})")
    return merge(read_with_base(base, resolve, merge, names, what, chain), data, str(path))


def _merge(cls, base: Mapping, child: Mapping, where: str) -> dict:
    """``child``'s keys onto ``base`` (both raw mappings of dataclass ``cls``'s fields):
    a config section merges key by key; ``stages`` given as a mapping patches the
    base's stages by index; any other value replaces the base's."""
    out = dict(base)
    hints = _hints(cls)
    for key, value in child.items():
        sub = f"{where}: {key}" if cls is TrainConfig else f"{where}.{key}"
        old, tp = out.get(key), hints.get(key)
        if cls is TrainConfig and key == "stages" and isinstance(value, Mapping):
            stages = list(old) if isinstance(old, Sequence) and not isinstance(old, str) else []
            if not stages:
                raise ConfigError(f"{sub}: a mapping patches the base's stages by index, "
                                  "but the base has no list of stages")
            for i, patch in value.items():
                if not isinstance(i, int) or isinstance(i, bool) or not 0 <= i < len(stages):
                    raise ConfigError(f"{sub}: a mapping patches the base's stages by index; "
                                      f"allowed: 0..{len(stages) - 1}, got {i!r}")
                if not isinstance(patch, Mapping) or not isinstance(stages[i], Mapping):
                    raise ConfigError(f"{sub}.{i}: expected a mapping of StageConfig fields")
                stages[i] = _merge(StageConfig, stages[i], patch, f"{sub}.{i}")
            out[key] = stages
        elif (tp is not None and tp is not Dist and dataclasses.is_dataclass(tp)
              and isinstance(value, Mapping) and isinstance(old, Mapping)):
            out[key] = _merge(tp, old, value, sub)
        else:
            out[key] = value
    return out


RETIRED_KEYS = ("eval_seeds",)  # unused by anything (evaluate has --seeds)


def dump(cfg, path: str | Path) -> None:
    """Write ``cfg`` as YAML atomically (a killed process leaves the old file or the new)."""
    path = Path(path)
    tmp = path.with_name(f".{path.name}.tmp")
    tmp.write_text(yaml.safe_dump(to_dict(cfg), sort_keys=False))
    os.replace(tmp, path)
