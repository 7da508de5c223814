"""read_recording() and infer() against `tremorplan infer` on the same inputs."""

import json
import warnings

import numpy as np
import pandas as pd
import pytest

import tremorplan as tp
from helpers import TOLERANCE, assert_same_table, read_cli_csv

RECORDING = "interventions/recordings/synthetic-patient.csv"
DRIVE_NUMERIC = {"amplitude_mvc", "amplitude_min_mvc", "amplitude_max_mvc", "power_share"}


def assert_close_json(a, b, path="inference"):
    if isinstance(b, dict):
        assert set(a) == set(b), path
        for k in b:
            assert_close_json(a[k], b[k], f"{path}.{k}")
    elif isinstance(b, list):
        assert len(a) == len(b), path
        for k, (x, y) in enumerate(zip(a, b)):
            assert_close_json(x, y, f"{path}[{k}]")
    elif isinstance(b, float) or isinstance(a, float):
        assert abs(a - b) <= TOLERANCE, (path, a, b)
    else:
        assert a == b, path


def test_a_dof_csv_reads_as_the_file_says(repo):
    r = tp.read_recording(repo / RECORDING)
    table = pd.read_csv(repo / RECORDING, comment="#")
    assert r.channels == tuple(table.columns[1:])
    assert np.array_equal(r.time_s, table.time_s.to_numpy())
    assert np.allclose(r.samples, np.radians(table.iloc[:, 1:].to_numpy()), rtol=0, atol=1e-15)
    assert r.sample_rate_hz == pytest.approx(100.0)
    assert list(r.to_pandas().columns) == ["time_s", *r.channels]


def test_a_motion_file_and_a_summary(cli, tmp_path):
    mot = tmp_path / "p.mot"
    cli("simulate", "--muscles", "FCR=0.08,PT=0.1", "--posture", "4", "--seed", "3", "-o", mot)
    r = tp.read_recording(mot)
    assert "elv_angle" in r.channels and "flexion" in r.channels
    dh = tp.read_recording(mot, dh=True)
    assert dh.channels == tuple(tp.DOF_NAMES)
    summary = tmp_path / "s.csv"
    summary.write_text("dof,rms_deg,peak_hz\nWFE,1.5,5.8\nFPS,0.7,5.8\n")
    s = tp.read_recording(summary)
    assert isinstance(s, tp.TremorSummary) and s.dofs == ("WFE", "FPS")
    assert s.rms_rad[0] == pytest.approx(np.radians(1.5))


@pytest.mark.parametrize(
    "name, text, kwargs, args",
    [
        ("r.txt", "time_s,WFE\n", {}, []),
        ("r.csv", "time_s,WFE\n0,1\n0.01,x\n", {}, []),
        ("r.csv", "time_s,WFE\n" + "".join(f"{n / 100},{0.3 + 0.01 * np.sin(n)}\n" for n in range(300)), {}, []),
        ("r.csv", "time_s,WFE\n" + "".join(f"{n / 100},{30 * np.sin(n)}\n" for n in range(300)), {"units": "rad"}, ["--units", "rad"]),
    ],
)
def test_reading_errors_carry_the_clis_message(cli_error, tmp_path, name, text, kwargs, args):
    path = tmp_path / name
    path.write_text(text)
    with pytest.raises(tp.TremorplanError) as e:
        tp.read_recording(path, **kwargs)
    assert str(e.value) == cli_error("infer", path, *args, "--out", tmp_path / "out")


@pytest.fixture(scope="module")
def cli_infer(cli, tmp_path_factory):
    out = tmp_path_factory.mktemp("infer") / "out"
    cli("infer", RECORDING, "--out", out)
    return out


def test_infer_equals_the_cli(repo, cli_infer, monkeypatch):
    # The recording named as the CLI was given it (sources and mean-posture labels carry the name).
    monkeypatch.chdir(repo)
    with warnings.catch_warnings():
        warnings.simplefilter("error")
        fit = tp.infer(RECORDING)
    fit_json = json.loads((cli_infer / "fit.json").read_text())
    assert_close_json(fit.to_dict(), fit_json["inference"])
    assert fit.sources == (RECORDING,)
    assert_same_table(fit.to_pandas(), read_cli_csv(cli_infer / "drive.csv"), DRIVE_NUMERIC)
    assert fit.amplitude_mvc.shape == (50,) and fit.bounded.dtype == bool
    assert fit.reduced_chi2 == pytest.approx(fit_json["inference"]["reduced_chi2"], abs=TOLERANCE)


