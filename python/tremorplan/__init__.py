"""tremorplan: tremor propagation and tremor-suppression planning on the model of Baker et al. 2025.

Neural drive to 50 muscles becomes muscle force, joint torque through the moment arms and joint rotation in
7 DOF through the limb's inertia, damping and stiffness (doi:10.5334/tohm.949). This package binds the Rust
library (not the command line): models, gains, sensitivities, recordings and the inferred drive, as numpy
arrays with labelled axes and pandas long tables whose columns are those of the CLI's CSV files; intervention
specs, plans (``design``, ``evaluate``) and plans on sampled populations (``population``), whose files are
the CLI's; and cohorts of patients mapped over a Dask cluster (:mod:`tremorplan.cohort`).

>>> import tremorplan as tp
>>> model = tp.Model()                      # the embedded default, baker2025
>>> g = tp.gains(model, frequencies_hz="4:8:0.1")
>>> g.gain.shape                            # (posture, frequency, muscle, output)
(7, 41, 50, 7)
>>> round(float(g.gain[0, 20, g.muscles.index("FCU"), g.outputs.index("WFE")]), 3)
1.655

Every error is a :class:`TremorplanError` (a ``ValueError``) with the message the CLI prints, naming the
file, line and column where they apply. Heavy calls release the GIL, so threads run them in parallel.
"""

from __future__ import annotations

import json
import os
import threading
import warnings
from dataclasses import dataclass
from typing import Any, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np

from . import _tremorplan as _native
from ._tremorplan import (
    DEFAULT_MODEL,
    DOF_NAMES,
    EMBEDDED_MODELS,
    HAND_AXES,
    MUSCLE_NAMES,
    STAGES,
    Model,
    NoTremorError,
    TremorplanError,
    __version__,
    frequency_grid,
)

__all__ = [
    "DEFAULT_MODEL",
    "DOF_NAMES",
    "EMBEDDED_MODELS",
    "HAND_AXES",
    "MUSCLE_NAMES",
    "STAGES",
    "Gains",
    "Inference",
    "Model",
    "NoTremorError",
    "Plan",
    "Population",
    "Recording",
    "Sensitivity",
    "Spec",
    "TremorSummary",
    "TremorplanError",
    "__version__",
    "design",
    "evaluate",
    "frequency_grid",
    "gains",
    "infer",
    "population",
    "read_recording",
    "sensitivity",
    "simulate",
    "synthetic_patient",
]

# The exceptions are defined in the native module: named here, so that they pickle (a Dask worker's error
# reaches the client) and print as tremorplan.TremorplanError.
TremorplanError.__module__ = "tremorplan"
NoTremorError.__module__ = "tremorplan"

PathLike = Union[str, "os.PathLike[str]"]

_default_lock = threading.Lock()
_default: Optional[Model] = None


def _model(model: Optional[Model]) -> Model:
    """The model given, or the embedded default (loaded once per process)."""
    global _default
    if model is not None:
        if not isinstance(model, Model):
            raise TypeError(f"model must be a tremorplan.Model, not {type(model).__name__}")
        return model
    with _default_lock:
        if _default is None:
            _default = Model()
        return _default


def _pandas():
    try:
        import pandas
    except ImportError as e:  # pragma: no cover - depends on the environment
        raise ImportError("to_pandas() needs pandas: pip install pandas") from e
    return pandas


def _names(names: Sequence[Optional[str]]) -> np.ndarray:
    return np.array(list(names), dtype=object)


