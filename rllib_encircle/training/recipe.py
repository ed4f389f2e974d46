"""Recipes: the files in ``tune_configs/``, each the whole route to one result, parsed once.

A recipe is a YAML mapping of :class:`~rllib_encircle.training.config.TrainConfig` sections (``env``,
``model``, ``ppo``, ``curriculum``, ...) plus four recipe keys::

    extends: table2_paper.yaml          # files (relative to this one) whose keys come first, deep-merged
    title: Paper Table II, our best route
    paper: table2                       # the paper table its results are set beside: table1, table2, table3
    phases:                             # run in order; without it, one train phase named "train"
      - name: clone
        imitate: {team_sizes: [2, 3, 4], episodes: 150}   # ImitationParams fields (env and model: the recipe's)
      - name: curriculum
        train: {curriculum: {start_stage: 0}}             # TrainConfig overrides over the recipe's sections
      - name: n8
        train: {curriculum: {start_stage: 20, max_updates: 60}}
        keep: best                      # hand on the stage's best-evaluated module, not the last one

Each phase starts from the module the phase before it ends with (``restore: previous``, the default after
a first phase), from a path (``restore: PATH``, or ``pretrained:NAME`` for a module shipped in the
package), or from fresh weights (``restore: none``). A train phase may stop early: ``until_stage: K`` trains
the curriculum's stages up to K only. Mappings merge key by key (a stage grid is replaced whole); lists and
values replace.

Overrides (``encircle train --set KEY=VALUE``) are applied to the merged mapping before the one parse:
``ppo.lr=1e-4`` sets that field in every train phase (after the phase's own settings), ``n8.ppo.lr=1e-4``
(a phase's name first) in that phase only. Values are read as YAML (``1e-4`` is a number). Every error
names the file or ``--set`` and the field.
"""

from __future__ import annotations

import copy
import dataclasses
import re
from collections.abc import Mapping, Sequence
from dataclasses import dataclass
from pathlib import Path
from typing import Any

import yaml

from rllib_encircle.offline.params import ImitationParams
from rllib_encircle.policies.learned import find_module_dir
from rllib_encircle.training.config import TrainConfig

RECIPE_KEYS = ("extends", "title", "paper", "phases")
"""Keys of a recipe file that are not TrainConfig sections."""
PAPER_TABLES = ("table1", "table2", "table3")
"""Paper tables a recipe's results can be set beside (``paper``)."""
PHASE_KEYS = ("name", "train", "imitate", "restore", "keep", "until_stage")
KEEP = ("last", "best")
"""Which module a train phase hands on: its last checkpoint's, or its last stage's best-evaluated one."""
IMITATE_FIELDS = (
    "team_sizes",
    "target_speeds",
    "episodes",
    "rounds",
    "epochs",
    "minibatch_size",
    "lr",
    "seed",
    "obstacle_weight",
    "teacher_params",
    "label_temperature",
)
"""``ImitationParams`` fields an imitate phase may set; its env and model are the recipe's own, so the clone
is the network that the train phases continue."""
PRETRAINED_PREFIX = "pretrained:"
PRETRAINED_DIR = Path(__file__).resolve().parent.parent / "pretrained"
"""The modules shipped in the package (``restore: pretrained:NAME``)."""
PREVIOUS = "previous"
NONE = "none"
PHASE_NAME = re.compile(r"^[a-z][a-z0-9_]{0,39}$")
MAX_EXTENDS_DEPTH = 8


class RecipeError(ValueError):
    """A recipe file, or an override of it, that cannot run: the message names the file or option and field."""


@dataclass(frozen=True)
class TrainPhase:
    """A PPO run under Tune (:mod:`rllib_encircle.training.tune_run`).

    Attributes:
        name: folder name of the phase in the run folder.
        config: the phase's validated training config.
        restore: module weights to start from: ``previous``, ``none`` or a path.
        keep: ``last`` or ``best`` (the module handed to the next phase and reported).
    """

    name: str
    config: TrainConfig
    restore: str
    keep: str = "last"

    kind = "train"

    def to_dict(self) -> dict[str, Any]:
        return {"name": self.name, "kind": self.kind, "config": self.config.to_dict(), "restore": self.restore,
                "keep": self.keep}  # fmt: skip