def test_infer_on_a_recording_in_memory(repo, cli_infer):
    r = tp.read_recording(repo / RECORDING)
    fit = tp.infer([r])
    drive = read_cli_csv(cli_infer / "drive.csv")
    assert np.max(np.abs(fit.amplitude_mvc - drive.amplitude_mvc.astype(float))) <= TOLERANCE
    again = tp.infer(tp.Recording.from_arrays(r.time_s, dict(zip(r.channels, r.samples.T)), source="mem"))
    assert np.array_equal(again.amplitude_mvc, fit.amplitude_mvc)


def test_infer_a_wrist_recording_in_a_posture(cli, tmp_path):
    rec = tmp_path / "wrist.csv"
    cli("simulate", "--muscles", "FCR=0.08,PT=0.1", "--posture", "4", "--dofs", "FPS,WFE,WRUD", "-o", rec)
    out = tmp_path / "out"
    cli("infer", rec, "--posture", "4", "--band", "4:10", "--prior", "ridge", "--out", out)
    fit = tp.infer(str(rec), postures=4, band=(4, 10), prior="ridge")
    assert_close_json(fit.to_dict(), json.loads((out / "fit.json").read_text())["inference"])
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer(rec)
    assert "--posture" in str(e.value) and str(rec) in str(e.value)


def test_no_tremor_is_its_own_error(tmp_path):
    flat = tmp_path / "flat.csv"
    flat.write_text("time_s,WFE\n" + "".join(f"{n / 100},{10 + 0 * n}\n" for n in range(3000)))
    with pytest.raises(tp.NoTremorError, match="no tremor"):
        tp.infer(flat, postures=4, trust_units=True)


@pytest.mark.parametrize(
    "kwargs, message",
    [
        ({"prior": "lasso"}, "prior: unknown prior `lasso`; valid priors: none, ridge, sparse"),
        ({"confidence": 1.0}, "confidence: must be in (0, 1), found 1"),
        ({"postures": [1, 2]}, "postures: give one posture for every recording, or one for each of the 1; found 2"),
    ],
)
def test_bad_settings(repo, kwargs, message):
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer(repo / RECORDING, **kwargs)
    assert str(e.value) == message


@pytest.fixture(scope="module")
def watch(cli, tmp_path_factory):
    """A SYNTHETIC watch recording (PT 0.1 MVC, posture 4, mounting a quarter turn about z, jittered time
    stamps; as tests/it/sensor_cli.rs makes it) and the CLI's fit of it with the mounting unknown."""
    dir = tmp_path_factory.mktemp("watch")
    csv = dir / "watch.csv"
    cli("simulate", "--muscles", "PT=0.1", "--posture", 4, "--snr-db", 30, "--duration-s", 40, "--sensor", "forearm",
        "--mounting", "-y,+x,+z", "--jitter", "watch", "-o", csv)
    out = dir / "infer"
    cli("infer", csv, "--sensor", "forearm", "--posture", 4, "--band", "4:10", "--out", out)
    return csv, out


def test_a_watch_recording_equals_the_cli(watch, repo):
    csv, out = watch
    fit = tp.infer(csv, sensor="watch", postures=4, band=(4, 10))  # `watch`: the CLI's alias of forearm
    fit_json = json.loads((out / "fit.json").read_text())
    assert_close_json(fit.to_dict(), fit_json["inference"])
    assert_close_json(fit.sensor, fit_json["sensor"], "sensor")
    assert list(fit.warnings) == fit_json["warnings"]
    assert fit.sources == (str(csv),)
    assert_same_table(fit.to_pandas(), read_cli_csv(out / "drive.csv"), DRIVE_NUMERIC)
    assert fit.sensor["identifiability"]["invisible"] == ["WFE", "WRUD"]
    print(f"watch: fit.json's inference and sensor equal the CLI's; mounting {fit.sensor['mounting']}")
    # A joint-angle recording has no sensor record.
    assert tp.infer(repo / RECORDING).sensor is None


