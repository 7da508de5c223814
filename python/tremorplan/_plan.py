"""Specs, plans and populations: the CLI's ``design``, ``evaluate`` and ``population`` as Python objects.

>>> import tremorplan as tp
>>> spec = tp.Spec.from_dict({
...     "scenario": {"postures": [1, 4], "frequencies": [5.0, 6.0]},
...     "device": [{"kind": "damping", "name": "wrist damper", "dof": "WFE", "max": 0.3}],
... })
>>> plan = tp.design(spec)
>>> plan.variables[["device", "variable", "value"]].to_dict("records")
[{'device': 'wrist damper', 'variable': 'magnitude', 'value': 0.3}]
>>> round(plan.tremor["change_vs_bare_limb_pct"], 1) < 0
True
>>> pop = tp.population(plan, subjects=50, seed=2)
>>> len(pop.outcomes), pop.summary["subjects"]
(50, 50)
"""

from __future__ import annotations

import json
import os
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tremorplan as _native

PathLike = Union[str, "os.PathLike[str]"]
FileText = Union[str, bytes, Any]  # text, bytes (UTF-8) or an Inference (its drive.csv)


def _files(files: Optional[Mapping[str, FileText]]) -> List[Tuple[str, str]]:
    out = []
    for name, value in (files or {}).items():
        if hasattr(value, "drive_csv"):
            value = value.drive_csv()
        elif isinstance(value, bytes):
            value = value.decode("utf-8")
        if not isinstance(value, str):
            raise TypeError(f"files[{name!r}] must be text, bytes or an Inference, not {type(value).__name__}")
        out.append((os.fspath(name), value))
    return out


def _readonly(values, dtype) -> np.ndarray:
    a = np.array(values, dtype=dtype)
    a.setflags(write=False)
    return a