@dataclass(frozen=True, eq=False)
class Gains:
    """Gains and phases of one stage, per posture, frequency, input muscle and output.

    ``gain`` and ``phase_deg`` are read-only float64 arrays of shape (posture, frequency, muscle, output),
    labelled by ``postures`` (numbers), ``posture_names``, ``frequencies_hz``, ``muscles`` and ``outputs``
    (DOF for torque and rotation, hand axes x, y, z for hand; for force the outputs are the 50 muscles and
    only a muscle's own force is non-zero). ``gain`` is in ``unit``; ``phase_deg`` in degrees, in
    (-180, 180].

    >>> import tremorplan as tp
    >>> g = tp.gains(postures=[1, 3], frequencies_hz=[5.0, 6.0], stage="torque")
    >>> g.gain.shape, g.unit
    ((2, 2, 50, 7), 'N·m/MVC')
    >>> list(g.to_pandas().columns)
    ['posture', 'posture_name', 'frequency_hz', 'stage', 'muscle', 'output', 'gain', 'phase_deg']
    """

    gain: np.ndarray
    phase_deg: np.ndarray
    postures: Tuple[int, ...]
    posture_names: Tuple[Optional[str], ...]
    frequencies_hz: np.ndarray
    muscles: Tuple[str, ...]
    outputs: Tuple[str, ...]
    stage: str
    unit: str

    #: The axes of ``gain`` and ``phase_deg``.
    dims = ("posture", "frequency", "muscle", "output")

    def to_pandas(self):
        """The long table of ``tremorplan gains``: one row per (posture, frequency, muscle, output) in that
        order, columns posture, posture_name, frequency_hz, stage, muscle, output, gain, phase_deg (the
        force stage: a muscle's own force only, as the CLI writes it)."""
        pd = _pandas()
        p, f, m, o = self.gain.shape
        idx = np.indices((p, f, m, o)).reshape(4, -1)
        keep = slice(None) if self.stage != "force" else (idx[2] == idx[3])
        ip, jf, km, lo = (a[keep] for a in idx)
        return pd.DataFrame(
            {
                "posture": np.asarray(self.postures, dtype=np.int64)[ip],
                "posture_name": _names(self.posture_names)[ip],
                "frequency_hz": self.frequencies_hz[jf],
                "stage": self.stage,
                "muscle": _names(self.muscles)[km],
                "output": _names(self.outputs)[lo],
                "gain": self.gain.reshape(-1)[keep],
                "phase_deg": self.phase_deg.reshape(-1)[keep],
            }
        )


    def summary(self):
        """Mean and sample SD (n - 1; 0 for one posture) of each pair's gain over the postures: the table of
        ``tremorplan gains --summary``, columns frequency_hz, stage, muscle, output, mean_gain, sd_gain.

        >>> import tremorplan as tp
        >>> s = tp.gains(frequencies_hz=6.0).summary()
        >>> s.loc[(s.muscle == "FCU") & (s.output == "WFE"), "mean_gain"].round(3).tolist()
        [1.449]
        """
        pd = _pandas()
        n = self.gain.shape[0]
        mean = self.gain.mean(axis=0)
        sd = self.gain.std(axis=0, ddof=1) if n > 1 else np.zeros_like(mean)
        f, m, o = mean.shape
        idx = np.indices((f, m, o)).reshape(3, -1)
        keep = slice(None) if self.stage != "force" else (idx[1] == idx[2])
        jf, km, lo = (a[keep] for a in idx)
        return pd.DataFrame(
            {
                "frequency_hz": self.frequencies_hz[jf],
                "stage": self.stage,
                "muscle": _names(self.muscles)[km],
                "output": _names(self.outputs)[lo],
                "mean_gain": mean.reshape(-1)[keep],
                "sd_gain": sd.reshape(-1)[keep],
            }
        )


def gains(
    model: Optional[Model] = None,
    postures: Union[None, str, int, Sequence[Union[int, str]]] = "all",
    frequencies_hz: Union[float, str, Sequence[float], np.ndarray] = 6.0,
    stage: str = "rotation",
) -> Gains:
    """Gains and phases of every input–output pair of one stage (``tremorplan gains``).

    ``postures``: ``"all"``, a number, a name, the CLI's list (``"1,3,5-7"``) or a sequence of numbers and
    names. ``frequencies_hz``: one frequency, a sequence or array, or the CLI's ``"START:STOP:STEP"``
    (inclusive; see :func:`frequency_grid`), each in (0, 100] Hz. ``stage``: force, torque, rotation or hand.

    >>> import tremorplan as tp
    >>> g = tp.gains(frequencies_hz="4:8:0.5", stage="hand")
    >>> g.gain.shape, g.outputs
    ((7, 9, 50, 3), ('x', 'y', 'z'))
    """
    d = _native._gains(_model(model), postures, frequencies_hz, stage)
    return Gains(
        gain=d["gain"],
        phase_deg=d["phase_deg"],
        postures=tuple(d["postures"]),
        posture_names=tuple(d["posture_names"]),
        frequencies_hz=d["frequencies_hz"],
        muscles=tuple(d["muscles"]),
        outputs=tuple(d["outputs"]),
        stage=d["stage"],
        unit=d["unit"],
    )


