"""Task cards (``tasks/*.toml``): loading and validation.

A task card is the single source of truth for a task's registration and evaluation
protocol. This module only reads and checks them (stdlib only, so ``import hrc_bench``
stays cheap); :mod:`hrc_bench.evaluation.protocol` runs policies under them.
"""

from __future__ import annotations

import re
import tomllib
from dataclasses import dataclass, field, replace
from pathlib import Path
from typing import Any

SCHEMA = 1
SMOKE, SITTING, FULL = "smoke", "sitting", "full"
"""The tiers' names; ``sitting`` is also the one budget with datasets of its own (CobotPickPlace's and
StationAssist's demonstrations of one sitting; ``smoke`` and ``full`` train on the full datasets)."""
BUDGET_TIERS = (SMOKE, SITTING, FULL)
"""The training-budget tiers every task card has, smallest first: ``smoke`` checks the pipeline (CI),
``sitting`` is the interaction one person gives in about 30 minutes at the study's pace (the
headline), ``full`` the asymptote."""
HEADLINE_TIER = SITTING
"""The tier the leaderboard leads with."""
UNTRAINED = "none"
"""A results file's ``meta.budget`` for a policy that is not trained (a reference: random, scripted, people)."""
BUDGETS = (*BUDGET_TIERS, UNTRAINED)
"""Every value of a results file's ``meta.budget``."""
TABLE_ORDER = {tier: i for i, tier in enumerate((HEADLINE_TIER, FULL, SMOKE, UNTRAINED))}
"""How tables order results by budget: the headline ``sitting`` first, the ``full`` asymptote, ``smoke``,
then ``none`` (untrained policies)."""


class CardError(ValueError):
    """A task card is missing, malformed, or inconsistent."""


@dataclass(frozen=True)
class Budget:
    """One training-budget tier of a protocol (one of :data:`BUDGET_TIERS`)."""

    name: str
    values: dict[str, int]
    """Tier settings, e.g. ``episodes``, ``pretrain_steps``, ``demonstrations``."""

    def __getitem__(self, key: str) -> int:
        if key not in self.values:
            raise CardError(f"budget {self.name!r} has no {key!r}; it has {sorted(self.values)}")
        return self.values[key]


@dataclass(frozen=True)
class Comparison:
    """A study's question as two results files of the task's tables: ``a`` minus ``b``, paired by seed."""

    a: str
    """The stem of method a's results files, ``<a>_<budget>.json`` (e.g. ``dqfd_letter_assembly``)."""
    b: str
    question: str


@dataclass(frozen=True)
class Variant:
    """A kwargs variant registered beside the task's main id."""

    id: str
    kwargs: dict[str, Any]
    summary: str = ""
    train_humans: tuple[str, ...] | None = None
    """Profiles for this variant (``None``: the task's); e.g. when its products differ."""
    test_humans: tuple[str, ...] | None = None
    normalization: dict[str, Any] | None = None
    """``[variants.normalization]``: this variant's anchors (``None``: the task's)."""
    revision: int | None = None
    """``[[variants]] revision``: this variant's protocol revision (``None``: the card's), for a card
    whose evaluation changed for its main id only (TeleopAssist's reach, revision 2, beside its
    pick-and-place at 1): the variant's records and results stay valid."""
    reset_options: dict[str, Any] | None = None
    """``[variants.protocol] reset_options``: this variant's (``None``: the card's ``[protocol]``'s)."""