@dataclass(frozen=True)
class ImitatePhase:
    """A clone of the scripted controller (:func:`rllib_encircle.offline.imitation.imitate`), no Ray.

    Attributes:
        name: folder name of the phase in the run folder.
        params: the validated imitation settings (env and model are the recipe's).
        restore: ``previous`` (continue the module so far: more DAgger rounds), ``none`` or a path.
    """

    name: str
    params: ImitationParams
    restore: str

    kind = "imitate"

    def to_dict(self) -> dict[str, Any]:
        p = self.params
        data = {f.name: getattr(p, f.name) for f in dataclasses.fields(p) if f.name not in ("env", "model_config")}
        return {"name": self.name, "kind": self.kind, "restore": self.restore, "params": {
            **data, "team_sizes": list(p.team_sizes), "target_speeds": list(p.target_speeds),
            "env": p.env.to_dict(), "model_config": dict(p.model_config)}}  # fmt: skip


Phase = TrainPhase | ImitatePhase


@dataclass(frozen=True)
class Recipe:
    """A parsed recipe: its phases, ready to run.

    Attributes:
        source: the file it was read from ("" when built from data).
        title: one line for people.
        paper: the paper table its results stand beside, or None.
        phases: at least one.
    """

    source: str
    title: str
    paper: str | None
    phases: tuple[Phase, ...]

    def to_dict(self) -> dict[str, Any]:
        """JSON-safe; :func:`recipe_from_dict` reads it back (the run folder's ``recipe.json``)."""
        return {
            "source": self.source,
            "title": self.title,
            "paper": self.paper,
            "phases": [phase.to_dict() for phase in self.phases],
        }


class _Loader(yaml.SafeLoader):
    """YAML 1.2 numbers (``1e-4`` is a float, not a string) and no duplicate keys."""


_Loader.add_implicit_resolver(
    "tag:yaml.org,2002:float",
    re.compile(r"^[-+]?(?:\d[\d_]*)?(?:\.\d*)?[eE][-+]?\d+$|^[-+]?(?:\d[\d_]*)?\.\d+$|^[-+]?\d[\d_]*\.$"),
    list("-+0123456789."),
)


def _mapping_without_duplicates(loader: _Loader, node: yaml.MappingNode) -> dict[Any, Any]:
    """A mapping whose own keys are unique (keys merged in with ``<<: *anchor`` may be overridden)."""
    seen: set[Any] = set()
    for key_node, _ in node.value:
        if key_node.tag == "tag:yaml.org,2002:merge":
            continue
        key = loader.construct_object(key_node)
        if key in seen:
            raise yaml.constructor.ConstructorError(
                None, None, f"duplicate key {key!r} (line {key_node.start_mark.line + 1})", key_node.start_mark
            )
        seen.add(key)
    return loader.construct_mapping(node)


_Loader.add_constructor(yaml.resolver.BaseResolver.DEFAULT_MAPPING_TAG, _mapping_without_duplicates)


def read_yaml(path: str | Path) -> dict[str, Any]:
    """The mapping in a YAML file (YAML 1.2 numbers, duplicate keys refused).

    Raises:
        RecipeError: a missing or unreadable file, bad YAML, a duplicate key, an empty file or one that does
            not hold a mapping (one line naming the file).
    """
    try:
        text = Path(path).read_text(encoding="utf-8")
    except OSError as err:
        raise RecipeError(f"cannot read {path}: {err.strerror}") from None
    try:
        data = yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError as err:
        problem = getattr(err, "problem", None) or str(err).splitlines()[0]
        mark = getattr(err, "problem_mark", None)
        where = f" (line {mark.line + 1})" if mark is not None and "line" not in problem else ""
        raise RecipeError(f"{path} is not valid YAML: {problem}{where}") from None
    if data is None:
        raise RecipeError(f"{path} is empty: a recipe is a mapping of config sections")
    if not isinstance(data, dict):
        raise RecipeError(f"{path} must hold a mapping of config sections, got {type(data).__name__}")
    return data


def parse_value(text: str) -> Any:
    """A ``--set`` value as YAML reads it: ``1e-4`` -> 0.0001, ``true`` -> True, ``[2, 3]`` -> a list."""
    try:
        return yaml.load(text, Loader=_Loader)  # noqa: S506 (a SafeLoader subclass)
    except yaml.YAMLError:
        return text


def parse_overrides(items: Sequence[str]) -> dict[str, Any]:
    """``["ppo.lr=1e-4", "seed=3"]`` -> ``{"ppo.lr": 0.0001, "seed": 3}``.

    Raises:
        RecipeError: an item that is not ``KEY=VALUE`` with a dotted KEY.
    """
    out: dict[str, Any] = {}
    for item in items:
        key, sep, value = item.partition("=")
        key = key.strip()
        if not sep or not key or any(not part for part in key.split(".")):
            raise RecipeError(f"argument --set: {item!r} must be KEY=VALUE, e.g. ppo.lr=1e-4")
        out[key] = parse_value(value)
    return out