class Spec:
    """An intervention spec (the TOML of ``tremorplan design``; every key in interventions/README.md), checked
    as the CLI checks it: an error is a :class:`TremorplanError` naming the line and column.

    Build one with :meth:`load` (a file), :meth:`from_toml` (text) or :meth:`from_dict` (the TOML document
    as dicts and lists: ``{"scenario": {...}, "device": [{...}, ...]}``, keys exactly as in TOML). ``files``
    gives files the spec names in memory, by the name it gives them: ``{"drive.csv": inference}`` for
    ``drive_file = "drive.csv"`` (text, bytes or an :class:`Inference`, whose drive.csv is used).

    >>> import tremorplan as tp
    >>> s = tp.Spec.from_toml('[[device]]\\nkind = "damping"\\ndof = "WFE"\\nmax = 0.5\\n')
    >>> s.device_names
    ['damping on WFE']
    >>> tp.Spec.from_toml('[[device]]\\nkind = "dampin"\\n')  # doctest: +ELLIPSIS
    Traceback (most recent call last):
    ...
    tremorplan.TremorplanError: <string>:2:8: unknown device kind `dampin`; valid device kinds: damping, ...
    """

    __slots__ = ("_native",)

    def __init__(self, native):
        if not isinstance(native, _native._Spec):
            raise TypeError("use Spec.load, Spec.from_toml or Spec.from_dict")
        self._native = native

    def __getstate__(self):
        return self._native

    def __setstate__(self, state):
        self._native = state

    @classmethod
    def load(cls, path: PathLike, *, files: Optional[Mapping[str, FileText]] = None) -> "Spec":
        """Reads a spec file; relative paths in it are relative to its folder."""
        return cls(_native._Spec._load(os.fspath(path), _files(files)))

    @classmethod
    def from_toml(
        cls, text: str, path: PathLike = "<string>", *, files: Optional[Mapping[str, FileText]] = None
    ) -> "Spec":
        """Parses spec text. ``path`` names it in messages and anchors the relative paths it names."""
        return cls(_native._Spec._from_toml(text, os.fspath(path), _files(files)))

    @classmethod
    def from_dict(
        cls, spec: Mapping[str, Any], path: PathLike = "<dict>", *, files: Optional[Mapping[str, FileText]] = None
    ) -> "Spec":
        """A spec from its TOML document as dicts, lists, strings, numbers and booleans (numpy scalars and
        arrays are converted). It is written as TOML (:attr:`text`) and parsed: messages name lines of
        :attr:`text`."""
        return cls(_native._Spec._from_json(json.dumps(spec, default=_json_default), os.fspath(path), _files(files)))

    def to_dict(self) -> Dict[str, Any]:
        """The spec's TOML document as dicts, lists, strings, numbers and booleans, keys exactly as in the TOML
        (``device`` is the list of ``[[device]]`` tables): the inverse of :meth:`from_dict`, so that
        ``Spec.from_dict(spec.to_dict(), spec.path, files=spec.files)`` is the same spec (it designs the same
        plan; the path anchors the relative paths it names, such as a ``drive_file``). Integers and floats are
        as TOML types them; comments and layout are not kept. A fresh dict on every call.

        >>> import tremorplan as tp
        >>> s = tp.Spec.from_toml('[scenario]\\npostures = [1, 4]\\n[[device]]\\nkind = "damping"\\ndof = "WFE"\\nmax = 0.5\\n')
        >>> s.to_dict()
        {'device': [{'dof': 'WFE', 'kind': 'damping', 'max': 0.5}], 'scenario': {'postures': [1, 4]}}
        >>> tp.Spec.from_dict(s.to_dict()).to_dict() == s.to_dict()
        True
        """
        return json.loads(self._native._to_json())

    @property
    def text(self) -> str:
        """The spec's TOML text."""
        return self._native.text

    @property
    def path(self) -> str:
        """The path that names the spec."""
        return os.fspath(self._native.path)

    @property
    def files(self) -> Dict[str, str]:
        """The files given in memory, by name."""
        return dict(self._native.files)

    @property
    def device_names(self) -> List[str]:
        """Device names, in spec order."""
        return list(self._native.device_names)

    def fully_given(self, model=None) -> bool:
        """Whether every device is given (``value`` on every impedance variable, ``reductions`` on every
        drive device): what :func:`evaluate` needs."""
        from . import _model

        return self._native.fully_given(_model(model))

    def __repr__(self) -> str:
        return f"Spec(path={self.path!r}, devices={self.device_names!r})"


def _json_default(o):
    if isinstance(o, np.ndarray):
        return o.tolist()
    if isinstance(o, np.generic):
        return o.item()
    if isinstance(o, os.PathLike):
        return os.fspath(o)
    raise TypeError(f"a spec holds dicts, lists, strings, numbers and booleans, not {type(o).__name__}")


def _spec(spec: Union[Spec, PathLike, Mapping[str, Any]]) -> Spec:
    if isinstance(spec, Spec):
        return spec
    if isinstance(spec, Mapping):
        return Spec.from_dict(spec)
    if isinstance(spec, (str, os.PathLike)):
        return Spec.load(spec)
    raise TypeError(f"spec must be a Spec, a path or a dict, not {type(spec).__name__}")


def _pd():
    from . import _pandas

    return _pandas()


_FLAG_COLUMNS = [
    "comparison",
    "tier",
    "posture",
    "posture_name",
    "frequency_hz",
    "muscle",
    "output",
    "stage",
    "in_objective",
    "before",
    "after",
    "change_pct",
]


def _flag_frame(rows: List[Dict[str, Any]]):
    pd = _pd()
    df = pd.DataFrame(rows, columns=_FLAG_COLUMNS)
    df["posture"] = pd.array([None if v is None or v != v else int(v) for v in df["posture"]], dtype="Int64")
    for c in ["frequency_hz", "before", "after", "change_pct"]:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    df["in_objective"] = df["in_objective"].astype(bool)
    return df


