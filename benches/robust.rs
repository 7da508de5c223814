//! The worked robust designs (`weighted-forearm-cuff-robust.toml`, `wrist-stiffness-brace-robust.toml`: CVaR
//! over 200 subjects, 10,800 cases) through the spectral path against the residual terms' path as it was
//! (`design_impedance_baseline`), in the same process. Criterion samples the spectral designer; the baseline,
//! tens of seconds a run, is timed once per spec, as the spectral one is again next to it, and the two optima
//! are printed with their relative difference.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use std::time::{Duration, Instant};
use tremorplan::Model;
use tremorplan::plan::impedance::{design_impedance_baseline, design_impedance_with};
use tremorplan::plan::{Problem, Spec};
use tremorplan::progress::Silent;

const SPECS: [&str; 2] = ["weighted-forearm-cuff-robust.toml", "wrist-stiffness-brace-robust.toml"];

fn bench(c: &mut Criterion) {
    let model = Model::embedded_default().unwrap();
    let specs: Vec<Spec> = SPECS
        .iter()
        .map(|name| {
            let path = std::path::Path::new(env!("CARGO_MANIFEST_DIR"))
                .join("../interventions")
                .join(name);
            Spec::load(&path).unwrap()
        })
        .collect();
    let scale = Problem::no_reduction();
    let mut g = c.benchmark_group("robust_design");
    g.sample_size(10).measurement_time(Duration::from_secs(20));
    for (name, spec) in SPECS.iter().zip(&specs) {
        let problem = Problem::new(spec, &model).unwrap();
        assert_eq!(problem.cases.len(), 200 * 6 * 9);
        g.bench_function(format!("{name}_spectral"), |b| {
            b.iter(|| black_box(design_impedance_with(&problem, &scale, &Silent).unwrap()))
        });
    }
    g.finish();

    // Baseline and spectral once each, back to back, per spec.
    for (name, spec) in SPECS.iter().zip(&specs) {
        let problem = Problem::new(spec, &model).unwrap();
        let t0 = Instant::now();
        let base = design_impedance_baseline(&problem, &scale, &Silent).unwrap();
        let t_base = t0.elapsed().as_secs_f64();
        let t0 = Instant::now();
        let fast = design_impedance_with(&problem, &scale, &Silent).unwrap();
        let t_fast = t0.elapsed().as_secs_f64();
        let (a, b) = (base.objective(), fast.objective());
        println!(
            "{name}: baseline (terms) {t_base:.2} s, spectral {t_fast:.2} s, ratio {:.1}x ({} linearizations, \
             {} evaluations each); optimum {a:.12e} vs {b:.12e}, relative difference {:.1e}",
            t_base / t_fast,
            fast.jacobian_evaluations,
            fast.model_evaluations,
            (a - b).abs() / a.abs()
        );
    }
}

criterion_group!(benches, bench);
criterion_main!(benches);