@dataclass(frozen=True)
class TaskCard:
    """A parsed, validated task card."""

    path: str
    revision: int
    id: str
    entry_point: str
    max_episode_steps: int
    kwargs: dict[str, Any]
    summary: str
    study: str
    variants: tuple[Variant, ...]
    human_kind: str
    human_profiles: str
    """``[humans] profiles``: the module naming the kind's profiles (``NAMES``, ``get``)."""
    train_humans: tuple[str, ...]
    test_humans: tuple[str, ...]
    demonstrator: str
    setting: str
    train_seeds: tuple[int, ...]
    eval_seeds: tuple[int, ...]
    episodes_per_product: int
    """Evaluation episodes per eval seed, human and condition (``episodes_per_condition`` in TOML)."""
    primary_metric: str
    primary_max: float
    secondary_metrics: tuple[str, ...]
    budgets: dict[str, Budget]
    normalization: dict[str, Any]
    reference: dict[str, Any] = field(default_factory=dict)
    vector_entry_point: str | None = None
    expert: str = ""
    """``[task] expert``: the task's scripted expert as ``"module:callable"`` (``builtin:expert``)."""
    datasets: str | None = None
    """``[task] datasets``: the ``"module:callable"`` behind ``hrc-bench datasets build|verify``, called
    as ``(action, task_id, tier, overwrite, budget)``; ``None``: the task ships no datasets."""
    model_policy: str | None = None
    """``[task] model_policy``: the ``"module:callable"`` that loads a task's own saved model as a
    policy for ``hrc-bench evaluate --policy``: StationAssist's CNN (a ``.pt`` file), TeleopAssist's
    TQC + HER (a ``.zip`` that SB3 loads only with its class and an env; ``--algo`` still names
    another SB3 class); ``None``: SB3 ``.zip`` models by ``--algo`` only. It raises ``ValueError``
    (one line) for a file it does not load."""
    training_column: str | None = None
    """``[task] training_column``: the ``"module:name"`` of the task's
    :class:`~hrc_bench.leaderboard.tables.TrainingColumn` (the leaderboard's training-time column);
    ``None``: the tables have none."""
    driver: str | None = None
    """``[task] driver``: the ``"module:callable"`` behind ``hrc-bench train``, called as ``(algo, task_id,
    seeds, budget, out, human, progress)`` and returning the results files; ``None``: only its script trains it."""
    condition: str = "product"
    """The reset option that the protocol varies (``product``, ``start``, ...)."""
    conditions: tuple[Any, ...] | None = None
    """Its values, each evaluated equally often (``None``: ``kwargs[condition + "s"]`` if any)."""
    reset_options: dict[str, Any] = field(default_factory=dict)
    """``[protocol] reset_options``: reset options every evaluation episode gets besides the
    condition (CobotPickPlace's held-out ``ranges``); the card's revision fixes them, so a record
    does not carry them. Evaluation (:mod:`hrc_bench.evaluation.protocol`) and ``hrc-bench verify``
    reset with them; training and a task's own validation do not."""
    eval_humans: tuple[str, ...] | None = None
    """Who is present in evaluation episodes (``None``: the held-out test profiles)."""
    suite_entries: dict[str, str] = field(default_factory=dict)
    """``[suite] entries``: method name -> the entry it counts under in the suite-wide table."""
    record_kwargs: dict[str, tuple[Any, ...]] = field(default_factory=dict)
    """``[protocol.record_kwargs]``: the env keyword arguments an episode record may carry in its
    ``env_kwargs``, each with the values the protocol evaluates (TeleopAssist's ``control``);
    empty for a task whose records carry none."""
    comparisons: tuple[Comparison, ...] = ()
    """``[[comparisons]]``: the study comparisons the task's tables give at every tier both files exist."""
    human_minutes: dict[str, dict[str, float]] = field(default_factory=dict)
    """``[protocol.human_minutes.<tier>]``: the minutes of a person's time each reference method's
    training takes at that tier (policy id -> minutes, at the study's pace; 0 where no person takes
    part), and ``limit``, the most a results file at that tier may record (see
    :meth:`human_minutes_limit`)."""

    @property
    def package(self) -> str:
        """The task's package, where its entry point is (``hrc_bench.letter_assembly``)."""
        return self.entry_point.partition(":")[0].rpartition(".")[0]

    @property
    def version(self) -> int:
        """The ``-vN`` of the task id."""
        return int(self.id.rsplit("-v", 1)[1])

    def humans_for(self, env_id: str) -> tuple[tuple[str, ...], tuple[str, ...]]:
        """(train, test) human profiles of the task or of one of its variants."""
        for v in self.variants:
            if v.id == env_id:
                return v.train_humans or self.train_humans, v.test_humans or self.test_humans
        return self.train_humans, self.test_humans

    def for_id(self, env_id: str | None) -> TaskCard:
        """The card as ``env_id`` is evaluated: a variant's own ``revision`` and ``reset_options``
        where it sets them (``id`` stays the card's); the card itself for its main id or ``None``."""
        for v in self.variants:
            if v.id == env_id:
                changes: dict[str, Any] = {}
                if v.revision is not None and v.revision != self.revision:
                    changes["revision"] = v.revision
                if v.reset_options is not None and v.reset_options != self.reset_options:
                    changes["reset_options"] = v.reset_options
                return replace(self, **changes) if changes else self
        return self

    def normalization_for(self, env_id: str | None = None) -> dict[str, Any]:
        """The normalization anchors of the task or of one of its variants (its own, if it has any)."""
        for v in self.variants:
            if v.id == env_id and v.normalization is not None:
                return v.normalization
        return self.normalization

    def evaluation_humans(self, env_id: str | None = None) -> tuple[str, ...]:
        """Who is present in evaluation episodes: ``eval_humans``, else the held-out test profiles."""
        if self.eval_humans is not None:
            return self.eval_humans
        return self.humans_for(env_id or self.id)[1]

    def episode_options(self, condition: Any) -> dict[str, Any] | None:
        """The reset options of an evaluation episode in ``condition``: the fixed ``reset_options`` and the condition."""
        options = dict(self.reset_options)
        if condition is not None:
            options[self.condition] = condition
        return options or None

    def evaluated_at(self, budget: str) -> TaskCard:
        """The card as a run at ``budget`` is evaluated: a tier may evaluate fewer episodes per condition
        (its ``episodes_per_condition``, e.g. TeleopAssist's ``smoke``) and on fewer eval seeds (its
        ``eval_seeds``: the first that many of the card's, e.g. StationAssist's ``smoke``); any other
        budget, ``none`` included, evaluates the card's protocol."""
        tier = self.budgets.get(budget)
        if tier is None:
            return self
        changes: dict[str, Any] = {}
        if "episodes_per_condition" in tier.values:
            changes["episodes_per_product"] = tier["episodes_per_condition"]
        if "eval_seeds" in tier.values:
            changes["eval_seeds"] = self.eval_seeds[: tier["eval_seeds"]]
        return replace(self, **changes) if changes else self

    def human_minutes_for(self, budget: str, policy: str) -> float | None:
        """The card's human minutes for a reference method's training at ``budget``, or ``None``."""
        value = self.human_minutes.get(budget, {}).get(policy)
        return None if value is None else float(value)

    def human_minutes_limit(self, budget: str) -> float | None:
        """The most human minutes a results file at ``budget`` may record: the tier's ``limit``, else the
        largest of its reference methods' (``None``: the card sets no bound for that budget)."""
        tier = self.human_minutes.get(budget)
        if not tier:
            return None
        return float(tier["limit"] if "limit" in tier else max(tier.values()))

    def budget(self, name: str) -> Budget:
        if name not in self.budgets:
            raise CardError(
                f"unknown budget {name!r} for {self.id}; the task card has {sorted(self.budgets)}"
            )
        return self.budgets[name]


