//! Helpers shared by the integration tests.
#![allow(dead_code)]

use std::path::PathBuf;

use tremorplan::Model;

/// Why a test is ignored when `../shared` is absent (the build script then sets `cfg(shared_absent)`, and every
/// test that needs the reference set carries `#[cfg_attr(shared_absent, ignore = ...)]`, so that it shows as
/// ignored in `cargo test`'s summary instead of passing).
pub const SHARED_ABSENT: &str = "needs ../shared (the authors' reference set), which is absent";

/// `../shared` relative to the crate. Tests that call it are ignored when it is absent.
pub fn shared_dir() -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_MANIFEST_DIR")).join("../shared");
    assert!(
        dir.join("reference/baker2025-lab/muscles.csv").is_file(),
        "{}: {SHARED_ABSENT} (rebuild so that the test is marked ignored)",
        dir.display()
    );
    dir
}

/// True when the suites with a size (the fuzz cases, the inference study's patients) run at full size:
/// `TREMORPLAN_FULL_TESTS=1`, as `.ci/run` sets it. `cargo test` alone runs their smoke size, so that a
/// developer's loop stays in minutes; CI still runs everything at full size.
pub fn full_size() -> bool {
    std::env::var("TREMORPLAN_FULL_TESTS").is_ok_and(|v| v == "1")
}

/// `full` at full size ([`full_size`]), else `smoke`; the size is printed so that a run's log says which ran.
pub fn sized<T: Copy + std::fmt::Display>(suite: &str, full: T, smoke: T) -> T {
    let (n, which) = if full_size() { (full, "full") } else { (smoke, "smoke") };
    println!("{suite}: {which} size {n} (TREMORPLAN_FULL_TESTS=1 for the full {full})");
    n
}

/// The reference set (`../shared/reference/baker2025-lab`).
pub fn reference_model() -> Model {
    Model::from_dir(shared_dir().join("reference/baker2025-lab")).expect("reference set loads")
}

/// The default model.
pub fn default_model() -> Model {
    Model::embedded_default().expect("default model loads")
}

/// A fresh empty directory under the target directory.
pub fn scratch_dir(name: &str) -> PathBuf {
    let dir = PathBuf::from(env!("CARGO_TARGET_TMPDIR")).join(name);
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    dir
}

/// Runs the `tremorplan` binary in `dir` and asserts that it exits 0, showing its standard error if not.
pub fn run_ok_in(dir: &std::path::Path, args: &[&str]) {
    let o = std::process::Command::new(env!("CARGO_BIN_EXE_tremorplan"))
        .args(args)
        .current_dir(dir)
        .output()
        .expect("binary runs");
    assert!(
        o.status.success(),
        "tremorplan {args:?}: {}",
        String::from_utf8_lossy(&o.stderr)
    );
}

/// Runs the `tremorplan` binary with `args` (in the test's working directory).
pub fn tremorplan(args: &[&str]) -> std::process::Output {
    std::process::Command::new(env!("CARGO_BIN_EXE_tremorplan"))
        .args(args)
        .output()
        .expect("binary runs")
}

/// A process's standard error as text.
pub fn stderr(o: &std::process::Output) -> String {
    String::from_utf8_lossy(&o.stderr).into_owned()
}

/// `csv`: a synthetic watch recording of `drive` (`PT=0.1`) in posture 4 (the forearm, 30 dB, 40 s, mounting a
/// quarter turn about z, `-y,+x,+z`), with `extra` options of `simulate`; asserts that `simulate` exits 0.
pub fn simulate_watch(csv: &std::path::Path, drive: &str, extra: &[&str]) {
    let mut args = vec![
        "simulate",
        "--muscles",
        drive,
        "--posture",
        "4",
        "--sensor",
        "forearm",
        "--snr-db",
        "30",
        "--duration-s",
        "40",
        "--mounting",
        "-y,+x,+z",
        "-o",
        csv.to_str().unwrap(),
    ];
    args.extend_from_slice(extra);
    let o = tremorplan(&args);
    assert_eq!(o.status.code(), Some(0), "{}", stderr(&o));
}
