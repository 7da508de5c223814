"""Type stubs of the tremorplan package (the native module and its pure-Python layer)."""

import os
from typing import Any, ClassVar, Dict, List, Mapping, Optional, Sequence, Tuple, Union

import numpy as np
import numpy.typing as npt
import pandas

PathLike = Union[str, os.PathLike[str]]
Postures = Union[None, str, int, Sequence[Union[int, str]]]
Frequencies = Union[float, str, Sequence[float], npt.NDArray[np.float64]]
F64 = npt.NDArray[np.float64]

__version__: str
DEFAULT_MODEL: str
EMBEDDED_MODELS: List[str]
DOF_NAMES: List[str]
MUSCLE_NAMES: List[str]
HAND_AXES: List[str]
STAGES: List[str]

class TremorplanError(ValueError):
    """Bad input or an impossible computation; the message is the CLI's (file:line:column where known)."""

class NoTremorError(TremorplanError):
    """A recording shows no tremor in the band fitted."""

class Model:
    """A loaded, validated tremor-propagation model (immutable; pickles by name or by its files)."""

    def __init__(self, source: Optional[PathLike] = None) -> None: ...
    @staticmethod
    def load(source: PathLike) -> Model: ...
    @staticmethod
    def new_patient(
        stature_m: Optional[float] = None,
        mass_kg: Optional[float] = None,
        sex: Optional[str] = None,
        postures: Optional[PathLike] = None,
        *,
        base: Optional[Model] = None,
        convention: Optional[str] = None,
        name: Optional[str] = None,
        out: Optional[PathLike] = None,
    ) -> Model: ...
    @property
    def name(self) -> str: ...
    @property
    def source(self) -> str: ...
    @property
    def description(self) -> str: ...
    @property
    def content_hash(self) -> str: ...
    @property
    def postures(self) -> List[int]: ...
    @property
    def posture_names(self) -> List[Optional[str]]: ...
    @property
    def dofs(self) -> List[str]: ...
    @property
    def muscles(self) -> List[str]: ...
    @property
    def muscle_names(self) -> List[str]: ...
    @property
    def peak_forces_n(self) -> F64: ...
    @property
    def has_chain(self) -> bool: ...
    def posture(self, posture: Union[int, str]) -> Dict[str, Any]: ...
    def export(self, out: PathLike) -> None: ...
    def __reduce__(self) -> Tuple[Any, Tuple[str, Any]]: ...

def frequency_grid(start: float, stop: float, step: float) -> F64: ...

class Gains:
    gain: F64
    phase_deg: F64
    postures: Tuple[int, ...]
    posture_names: Tuple[Optional[str], ...]
    frequencies_hz: F64
    muscles: Tuple[str, ...]
    outputs: Tuple[str, ...]
    stage: str
    unit: str
    dims: ClassVar[Tuple[str, str, str, str]]
    def to_pandas(self) -> pandas.DataFrame: ...
    def summary(self) -> pandas.DataFrame: ...

def gains(
    model: Optional[Model] = None,
    postures: Postures = "all",
    frequencies_hz: Frequencies = 6.0,
    stage: str = "rotation",
) -> Gains: ...

class Sensitivity:
    values: F64
    elements: F64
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
    dims: ClassVar[Tuple[str, str, str, str, str, str]]
    def to_pandas(self) -> pandas.DataFrame: ...

def sensitivity(
    model: Optional[Model] = None,
    postures: Postures = "all",
    frequency_hz: Union[float, str] = 6.0,
    convention: str = "pair",
    stage: str = "rotation",
    include_locked: bool = False,
) -> Sensitivity: ...

class Recording:
    source: str
    time_s: F64
    channels: Tuple[str, ...]
    samples: F64
    sample_rate_hz: float
    ignored_columns: Tuple[str, ...]
    def __init__(
        self,
        source: str,
        time_s: F64,
        channels: Tuple[str, ...],
        samples: F64,
        sample_rate_hz: float,
        ignored_columns: Tuple[str, ...] = (),
    ) -> None: ...
    @classmethod
    def from_arrays(
        cls, time_s: Sequence[float], channels: Mapping[str, Sequence[float]], source: str = "<memory>"
    ) -> Recording: ...
    def to_pandas(self) -> pandas.DataFrame: ...