WHOLE_KEYS = frozenset({"stages"})
"""Keys whose mapping replaces the one below instead of merging into it: a stage grid is one list of stages."""


def deep_merge(base: Mapping[str, Any], top: Mapping[str, Any]) -> dict[str, Any]:
    """``base`` with ``top`` over it: mappings merge key by key (but a stage grid is replaced whole),
    everything else is replaced.

    Example:
        >>> deep_merge({"ppo": {"lr": 1, "gamma": 0.9}, "seed": 0}, {"ppo": {"lr": 2}})
        {'ppo': {'lr': 2, 'gamma': 0.9}, 'seed': 0}
    """
    out = copy.deepcopy(dict(base))
    for key, value in top.items():
        if isinstance(value, Mapping) and isinstance(out.get(key), Mapping) and key not in WHOLE_KEYS:
            out[key] = deep_merge(out[key], value)
        else:
            out[key] = copy.deepcopy(value)
    return out


def set_path(data: dict[str, Any], dotted: str, value: Any) -> None:
    """Set ``data[a][b][c] = value`` for ``dotted = "a.b.c"``, making the mappings on the way."""
    *parents, last = dotted.split(".")
    node = data
    for part in parents:
        child = node.get(part)
        if not isinstance(child, dict):
            child = node[part] = {}
        node = child
    node[last] = value


def resolve_file(path: str | Path, depth: int = 0) -> dict[str, Any]:
    """A recipe file with its ``extends`` chain merged in (the extended files first, in order).

    Raises:
        RecipeError: a bad file anywhere in the chain, or a chain deeper than 8 (a loop).
    """
    if depth > MAX_EXTENDS_DEPTH:
        raise RecipeError(f"{path}: extends is nested more than {MAX_EXTENDS_DEPTH} deep (a loop?)")
    data = read_yaml(path)
    parents = data.pop("extends", [])
    if isinstance(parents, str):
        parents = [parents]
    if not isinstance(parents, list) or not all(isinstance(p, str) for p in parents):
        raise RecipeError(f"{path}: extends must be a file name or a list of them, got {parents!r}")
    merged: dict[str, Any] = {}
    for parent in parents:
        merged = deep_merge(merged, resolve_file(Path(path).parent / parent, depth + 1))
    return deep_merge(merged, data)


def load_recipe(path: str | Path, overrides: Mapping[str, Any] | None = None) -> Recipe:
    """Read, merge, override and validate a recipe file (see the module docstring).

    Args:
        path: the recipe (``tune_configs/NAME.yaml``).
        overrides: dotted keys and values (:func:`parse_overrides`), applied before the parse.

    Raises:
        RecipeError: anything wrong, in one line naming the file (or ``--set``) and the field.
    """
    return recipe_from_data(resolve_file(path), str(path), overrides)


def recipe_from_data(data: Mapping[str, Any], source: str = "", overrides: Mapping[str, Any] | None = None) -> Recipe:
    """Validate merged recipe data (what :func:`resolve_file` gives) into a :class:`Recipe`.

    Raises:
        RecipeError: as :func:`load_recipe`.
    """
    where = source or "recipe"
    data = dict(data)
    data.pop("extends", None)
    title = data.pop("title", "")
    paper = data.pop("paper", None)
    raw_phases = data.pop("phases", None)
    if not isinstance(title, str):
        raise RecipeError(f"{where}: title must be text, got {title!r}")
    if paper is not None and paper not in PAPER_TABLES:
        raise RecipeError(f"{where}: paper must be one of {list(PAPER_TABLES)}, got {paper!r}")
    if raw_phases is None:
        raw_phases = [{"name": "train", "train": {}}]
    if not isinstance(raw_phases, list) or not raw_phases:
        raise RecipeError(f"{where}: phases must be a non-empty list of phases, got {raw_phases!r}")
    names = [p.get("name") if isinstance(p, Mapping) else None for p in raw_phases]
    by_phase, everywhere = _split_overrides(overrides or {}, names, where)
    try:
        TrainConfig.from_dict(data)  # the sections alone must already be a valid config
    except ValueError as err:
        raise RecipeError(f"{where}: {err}") from None
    checked = copy.deepcopy(data)
    for key, value in everywhere.items():
        set_path(checked, key, value)
    try:
        TrainConfig.from_dict(checked)  # and so with the overrides (also when no phase trains)
    except ValueError as err:
        raise RecipeError(_name_origin(f"{where}: {err}", err, everywhere)) from None
    phases: list[Phase] = []
    for i, raw in enumerate(raw_phases):
        phases.append(_phase(raw, i, data, by_phase.get(str(names[i]), {}), everywhere, where))
    return Recipe(source=source, title=title, paper=paper, phases=tuple(phases))


