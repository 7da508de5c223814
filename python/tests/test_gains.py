"""gains() against `tremorplan gains` on the same inputs."""

import numpy as np
import pytest

import tremorplan as tp
from helpers import assert_same_table, read_cli_csv

NUMERIC = {"posture", "frequency_hz", "gain", "phase_deg"}


@pytest.mark.parametrize("stage", ["force", "torque", "rotation", "hand"])
def test_every_stage_equals_the_cli(cli, tmp_path, stage):
    out = tmp_path / "gains.csv"
    cli("gains", "--posture", "all", "--freq", "4:8:0.5", "--stage", stage, "-o", out)
    g = tp.gains(tp.Model(), postures="all", frequencies_hz="4:8:0.5", stage=stage)
    assert_same_table(g.to_pandas(), read_cli_csv(out), NUMERIC)


def test_the_7_by_41_table_and_its_labels(cli, tmp_path):
    out = tmp_path / "gains.csv"
    cli("gains", "--freq", "4:8:0.1", "-o", out)
    g = tp.gains(frequencies_hz="4:8:0.1")
    assert g.gain.shape == (7, 41, 50, 7) and g.gain.dtype == np.float64
    assert g.dims == ("posture", "frequency", "muscle", "output")
    assert g.postures == (1, 2, 3, 4, 5, 6, 7) and g.outputs == tuple(tp.DOF_NAMES)
    assert g.muscles == tuple(tp.MUSCLE_NAMES)
    assert not g.gain.flags.writeable
    assert_same_table(g.to_pandas(), read_cli_csv(out), NUMERIC)


def test_posture_lists_and_frequency_arrays(cli, tmp_path):
    out = tmp_path / "gains.csv"
    cli("gains", "--posture", "1,3,5-7", "--freq", "6", "--stage", "rotation", "-o", out)
    expected = read_cli_csv(out)
    for postures in ["1,3,5-7", [1, 3, 5, 6, 7], (1, "3", 5, 6, 7), np.array([1, 3, 5, 6, 7])]:
        g = tp.gains(postures=postures, frequencies_hz=np.array([6.0]))
        assert_same_table(g.to_pandas(), expected, NUMERIC)


def test_frequency_grid_is_the_clis():
    f = tp.frequency_grid(4, 8, 0.1)
    assert len(f) == 41 and f[3] == 4.3 and f[-1] == 8.0
    assert np.array_equal(tp.gains(frequencies_hz="4:8:0.1").frequencies_hz, f)


def test_a_patient_model_equals_the_clis(cli, repo, tmp_path):
    tasks = repo / "interventions" / "patient-tasks.csv"
    cli_dir = tmp_path / "patient-cli"
    cli("model", "new", "--stature-m", "1.50", "--mass-kg", "45", "--sex", "female", "--postures", tasks, "--out", cli_dir)
    out = tmp_path / "gains.csv"
    cli("gains", "--model", cli_dir, "--posture", "all", "--freq", "5:7:1", "--stage", "rotation,hand", "-o", out)
    model = tp.Model.new_patient(stature_m=1.50, mass_kg=45, sex="female", postures=tasks)
    assert model.posture_names == tp.Model.load(cli_dir).posture_names
    import pandas as pd

    ours = pd.concat(
        [tp.gains(model, frequencies_hz="5:7:1", stage=s).to_pandas() for s in ("rotation", "hand")]
    )
    # The CLI orders by posture, frequency, then stage.
    ours = ours.sort_values(["posture", "frequency_hz"], kind="stable").reset_index(drop=True)
    assert_same_table(ours, read_cli_csv(out), NUMERIC)
    # By name, as the CLI's --posture takes it.
    name = model.posture_names[0]
    by_name = tp.gains(model, postures=name, frequencies_hz=6.0)
    assert by_name.posture_names == (name,)


