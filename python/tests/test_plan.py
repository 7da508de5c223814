"""Specs, design, evaluate and population against the CLI on the same inputs: plan.json and population.json
equal (every number to 1e-12; they are in fact equal), the files `write` writes byte for byte the CLI's,
the DataFrames against relationships.csv, errors with the CLI's messages, and pickling."""

import json
import pickle
import threading
from pathlib import Path

import numpy as np
import pytest

import tremorplan as tp
from helpers import TOLERANCE, assert_same_table, read_cli_csv

DESIGN = "interventions/wrist-damping-orthosis.toml"
EVALUATE = "interventions/absorber-vs-orthosis-vs-weight.toml"  # every device given; fixed parts
ROBUST = "interventions/wrist-stiffness-brace-robust.toml"
INFERRED = "interventions/inferred-drive-botulinum.toml"
GYRO = "interventions/gyroglove-like.toml"  # every device given; a flywheel (fixed parts)


@pytest.fixture(autouse=True)
def at_repo(repo, monkeypatch):
    # Spec paths relative to the repository's root, as the CLI is given them.
    monkeypatch.chdir(repo)


def assert_same_json(a, b, path="$"):
    """Equal structure, equal text, numbers within TOLERANCE (relative to the larger magnitude, or absolute
    below 1)."""
    if isinstance(a, dict):
        assert isinstance(b, dict) and sorted(a) == sorted(b), (path, sorted(a), sorted(b))
        for k in a:
            assert_same_json(a[k], b[k], f"{path}.{k}")
    elif isinstance(a, list):
        assert isinstance(b, list) and len(a) == len(b), path
        for i, (x, y) in enumerate(zip(a, b)):
            assert_same_json(x, y, f"{path}[{i}]")
    elif isinstance(a, float) or isinstance(b, float):
        scale = max(1.0, abs(a), abs(b))
        assert abs(a - b) <= TOLERANCE * scale, (path, a, b)
    else:
        assert a == b, (path, a, b)


def same_files(ours: Path, cli: Path):
    names = sorted(p.name for p in cli.iterdir())
    assert sorted(p.name for p in ours.iterdir()) == names
    for n in names:
        assert (ours / n).read_bytes() == (cli / n).read_bytes(), n
    return names


@pytest.mark.parametrize(
    "spec_path,command", [(DESIGN, "design"), (EVALUATE, "evaluate"), (GYRO, "evaluate"), (ROBUST, "design"), (INFERRED, "design")]
)
def test_plan_equals_the_cli(cli, tmp_path, spec_path, command):
    cli(command, spec_path, "--out", tmp_path / "cli")
    spec = tp.Spec.load(spec_path)
    plan = (tp.design if command == "design" else tp.evaluate)(spec)
    cli_json = json.loads((tmp_path / "cli" / "plan.json").read_text())
    assert_same_json(plan.to_dict(), cli_json)
    print(f"{spec_path}: plan.json equal to the CLI's ({len(plan.to_json())} characters)")
    files = plan.write(tmp_path / "ours")
    assert "plan.json" in files and "report.md" in files
    names = same_files(tmp_path / "ours", tmp_path / "cli")
    print(f"{spec_path}: {len(names)} files byte for byte the CLI's: {names}")
    # The tiered flags: relationship rows are relationships.csv's.
    flags = plan.flags
    rel = flags[flags["tier"] == "relationship"].drop(columns="tier").reset_index(drop=True)
    rel["posture_name"] = rel["posture_name"].astype(object)
    cli_rel = read_cli_csv(tmp_path / "cli" / "relationships.csv")
    assert_same_table(rel, cli_rel, numeric={"frequency_hz", "before", "after", "change_pct"})
    # Other tiers and before/after are plan.json's.
    r = cli_json["comparison"]["vs_bare_limb"]
    scen = flags[(flags["comparison"] == "vs_bare_limb") & (flags["tier"] == "scenario")]
    assert list(scen["output"]) == [f["output"] for f in r["scenario"]]
    ba = plan.before_after
    per_dof = ba[(ba["comparison"] == "vs_bare_limb") & (ba["level"] == "dof")]
    assert np.array_equal(per_dof["after"].to_numpy(), [c["after"] for c in r["per_dof"]])
    assert plan.tremor == cli_json["tremor"]
    # dtypes a pandas user expects
    assert str(flags["posture"].dtype) == "Int64" and flags["before"].dtype == np.float64
    assert plan.x.dtype == np.float64 and plan.drive_scale.shape == (50,)