def _split_overrides(
    overrides: Mapping[str, Any], names: list[Any], where: str
) -> tuple[dict[str, dict[str, Any]], dict[str, Any]]:
    """Overrides by phase (``NAME.rest``) and for every train phase (TrainConfig paths)."""
    sections = {f.name for f in dataclasses.fields(TrainConfig)}
    by_phase: dict[str, dict[str, Any]] = {}
    everywhere: dict[str, Any] = {}
    for key, value in overrides.items():
        head, _, rest = key.partition(".")
        if head in names and head not in sections:
            if not rest:
                raise RecipeError(f"argument --set: {key!r} names a phase; give a field, e.g. {head}.ppo.lr=1e-4")
            by_phase.setdefault(head, {})[rest] = value
        elif head in sections:
            everywhere[key] = value
        else:
            known = sorted(sections | {str(n) for n in names if n})
            raise RecipeError(f"argument --set: {key!r} starts with neither a config section nor a phase: {known}")
    return by_phase, everywhere


def _name_origin(message: str, err: Exception, overrides: Mapping[str, Any]) -> str:
    """Say ``--set KEY`` when the field an error names came from the command line.

    Config errors name a field as ``section.field=value`` (``ppo.lr=-1 ...``), as ``field=value`` for env and
    imitation fields, or quote an unknown key (``unknown ppo keys ['lrr']``).
    """
    text = str(err)
    for key in overrides:
        last = key.rsplit(".", 1)[-1]
        tail = key.split(".", 1)[-1]
        if text.startswith((f"{key}=", f"{tail}=", f"{last}=", f"{key} ")) or f"'{last}'" in text:
            return f"argument --set {key}: {text}"
    return message


def _phase(
    raw: Any,
    index: int,
    sections: Mapping[str, Any],
    own: Mapping[str, Any],
    everywhere: Mapping[str, Any],
    where: str,
) -> Phase:
    """One phase of the recipe, validated (see the module docstring)."""
    at = f"{where}: phases[{index}]"
    if not isinstance(raw, Mapping):
        raise RecipeError(f"{at} must be a mapping with name and train or imitate, got {raw!r}")
    unknown = sorted(k for k in raw if k not in PHASE_KEYS)
    if unknown:
        raise RecipeError(f"{at}: unknown keys {unknown}; known: {list(PHASE_KEYS)}")
    name = raw.get("name")
    if not isinstance(name, str) or not PHASE_NAME.match(name):
        raise RecipeError(f"{at}: name must be a folder name of lower-case letters, digits and _, got {name!r}")
    at = f"{where}: phase {name}"
    kinds = [k for k in ("train", "imitate") if k in raw]
    if len(kinds) != 1:
        raise RecipeError(f"{at} must have exactly one of train or imitate, got {kinds or 'neither'}")
    block = raw[kinds[0]] if raw[kinds[0]] is not None else {}
    if not isinstance(block, Mapping):
        raise RecipeError(f"{at}: {kinds[0]} must be a mapping, got {block!r}")
    block = dict(block)
    for key, value in own.items():
        if key in ("restore", "keep", "until_stage"):
            raw = {**raw, key: value}
        else:
            set_path(block, key, value)
    restore = raw.get("restore", PREVIOUS if index > 0 else NONE)
    if restore is None:
        restore = NONE
    if not isinstance(restore, str) or not restore:
        raise RecipeError(f"{at}: restore must be previous, none, a path or pretrained:NAME, got {restore!r}")
    if index == 0 and restore == PREVIOUS:
        raise RecipeError(f"{at}: restore: previous, but this is the first phase")
    if kinds[0] == "imitate":
        for key in ("keep", "until_stage"):
            if key in raw:
                raise RecipeError(f"{at}: {key} is for train phases only")
        return ImitatePhase(name=name, params=_imitation(block, sections, at, own), restore=restore)
    keep = raw.get("keep", "last")
    if keep not in KEEP:
        raise RecipeError(f"{at}: keep must be one of {list(KEEP)}, got {keep!r}")
    merged = deep_merge(sections, block)
    for key, value in everywhere.items():
        set_path(merged, key, value)
    until = raw.get("until_stage")
    if until is not None:
        merged = _until_stage(merged, until, at)
    try:
        config = TrainConfig.from_dict(merged)
    except ValueError as err:
        origin = {**everywhere, **{f"{name}.{k}": v for k, v in own.items()}}
        raise RecipeError(_name_origin(f"{at}: {err}", err, origin)) from None
    if keep == "best" and not config.curriculum.keep_best:
        raise RecipeError(f"{at}: keep: best needs curriculum.keep_best: true")
    return TrainPhase(name=name, config=config, restore=restore, keep=keep)