def test_the_default_band_is_cut_below_the_accelerometers_second_harmonic_as_on_the_cli(cli, watch, tmp_path):
    csv, _ = watch
    out = tmp_path / "default-band"
    cli("infer", csv, "--sensor", "forearm", "--posture", 4, "--mounting", "-y,+x,+z", "--out", out)
    fit_json = json.loads((out / "fit.json").read_text())
    fit = tp.infer(csv, sensor="forearm", postures=4, mounting="-y,+x,+z")
    assert_close_json(fit.sensor, fit_json["sensor"], "sensor")
    cut = fit.sensor["band_cut"]
    assert cut["first_hz"] == [4.0, 12.0] and cut["fitted_hz"][1] < 2 * cut["peak_hz"], cut
    assert not [w for w in fit.warnings if "second harmonic" in w], fit.warnings
    # the whole band asked for: fitted as it is, with the warning
    with pytest.warns(UserWarning, match="second harmonic"):
        whole = tp.infer(csv, sensor="forearm", postures=4, mounting="-y,+x,+z", band=(4, 12))
    assert whole.sensor["band_cut"] is None
    print(f"default band cut to {cut['fitted_hz']} (harmonic {cut['harmonic_excess']:.1f} x the median): reduced "
          f"chi2 {whole.reduced_chi2:.2f} -> {cut['fitted_reduced_chi2']:.2f}")


def test_a_watch_whose_gyroscope_is_rad_s_declared_deg_s_is_refused_as_on_the_cli(cli, watch, tmp_path):
    csv, _ = watch
    # the same numbers, their columns renamed deg/s: 57 times too small as declared
    text = csv.read_text().replace("gyro_x_rad_s", "gyro_x_deg_s").replace("gyro_y_rad_s", "gyro_y_deg_s")
    wrong = tmp_path / "rad-as-deg.csv"
    wrong.write_text(text.replace("gyro_z_rad_s", "gyro_z_deg_s"))
    out = tmp_path / "cli"
    completed = cli("infer", wrong, "--sensor", "forearm", "--posture", 4, "--out", out, check=False)
    assert completed.returncode == 2 and not out.exists()
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer(wrong, sensor="forearm", postures=4)
    assert "they are rad/s" in str(e.value) and str(e.value) in completed.stderr, (str(e.value), completed.stderr)
    # read as declared on request: a fit the model cannot explain
    fit = tp.infer(wrong, sensor="forearm", postures=4, trust_units=True)
    assert fit.reduced_chi2 > 20, fit.reduced_chi2
    print(f"rad/s declared deg/s: refused ({e.value}); trusted, reduced chi2 {fit.reduced_chi2:.1f}")


def test_a_watch_off_the_forearms_axis_equals_the_cli(cli, watch, tmp_path):
    csv, _ = watch
    out = tmp_path / "offset"
    cli("infer", csv, "--sensor", "forearm", "--posture", 4, "--band", "4:10", "--mounting", "-y,+x,+z",
        "--sensor-offset-m=-0.02,0,0.01", "--out", out)
    fit_json = json.loads((out / "fit.json").read_text())
    # a sequence of numbers or the CLI's text, the same fit
    for offset in ((-0.02, 0, 0.01), "-0.02,0,0.01"):
        fit = tp.infer(csv, sensor="forearm", postures=4, band=(4, 10), mounting="-y,+x,+z", sensor_offset_m=offset)
        assert_close_json(fit.to_dict(), fit_json["inference"])
        assert_close_json(fit.sensor, fit_json["sensor"], "sensor")
    assert fit.sensor["offset_m"] == [-0.02, 0.0, 0.01]
    with pytest.raises(tp.TremorplanError, match="^sensor_offset_m: expected three numbers"):
        tp.infer(csv, sensor="forearm", postures=4, sensor_offset_m=("a", 0, 0))


