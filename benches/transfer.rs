//! The fast transfer kernel against the exact solve in the same process, and the 7-posture × 41-frequency
//! rotation-gains table against the numpy baseline `../shared/perf/numpy_gains.py` run in the same process
//! tree (when `../shared` and numpy are present; otherwise the numpy line says why it is missing).

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use std::time::Instant;
use tremorplan::propagation::rotation_gain_grid;
use tremorplan::propagation::{force_response, frequency_grid, omega};
use tremorplan::transfer::TransferKernel;
use tremorplan::{Model, PostureResponse};

/// Runs the numpy baseline on an exported copy of `model`; its printed line, or why it could not run.
fn numpy_baseline(model: &Model) -> String {
    let script = std::path::Path::new(concat!(env!("CARGO_MANIFEST_DIR"), "/../../shared/perf/numpy_gains.py"));
    if !script.exists() {
        return format!("numpy baseline: {} is absent", script.display());
    }
    let dir = std::env::temp_dir().join(format!("tremorplan-bench-model-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    if let Err(e) = tremorplan::model::export(model, &dir) {
        return format!("numpy baseline: could not export the model: {e}");
    }
    let out = std::process::Command::new("python3").arg(script).arg(&dir).output();
    let _ = std::fs::remove_dir_all(&dir);
    match out {
        Ok(o) if o.status.success() => String::from_utf8_lossy(&o.stdout).trim().to_string(),
        Ok(o) => format!("numpy baseline failed: {}", String::from_utf8_lossy(&o.stderr).trim()),
        Err(e) => format!("numpy baseline: python3 did not run: {e}"),
    }
}

fn bench(c: &mut Criterion) {
    let model = Model::embedded_default().unwrap();
    let posture = &model.postures[0];
    let kernel = TransferKernel::new(posture);
    let w = omega(6.0);
    let force = force_response(&model.peak_forces(), &model.t1_s, &model.t2_s, w);

    let mut one = c.benchmark_group("one_transfer_matrix");
    one.bench_function("kernel", |b| {
        b.iter(|| black_box(kernel.rotation(black_box(w), &force).unwrap()))
    });
    one.bench_function("kernel_gains_only", |b| {
        let mut out = vec![0.0; 350];
        b.iter(|| kernel.rotation_gains_into(black_box(w), &force, &mut out).unwrap())
    });
    one.bench_function("baseline_exact_solve", |b| {
        b.iter(|| black_box(PostureResponse::compute_exact(&model, posture, black_box(6.0)).unwrap()))
    });
    one.finish();

    let freqs = frequency_grid(4.0, 8.0, 0.1).unwrap();
    let postures: Vec<usize> = (0..model.postures.len()).collect();
    let mut table = c.benchmark_group("rotation_gains_7_postures_x_41_frequencies");
    table.bench_function("kernel_single_thread", |b| {
        b.iter(|| black_box(rotation_gain_grid(&model, &postures, &freqs).unwrap()))
    });
    table.bench_function("baseline_exact_solve_single_thread", |b| {
        b.iter(|| {
            for p in &model.postures {
                for &f in &freqs {
                    black_box(PostureResponse::compute_exact(&model, p, f).unwrap());
                }
            }
        })
    });
    table.finish();

    // The numpy baseline, and our table timed the same way (best of 5 one-second rounds) for the ratio.
    let numpy = numpy_baseline(&model);
    let mut best = f64::INFINITY;
    for _ in 0..5 {
        let (t0, mut n) = (Instant::now(), 0u32);
        while t0.elapsed().as_secs_f64() < 1.0 {
            black_box(rotation_gain_grid(&model, &postures, &freqs).unwrap());
            n += 1;
        }
        best = best.min(t0.elapsed().as_secs_f64() / n as f64);
    }
    println!(
        "tremorplan kernel gains table: {:.3} ms per table (single thread, best of 5 one-second rounds)",
        best * 1e3
    );
    println!("{numpy}");
    if let Some(ms) = numpy
        .split("frequencies: ")
        .nth(1)
        .and_then(|s| s.split(" ms").next())
        .and_then(|s| s.parse::<f64>().ok())
    {
        println!("ratio numpy / tremorplan: {:.1}x", ms / (best * 1e3));
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