class Plan:
    """A plan: a spec designed (:func:`design`) or evaluated as given (:func:`evaluate`) on a model.

    ``to_json()`` is the CLI's plan.json and ``write(dir)`` writes the CLI's files (plan.json,
    relationships.csv, the heatmaps, report.md). DataFrames (pandas): :attr:`devices`, :attr:`variables`,
    :attr:`reductions`, :attr:`before_after` and the tiered :attr:`flags`; amplitudes are RMS in SI units
    (rad for rotation, m for the hand), changes in %. Pickling sends the spec and model; unpickling runs the
    design again (deterministic: the same numbers).
    """

    __slots__ = ("_native", "_dict")

    def __init__(self, native):
        self._native = native
        self._dict = None

    def __getstate__(self):
        return self._native

    def __setstate__(self, state):
        self._native = state
        self._dict = None

    @property
    def command(self) -> str:
        """``design`` or ``evaluate``."""
        return self._native.command

    @property
    def spec(self) -> Spec:
        return Spec(self._native.spec)

    @property
    def model(self):
        return self._native.model

    @property
    def warnings(self) -> List[str]:
        """What to know first (solver statuses, limits broken, devices sharing a DOF), as the CLI warns."""
        return list(self._native.warnings)

    @property
    def x(self) -> np.ndarray:
        """Impedance magnitudes, one per device variable (the rows of :attr:`variables`), float64."""
        return _readonly(self._native.x, np.float64)

    @property
    def drive_scale(self) -> np.ndarray:
        """Remaining drive fraction 1 - r_j per muscle, (50,) float64 (1 where no reduction)."""
        return _readonly(self._native.drive_scale, np.float64)

    @property
    def solver_summary(self) -> Optional[str]:
        return self._native.solver_summary

    def to_json(self) -> str:
        """plan.json, as ``tremorplan design --out`` writes it (numbers exact)."""
        return self._native.to_json()

    def to_dict(self) -> Dict[str, Any]:
        """plan.json as a dict (parsed once)."""
        if self._dict is None:
            self._dict = json.loads(self.to_json())
        return self._dict

    def write(self, out: PathLike) -> List[str]:
        """Writes the CLI's files into the folder ``out`` (built beside it, renamed into place; an earlier
        output of the same command is replaced, any other folder refused). Returns the files written."""
        return list(self._native.write(os.fspath(out)))

    @property
    def tremor(self) -> Dict[str, Any]:
        """The headline: the objective's RMS tremor on the bare limb, worn switched off, with the plan, and
        the changes (plan.json's ``tremor``)."""
        return dict(self.to_dict()["tremor"])

    @property
    def devices(self):
        """One row per device: device, kind, description, max_reduction (drive devices)."""
        pd = _pd()
        rows = [
            {
                "device": d["name"],
                "kind": d["kind"],
                "description": d["description"],
                "max_reduction": np.nan if d["max_reduction"] is None else d["max_reduction"],
            }
            for d in self.to_dict()["devices"]
        ]
        return pd.DataFrame(rows, columns=["device", "kind", "description", "max_reduction"])

    @property
    def variables(self):
        """One row per impedance variable: device, kind, variable, unit, min, max, value."""
        pd = _pd()
        rows = [
            {"device": d["name"], "kind": d["kind"], "variable": v["name"], "unit": v["unit"], "min": v["min"], "max": v["max"], "value": v["value"]}
            for d in self.to_dict()["devices"]
            for v in d["variables"]
        ]
        return pd.DataFrame(rows, columns=["device", "kind", "variable", "unit", "min", "max", "value"])

    @property
    def reductions(self):
        """One row per planned drive reduction: device, kind, muscle, reduction (fraction), dose_u (botulinum;
        NaN otherwise)."""
        pd = _pd()
        rows = [
            {"device": d["name"], "kind": d["kind"], "muscle": r["muscle"], "reduction": r["reduction"], "dose_u": np.nan if r["dose_u"] is None else r["dose_u"]}
            for d in self.to_dict()["devices"]
            for r in d["reductions"]
        ]
        return pd.DataFrame(rows, columns=["device", "kind", "muscle", "reduction", "dose_u"])

    def _comparisons(self):
        c = self.to_dict()["comparison"]
        return [(name, c[name]) for name in ("vs_bare_limb", "vs_worn_inactive", "worn_inactive_vs_bare_limb") if c.get(name) is not None]

    @property
    def before_after(self):
        """RMS tremor before and after, long: comparison (``vs_bare_limb``, and with devices with fixed parts
        ``vs_worn_inactive``, ``worn_inactive_vs_bare_limb``), level (``output``: the objective's outputs;
        ``dof``; ``posture``: the objective per posture; ``posture_dof``), posture (Int64), label, before,
        after, change_pct."""
        pd = _pd()
        rows = []
        for name, r in self._comparisons():
            for level, key in (("output", "per_output"), ("dof", "per_dof"), ("posture", "per_posture")):
                for c in r[key]:
                    posture = int(c["label"]) if level == "posture" and c["label"].isdigit() else None
                    rows.append({"comparison": name, "level": level, "posture": posture, "label": c["label"], "before": c["before"], "after": c["after"], "change_pct": c["change_pct"]})
            for p in r["posture_table"]:
                for c in p["dofs"]:
                    rows.append({"comparison": name, "level": "posture_dof", "posture": p["posture"], "label": c["label"], "before": c["before"], "after": c["after"], "change_pct": c["change_pct"]})
        df = pd.DataFrame(rows, columns=["comparison", "level", "posture", "label", "before", "after", "change_pct"])
        df["posture"] = pd.array(list(df["posture"]), dtype="Int64")
        df["change_pct"] = pd.to_numeric(df["change_pct"], errors="coerce").astype("float64")
        return df

    @property
    def flags(self):
        """Every rise, in tiers (``scenario``, ``posture``, ``case``, ``relationship``), for every comparison:
        comparison, tier, posture (Int64), posture_name, frequency_hz, muscle, output, stage, in_objective,
        before, after, change_pct. Relationship rows are relationships.csv's (all of them); the others
        plan.json's."""
        rows = []
        for name, r in self._comparisons():
            for key in ("scenario", "postures", "cases"):
                rows.extend(dict(f, comparison=name) for f in r[key])
        rows.extend(json.loads(self._native._relationships_json()))
        for f in rows:
            f.setdefault("tier", "relationship")
        return _flag_frame(rows)

    def __repr__(self) -> str:
        return f"Plan(command={self.command!r}, spec={self.spec.path!r}, devices={self.spec.device_names!r})"