@dataclass(frozen=True, eq=False)
class Sensitivity:
    """Normalized sensitivities S = (p/|G|) ∂|G|/∂p of every gain to every non-zero element p of I, D, K.

    ``values`` is a read-only float64 array of shape (posture, matrix, row, col, muscle, output), matrices
    ``("I", "D", "K")``, rows and columns the 7 DOF; it is NaN where the CLI writes no row (a zero element,
    the lower triangle under the ``pair`` convention, D and K of a locked posture unless
    ``include_locked``, a structurally zero gain). ``elements`` (posture, matrix, row, col) holds the
    elements' values (NaN likewise). ``summary`` is the paper's statistics (the CLI's ``--summary --format
    json`` without its provenance).

    >>> import tremorplan as tp
    >>> s = tp.sensitivity(frequency_hz=6.0)
    >>> s.values.shape
    (7, 3, 7, 7, 50, 7)
    >>> s.summary["own_dof_damping_increases"]
    0
    """

    values: np.ndarray
    elements: np.ndarray
    postures: Tuple[int, ...]
    posture_names: Tuple[Optional[str], ...]
    matrices: Tuple[str, ...]
    dofs: Tuple[str, ...]
    muscles: Tuple[str, ...]
    outputs: Tuple[str, ...]
    frequency_hz: float
    convention: str
    stage: str
    summary: Dict[str, Any]

    #: The axes of ``values``.
    dims = ("posture", "matrix", "row", "col", "muscle", "output")

    def to_pandas(self):
        """The long table of ``tremorplan sensitivity``, in its row order: columns posture, posture_name,
        matrix, row, col, muscle, output, sensitivity; only defined sensitivities."""
        pd = _pandas()
        # The CLI lists outputs before muscles within an element.
        v = np.moveaxis(self.values, 5, 4)
        keep = ~np.isnan(v.reshape(-1))
        idx = np.indices(v.shape).reshape(6, -1)[:, keep]
        dofs = _names(self.dofs)
        return pd.DataFrame(
            {
                "posture": np.asarray(self.postures, dtype=np.int64)[idx[0]],
                "posture_name": _names(self.posture_names)[idx[0]],
                "matrix": _names(self.matrices)[idx[1]],
                "row": dofs[idx[2]],
                "col": dofs[idx[3]],
                "muscle": _names(self.muscles)[idx[5]],
                "output": _names(self.outputs)[idx[4]],
                "sensitivity": v.reshape(-1)[keep],
            }
        )


def sensitivity(
    model: Optional[Model] = None,
    postures: Union[None, str, int, Sequence[Union[int, str]]] = "all",
    frequency_hz: Union[float, str] = 6.0,
    convention: str = "pair",
    stage: str = "rotation",
    include_locked: bool = False,
) -> Sensitivity:
    """Sensitivities of every gain of ``stage`` (rotation or hand) to I, D and K (``tremorplan
    sensitivity``). ``convention``: ``pair`` (p_ab with p_ba, upper triangle) or ``element``.

    >>> import tremorplan as tp
    >>> s = tp.sensitivity(postures=1, convention="element")
    >>> df = s.to_pandas()
    >>> bool((df[df.matrix == "D"].sensitivity <= 1e-12).mean() > 0.5)
    True
    """
    d = _native._sensitivity(_model(model), postures, frequency_hz, convention, stage, include_locked)
    return Sensitivity(
        values=d["values"],
        elements=d["elements"],
        postures=tuple(d["postures"]),
        posture_names=tuple(d["posture_names"]),
        matrices=tuple(d["matrices"]),
        dofs=tuple(d["dofs"]),
        muscles=tuple(d["muscles"]),
        outputs=tuple(d["outputs"]),
        frequency_hz=float(d["frequency_hz"]),
        convention=d["convention"],
        stage=d["stage"],
        summary=json.loads(d["summary_json"]),
    )