def _module_name(value: str, where: str) -> str:
    if not all(p.isidentifier() for p in value.split(".")):
        raise CardError(
            f'{where} must be a module name (e.g. "hrc_bench.letter_assembly.profiles"), got {value!r}'
        )
    return value


def _callable_name(value: str, where: str) -> str:
    module, _, name = value.partition(":")
    if not (module and name and all(p.isidentifier() for p in (*module.split("."), name))):
        raise CardError(
            f'{where} must be "module:callable" (e.g. "hrc_bench.letter_assembly.expert:ExpertPolicy"), got {value!r}'
        )
    return value


def _suite_entries(table: Any, where: str) -> dict[str, str]:
    entries = table.get("entries", {}) if isinstance(table, dict) else None
    if not isinstance(entries, dict) or not all(
        isinstance(k, str) and isinstance(v, str) and v for k, v in entries.items()
    ):
        raise CardError(f"{where}: entries must be a table of method name = suite entry name (strings)")
    return dict(entries)


def _variant_revision(v: dict[str, Any], where: str) -> int | None:
    if "revision" not in v:
        return None
    r = v["revision"]
    if not isinstance(r, int) or isinstance(r, bool) or r < 1:
        raise CardError(f"{where}: revision must be a positive integer, got {r!r}")
    return r


