#[test]
fn scratch_bench() {
    for n in [1usize, 2, 8, 32] {
        let r = nsrl_envs::gym::bench("gym:CartPole-v1", 100_000, n).unwrap().unwrap();
        eprintln!("{}", serde_json::to_string(&r).unwrap());
    }
}
