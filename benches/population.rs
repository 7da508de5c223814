//! A plan on a population: 10,000 subjects × 6 postures × 9 frequencies (every variation source), against a
//! baseline in the same process: the same before/after evaluation per subject through the nominal problem's
//! exact path (`Problem::evaluate`, nalgebra LU per case), as a tool without the kernel would run it.

use criterion::{black_box, criterion_group, criterion_main, Criterion};
use std::time::{Duration, Instant};
use tremorplan::plan::population::PlanOnPopulation;
use tremorplan::plan::{plan, Problem, Spec};
use tremorplan::population::{Population, Source};
use tremorplan::progress::Silent;
use tremorplan::Model;

fn bench(c: &mut Criterion) {
    let model = Model::embedded_default().unwrap();
    let path = concat!(env!("CARGO_MANIFEST_DIR"), "/interventions/wrist-stiffness-brace.toml");
    let spec = Spec::load(std::path::Path::new(path)).unwrap();
    let problem = Problem::new(&spec, &model).unwrap();
    let planned = plan(&problem).unwrap();
    assert_eq!(problem.cases.len(), 54, "6 postures × 9 frequencies");
    let on = PlanOnPopulation::new(&problem, &planned.x, &planned.scale).unwrap();
    let population = Population {
        subjects: 10_000,
        seed: 1,
        sources: Source::ALL.to_vec(),
    };
    let mut g = c.benchmark_group("plan_on_population");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("10000_subjects_x_54_cases_kernel", |b| {
        b.iter(|| black_box(on.evaluate(&population, &Silent).unwrap()))
    });
    let none = vec![0.0; planned.x.len()];
    g.bench_function("baseline_exact_evaluate_one_subject", |b| {
        b.iter(|| {
            black_box(problem.evaluate(&none, &Problem::no_reduction()).unwrap());
            black_box(problem.evaluate(&planned.x, &planned.scale).unwrap())
        })
    });
    g.finish();

    let time = |f: &dyn Fn()| {
        let mut best = f64::INFINITY;
        for _ in 0..3 {
            let t0 = Instant::now();
            f();
            best = best.min(t0.elapsed().as_secs_f64());
        }
        best
    };
    let kernel = time(&|| {
        black_box(on.evaluate(&population, &Silent).unwrap());
    }) / 10_000.0;
    let exact = time(&|| {
        for _ in 0..100 {
            black_box(problem.evaluate(&none, &Problem::no_reduction()).unwrap());
            black_box(problem.evaluate(&planned.x, &planned.scale).unwrap());
        }
    }) / 100.0;
    println!(
        "per subject (54 cases, before and after, both cores): kernel {:.1} µs, exact path {:.1} µs, ratio {:.1}x",
        kernel * 1e6,
        exact * 1e6,
        exact / kernel
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
