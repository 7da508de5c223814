"""tremorplan.cohort: one patient's row against the CLI's chain (model new -> infer -> design -> population)
on the same recording; a small cohort on a 2-worker Dask LocalCluster identical, bit for bit, to the serial
run; failing patients kept with their error."""

import json

import numpy as np
import pandas as pd
import pytest

import tremorplan as tp
from tremorplan import cohort

SPEC = {
    "scenario": {"postures": [4], "frequencies": [5.5, 5.75, 6.0]},
    "objective": {"output": "rotation", "weights": {"FPS": 1.0, "WFE": 1.0, "WRUD": 1.0}},
    "device": [
        {
            "name": "onabotulinumtoxinA",
            "kind": "botulinum",
            "muscles": ["FCR", "FCU", "ECRL", "ECRB", "ECU", "PT", "PQ"],
            "session_cap_u": 200,
            "max_muscles": 3,
        }
    ],
}
SPEC_TOML = """[scenario]
postures = [4]
frequencies = [5.5, 5.75, 6.0]
drive = "inferred"
drive_file = "infer/drive.csv"

[objective]
output = "rotation"
weights = { FPS = 1.0, WFE = 1.0, WRUD = 1.0 }

[[device]]
name = "onabotulinumtoxinA"
kind = "botulinum"
muscles = ["FCR", "FCU", "ECRL", "ECRB", "ECU", "PT", "PQ"]
session_cap_u = 200
max_muscles = 3
"""


def test_a_patient_row_is_the_cli_chain(cli, tmp_path):
    rec = tmp_path / "p1.csv"
    cli("simulate", "--muscles", "FCU=0.08,ECRB=0.04", "--posture", 4, "--seed", 11, "--duration-s", 30, "-o", rec)
    cli("model", "new", "--stature-m", 1.62, "--mass-kg", 58, "--sex", "female", "--out", tmp_path / "model")
    cli("infer", rec, "--model", tmp_path / "model", "--posture", 4, "--out", tmp_path / "infer")
    (tmp_path / "spec.toml").write_text(SPEC_TOML)
    cli("population", tmp_path / "spec.toml", "--model", tmp_path / "model", "--subjects", 80, "--seed", 4,
        "--out", tmp_path / "pop")
    cli("design", tmp_path / "spec.toml", "--model", tmp_path / "model", "--out", tmp_path / "plan")
    pop = json.loads((tmp_path / "pop" / "population.json").read_text())
    plan = json.loads((tmp_path / "plan" / "plan.json").read_text())

    patient = {"patient": "p1", "stature_m": 1.62, "mass_kg": 58.0, "sex": "female", "posture": 4, "recordings": str(rec)}
    table = cohort.run([patient], SPEC, subjects=80, seed=4)
    row = table.iloc[0]
    assert row["error"] is None
    s = pop["summary"]
    expected = {
        "tremor_bare_limb": plan["tremor"]["bare_limb"],
        "tremor_planned": plan["tremor"]["planned"],
        "change_vs_bare_limb_pct": plan["tremor"]["change_vs_bare_limb_pct"],
        "benefit_probability": s["benefit"]["p"],
        "change_median": [q for q in s["change"] if q["level"] == 0.5][0]["value"],
    }
    for k, v in expected.items():
        assert abs(row[k] - v) <= 1e-12 * max(1.0, abs(v)), (k, row[k], v)
    for r in plan["devices"][0]["reductions"]:
        assert abs(row[f"onabotulinumtoxinA: {r['muscle']} reduction"] - r["reduction"]) <= 1e-12
    print(f"patient row = the CLI's chain: {expected}")
    # The moment-arm spread reaches the patient's population: `assumed` is the CLI's --moment-arm-spread assumed.
    cli("population", tmp_path / "spec.toml", "--model", tmp_path / "model", "--subjects", 80, "--seed", 4,
        "--moment-arm-spread", "assumed", "--out", tmp_path / "pop-assumed")
    s = json.loads((tmp_path / "pop-assumed" / "population.json").read_text())["summary"]
    assumed = cohort.run([patient], SPEC, subjects=80, seed=4, moment_arm_spread="assumed").iloc[0]
    for k, v in (("benefit_probability", s["benefit"]["p"]),
                 ("change_median", [q for q in s["change"] if q["level"] == 0.5][0]["value"])):
        assert abs(assumed[k] - v) <= 1e-12 * max(1.0, abs(v)), (k, assumed[k], v)
    assert assumed["change_median"] != row["change_median"]


@pytest.fixture(scope="module")
def patients():
    return cohort.synthetic_patients(4, seed=3, duration_s=20)


def test_dask_local_cluster_is_the_serial_run_bit_for_bit(patients):
    distributed = pytest.importorskip("distributed")
    serial = cohort.run(patients, SPEC, subjects=100, seed=2)
    with distributed.LocalCluster(n_workers=2, threads_per_worker=1, processes=True, dashboard_address=None) as lc:
        with distributed.Client(lc) as client:
            on_cluster = cohort.run(patients, SPEC, subjects=100, seed=2, client=client)
        # any scheduler address works: the function connects and disconnects
        by_address = cohort.run(patients.iloc[:1], SPEC, subjects=100, seed=2, client=lc.scheduler_address)
    pd.testing.assert_frame_equal(serial, on_cluster, check_exact=True)
    # (columns of reductions only the other patients have are missing there)
    pd.testing.assert_frame_equal(serial.iloc[:1][by_address.columns], by_address, check_exact=True)
    assert serial.iloc[:1].drop(columns=by_address.columns).isna().all().all()
    assert list(serial["patient"]) == list(patients["patient"])
    assert serial["error"].isna().all()
    assert list(serial.columns[: len(cohort.COLUMNS)]) == cohort.COLUMNS
    print(serial[["patient", "drive_largest_muscle", "change_vs_bare_limb_pct", "benefit_probability"]].to_string())


def test_failing_patients_are_kept_with_their_error(patients):
    bad = patients.iloc[:1].copy()
    bad["stature_m"] = [3.5]  # outside 1.2-2.2 m
    with pytest.raises(tp.TremorplanError, match="stature"):
        cohort.run(bad, SPEC, subjects=20)
    table = cohort.run(bad, SPEC, subjects=20, errors="coerce")
    assert "stature" in table.loc[0, "error"] and np.isnan(table.loc[0, "tremor_planned"])