def test_evaluate_tables():
    plan = tp.evaluate(GYRO)
    d = plan.to_dict()
    v = plan.variables
    assert list(v["value"]) == [u["value"] for dev in d["devices"] for u in dev["variables"]]
    assert np.array_equal(plan.x, v["value"].to_numpy())
    # fixed parts: three comparisons
    assert set(plan.before_after["comparison"]) == {"vs_bare_limb", "vs_worn_inactive", "worn_inactive_vs_bare_limb"}


def test_population_equals_the_cli(cli, tmp_path):
    cli("population", DESIGN, "--subjects", 60, "--seed", 3, "--out", tmp_path / "cli")
    pop = tp.population(tp.Spec.load(DESIGN), subjects=60, seed=3)
    cli_json = json.loads((tmp_path / "cli" / "population.json").read_text())
    assert_same_json(pop.to_dict(), cli_json)
    assert "population.json" in pop.write(tmp_path / "ours")
    same_files(tmp_path / "ours", tmp_path / "cli")
    # A plan designed first gives the same population.
    again = tp.population(tp.design(DESIGN), subjects=60, seed=3)
    assert again.to_json() == pop.to_json()
    out = pop.outcomes
    assert list(out.columns) == ["subject", "before", "after", "change", "worn_inactive"]
    assert len(out) == 60 and out["subject"].dtype == np.int64
    q = np.quantile(out["change"].to_numpy(), 0.5)  # type-7 quantile, as the summary's
    assert abs(q - [c for c in pop.summary["change"] if c["level"] == 0.5][0]["value"]) <= TOLERANCE
    print(f"population of 60: population.json equal to the CLI's; median change {q:+.4f}")


def test_population_sources_and_body_size(cli, tmp_path):
    cli("population", EVALUATE, "--subjects", 30, "--sources", "body-size,drive", "--body-size", "general",
        "--out", tmp_path / "cli")
    pop = tp.population(EVALUATE, subjects=30, sources=["body-size", "drive"], body_size="general")
    assert_same_json(pop.to_dict(), json.loads((tmp_path / "cli" / "population.json").read_text()))


def test_population_moment_arm_spread_equals_the_cli(cli, cli_error, tmp_path):
    # Only the moment-arms source varies, so that the two spreads are what differs between the populations.
    plan = tp.design(DESIGN)
    outcomes = {}
    for spread in ("fitted", "assumed"):
        out = tmp_path / spread
        cli("population", DESIGN, "--subjects", 40, "--seed", 4, "--sources", "moment-arms",
            "--moment-arm-spread", spread, "--out", out)
        pop = tp.population(plan, subjects=40, seed=4, sources="moment-arms", moment_arm_spread=spread)
        assert_same_json(pop.to_dict(), json.loads((out / "population.json").read_text()))
        # The setting survives pickling (unpickling samples again).
        assert pickle.loads(pickle.dumps(pop)).to_json() == pop.to_json()
        outcomes[spread] = pop.outcomes["change"].to_numpy()
    # The default is the CLI's default.
    default = tp.population(plan, subjects=40, seed=4, sources="moment-arms")
    assert np.array_equal(default.outcomes["change"].to_numpy(), outcomes["fitted"])
    differ = int(np.sum(outcomes["fitted"] != outcomes["assumed"]))
    print(f"moment-arm spread: {differ} of 40 subjects' changes differ between fitted and assumed")
    assert differ == 40
    message = cli_error("population", DESIGN, "--subjects", 5, "--moment-arm-spread", "guessed")
    with pytest.raises(tp.TremorplanError) as e:
        tp.population(plan, subjects=5, moment_arm_spread="guessed")
    assert str(e.value) == f"moment_arm_spread: {message}"
    assert "fitted, assumed" in message


