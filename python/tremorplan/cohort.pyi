"""Type stubs of tremorplan.cohort."""

from typing import Any, Dict, List, Mapping, Optional, Sequence, Union

import pandas

from . import Model

COLUMNS: List[str]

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
) -> Dict[str, Any]: ...
def run(
    patients: Union[pandas.DataFrame, Sequence[Mapping[str, Any]]],
    spec: Mapping[str, Any],
    *,
    client: Any = None,
    subjects: int = 1000,
    seed: int = 1,
    sources: Union[str, Sequence[str]] = "all",
    body_size: str = "patient",
    moment_arm_spread: str = "fitted",
    infer_options: Optional[Mapping[str, Any]] = None,
    errors: str = "raise",
) -> pandas.DataFrame: ...
def synthetic_patients(
    n: int,
    *,
    seed: int = 1,
    posture: Union[int, str] = 4,
    duration_s: float = 60.0,
    model: Optional[Model] = None,
) -> pandas.DataFrame: ...