@pytest.mark.parametrize(
    "kwargs, args",
    [
        ({"postures": 9}, ["--posture", "9"]),
        ({"postures": "1,3-9"}, ["--posture", "1,3-9"]),
        ({"postures": "writing"}, ["--posture", "writing"]),
        ({"stage": "rotaton"}, ["--stage", "rotaton"]),
    ],
)
def test_errors_carry_the_clis_message(cli_error, kwargs, args):
    with pytest.raises(tp.TremorplanError) as e:
        tp.gains(**kwargs)
    assert str(e.value) == cli_error("gains", *args)
    assert isinstance(e.value, ValueError)


@pytest.mark.parametrize(
    "freq, message",
    [
        (0.0, "frequencies_hz: a frequency must lie in (0, 100] Hz, found 0"),
        ("4:8", "frequencies_hz: expected a frequency in Hz (`6`) or a range START:STOP:STEP (`4:8:0.5`), found `4:8`"),
        ("4:8:1e-9", None),
        ([], "frequencies_hz: no frequency given"),
    ],
)
def test_bad_frequencies(cli_error, freq, message):
    with pytest.raises(tp.TremorplanError) as e:
        tp.gains(frequencies_hz=freq)
    if isinstance(freq, str):
        # The CLI says the same of --freq.
        assert str(e.value) == cli_error("gains", "--freq", freq).replace("--freq", "frequencies_hz", 1)
    if message is not None:
        assert str(e.value) == message


def test_wrong_types_are_type_errors():
    with pytest.raises(TypeError):
        tp.gains(model="baker2025")
    with pytest.raises(TypeError):
        tp.gains(postures=1.5)


def test_threads_get_the_same_numbers():
    from concurrent.futures import ThreadPoolExecutor

    model = tp.Model()
    with ThreadPoolExecutor(4) as pool:
        results = list(pool.map(lambda _: tp.gains(model, frequencies_hz="4:8:0.5").gain, range(4)))
    for r in results[1:]:
        assert np.array_equal(r, results[0])


def test_the_gil_is_released_during_the_computation():
    # While a long gains call runs in a thread, the main thread keeps running Python: the longest pause
    # between its ticks is far shorter than the call (with the GIL held it would be the whole call).
    import threading
    import time

    model = tp.Model()
    freqs = tp.frequency_grid(1, 100, 0.1)  # 991 frequencies x 7 postures (the grid's most): about 0.05 s a call
    started, done, took = threading.Event(), threading.Event(), []

    def work():
        # repeated until 0.3 s have passed: one call can be too short to tell (0.048 s seen on a quiet machine)
        started.set()
        begin = time.perf_counter()
        while time.perf_counter() - begin < 0.3:
            t = time.perf_counter()
            tp.gains(model, frequencies_hz=freqs, stage="hand")
            took.append(time.perf_counter() - t)
        done.set()

    worker = threading.Thread(target=work)
    worker.start()
    started.wait()
    last, longest = time.perf_counter(), 0.0
    while not done.is_set():
        now = time.perf_counter()
        longest, last = max(longest, now - last), now
    worker.join()
    # with the GIL held the main thread would stall for a whole call (Python's switch interval is 5 ms)
    assert longest < 0.5 * min(took), (longest, took)


def test_results_pickle_for_workers():
    import pickle

    g = tp.gains(frequencies_hz="5:6:0.5")
    again = pickle.loads(pickle.dumps(g))
    assert np.array_equal(again.gain, g.gain) and again.postures == g.postures
    assert again.to_pandas().equals(g.to_pandas())


@pytest.mark.parametrize("stage, postures", [("rotation", "all"), ("force", "1-3"), ("hand", "2")])
def test_the_summary_equals_the_clis(cli, tmp_path, stage, postures):
    out = tmp_path / "summary.csv"
    cli("gains", "--summary", "--posture", postures, "--freq", "4:8:1", "--stage", stage, "-o", out)
    s = tp.gains(postures=postures, frequencies_hz="4:8:1", stage=stage).summary()
    assert_same_table(s, read_cli_csv(out), {"frequency_hz", "mean_gain", "sd_gain"})