def design(spec: Union[Spec, PathLike, Mapping[str, Any]], model=None) -> Plan:
    """Plans every device of ``spec`` on ``model`` (default: the embedded ``baker2025``), as ``tremorplan
    design``: impedance devices by sequential convex programming, drive reduction by exact convex programs.
    A robust spec (``aggregate = "expected"`` or ``"cvar"``) is also compared with its nominal design on a
    held-out population. Releases the GIL."""
    from . import _model

    return Plan(_native._design(_spec(spec)._native, _model(model)))


def evaluate(spec: Union[Spec, PathLike, Mapping[str, Any]], model=None) -> Plan:
    """The devices of ``spec`` as given (``value`` on every variable, ``reductions`` on every drive device),
    compared with the bare limb, as ``tremorplan evaluate``."""
    from . import _model

    return Plan(_native._evaluate(_spec(spec)._native, _model(model)))


class Population:
    """A plan on a sampled population of plausible patients (``tremorplan population``).

    ``to_json()`` is population.json, ``write(dir)`` the CLI's files; :attr:`summary` is population.json's
    summary (quantiles of the change, probabilities of benefit and of rises) and :attr:`outcomes` one row
    per subject. Pickles by its plan and settings (unpickling evaluates again: the same numbers).
    """

    __slots__ = ("_native", "_dict")

    def __init__(self, native):
        self._native = native
        self._dict = None

    def __getstate__(self):
        return self._native

    def __setstate__(self, state):
        self._native = state
        self._dict = None

    @property
    def plan(self) -> Plan:
        return Plan(self._native.plan)

    @property
    def subjects(self) -> int:
        return self._native.settings[0]

    @property
    def seed(self) -> int:
        return self._native.settings[1]

    def to_json(self) -> str:
        """population.json, as ``tremorplan population --out`` writes it."""
        return self._native.to_json()

    def to_dict(self) -> Dict[str, Any]:
        if self._dict is None:
            self._dict = json.loads(self.to_json())
        return self._dict

    @property
    def summary(self) -> Dict[str, Any]:
        """population.json's ``summary``."""
        return self.to_dict()["summary"]

    def write(self, out: PathLike) -> List[str]:
        """Writes population.json, population.md and the SVGs into the folder ``out``."""
        return list(self._native.write(os.fspath(out)))

    @property
    def outcomes(self):
        """One row per subject: subject (0-based index), before and after (the objective's tremor part: a
        mean square, rad² or m²; an amplitude for a worst-case objective), change (relative change of its
        RMS amplitude, a fraction), worn_inactive (the objective with the devices worn switched off; NaN
        without fixed parts)."""
        pd = _pd()
        rows = json.loads(self._native._outcomes_json())
        return pd.DataFrame(
            {
                "subject": np.array([r["index"] for r in rows], dtype=np.int64),
                "before": np.array([r["before"] for r in rows], dtype=np.float64),
                "after": np.array([r["after"] for r in rows], dtype=np.float64),
                "change": np.array([r["change"] for r in rows], dtype=np.float64),
                "worn_inactive": np.array(
                    [np.nan if r["worn_inactive"] is None else r["worn_inactive"]["objective"] for r in rows], dtype=np.float64
                ),
            }
        )

    def __repr__(self) -> str:
        return f"Population(subjects={self.subjects}, seed={self.seed}, plan={self.plan!r})"


