//! Page-Hinkley and ADWIN against river (`river.drift`): alarm indices on
//! the committed streams of `scripts/gen_detect_reference.py`
//! (tests/data/river_streams.json: river's own doc stream and Gaussian mean,
//! variance and two-change streams). Page-Hinkley is checked against river
//! 0.27 (and 0.21, identical); ADWIN against river 0.21's Cython ADWIN, which
//! nsrl ports (river 0.27's Rust rewrite alarms earlier on two streams:
//! 1535 vs 1599 on `gauss-shift`, 831 vs 895 on `gauss-down`, and once on
//! `gauss-var`, where 0.21 does not).

use nsrl_detect::detectors::{adwin::AdwinConfig, page_hinkley::PageHinkleyConfig};
use serde_json::Value;

/// (name, values, Page-Hinkley alarms, ADWIN alarms).
type Stream = (String, Vec<f64>, Vec<u64>, Vec<u64>);

fn streams() -> Vec<Stream> {
    let s = std::fs::read_to_string(concat!(
        env!("CARGO_MANIFEST_DIR"),
        "/tests/data/river_streams.json"
    ))
    .unwrap();
    let v: Value = serde_json::from_str(&s).unwrap();
    v["streams"]
        .as_array()
        .unwrap()
        .iter()
        .map(|s| {
            let ints = |k: &str| {
                s[k].as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_u64().unwrap())
                    .collect()
            };
            (
                s["name"].as_str().unwrap().to_string(),
                s["x"]
                    .as_array()
                    .unwrap()
                    .iter()
                    .map(|x| x.as_f64().unwrap())
                    .collect(),
                {
                    let a: Vec<u64> = ints("page_hinkley");
                    assert_eq!(a, ints("page_hinkley_river_0_21_0"));
                    a
                },
                ints("adwin_river_0_21_0"),
            )
        })
        .collect()
}

#[test]
fn page_hinkley_alarms_where_river_does() {
    for (name, x, want, _) in streams() {
        let mut ph = PageHinkleyConfig::river().build(0).unwrap();
        let got: Vec<u64> = x
            .iter()
            .enumerate()
            .filter_map(|(i, &v)| ph.update(v).changed.then_some(i as u64))
            .collect();
        assert_eq!(got, want, "stream {name}");
    }
}

#[test]
fn adwin_alarms_where_river_does() {
    for (name, x, _, want) in streams() {
        let mut ad = AdwinConfig::default().build(0).unwrap();
        let got: Vec<u64> = x
            .iter()
            .enumerate()
            .filter_map(|(i, &v)| ad.update(v).changed.then_some(i as u64))
            .collect();
        assert_eq!(got, want, "stream {name}");
    }
}
