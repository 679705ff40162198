use nsrl_detect::detectors::bocpd::{BocpdConfig, BocpdRule};
use nsrl_detect::stats::bocpd::{Bocpd, NormalGamma};
use rand::SeedableRng;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
#[test]
fn s() {
    let mut r = ChaCha8Rng::seed_from_u64(9);
    let xs: Vec<f64> = (0..600).map(|t| { let z: f64 = StandardNormal.sample(&mut r); if t < 300 && t % 7 == 0 { 20.0 + z } else { z } }).collect();
    let mut d = BocpdConfig { rule: BocpdRule::WindowMax, window: 20, ..Default::default() }.build(0).unwrap();
    let mut out = vec![];
    for (t, &x) in xs.iter().enumerate() { let dec = d.update(&[x]).unwrap(); if let Some(s) = dec.score { out.push(s as i64); } let _ = t; }
    println!("{out:?}");
    let mut b = Bocpd::new(1, NormalGamma::default(), 1000.0, 1000);
    let m: Vec<usize> = xs[20..60].iter().map(|x| { b.update(&[*x]); b.map_run_length() }).collect();
    println!("{m:?}");
}