@dataclass(frozen=True, eq=False)
class Recording:
    """A uniformly sampled recording of joint angles (rad): ``time_s`` (n,), ``samples`` (n, channels),
    ``channels`` the DOF (SFE, ...) or OpenSim MoBL-ARMS coordinates (elv_angle, ...) in file order.

    Build one from arrays with :meth:`from_arrays`; it is checked as a file is when it is used.
    """

    source: str
    time_s: np.ndarray
    channels: Tuple[str, ...]
    samples: np.ndarray
    sample_rate_hz: float
    ignored_columns: Tuple[str, ...] = ()

    @classmethod
    def from_arrays(
        cls, time_s: Sequence[float], channels: Mapping[str, Sequence[float]], source: str = "<memory>"
    ) -> "Recording":
        """A recording from arrays in radians: ``channels`` maps a DOF or coordinate name to its samples.

        >>> import numpy as np, tremorplan as tp
        >>> t = np.arange(2000) / 100.0
        >>> r = tp.Recording.from_arrays(t, {"WFE": 0.03 * np.sin(2 * np.pi * 6 * t)}, source="wrist")
        >>> r.samples.shape
        (2000, 1)
        """
        t = np.asarray(time_s, dtype=np.float64)
        names = tuple(channels)
        samples = np.column_stack([np.asarray(channels[c], dtype=np.float64) for c in names]) if names else np.empty((len(t), 0))
        rate = (len(t) - 1) / (t[-1] - t[0]) if len(t) > 1 and t[-1] != t[0] else float("nan")
        return cls(source=source, time_s=t, channels=names, samples=samples, sample_rate_hz=float(rate))

    def to_pandas(self):
        """The recording as a DOF CSV reads: column time_s, then one column per channel (rad)."""
        pd = _pandas()
        data = {"time_s": self.time_s}
        for k, c in enumerate(self.channels):
            data[c] = self.samples[:, k]
        return pd.DataFrame(data)

    def _to_native(self) -> Dict[str, Any]:
        return {
            "kind": "recording",
            "source": self.source,
            "time_s": self.time_s,
            "channels": list(self.channels),
            "samples": self.samples,
        }


@dataclass(frozen=True, eq=False)
class TremorSummary:
    """A per-DOF tremor summary (a ``dof,rms_deg,peak_hz`` file): ``rms_rad`` and ``peak_hz`` per DOF."""

    source: str
    dofs: Tuple[str, ...]
    rms_rad: np.ndarray
    peak_hz: np.ndarray

    def to_pandas(self):
        """Columns dof, rms_deg, peak_hz, as the file."""
        pd = _pandas()
        return pd.DataFrame({"dof": list(self.dofs), "rms_deg": np.degrees(self.rms_rad), "peak_hz": self.peak_hz})

    def _to_native(self) -> Dict[str, Any]:
        return {
            "kind": "summary",
            "source": self.source,
            "dofs": list(self.dofs),
            "rms_rad": self.rms_rad,
            "peak_hz": self.peak_hz,
        }


def _wrap_read(d: Dict[str, Any]) -> Union[Recording, TremorSummary]:
    if d["kind"] == "summary":
        return TremorSummary(source=d["source"], dofs=tuple(d["dofs"]), rms_rad=d["rms_rad"], peak_hz=d["peak_hz"])
    return Recording(
        source=d["source"],
        time_s=d["time_s"],
        channels=tuple(d["channels"]),
        samples=d["samples"],
        sample_rate_hz=float(d["sample_rate_hz"]),
        ignored_columns=tuple(d["ignored_columns"]),
    )


def read_recording(
    path: PathLike, units: str = "deg", trust_units: bool = False, dh: bool = False
) -> Union[Recording, TremorSummary]:
    """Reads a recording as ``tremorplan infer`` does: an OpenSim motion file (.mot, .sto; its header says
    the unit), a DOF CSV ``time_s,SFE,...`` in ``units`` (``"deg"`` or ``"rad"``), or a summary CSV
    ``dof,rms_deg,peak_hz`` (returned as a :class:`TremorSummary`). Angles implausible in their declared unit
    are refused unless ``trust_units``. ``dh=True`` converts OpenSim coordinates to the model's DH angles.
    Samples are in radians.

    >>> import tremorplan as tp
    >>> r = tp.read_recording("interventions/recordings/synthetic-patient.csv")  # doctest: +SKIP
    >>> r.channels  # doctest: +SKIP
    ('SFE', 'SAA', 'SIER', 'EFE', 'FPS', 'WFE', 'WRUD')
    """
    return _wrap_read(_native._read_recording(os.fspath(path), units, trust_units, dh))