def _worked_specs():
    """interventions/*.toml, as paths from the repository's root."""
    root = Path(__file__).resolve().parents[2]
    specs = sorted(str(p.relative_to(root)) for p in (root / "interventions").glob("*.toml"))
    assert len(specs) >= 10, specs
    return specs


def _without_spec_records(d):
    """plan.json less what records the spec's text (its SHA-256, the text, where it was): a spec rebuilt from a
    dict has other text for the same content."""
    d = dict(d)
    for k in ("spec", "spec_text", "spec_path_absolute"):
        d.pop(k, None)
    d["provenance"] = {k: v for k, v in d["provenance"].items() if "spec" not in k}
    return d


@pytest.mark.parametrize("spec_path", _worked_specs())
def test_spec_to_dict_round_trips(spec_path):
    spec = tp.Spec.load(spec_path)
    d = spec.to_dict()
    # Keys exactly the TOML's: the document as Python's own TOML reader reads it (3.11 and later).
    try:
        import tomllib
    except ImportError:
        tomllib = None
    if tomllib is not None:
        assert d == tomllib.loads(Path(spec_path).read_text(encoding="utf-8-sig"))
    assert "device" in d and isinstance(d["device"], list)
    again = tp.Spec.from_dict(d, spec.path, files=spec.files)
    assert again.to_dict() == d and again.device_names == spec.device_names
    d["device"][0]["name"] = "changed"  # a fresh dict each call: changing one changes no spec
    assert spec.to_dict() != d and again.to_dict() != d
    d = spec.to_dict()
    run = tp.evaluate if spec.fully_given() else tp.design
    ours, theirs = run(again).to_dict(), run(spec).to_dict()
    assert _without_spec_records(ours) == _without_spec_records(theirs)


def test_inferred_drive_in_memory_equals_the_file(cli, tmp_path):
    cli("design", INFERRED, "--out", tmp_path / "cli")
    text = Path(INFERRED).read_text()
    drive = Path("interventions/drives/inferred-synthetic-patient.csv").read_text()
    # The spec's drive file given in memory (by the name the spec gives it): the same plan, and the same
    # record of the drive in plan.json.
    spec = tp.Spec.from_toml(text, INFERRED, files={"drives/inferred-synthetic-patient.csv": drive})
    ours = tp.design(spec).to_dict()
    theirs = json.loads((tmp_path / "cli" / "plan.json").read_text())
    assert_same_json(ours, theirs)


def test_spec_from_dict_plans_as_the_toml(tmp_path):
    d = {
        "scenario": {"postures": [1, 4], "frequencies": [5.0, 6.0]},
        "objective": {"output": "rotation", "weights": {"WFE": 1.0, "WRUD": np.float64(1.0)}},
        "device": [{"kind": "damping", "name": "wrist damper", "dof": ["WFE", "WRUD"], "max": 0.3}],
    }
    from_dict = tp.Spec.from_dict(d)
    toml = tp.Spec.from_toml(from_dict.text)
    a, b = tp.design(from_dict).to_dict(), tp.design(toml).to_dict()
    assert a["comparison"] == b["comparison"] and a["devices"] == b["devices"]
    assert "[[device]]" in from_dict.text