def _variant_reset_options(v: dict[str, Any], condition: str, where: str) -> dict[str, Any] | None:
    vp = v.get("protocol", {})
    if not isinstance(vp, dict) or set(vp) - {"reset_options"}:
        got = sorted(vp) if isinstance(vp, dict) else vp
        raise CardError(f"{where}: [variants.protocol] may set only reset_options, got {got!r}")
    if "reset_options" not in vp:
        return None
    return _reset_options(vp["reset_options"], condition, f"{where} [variants.protocol] reset_options")


def _reset_options(table: Any, condition: str, where: str) -> dict[str, Any]:
    if not isinstance(table, dict) or not all(
        isinstance(k, str) and k and isinstance(v, str | int | float) for k, v in table.items()
    ):
        raise CardError(
            f"{where}: reset_options must be a table of reset option = its value (a string, number or "
            f"boolean), got {table!r}"
        )
    if condition in table:
        raise CardError(
            f"{where}: reset_options must not set {condition!r}, the condition the protocol varies"
        )
    return dict(table)


def _record_kwargs(table: Any, where: str) -> dict[str, tuple[Any, ...]]:
    if not isinstance(table, dict) or not all(
        isinstance(k, str)
        and isinstance(v, list)
        and v
        and all(isinstance(x, str | int | float) and not isinstance(x, bool) for x in v)
        for k, v in table.items()
    ):
        raise CardError(
            f"{where}: record_kwargs must be a table of env keyword = non-empty list of its allowed values "
            f"(strings or numbers), got {table!r}"
        )
    return {k: tuple(v) for k, v in table.items()}


def slug(task_id: str) -> str:
    """A task's file-name stem: ``"HRC/LetterAssembly-v0"`` -> ``"letter_assembly"`` (version dropped)."""
    name = task_id.split("/", 1)[-1].rsplit("-v", 1)[0]
    return re.sub(r"(?<=[a-z0-9])(?=[A-Z])|(?<=[A-Z])(?=[A-Z][a-z])", "_", name).lower()


def cards_dir() -> Path:
    """Where the task cards are: inside the installed package, or ``tasks/`` of a source checkout."""
    package = Path(__file__).resolve().parent
    packaged = package / "tasks"  # a wheel maps tasks/ there (see pyproject.toml)
    if packaged.is_dir() and any(packaged.glob("*.toml")):
        return packaged
    return package.parent / "tasks"


def _get(table: dict[str, Any], key: str, kind: type | tuple[type, ...], where: str) -> Any:
    if key not in table:
        raise CardError(f"{where}: missing key {key!r}")
    value = table[key]
    if not isinstance(value, kind) or (isinstance(value, bool) and kind is not bool):
        names = kind.__name__ if isinstance(kind, type) else " or ".join(k.__name__ for k in kind)
        raise CardError(f"{where}: {key!r} must be {names}, got {value!r}")
    return value


def _int_list(table: dict[str, Any], key: str, where: str) -> tuple[int, ...]:
    values = _get(table, key, list, where)
    if not values or not all(isinstance(v, int) and not isinstance(v, bool) for v in values):
        raise CardError(f"{where}: {key!r} must be a non-empty list of integers, got {values!r}")
    return tuple(values)


def _str_list(table: dict[str, Any], key: str, where: str) -> tuple[str, ...]:
    values = _get(table, key, list, where)
    if not all(isinstance(v, str) for v in values):
        raise CardError(f"{where}: {key!r} must be a list of strings, got {values!r}")
    return tuple(values)


