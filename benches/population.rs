//! A plan on a population: 10,000 subjects × 6 postures × 9 frequencies (every variation source), against a
//! baseline in the same process: the same subjects' before/after tremor through nalgebra (Z(ω) built, inverted
//! by LU, G = Z⁻¹ M diag(C h), every row's power), as a straightforward implementation would compute it.

use criterion::{Criterion, black_box, criterion_group, criterion_main};
use std::time::{Duration, Instant};
use tremorplan::Model;
use tremorplan::cohort::{Population, Source};
use tremorplan::dof::{CMat7x50, Vec50};
use tremorplan::plan::robust::PlanOnPopulation;
use tremorplan::plan::{Problem, Spec, plan};
use tremorplan::progress::Silent;
use tremorplan::propagation::{compliance, impedance, omega};

/// The baseline: one subject's scenario-mean hand power (before, after) the straightforward way.
fn exact_subject(problem: &Problem, x: &[f64], pop: &Population, index: usize) -> (f64, f64) {
    let model = problem.model;
    let subject = pop.subject(model, index).unwrap();
    let chain = subject.chain(model).unwrap();
    let amplitude = problem.spec.scenario.drive.amplitude();
    let (mut before, mut after) = (0.0, 0.0);
    for case in &problem.cases {
        let limb = subject.limb(model, &model.postures[case.posture], chain.as_ref());
        let w = omega(case.frequency_hz);
        let force = subject.force(model, w);
        let torque = CMat7x50::from_fn(|r, j| force[j] * limb.moment_arms[(r, j)]);
        let z0 = impedance(&limb.inertia, &limb.damping, &limb.stiffness, w);
        let mut dz = z0 * num_complex::Complex64::new(0.0, 0.0);
        for dev in &problem.devices {
            dz += dev
                .compiled
                .added(case.posture, w, &x[dev.first..dev.first + dev.count])
                .at(w);
        }
        let jac = limb.hand.unwrap().map(|v| num_complex::Complex64::new(v, 0.0));
        for (z, slot) in [(z0, &mut before), (z0 + dz, &mut after)] {
            let h = jac * (compliance(&z).unwrap() * torque);
            let p: f64 = (0..3)
                .map(|o| {
                    (0..50)
                        .map(|j| h[(o, j)].norm_sqr() * amplitude[j] * amplitude[j])
                        .sum::<f64>()
                })
                .sum();
            *slot += case.weight * p;
        }
    }
    (before, after)
}

fn bench(c: &mut Criterion) {
    let model = Model::embedded_default().unwrap();
    let path = concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/../interventions/wrist-stiffness-brace.toml"
    );
    let spec = Spec::load(std::path::Path::new(path)).unwrap();
    let problem = Problem::new(&spec, &model).unwrap();
    let planned = plan(&problem).unwrap();
    assert_eq!(problem.cases.len(), 54, "6 postures × 9 frequencies");
    let on = PlanOnPopulation::new(&problem, &planned.x, &planned.scale).unwrap();
    let population = Population {
        subjects: 10_000,
        seed: 1,
        sources: Source::ALL.to_vec(),
        drive_intervals: None,
        body_size: Default::default(),
        moment_arm_spread: Default::default(),
    };
    let mut g = c.benchmark_group("plan_on_population");
    g.sample_size(10).measurement_time(Duration::from_secs(15));
    g.bench_function("10000_subjects_x_54_cases_kernel", |b| {
        b.iter(|| black_box(on.evaluate(&population, &Silent).unwrap()))
    });
    let _: &Vec50 = &planned.scale; // impedance devices only: no drive reduction in this spec
    g.bench_function("baseline_nalgebra_one_subject", |b| {
        let mut i = 0;
        b.iter(|| {
            i += 1;
            black_box(exact_subject(&problem, &planned.x, &population, i % 10_000))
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
        for i in 0..200 {
            black_box(exact_subject(&problem, &planned.x, &population, i));
        }
    }) / 200.0;
    // The baseline runs on one core; the kernel run on every core rayon has.
    println!(
        "per subject (54 cases, before and after): kernel {:.1} µs (all cores), nalgebra baseline {:.1} µs (one core), ratio {:.1}x",
        kernel * 1e6,
        exact * 1e6,
        exact / kernel
    );
}

criterion_group!(benches, bench);
criterion_main!(benches);