def population(
    plan: Union[Plan, Spec, PathLike, Mapping[str, Any]],
    model=None,
    *,
    subjects: int = 1000,
    seed: int = 1,
    sources: Union[str, Sequence[str]] = "all",
    body_size: str = "patient",
    moment_arm_spread: str = "fitted",
) -> Population:
    """Evaluates a plan on ``subjects`` plausible patients sampled from ``seed`` (``tremorplan population``):
    variation ``sources`` (``"all"``, or names among time-constants, body-size, co-contraction, moment-arms,
    peak-forces, impedance, drive), ``body_size`` around a patient model (``patient``) or the US adult
    population (``general``). ``moment_arm_spread`` is how the moment-arms source draws (``--moment-arm-spread``):
    ``"fitted"`` (every moment arm plus its standard uncertainty times a standard-normal draw, from the
    surface's error bars; on a model without error bars, as ``"assumed"``) or ``"assumed"`` (each muscle's
    moment arms times a log-normal factor, SD 10 %). A spec is evaluated as given when every device is
    given, else designed first (on ``model``); a :class:`Plan` is evaluated on its own model. Releases the
    GIL.

    >>> import tremorplan as tp
    >>> spec = {"scenario": {"postures": [4], "frequencies": [6.0]},
    ...         "device": [{"kind": "damping", "dof": "WFE", "max": 0.3, "value": 0.2}]}
    >>> fitted = tp.population(spec, subjects=40, sources="moment-arms")
    >>> assumed = tp.population(spec, subjects=40, sources="moment-arms", moment_arm_spread="assumed")
    >>> bool((fitted.outcomes.change != assumed.outcomes.change).any())
    True
    >>> tp.population(spec, subjects=40, moment_arm_spread="guessed")
    Traceback (most recent call last):
    ...
    tremorplan.TremorplanError: moment_arm_spread: unknown moment-arm spread `guessed`; valid moment-arm spreads: fitted, assumed
    """
    if not isinstance(plan, Plan):
        spec = _spec(plan)
        plan = evaluate(spec, model) if spec.fully_given(model) else design(spec, model)
    elif model is not None:
        raise ValueError("a Plan is evaluated on the model it was made on: leave model out")
    if isinstance(sources, str):
        sources = [sources]
    return Population(
        _native._population(plan._native, int(subjects), int(seed), list(sources), body_size, moment_arm_spread)
    )