@dataclass(frozen=True, eq=False)
class Inference:
    """The inferred drive: per muscle the fitted peak amplitude (MVC) with the interval consistent with the
    recordings, and the groups of muscles the recordings cannot tell apart.

    Arrays (50,) in model order: ``amplitude_mvc``, ``amplitude_min_mvc``, ``amplitude_max_mvc``,
    ``power_share`` (float64), ``bounded`` (bool); ``group_index`` gives each muscle's index into ``groups``
    (or ``None``). ``groups`` and ``antagonists`` are lists of dicts, ``recordings`` each recording's fit (as
    fit.json). ``to_pandas()`` is drive.csv; ``to_json()`` is fit.json's ``inference`` object. ``sensor`` is
    fit.json's ``sensor`` object for a wearable-sensor recording (placement, mounting, samples used, what the
    sensor can and cannot identify), ``None`` for joint angles. ``band_cut`` is fit.json's ``band_cut``: set when
    the default band was changed for the tremor measured (its lower edge below a peak near it; for a sensor also
    its top below the accelerometer's second harmonic), ``None`` when the band fitted is the one asked for.
    """

    muscles: Tuple[str, ...]
    amplitude_mvc: np.ndarray
    amplitude_min_mvc: np.ndarray
    amplitude_max_mvc: np.ndarray
    bounded: np.ndarray
    power_share: np.ndarray
    group_index: Tuple[Optional[int], ...]
    groups: List[Dict[str, Any]]
    antagonists: List[Dict[str, Any]]
    recordings: List[Dict[str, Any]]
    reduced_chi2: float
    chi2_min: float
    degrees_of_freedom: int
    confidence: float
    prior: str
    warnings: Tuple[str, ...]
    sources: Tuple[str, ...]
    _json: str
    _drive_csv: str = ""
    sensor: Optional[Dict[str, Any]] = None
    band_cut: Optional[Dict[str, Any]] = None

    def to_json(self) -> str:
        """The whole inference as JSON (fit.json's ``inference``), numbers exact."""
        return self._json

    def to_dict(self) -> Dict[str, Any]:
        """The whole inference as a dict (``json.loads(to_json())``)."""
        return json.loads(self._json)

    def drive_csv(self) -> str:
        """drive.csv's text as ``tremorplan infer`` writes it: give it to a spec with
        ``Spec.from_dict(..., files={"drive.csv": inference})`` and ``drive = "inferred"``,
        ``drive_file = "drive.csv"``."""
        return self._drive_csv

    def to_pandas(self):
        """drive.csv: muscle, amplitude_mvc, amplitude_min_mvc, amplitude_max_mvc, bounded, power_share,
        group (1-based as in drive.csv, pandas' nullable Int64; missing for a muscle in no group)."""
        pd = _pandas()
        group = pd.array([None if g is None else g + 1 for g in self.group_index], dtype="Int64")
        return pd.DataFrame(
            {
                "muscle": list(self.muscles),
                "amplitude_mvc": self.amplitude_mvc,
                "amplitude_min_mvc": self.amplitude_min_mvc,
                "amplitude_max_mvc": self.amplitude_max_mvc,
                "bounded": self.bounded,
                "power_share": self.power_share,
                "group": group,
            }
        )


def _readonly(values, dtype) -> np.ndarray:
    a = np.array(values, dtype=dtype)
    a.setflags(write=False)
    return a


def _offset_text(offset: Union[None, str, Sequence[float]]) -> Optional[str]:
    """A sensor offset as the CLI's ``x,y,z`` (the library checks it and names ``sensor_offset_m``)."""
    if offset is None or isinstance(offset, str):
        return offset
    try:
        values = [float(v) for v in offset]
    except (TypeError, ValueError):
        raise TremorplanError("sensor_offset_m: expected three numbers (x, y, z) in metres, found %r" % (offset,))
    return ",".join(repr(v) for v in values)


