//! Permutation p-values are exactly reproducible for a seed and valid: under
//! the null, rejections at α = 0.05 occur about 5 % of the time, also on
//! autocorrelated (episode-structured) data when whole episodes are
//! permuted; permuting single states there is not valid.
//!
//! Acceptance bands: with R repetitions the rejection count is
//! Binomial(R, 0.05) under validity; the bands are about ±3 binomial sd.

use nsrl_detect::stats::{
    knn_kl::knn_kl_test,
    mmd::{mmd_test, Bandwidth},
    ot::wasserstein_test,
    Groups,
};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};

fn z(r: &mut ChaCha8Rng) -> f64 {
    StandardNormal.sample(r)
}

fn normal_rows(n: usize, d: usize, r: &mut ChaCha8Rng) -> Vec<Vec<f64>> {
    (0..n).map(|_| (0..d).map(|_| z(r)).collect()).collect()
}

/// `episodes` AR(1) episodes (φ = 0.9, stationary start) of `len` states in
/// 2-D, each with its own random level N(0, 0.5²): states within an episode
/// are strongly dependent, episodes are i.i.d.
fn ar_episodes(episodes: usize, len: usize, r: &mut ChaCha8Rng) -> (Vec<Vec<f64>>, Vec<i64>) {
    let phi: f64 = 0.9;
    let sd = (1.0 - phi * phi).sqrt();
    let mut rows = Vec::new();
    let mut labels = Vec::new();
    for e in 0..episodes {
        let level: Vec<f64> = (0..2).map(|_| 0.5 * z(r)).collect();
        let mut x: Vec<f64> = (0..2).map(|_| z(r)).collect();
        for _ in 0..len {
            rows.push(x.iter().zip(&level).map(|(a, b)| a + b).collect());
            labels.push(e as i64);
            for v in x.iter_mut() {
                *v = phi * *v + sd * z(r);
            }
        }
    }
    (rows, labels)
}

#[test]
fn p_values_are_reproducible_per_seed() {
    let mut r = ChaCha8Rng::seed_from_u64(1);
    let x = normal_rows(30, 3, &mut r);
    let y = normal_rows(25, 3, &mut r);
    let a = mmd_test(&x, &y, Bandwidth::Median, 199, 42, None).unwrap();
    let b = mmd_test(&x, &y, Bandwidth::Median, 199, 42, None).unwrap();
    assert_eq!(a, b);
    let c = mmd_test(&x, &y, Bandwidth::Median, 199, 43, None).unwrap();
    assert_eq!(a.test.statistic, c.test.statistic);
    assert_ne!(
        a.test.p_value, c.test.p_value,
        "another seed draws other permutations"
    );
    let w1 = wasserstein_test(&x, &y, 1, 199, 42, None).unwrap();
    assert_eq!(w1, wasserstein_test(&x, &y, 1, 199, 42, None).unwrap());
}

#[test]
fn iid_null_rejects_about_five_percent() {
    let mut r = ChaCha8Rng::seed_from_u64(2);
    let reps = 400;
    let (mut mmd, mut w1, mut kl) = (0, 0, 0);
    for i in 0..reps {
        let x = normal_rows(20, 2, &mut r);
        let y = normal_rows(20, 2, &mut r);
        let seed = 1000 + i as u64;
        if mmd_test(&x, &y, Bandwidth::Median, 99, seed, None)
            .unwrap()
            .test
            .p_value
            .unwrap()
            <= 0.05
        {
            mmd += 1;
        }
        if wasserstein_test(&x, &y, 1, 99, seed, None)
            .unwrap()
            .p_value
            .unwrap()
            <= 0.05
        {
            w1 += 1;
        }
        if i < 200
            && knn_kl_test(&x, &y, 1, 99, seed, None)
                .unwrap()
                .p_value
                .unwrap()
                <= 0.05
        {
            kl += 1;
        }
    }
    println!("rejections at 0.05: MMD {mmd}/400, W1 {w1}/400, KL {kl}/200");
    // Binomial(400, 0.05): mean 20, sd 4.4 -> [7, 33]; (200, 0.05): [3, 19].
    assert!((7..=33).contains(&mmd), "MMD rejected {mmd}/400");
    assert!((7..=33).contains(&w1), "W1 rejected {w1}/400");
    assert!((3..=19).contains(&kl), "KL rejected {kl}/200");
}

#[test]
fn grouped_permutation_is_valid_on_autocorrelated_episodes() {
    let mut r = ChaCha8Rng::seed_from_u64(3);
    let reps = 300;
    let (mut grouped, mut single) = (0, 0);
    for i in 0..reps {
        let (x, gx) = ar_episodes(5, 20, &mut r);
        let (y, gy) = ar_episodes(5, 20, &mut r);
        let g = Groups { a: &gx, b: &gy };
        let seed = 5000 + i as u64;
        let pg = mmd_test(&x, &y, Bandwidth::Median, 99, seed, Some(g))
            .unwrap()
            .test
            .p_value
            .unwrap();
        let ps = mmd_test(&x, &y, Bandwidth::Median, 99, seed, None)
            .unwrap()
            .test
            .p_value
            .unwrap();
        grouped += usize::from(pg <= 0.05);
        single += usize::from(ps <= 0.05);
    }
    println!("AR(1) episodes: grouped {grouped}/300, single states {single}/300");
    // Binomial(300, 0.05): mean 15, sd 3.8 -> [4, 27].
    assert!(
        (4..=27).contains(&grouped),
        "grouped rejected {grouped}/300"
    );
    // Permuting single states treats dependent states as exchangeable: far
    // above the nominal 5 % (the CartPole prototype saw 58 %).
    assert!(
        single > 90,
        "single-state permutation rejected only {single}/300"
    );
}