def test_a_watch_recording_with_its_mounting_given(cli, watch, tmp_path):
    csv, _ = watch
    out = tmp_path / "known"
    cli("infer", csv, "--sensor", "forearm", "--posture", 4, "--band", "4:10", "--mounting", "-y,+x,+z",
        "--gyro-units", "rad/s", "--acc-units", "m/s2", "--out", out)
    fit = tp.infer([csv], sensor="forearm", postures=[4], band=(4, 10), mounting="-y,+x,+z", gyro_units="rad/s",
                   acc_units="m/s2")
    fit_json = json.loads((out / "fit.json").read_text())
    assert_close_json(fit.to_dict(), fit_json["inference"])
    assert_close_json(fit.sensor, fit_json["sensor"], "sensor")
    assert fit.sensor["mounting"]["given"] is True


@pytest.fixture(scope="module")
def gyro_only(tmp_path_factory):
    path = tmp_path_factory.mktemp("gyro") / "gyro.csv"
    t = np.arange(3000) / 100
    rows = "".join(f"{x},{0.3 * np.sin(2 * np.pi * 5 * x)},0,0\n" for x in t)
    path.write_text("time_s,gyro_x_rad_s,gyro_y_rad_s,gyro_z_rad_s\n" + rows)
    return path


# (Python keyword arguments, the CLI's arguments, the CLI's option named in its message, the Python parameter)
BAD_SENSOR = [
    ({"sensor": "ankle", "postures": 4}, ["--sensor", "ankle", "--posture", 4], "--sensor", "sensor"),
    ({"sensor": "forearm"}, ["--sensor", "forearm"], "--posture", "postures"),
    ({"sensor": "forearm", "postures": 4}, ["--sensor", "forearm", "--posture", 4], "--mounting", "mounting"),
    ({"sensor": "forearm", "postures": 4, "mounting": "+x,+x,+z"},
     ["--sensor", "forearm", "--posture", 4, "--mounting", "+x,+x,+z"], "--mounting", "mounting"),
    ({"sensor": "forearm", "postures": 4, "sensor_distance_m": 0.9},
     ["--sensor", "forearm", "--posture", 4, "--sensor-distance-m", 0.9], "--sensor-distance-m", "sensor_distance_m"),
    ({"sensor": "forearm", "postures": 4, "sensor_offset_m": "0.02,0"},
     ["--sensor", "forearm", "--posture", 4, "--sensor-offset-m", "0.02,0"], "--sensor-offset-m", "sensor_offset_m"),
    ({"sensor": "forearm", "postures": 4, "sensor_offset_m": (0.3, 0, 0)},
     ["--sensor", "forearm", "--posture", 4, "--sensor-offset-m", "0.3,0.0,0.0"], "--sensor-offset-m",
     "sensor_offset_m"),
    ({"sensor": "hand", "postures": 4, "gyro_units": "rpm"},
     ["--sensor", "hand", "--posture", 4, "--gyro-units", "rpm"], None, None),
]


@pytest.mark.parametrize("kwargs, args, option, parameter", BAD_SENSOR)
def test_bad_sensor_input_carries_the_clis_message(cli_error, gyro_only, tmp_path, kwargs, args, option, parameter):
    message = cli_error("infer", gyro_only, *args, "--out", tmp_path / "out")
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer(gyro_only, **kwargs)
    if option is None:
        assert str(e.value) == message
    else:
        assert message.startswith(f"{option}: ")
        assert str(e.value) == f"{parameter}: {message[len(option) + 2:]}"
    assert not (tmp_path / "out").exists()