def infer(
    recordings: Union[PathLike, Recording, TremorSummary, Sequence[Union[PathLike, Recording, TremorSummary]]],
    model: Optional[Model] = None,
    *,
    postures: Union[None, str, int, Sequence[Union[int, str]]] = None,
    band: Optional[Tuple[float, float]] = None,
    resolution_hz: float = 0.25,
    units: str = "deg",
    trust_units: bool = False,
    prior: str = "none",
    confidence: float = 0.99,
    sensor: Optional[str] = None,
    sensor_distance_m: Optional[float] = None,
    sensor_offset_m: Union[None, str, Sequence[float]] = None,
    mounting: str = "unknown",
    windows: str = "all",
    gyro_units: Optional[str] = None,
    acc_units: Optional[str] = None,
) -> Inference:
    """Infers the muscle drive that could cause the recorded tremor, with intervals (``tremorplan infer``).

    ``recordings``: files (as :func:`read_recording` reads them) or :class:`Recording` /
    :class:`TremorSummary` objects, fitted jointly with one drive. ``postures``: the posture each was
    recorded in, one for all or one per recording (default: each recording's mean joint angles; a summary
    needs one). ``band`` (Hz; default ``(4, 12)``), ``resolution_hz`` of the Welch spectra, ``prior`` of the point estimate
    (none, ridge, sparse), ``confidence`` of each interval. The CLI's warnings are issued as
    ``UserWarning`` and kept in ``Inference.warnings``; a recording without tremor raises
    :class:`NoTremorError`.

    A wearable sensor's recording (``infer --sensor``): one file, an IMU CSV (``time_s,gyro_x,...[,acc_x,...]``)
    or a TSDF recording (its metadata or folder), with ``sensor`` its site, ``forearm`` (a watch; aliases
    ``watch``, ``wrist``) or ``hand`` (``glove``, ``ring``), and ``postures`` the one posture the patient held
    (required). ``sensor_distance_m``: its distance from the segment's proximal joint centre (default: a watch
    0.02 m proximal to the wrist, a hand sensor mid-hand); ``sensor_offset_m``: its offset from the segment's long
    axis, ``(x, y, z)`` in metres in the segment's link frame or the CLI's ``"x,y,z"`` (forearm: x anterior in the
    anatomical position, so a watch on the dorsal wrist is about ``(-0.02, 0, 0)``; default on the axis);
    ``mounting``: its axes in the segment's frame as three
    signed axes (``"+x,+y,+z"``), or ``"unknown"`` (gravity fixes two angles, the fit profiles the third);
    ``windows``: ``"all"`` samples or only the ``"tremor"`` windows; ``gyro_units`` (deg/s, rad/s) and
    ``acc_units`` (g, m/s2) of a CSV whose header does not state them. :attr:`Inference.sensor` is then
    fit.json's ``sensor``. These options without ``sensor`` are an error, as on the command line. With the
    default band and an accelerometer, the band ends below twice the measured peak, where the accelerometer
    records the tremor's second harmonic. With the default band (sensor or joint angles) its lower edge moves
    below a tremor peaking within 1 Hz of 4 Hz or below it (to 2 Hz at most), so that the fit holds the whole
    tremor; ``Inference.band_cut`` says what changed (``None`` otherwise). A ``band`` given is fitted as it is,
    with a warning where the harmonic stands out or the peak lies at its edge.

    >>> import tremorplan as tp
    >>> fit = tp.infer("watch.csv", sensor="watch", postures=4, band=(4, 10))  # doctest: +SKIP
    >>> fit.sensor["identifiability"]["invisible"]  # doctest: +SKIP
    ['WFE', 'WRUD']
    >>> tp.infer("watch.csv", sensor="ankle", postures=4)
    Traceback (most recent call last):
    ...
    tremorplan.TremorplanError: sensor: unknown sensor site `ankle`; valid sensor sites: forearm, hand, watch, wrist, glove, ring
    """
    if isinstance(recordings, (str, os.PathLike, Recording, TremorSummary)):
        recordings = [recordings]
    items = [r._to_native() if isinstance(r, (Recording, TremorSummary)) else os.fspath(r) for r in recordings]
    sensor_options = {
        "site": sensor,
        "distance_m": None if sensor_distance_m is None else float(sensor_distance_m),
        "offset_m": _offset_text(sensor_offset_m),
        "mounting": mounting,
        "windows": windows,
        "gyro_units": gyro_units,
        "acc_units": acc_units,
    }
    band_hz = None if band is None else (float(band[0]), float(band[1]))
    text, notes, sources, drive_csv, sensor_json, band_cut_json = _native._infer(
        _model(model), items, postures, band_hz, resolution_hz, units, trust_units, prior, confidence, sensor_options
    )
    for w in notes:
        warnings.warn(w, UserWarning, stacklevel=2)
    d = json.loads(text)
    ms = d["muscles"]
    return Inference(
        muscles=tuple(m["muscle"] for m in ms),
        amplitude_mvc=_readonly([m["amplitude_mvc"] for m in ms], np.float64),
        amplitude_min_mvc=_readonly([m["min_mvc"] for m in ms], np.float64),
        amplitude_max_mvc=_readonly([m["max_mvc"] for m in ms], np.float64),
        bounded=_readonly([m["bounded"] for m in ms], bool),
        power_share=_readonly([m["power_share"] for m in ms], np.float64),
        group_index=tuple(m["group"] for m in ms),
        groups=d["groups"],
        antagonists=d["antagonists"],
        recordings=d["recordings"],
        reduced_chi2=float(d["reduced_chi2"]),
        chi2_min=float(d["chi2_min"]),
        degrees_of_freedom=int(d["degrees_of_freedom"]),
        confidence=float(d["confidence"]),
        prior=d["prior"],
        warnings=tuple(notes),
        sources=tuple(sources),
        _json=text,
        _drive_csv=drive_csv,
        sensor=None if sensor_json is None else json.loads(sensor_json),
        band_cut=None if band_cut_json is None else json.loads(band_cut_json),
    )


