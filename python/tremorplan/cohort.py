"""Cohorts: "recording(s) + body size -> patient model -> inferred drive -> design -> population" mapped over a
table of patients, serially or on a Dask cluster, collected in one tidy DataFrame (one row per patient).

Each patient is independent and every step is deterministic, so the table is the same, bit for bit, whatever
runs it: in this process, on a ``dask.distributed`` ``LocalCluster``, or on any scheduler (``client`` is a
``distributed.Client`` or a scheduler address such as ``"tcp://10.0.0.5:8786"``). Workers need this package
installed; recordings given as paths must be readable by the workers (give :class:`~tremorplan.Recording`
objects to send the samples with the task).

>>> import pandas as pd, tremorplan as tp
>>> from tremorplan import cohort
>>> patients = cohort.synthetic_patients(2, duration_s=20)
>>> list(patients.columns)
['patient', 'stature_m', 'mass_kg', 'sex', 'posture', 'recordings']
>>> spec = {"scenario": {"postures": [4], "frequencies": [5.0, 6.0, 7.0]},
...         "device": [{"kind": "damping", "name": "wrist damper", "dof": ["WFE", "WRUD"], "max": 0.3}]}
>>> table = cohort.run(patients, spec, subjects=40)
>>> len(table), table["population_subjects"].tolist()
(2, [40, 40])
"""

from __future__ import annotations

import copy
import math
import warnings
from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import numpy as np

import tremorplan as tp

__all__ = ["COLUMNS", "run", "run_patient", "synthetic_patients"]

#: The columns every row has, in order; then one column per device variable (``"<device>: <variable>"``,
#: its planned value) and per drive reduction (``"<device>: <muscle> reduction"``), then ``error``.
COLUMNS = [
    "patient",
    "stature_m",
    "mass_kg",
    "sex",
    "model_sha256",
    "recordings",
    "reduced_chi2",
    "drive_largest_muscle",
    "drive_largest_mvc",
    "plan",
    "tremor_bare_limb",
    "tremor_planned",
    "change_vs_bare_limb_pct",
    "population_subjects",
    "population_seed",
    "benefit_probability",
    "change_q05",
    "change_median",
    "change_q95",
    "warnings",
]


def _missing(v) -> bool:
    return v is None or (isinstance(v, float) and math.isnan(v)) or v is getattr(_pd(), "NA", object())


def _pd():
    import pandas

    return pandas


def _spec_with_drive(spec: Mapping[str, Any]) -> Dict[str, Any]:
    """The spec template with the patient's inferred drive."""
    s = copy.deepcopy(dict(spec))
    scenario = dict(s.get("scenario", {}))
    for key in ("drive_file", "amplitude_mvc"):
        scenario.pop(key, None)
    scenario["drive"] = "inferred"
    scenario["drive_file"] = "drive.csv"
    s["scenario"] = scenario
    return s