def test_bad_sensor_input_without_a_cli_twin(cli, cli_error, gyro_only, tmp_path, repo):
    # A recording without a gyroscope: the reader's message, as the CLI's.
    no_gyro = tmp_path / "acc.csv"
    no_gyro.write_text("time_s,acc_x_g,acc_y_g,acc_z_g\n0,0,1,0\n0.01,0,1,0\n")
    message = cli_error("infer", no_gyro, "--sensor", "forearm", "--posture", 4, "--out", tmp_path / "out")
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer(no_gyro, sensor="forearm", postures=4)
    assert str(e.value) == message and "gyro" in message
    # Two recordings: one sensor recording at a time.
    message = cli_error("infer", gyro_only, gyro_only, "--sensor", "forearm", "--posture", 4, "--out", tmp_path / "out")
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer([gyro_only, gyro_only], sensor="forearm", postures=4)
    assert str(e.value) == "sensor: " + message[len("--sensor: "):]
    # The selection of samples: the valid ones listed.
    with pytest.raises(tp.TremorplanError) as e:
        tp.infer(gyro_only, sensor="forearm", postures=4, mounting="+x,+y,+z", windows="some")
    assert str(e.value) == "windows: unknown sample selection `some`; valid: all, tremor"
    # A Recording (joint angles in memory) is not a sensor's file.
    with pytest.raises(tp.TremorplanError, match="^recordings: a wearable-sensor recording is read from its file"):
        tp.infer(tp.read_recording(repo / RECORDING), sensor="forearm", postures=4)
    # Sensor options without a sensor, as the CLI refuses them (`requires = "sensor"`).
    for kwargs in ({"mounting": "+x,+y,+z"}, {"windows": "tremor"}, {"sensor_distance_m": 0.1}, {"gyro_units": "deg/s"},
                   {"acc_units": "g"}, {"sensor_offset_m": "-0.02,0,0"}):
        (parameter,) = kwargs
        with pytest.raises(tp.TremorplanError) as e:
            tp.infer(repo / RECORDING, **kwargs)
        assert str(e.value) == f"{parameter}: applies to a wearable-sensor recording: give sensor (forearm or hand) too"
        p = cli("infer", repo / RECORDING, f"--{parameter.replace('_', '-')}", kwargs[parameter], "--out", tmp_path / "o",
                check=False)
        assert p.returncode == 2 and "--sensor" in p.stderr, p.stderr


def test_a_watch_recordings_tremor_windows_equal_the_cli(cli, watch, tmp_path):
    csv, _ = watch
    out = tmp_path / "tremor"
    p = cli("infer", csv, "--sensor", "forearm", "--posture", 4, "--windows", "tremor", "--out", out)
    assert "windows labelled tremor" in p.stderr
    fit = tp.infer(csv, sensor="forearm", postures=4, windows="tremor")
    fit_json = json.loads((out / "fit.json").read_text())
    assert_close_json(fit.to_dict(), fit_json["inference"])
    assert_close_json(fit.sensor, fit_json["sensor"], "sensor")
    assert fit.sensor["windows"] == "tremor"


def test_a_tremor_below_the_default_band_moves_its_lower_edge_as_on_the_cli(cli, tmp_path):
    # A SYNTHETIC slow tremor (FCR 0.1, ECRL 0.05 MVC at 3.6 Hz) in joint angles: the default band's lower edge
    # moves below the peak, on the CLI and here alike, and the planted amplitudes lie within their intervals.
    csv = tmp_path / "slow.csv"
    cli("simulate", "--muscles", "FCR=0.1,ECRL=0.05", "--posture", 4, "--peak-hz", 3.6, "-o", csv)
    out = tmp_path / "infer"
    cli("infer", csv, "--posture", 4, "--out", out)
    fit_json = json.loads((out / "fit.json").read_text())
    fit = tp.infer(csv, postures=4)
    assert fit.band_cut is not None and fit.band_cut["fitted_hz"][0] < 4.0, fit.band_cut
    assert_close_json(fit.band_cut, fit_json["band_cut"], "band_cut")
    assert_close_json(fit.to_dict(), fit_json["inference"], "inference")
    for name, planted in (("FCR", 0.1), ("ECRL", 0.05)):
        j = fit.muscles.index(name)
        assert fit.amplitude_min_mvc[j] <= planted <= fit.amplitude_max_mvc[j], (name, planted)
    # a band given from 4 Hz: fitted as it is, with the warning
    with pytest.warns(UserWarning, match="lower edge"):
        given = tp.infer(csv, postures=4, band=(4, 12))
    assert given.band_cut is None