def _until_stage(merged: dict[str, Any], until: Any, at: str) -> dict[str, Any]:
    """``merged`` with the curriculum cut after stage ``until``."""
    try:
        stages = TrainConfig.from_dict(merged).curriculum.stages
    except ValueError as err:
        raise RecipeError(f"{at}: {err}") from None
    if isinstance(until, bool) or not isinstance(until, int) or not 0 <= until < max(len(stages), 1):
        raise RecipeError(f"{at}: until_stage must be a stage index in [0, {max(len(stages), 1) - 1}], got {until!r}")
    out = copy.deepcopy(merged)
    out.setdefault("curriculum", {})["stages"] = [dict(s) for s in stages[: until + 1]]
    return out


def _imitation(
    block: Mapping[str, Any], sections: Mapping[str, Any], at: str, own: Mapping[str, Any]
) -> ImitationParams:
    """ImitationParams of an imitate phase: the block's fields, the recipe's env (padding raised to its team
    sizes, its first stage's task) and model."""
    unknown = sorted(k for k in block if k not in IMITATE_FIELDS)
    if unknown:
        raise RecipeError(f"{at}: unknown imitate keys {unknown}; known: {list(IMITATE_FIELDS)}")
    try:
        base = TrainConfig.from_dict(sections)
        env = base.stage_envs()[0]
        sizes = block.get("team_sizes", ImitationParams.team_sizes)
        if isinstance(sizes, (list, tuple)) and sizes and all(isinstance(n, int) for n in sizes):
            env = env.replace(n_robots=min(sizes), max_robots=max(env.max_robots, max(sizes)))
        return ImitationParams(**dict(block), env=env, model_config=dict(base.model))
    except (TypeError, ValueError) as err:
        origin = {f"{at.rsplit(' ', 1)[-1]}.{k}": v for k, v in own.items()}
        raise RecipeError(_name_origin(f"{at}: imitate.{err}", err, origin)) from None


def recipe_from_dict(data: Mapping[str, Any]) -> Recipe:
    """Read back :meth:`Recipe.to_dict` (a run folder's ``recipe.json``).

    Raises:
        RecipeError: the data is not a recipe of this version.
    """
    try:
        phases: list[Phase] = []
        for p in data["phases"]:
            if p["kind"] == "train":
                phases.append(TrainPhase(p["name"], TrainConfig.from_dict(p["config"]), p["restore"], p["keep"]))
            else:
                params = dict(p["params"])
                env = TrainConfig.from_dict({"env": params.pop("env")}).env
                phases.append(ImitatePhase(p["name"], ImitationParams(**params, env=env), p["restore"]))
        return Recipe(str(data["source"]), str(data["title"]), data["paper"], tuple(phases))
    except (KeyError, TypeError, ValueError) as err:
        raise RecipeError(f"not a recipe.json of this version ({type(err).__name__}: {err})") from None


def resolve_restore(restore: str, previous: str | None, phase: str) -> str | None:
    """The module path a phase starts from: the one handed on (``previous``), a shipped one
    (``pretrained:NAME``), a path, or None (``none``: fresh weights).

    Raises:
        RecipeError: the module is missing (named with the phase).
    """
    if restore == NONE:
        return None
    if restore == PREVIOUS:
        if previous is None:
            raise RecipeError(f"phase {phase}: restore: previous, but no earlier phase handed on a module")
        return previous
    path = PRETRAINED_DIR / restore.removeprefix(PRETRAINED_PREFIX) if restore.startswith(PRETRAINED_PREFIX) else None
    target = str(path) if path is not None else restore
    try:
        return str(find_module_dir(target))
    except (FileNotFoundError, ValueError) as err:
        raise RecipeError(f"phase {phase}: restore {restore!r}: {err}") from None


def check_restores(recipe: Recipe) -> None:
    """Fail before anything runs when a phase's ``restore`` path does not hold a module.

    Raises:
        RecipeError: the first such phase.
    """
    for phase in recipe.phases:
        if phase.restore not in (NONE, PREVIOUS):
            resolve_restore(phase.restore, None, phase.name)


def with_first_restore(recipe: Recipe, restore: str) -> Recipe:
    """``recipe`` whose first phase starts from ``restore`` (``encircle train --restore``)."""
    first = dataclasses.replace(recipe.phases[0], restore=restore)
    return dataclasses.replace(recipe, phases=(first, *recipe.phases[1:]))