def run_patient(
    patient: Mapping[str, Any],
    spec: Mapping[str, Any],
    *,
    subjects: int = 1000,
    seed: int = 1,
    sources: Union[str, Sequence[str]] = "all",
    body_size: str = "patient",
    moment_arm_spread: str = "fitted",
    infer_options: Optional[Mapping[str, Any]] = None,
    errors: str = "raise",
) -> Dict[str, Any]:
    """One patient, as :func:`run` maps it: ``patient`` has ``patient`` (an id), ``stature_m``, optional
    ``mass_kg`` and ``sex``, ``recordings`` (a path, a :class:`~tremorplan.Recording`, or a list of them) and
    optional ``posture`` (the posture they were recorded in, one or one per recording) and ``seed`` (of its
    population; default ``seed``). ``spec`` is the spec's TOML document as dicts without a drive: the
    patient's inferred drive is set (``drive = "inferred"``). ``subjects``, ``seed``, ``sources``, ``body_size``
    and ``moment_arm_spread`` are :func:`tremorplan.population`'s; ``infer_options`` are keyword arguments of
    :func:`tremorplan.infer` (a wearable sensor's ``sensor``, ``mounting``, ... among them). Returns the
    patient's row (:data:`COLUMNS`).
    ``errors="coerce"`` returns a row with the error's message in ``error`` instead of raising."""
    row: Dict[str, Any] = {c: None for c in COLUMNS}
    row["patient"] = patient["patient"]
    row["stature_m"] = float(patient["stature_m"])
    mass = patient.get("mass_kg")
    sex = patient.get("sex")
    row["mass_kg"] = None if _missing(mass) else float(mass)
    row["sex"] = None if _missing(sex) else str(sex)
    try:
        with warnings.catch_warnings(record=True) as caught:
            warnings.simplefilter("always")
            model = tp.Model.new_patient(stature_m=row["stature_m"], mass_kg=row["mass_kg"], sex=row["sex"])
            recordings = patient["recordings"]
            if isinstance(recordings, (str, tp.Recording)) or hasattr(recordings, "__fspath__"):
                recordings = [recordings]
            posture = patient.get("posture")
            options = dict(infer_options or {})
            if isinstance(posture, (list, tuple)) or not _missing(posture):
                options.setdefault("postures", posture)
            inference = tp.infer(list(recordings), model, **options)
            s = tp.Spec.from_dict(_spec_with_drive(spec), f"<cohort patient {row['patient']}>", files={"drive.csv": inference})
            plan = tp.design(s, model)
            pseed = patient.get("seed")
            pseed = seed if _missing(pseed) else int(pseed)
            pop = tp.population(
                plan,
                subjects=subjects,
                seed=pseed,
                sources=sources,
                body_size=body_size,
                moment_arm_spread=moment_arm_spread,
            )
        largest = int(np.argmax(inference.amplitude_mvc))
        headline = plan.tremor
        summary = pop.summary
        change = {q["level"]: q["value"] for q in summary["change"]}
        row.update(
            model_sha256=model.content_hash,
            recordings=len(recordings),
            reduced_chi2=inference.reduced_chi2,
            drive_largest_muscle=inference.muscles[largest],
            drive_largest_mvc=float(inference.amplitude_mvc[largest]),
            plan="; ".join(f"{d['name']}: {d['description']}" for d in plan.to_dict()["devices"]),
            tremor_bare_limb=headline["bare_limb"],
            tremor_planned=headline["planned"],
            change_vs_bare_limb_pct=headline["change_vs_bare_limb_pct"],
            population_subjects=summary["subjects"],
            population_seed=summary["seed"],
            benefit_probability=summary["benefit"]["p"],
            change_q05=change.get(0.05),
            change_median=change.get(0.5),
            change_q95=change.get(0.95),
            warnings="; ".join(plan.warnings + [str(w.message) for w in caught]),
        )
        for d in plan.to_dict()["devices"]:
            for v in d["variables"]:
                row[f"{d['name']}: {v['name']}"] = v["value"]
            for r in d["reductions"]:
                row[f"{d['name']}: {r['muscle']} reduction"] = r["reduction"]
        row["error"] = None
    except tp.TremorplanError as e:
        if errors != "coerce":
            raise
        row["error"] = f"{type(e).__name__}: {e}"
    return row


def _frame(rows: List[Dict[str, Any]]):
    pd = _pd()
    extra: List[str] = []
    for r in rows:
        for k in r:
            if k not in COLUMNS and k != "error" and k not in extra:
                extra.append(k)
    df = pd.DataFrame(rows, columns=COLUMNS + extra + ["error"])
    float_columns = [
        "stature_m", "mass_kg", "reduced_chi2", "drive_largest_mvc", "tremor_bare_limb", "tremor_planned",
        "change_vs_bare_limb_pct", "benefit_probability", "change_q05", "change_median", "change_q95",
    ] + extra
    for c in float_columns:
        df[c] = pd.to_numeric(df[c], errors="coerce").astype("float64")
    for c in ("recordings", "population_subjects", "population_seed"):
        df[c] = pd.array([None if _missing(v) else int(v) for v in df[c]], dtype="Int64")
    return df