def simulate(
    muscles: Mapping[str, float],
    posture: Union[int, str],
    model: Optional[Model] = None,
    *,
    peak_hz: float = 6.0,
    width_hz: float = 0.3,
    snr_db: float = 20.0,
    seed: int = 1,
    duration_s: float = 60.0,
    rate_hz: float = 100.0,
    dofs: Union[str, Sequence[str]] = "all",
) -> "Recording":
    """A SYNTHETIC patient's recording (``tremorplan simulate``): the driven ``muscles`` (name to peak
    amplitude, MVC) with a Gaussian drive spectrum (``peak_hz``, ``width_hz``) through the model in
    ``posture``, sensor noise at ``snr_db``, ``duration_s`` at ``rate_hz`` of the recorded ``dofs``. The
    samples are DH angles (rad), the same numbers the CLI writes (before its rounding to the file's digits).

    >>> import tremorplan as tp
    >>> r = tp.simulate({"FCU": 0.1}, posture=4, duration_s=20, seed=3)
    >>> r.samples.shape, r.channels[5]
    ((2000, 7), 'WFE')
    """
    if isinstance(dofs, str):
        dofs = [dofs]
    d = _native._simulate(
        _model(model), [(str(k), float(v)) for k, v in muscles.items()], posture, float(peak_hz), float(width_hz),
        float(snr_db), int(seed), float(duration_s), float(rate_hz), list(dofs),
    )
    return _wrap_read(d)


def synthetic_patient(seed: int) -> Dict[str, Any]:
    """A random synthetic patient (seeded) as the inference study draws them: ``muscles`` (1 to 5, name to
    peak MVC, log-uniform in 0.02-0.2), ``peak_hz`` (4-8), ``width_hz`` (0.2-0.5), ``snr_db`` (10-30); the
    keyword arguments of :func:`simulate`.

    >>> import tremorplan as tp
    >>> p = tp.synthetic_patient(7)
    >>> sorted(p) == ["muscles", "peak_hz", "snr_db", "width_hz"] and 4 <= p["peak_hz"] <= 8
    True
    """
    muscles, peak, width, snr = _native._synthetic_patient(int(seed))
    return {"muscles": dict(muscles), "peak_hz": peak, "width_hz": width, "snr_db": snr}


from ._plan import Plan, Population, Spec, design, evaluate, population  # noqa: E402  (uses _model above)