def parse_card(data: dict[str, Any], path: str = "<card>") -> TaskCard:
    """Validate the parsed TOML of a task card."""
    if _get(data, "schema", int, path) != SCHEMA:
        raise CardError(
            f"{path}: schema {data['schema']} is not supported; this hrc-bench reads schema {SCHEMA}"
        )
    task = _get(data, "task", dict, path)
    humans = _get(data, "humans", dict, path)
    protocol = _get(data, "protocol", dict, path)
    where = f"{path} [task]"
    task_id = _get(task, "id", str, where)
    if not task_id.startswith("HRC/") or "-v" not in task_id or not task_id.rsplit("-v", 1)[1].isdigit():
        raise CardError(f"{where}: id must look like 'HRC/Name-vN', got {task_id!r}")
    budgets_table = _get(protocol, "budgets", dict, f"{path} [protocol]")
    budgets = {}
    for name, values in budgets_table.items():
        if not isinstance(values, dict) or not all(
            isinstance(v, int) and not isinstance(v, bool) and v >= 0 for v in values.values()
        ):
            raise CardError(
                f"{path} [protocol.budgets.{name}]: values must be non-negative integers, got {values!r}"
            )
        budgets[name] = Budget(name, dict(values))
    for tier in BUDGET_TIERS:
        if tier not in budgets:
            raise CardError(f"{path} [protocol.budgets]: missing the {tier!r} tier")
    variants = []
    for i, v in enumerate(data.get("variants", [])):
        vw = f"{path} [[variants]] #{i}"
        vh = v.get("humans", {})
        variants.append(
            Variant(
                _get(v, "id", str, vw),
                dict(_get(v, "kwargs", dict, vw)),
                v.get("summary", ""),
                _str_list(vh, "train", f"{vw} humans") if "train" in vh else None,
                _str_list(vh, "test", f"{vw} humans") if "test" in vh else None,
                dict(_get(v, "normalization", dict, vw)) if "normalization" in v else None,
                _variant_revision(v, vw),
                _variant_reset_options(v, protocol.get("condition", "product"), vw),
            )
        )
    where_p = f"{path} [protocol]"
    card = TaskCard(
        path=path,
        revision=_get(data, "revision", int, path),
        id=task_id,
        entry_point=_get(task, "entry_point", str, where),
        max_episode_steps=_get(task, "max_episode_steps", int, where),
        kwargs=dict(task.get("kwargs", {})),
        summary=task.get("summary", ""),
        study=task.get("study", ""),
        variants=tuple(variants),
        human_kind=_get(humans, "kind", str, f"{path} [humans]"),
        human_profiles=_module_name(
            _get(humans, "profiles", str, f"{path} [humans]"), f"{path} [humans] profiles"
        ),
        train_humans=_str_list(humans, "train", f"{path} [humans]"),
        test_humans=_str_list(humans, "test", f"{path} [humans]"),
        demonstrator=humans.get("demonstrator", "oracle"),
        setting=_get(protocol, "setting", str, where_p),
        train_seeds=_int_list(protocol, "train_seeds", where_p),
        eval_seeds=_int_list(protocol, "eval_seeds", where_p),
        episodes_per_product=_get(
            protocol,
            "episodes_per_condition" if "episodes_per_condition" in protocol else "episodes_per_product",
            int,
            where_p,
        ),
        primary_metric=_get(protocol, "primary_metric", str, where_p),
        primary_max=float(_get(protocol, "primary_max", (int, float), where_p)),
        secondary_metrics=_str_list(protocol, "secondary_metrics", where_p),
        budgets=budgets,
        normalization=dict(data.get("normalization", {})),
        reference=dict(data.get("reference", {})),
        vector_entry_point=task.get("vector_entry_point"),
        expert=_callable_name(_get(task, "expert", str, where), f"{where} expert"),
        datasets=_callable_name(_get(task, "datasets", str, where), f"{where} datasets")
        if "datasets" in task
        else None,
        driver=_callable_name(_get(task, "driver", str, where), f"{where} driver")
        if "driver" in task
        else None,
        training_column=_callable_name(_get(task, "training_column", str, where), f"{where} training_column")
        if "training_column" in task
        else None,
        model_policy=_callable_name(_get(task, "model_policy", str, where), f"{where} model_policy")
        if "model_policy" in task
        else None,
        condition=protocol.get("condition", "product"),
        conditions=tuple(_get(protocol, "conditions", list, where_p)) if "conditions" in protocol else None,
        reset_options=_reset_options(
            protocol.get("reset_options", {}),
            protocol.get("condition", "product"),
            f"{where_p} reset_options",
        ),
        eval_humans=_str_list(protocol, "eval_humans", where_p) if "eval_humans" in protocol else None,
        suite_entries=_suite_entries(data.get("suite", {}), f"{path} [suite]"),
        record_kwargs=_record_kwargs(protocol.get("record_kwargs", {}), f"{path} [protocol.record_kwargs]"),
        comparisons=tuple(
            Comparison(
                _get(c, "a", str, f"{path} [[comparisons]] #{i}"),
                _get(c, "b", str, f"{path} [[comparisons]] #{i}"),
                _get(c, "question", str, f"{path} [[comparisons]] #{i}"),
            )
            for i, c in enumerate(_get(data, "comparisons", list, path) if "comparisons" in data else [])
        ),
        human_minutes=_human_minutes(
            protocol.get("human_minutes", {}), budgets, f"{path} [protocol.human_minutes]"
        ),
    )
    if set(card.train_seeds) & set(card.eval_seeds):
        raise CardError(
            f"{where_p}: eval_seeds must be disjoint from train_seeds; both have "
            f"{sorted(set(card.train_seeds) & set(card.eval_seeds))}"
        )
    for limits in card.budgets.values():
        for key in ("eval_seeds", "episodes_per_condition"):
            if key in limits.values and limits[key] < 1:
                raise CardError(
                    f"{path} [protocol.budgets.{limits.name}]: {key} must be at least 1, got {limits[key]}"
                )
        if "eval_seeds" in limits.values and limits["eval_seeds"] > len(card.eval_seeds):
            raise CardError(
                f"{path} [protocol.budgets.{limits.name}]: eval_seeds = {limits['eval_seeds']} is more than the "
                f"protocol's {len(card.eval_seeds)} eval seeds"
            )
    if set(card.train_humans) & set(card.test_humans):
        raise CardError(
            f"{path} [humans]: test profiles must be held out from train; both have "
            f"{sorted(set(card.train_humans) & set(card.test_humans))}"
        )
    if card.max_episode_steps < 1 or card.episodes_per_product < 1:
        raise CardError(f"{path}: max_episode_steps and episodes_per_product must be positive")
    return card