def run(
    patients,
    spec: Mapping[str, Any],
    *,
    client=None,
    subjects: int = 1000,
    seed: int = 1,
    sources: Union[str, Sequence[str]] = "all",
    body_size: str = "patient",
    moment_arm_spread: str = "fitted",
    infer_options: Optional[Mapping[str, Any]] = None,
    errors: str = "raise",
):
    """Runs :func:`run_patient` for every row of ``patients`` (a DataFrame or a list of dicts) and returns one
    DataFrame, one row per patient in the table's order (:data:`COLUMNS`, then the plan's variables, then
    ``error``). ``client``: ``None`` runs serially in this process; a ``distributed.Client`` or a scheduler
    address maps the patients over that cluster (one task per patient). The result is identical either way.
    ``errors="coerce"`` keeps going past a patient whose step fails (its ``error`` says why). The population
    options (``subjects``, ``seed``, ``sources``, ``body_size``, ``moment_arm_spread``) and ``infer_options``
    are :func:`run_patient`'s."""
    if errors not in ("raise", "coerce"):
        raise ValueError(f"errors must be 'raise' or 'coerce', not {errors!r}")
    if hasattr(patients, "to_dict"):
        records = patients.to_dict("records")
    else:
        records = [dict(p) for p in patients]
    kwargs = dict(
        subjects=subjects,
        seed=seed,
        sources=sources,
        body_size=body_size,
        moment_arm_spread=moment_arm_spread,
        infer_options=infer_options,
        errors=errors,
    )
    if client is None:
        rows = [run_patient(p, spec, **kwargs) for p in records]
        return _frame(rows)
    own = None
    if isinstance(client, str):
        from distributed import Client

        client = own = Client(client)
    try:
        spec_future = client.scatter(dict(spec), broadcast=True)
        futures = [
            client.submit(run_patient, p, spec_future, key=f"tremorplan-patient-{i}-{p['patient']}", pure=False, **kwargs)
            for i, p in enumerate(records)
        ]
        rows = client.gather(futures)
    finally:
        if own is not None:
            own.close()
    return _frame(rows)


def synthetic_patients(
    n: int,
    *,
    seed: int = 1,
    posture: Union[int, str] = 4,
    duration_s: float = 60.0,
    model=None,
):
    """A table of ``n`` SYNTHETIC patients (not measurements) for trying cohorts: patient ``P001``...,
    stature normal (mean 1.70 m, SD 0.09 m, clipped to 1.45-1.95 m), body mass from a BMI normal (mean 26,
    SD 4, clipped to 18-38 kg/m^2), sex alternating, each with one recording simulated (:func:`tremorplan.simulate`)
    from :func:`tremorplan.synthetic_patient` (seed ``seed + i``) in ``posture`` of its own patient model.
    Deterministic in ``seed``."""
    pd = _pd()
    rng = np.random.default_rng(seed)
    rows = []
    for i in range(n):
        stature = float(np.clip(rng.normal(1.70, 0.09), 1.45, 1.95))
        bmi = float(np.clip(rng.normal(26.0, 4.0), 18.0, 38.0))
        mass = round(bmi * stature**2, 1)
        stature = round(stature, 3)
        sex = "female" if i % 2 == 0 else "male"
        patient_model = tp.Model.new_patient(stature_m=stature, mass_kg=mass, sex=sex, base=model)
        drive = tp.synthetic_patient(seed + i)
        recording = tp.simulate(
            drive["muscles"], posture, patient_model, peak_hz=drive["peak_hz"], width_hz=drive["width_hz"],
            snr_db=drive["snr_db"], seed=seed + i, duration_s=duration_s,
        )
        rows.append(
            {"patient": f"P{i + 1:03d}", "stature_m": stature, "mass_kg": mass, "sex": sex, "posture": posture, "recordings": [recording]}
        )
    return pd.DataFrame(rows, columns=["patient", "stature_m", "mass_kg", "sex", "posture", "recordings"])
