//! Unit tests of the networks: the plain forward against candle's, the
//! encoder's value path, the Gaussian head against its closed form.

use super::*;
use rand::SeedableRng;

fn spaces() -> (Space, Space, Space) {
    let obs = Space::box1(vec![-1.0; 3], vec![1.0; 3]);
    (
        obs,
        Space::discrete(4),
        Space::box1(vec![-2.0; 2], vec![2.0; 2]),
    )
}

/// `[log-prob, entropy, value]` of one observation and action by the candle
/// graph ([`ActorCritic::evaluate`]).
fn evaluate_one(net: &ActorCritic, theta: &[f32], obs: &[f32], action: &[f32]) -> [f32; 3] {
    let vars = net.vars(theta).unwrap();
    let ev = net
        .evaluate(
            &vars,
            &net.obs_tensor(obs, 1).unwrap(),
            &net.actions_tensor(action, 1).unwrap(),
        )
        .unwrap();
    [ev.log_prob, ev.entropy, ev.value].map(|t| t.to_vec1::<f32>().unwrap()[0])
}

#[test]
fn plain_forward_matches_candle_forward() {
    let (obs_s, disc, cont) = spaces();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(3);
    for act_s in [disc, cont] {
        let cfg = NetConfig {
            hidden_sizes: vec![8, 5],
            log_std_init: -0.3,
            ..NetConfig::default()
        };
        let net = ActorCritic::new(&cfg, &obs_s, &act_s).unwrap();
        let mut theta = net.init_params(&mut rng);
        // Perturb so the output layer is not ~0 and biases are not 0.
        for v in theta.iter_mut() {
            *v += rng.random_range(-0.3..0.3);
        }
        let obs = [0.3f32, -0.7, 0.1];
        let (a, logp) = net.act(&theta, &obs, false, &mut rng);
        let [lp, _, v] = evaluate_one(&net, &theta, &obs, &a);
        assert!((lp - logp).abs() < 1e-5, "{lp} vs {logp}");
        assert!((v - net.value(&theta, &obs)).abs() < 1e-5);
    }
}

#[test]
fn value_of_an_encoder_network_goes_through_the_encoder() {
    let cfg = NetConfig {
        encoder: EncoderKind::Thesis,
        hidden_sizes: vec![],
        ..NetConfig::default()
    };
    let obs_s = Space::box_uniform(0.0, 1.0, vec![16, 16, 2]);
    let net = ActorCritic::new(&cfg, &obs_s, &Space::discrete(2)).unwrap();
    let theta = net.init_params(&mut rand_chacha::ChaCha8Rng::seed_from_u64(0));
    let obs: Vec<f32> = (0..16 * 16 * 2).map(|i| (i % 7) as f32 / 7.0).collect();
    let want = net.value_batch(&theta, &obs, 1).unwrap()[0];
    assert_eq!(net.value(&theta, &obs), want);
}

#[test]
fn gaussian_log_prob_and_entropy_match_closed_form() {
    // N(mu, sigma²) with mu = actor output; hand formula:
    // log p = −½((a−mu)/σ)² − log σ − ½ log 2π, H = ½ + ½ log 2π + log σ.
    let (obs_s, _, cont) = spaces();
    let cfg = NetConfig {
        log_std_init: 0.5,
        ..NetConfig::default()
    };
    let net = ActorCritic::new(&cfg, &obs_s, &cont).unwrap();
    let mut rng = rand_chacha::ChaCha8Rng::seed_from_u64(0);
    let theta = net.init_params(&mut rng);
    let obs = [0.1f32, 0.2, 0.3];
    let mu = net.actor_output(&theta, &obs);
    let a = [1.0f32, -0.5];
    let [lp, ent, _] = evaluate_one(&net, &theta, &obs, &a);
    let sigma = 0.5f64.exp();
    let want: f64 = (0..2)
        .map(|i| {
            let z = (a[i] as f64 - mu[i] as f64) / sigma;
            -0.5 * z * z - 0.5 - 0.5 * (2.0 * std::f64::consts::PI).ln()
        })
        .sum();
    let h = 2.0 * (0.5 + 0.5 * (2.0 * std::f64::consts::PI).ln() + 0.5);
    assert!((lp as f64 - want).abs() < 1e-5);
    assert!((ent as f64 - h).abs() < 1e-5);
}