def _human_minutes(table: Any, budgets: dict[str, Budget], where: str) -> dict[str, dict[str, float]]:
    """``[protocol.human_minutes]``: per budget tier, policy id (or ``limit``) -> non-negative minutes."""
    if not isinstance(table, dict):
        raise CardError(f"{where}: must be a table of budget tiers, got {table!r}")
    out = {}
    for tier, values in table.items():
        if tier not in budgets:
            raise CardError(f"{where}: {tier!r} is not a budget of the card; it has {sorted(budgets)}")
        if (
            not isinstance(values, dict)
            or not values
            or not all(
                isinstance(v, (int, float)) and not isinstance(v, bool) and 0 <= v < float("inf")
                for v in values.values()
            )
        ):
            raise CardError(f"{where}.{tier}: values must be non-negative minutes, got {values!r}")
        out[tier] = {k: float(v) for k, v in values.items()}
    return out


def load_card_file(path: str | Path) -> TaskCard:
    """Read and validate one task card file."""
    path = Path(path)
    try:
        data = tomllib.loads(path.read_text(encoding="utf-8"))
    except FileNotFoundError:
        raise CardError(f"task card {path} does not exist") from None
    except tomllib.TOMLDecodeError as e:
        raise CardError(f"{path}: not valid TOML ({e})") from None
    return parse_card(data, str(path))


def all_cards() -> dict[str, TaskCard]:
    """Every task card shipped with hrc-bench, keyed by task id."""
    cards = {}
    for path in sorted(cards_dir().glob("*.toml")):
        card = load_card_file(path)
        cards[card.id] = card
    return cards


def load_card(task_id: str) -> TaskCard:
    """The task card of a task id (a variant id gives its parent task's card, as that variant is
    evaluated: its own ``revision`` and ``reset_options`` where it sets them; ``id`` stays the parent's)."""
    cards = all_cards()
    if task_id in cards:
        return cards[task_id]
    for card in cards.values():
        if any(v.id == task_id for v in card.variants):
            return card.for_id(task_id)
    known = sorted(cards) + sorted(v.id for c in cards.values() for v in c.variants)
    raise CardError(f"unknown task {task_id!r}; known tasks: {', '.join(known)}")