class TremorSummary:
    source: str
    dofs: Tuple[str, ...]
    rms_rad: F64
    peak_hz: F64
    def __init__(self, source: str, dofs: Tuple[str, ...], rms_rad: F64, peak_hz: F64) -> None: ...
    def to_pandas(self) -> pandas.DataFrame: ...

def read_recording(
    path: PathLike, units: str = "deg", trust_units: bool = False, dh: bool = False
) -> Union[Recording, TremorSummary]: ...

class Inference:
    muscles: Tuple[str, ...]
    amplitude_mvc: F64
    amplitude_min_mvc: F64
    amplitude_max_mvc: F64
    bounded: npt.NDArray[np.bool_]
    power_share: F64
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
    sensor: Optional[Dict[str, Any]]
    def to_json(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def to_pandas(self) -> pandas.DataFrame: ...
    def drive_csv(self) -> str: ...

def infer(
    recordings: Union[PathLike, Recording, TremorSummary, Sequence[Union[PathLike, Recording, TremorSummary]]],
    model: Optional[Model] = None,
    *,
    postures: Postures = None,
    band: Optional[Tuple[float, float]] = None,
    resolution_hz: float = 0.25,
    units: str = "deg",
    trust_units: bool = False,
    prior: str = "none",
    confidence: float = 0.99,
    sensor: Optional[str] = None,
    sensor_distance_m: Optional[float] = None,
    mounting: str = "unknown",
    windows: str = "all",
    gyro_units: Optional[str] = None,
    acc_units: Optional[str] = None,
) -> Inference: ...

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
) -> Recording: ...
def synthetic_patient(seed: int) -> Dict[str, Any]: ...

FileText = Union[str, bytes, Inference]
SpecLike = Union[Spec, PathLike, Mapping[str, Any]]

class Spec:
    """An intervention spec (TOML), checked as the CLI checks it; pickles by its text and files."""

    @classmethod
    def load(cls, path: PathLike, *, files: Optional[Mapping[str, FileText]] = None) -> Spec: ...
    @classmethod
    def from_toml(cls, text: str, path: PathLike = "<string>", *, files: Optional[Mapping[str, FileText]] = None) -> Spec: ...
    @classmethod
    def from_dict(
        cls, spec: Mapping[str, Any], path: PathLike = "<dict>", *, files: Optional[Mapping[str, FileText]] = None
    ) -> Spec: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def text(self) -> str: ...
    @property
    def path(self) -> str: ...
    @property
    def files(self) -> Dict[str, str]: ...
    @property
    def device_names(self) -> List[str]: ...
    def fully_given(self, model: Optional[Model] = None) -> bool: ...

class Plan:
    """A designed or evaluated plan: plan.json, the CLI's files, and DataFrames."""

    @property
    def command(self) -> str: ...
    @property
    def spec(self) -> Spec: ...
    @property
    def model(self) -> Model: ...
    @property
    def warnings(self) -> List[str]: ...
    @property
    def x(self) -> F64: ...
    @property
    def drive_scale(self) -> F64: ...
    @property
    def solver_summary(self) -> Optional[str]: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    def write(self, out: PathLike) -> List[str]: ...
    @property
    def tremor(self) -> Dict[str, Any]: ...
    @property
    def devices(self) -> pandas.DataFrame: ...
    @property
    def variables(self) -> pandas.DataFrame: ...
    @property
    def reductions(self) -> pandas.DataFrame: ...
    @property
    def before_after(self) -> pandas.DataFrame: ...
    @property
    def flags(self) -> pandas.DataFrame: ...

def design(spec: SpecLike, model: Optional[Model] = None) -> Plan: ...
def evaluate(spec: SpecLike, model: Optional[Model] = None) -> Plan: ...

class Population:
    """A plan on a sampled population: population.json, the CLI's files, one row per subject."""

    @property
    def plan(self) -> Plan: ...
    @property
    def subjects(self) -> int: ...
    @property
    def seed(self) -> int: ...
    def to_json(self) -> str: ...
    def to_dict(self) -> Dict[str, Any]: ...
    @property
    def summary(self) -> Dict[str, Any]: ...
    def write(self, out: PathLike) -> List[str]: ...
    @property
    def outcomes(self) -> pandas.DataFrame: ...

def population(
    plan: Union[Plan, SpecLike],
    model: Optional[Model] = None,
    *,
    subjects: int = 1000,
    seed: int = 1,
    sources: Union[str, Sequence[str]] = "all",
    body_size: str = "patient",
    moment_arm_spread: str = "fitted",
) -> Population: ...