def test_errors_carry_the_cli_messages(cli_error, tmp_path):
    bad = tmp_path / "bad.toml"
    bad.write_text('[scenario]\npostures = [1]\n\n[[device]]\nkind = "damping"\ndof = "WFE"\nmax = 0.3\ncolour = "red"\n')
    message = cli_error("design", bad)
    with pytest.raises(tp.TremorplanError) as e:
        tp.Spec.load(bad)
    assert str(e.value) == message
    print(f"located: {message}")
    needs_value = tmp_path / "needs-value.toml"
    needs_value.write_text('[[device]]\nkind = "damping"\ndof = "WFE"\nmax = 0.3\n')
    message = cli_error("evaluate", needs_value)
    with pytest.raises(tp.TremorplanError) as e:
        tp.evaluate(tp.Spec.load(needs_value))
    assert str(e.value) == message
    with pytest.raises(tp.TremorplanError, match="valid device kinds"):
        tp.Spec.from_dict({"device": [{"kind": "dampr"}]})
    with pytest.raises(tp.TremorplanError, match="no None"):
        tp.Spec.from_dict({"device": [{"kind": "damping", "dof": None}]})
    with pytest.raises(tp.TremorplanError, match="subjects"):
        tp.population(EVALUATE, subjects=0)
    with pytest.raises(tp.TremorplanError, match="sources|source"):
        tp.population(EVALUATE, subjects=10, sources="weather")
    with pytest.raises(TypeError):
        tp.design(42)
    # An earlier output of another command, or any other folder, is not overwritten.
    (tmp_path / "keep").mkdir()
    (tmp_path / "keep" / "notes.txt").write_text("mine")
    with pytest.raises(tp.TremorplanError):
        tp.evaluate(EVALUATE).write(tmp_path / "keep")
    assert (tmp_path / "keep" / "notes.txt").read_text() == "mine"


def test_objects_pickle():
    spec = tp.Spec.from_toml(Path(INFERRED).read_text(), INFERRED,
                             files={"drives/inferred-synthetic-patient.csv": Path("interventions/drives/inferred-synthetic-patient.csv").read_text()})
    s2 = pickle.loads(pickle.dumps(spec))
    assert s2.text == spec.text and s2.files == spec.files
    plan = tp.design(spec)
    p2 = pickle.loads(pickle.dumps(plan))
    assert p2.to_json() == plan.to_json()
    pop = tp.population(plan, subjects=20, seed=5)
    assert pickle.loads(pickle.dumps(pop)).to_json() == pop.to_json()
    # errors pickle too (a Dask worker's error reaches the client)
    e = pickle.loads(pickle.dumps(tp.TremorplanError("x")))
    assert isinstance(e, tp.TremorplanError)


def test_design_releases_the_gil():
    # Two designs in threads give the results of one design each (the GIL is released inside; a deadlock or
    # shared state would show here).
    spec = tp.Spec.load(DESIGN)
    expected = tp.design(spec).to_json()
    out = [None, None]

    def work(i):
        out[i] = tp.design(spec).to_json()

    threads = [threading.Thread(target=work, args=(i,)) for i in range(2)]
    for t in threads:
        t.start()
    for t in threads:
        t.join()
    assert out == [expected, expected]


def test_simulate_equals_the_cli(cli, tmp_path):
    f = tmp_path / "sim.csv"
    cli("simulate", "--muscles", "FCU=0.1,ECRL=0.05", "--posture", 4, "--seed", 9, "--duration-s", 10, "-o", f)
    theirs = tp.read_recording(f)
    ours = tp.simulate({"FCU": 0.1, "ECRL": 0.05}, posture=4, seed=9, duration_s=10)
    assert ours.channels == theirs.channels and ours.samples.shape == theirs.samples.shape
    # The file holds degrees to its printed digits: compare at that resolution.
    diff = float(np.max(np.abs(ours.samples - theirs.samples)))
    print(f"simulate vs the CLI's file: largest difference {diff:.2e} rad")
    assert diff <= 1e-9
    with pytest.raises(tp.TremorplanError, match="FCUX"):
        tp.simulate({"FCUX": 0.1}, posture=4)
    with pytest.raises(tp.TremorplanError, match="peak_hz"):
        tp.simulate({"FCU": 0.1}, posture=4, peak_hz=-1)
