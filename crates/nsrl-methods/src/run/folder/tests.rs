//! Tests of the run folder: the lock, rows read back, the event file and
//! replay after a torn write.

use super::*;
use crate::run::tensorboard::read_scalars;

#[test]
fn a_locked_folder_is_refused_with_its_owner() {
    let dir = std::env::temp_dir().join(format!("nsrl-lock-{}", std::process::id()));
    let first = FolderLock::acquire(&dir).unwrap();
    let e = FolderLock::acquire(&dir).unwrap_err().to_string();
    assert!(
        e.contains("in use") && e.contains(&format!("pid {}", std::process::id())),
        "{e}"
    );
    drop(first);
    let again = FolderLock::acquire(&dir).unwrap();
    drop(again);
    std::fs::remove_dir_all(&dir).unwrap();
}

fn episode(i: u64) -> EpisodeRow {
    EpisodeRow {
        episode: i,
        env_step: 10 * (i + 1),
        update: i / 2,
        stage: (i / 3) as usize,
        ret: 0.1 + i as f64,
        length: 10,
    }
}

/// Logs episodes `0..n` with an update after every second one and a
/// change declared at the second update.
fn log_run(logs: &mut RunLogs, n: u64) {
    for i in 0..n {
        logs.episode(&episode(i)).unwrap();
        if i % 2 == 1 {
            let u = i / 2 + 1;
            logs.update(u, 10 * (i + 1), i + 1, &[1.0 / 3.0, -(u as f64)])
                .unwrap();
            if u == 2 {
                logs.detection(&DetectionRow {
                    update: u,
                    episode: i + 1,
                    env_step: 10 * (i + 1),
                    p_value: Some(1e-7),
                    score: None,
                    extent: Some(0.5),
                })
                .unwrap();
            }
        }
    }
    logs.flush().unwrap();
}

#[test]
fn rows_parse_back_from_their_lines() {
    let e = episode(4);
    assert_eq!(EpisodeRow::parse(&e.line()), Some(e));
    let d = DetectionRow {
        update: 3,
        episode: 9,
        env_step: 1000,
        p_value: None,
        score: Some(2.5),
        extent: None,
    };
    assert_eq!(d.line(), "3,9,1000,,2.5,");
    assert_eq!(DetectionRow::parse(&d.line()), Some(d));
    // A p-value of 3.8e-65 (a MiniGrid detection) in 22 characters, not
    // 85, and read back exactly.
    let tiny = DetectionRow {
        p_value: Some(3.7892712258298724e-65),
        score: Some(1e-5),
        extent: Some(-2.5e17),
        ..d
    };
    assert_eq!(
        tiny.line(),
        "3,9,1000,3.7892712258298724e-65,0.00001,-2.5e17"
    );
    assert_eq!(DetectionRow::parse(&tiny.line()), Some(tiny));
    assert_eq!(EpisodeRow::parse("1,2,3"), None);
    assert_eq!(DetectionRow::parse("1,2,3,x,,"), None);
}

#[test]
fn the_event_file_holds_each_row_once_however_the_run_resumes() {
    let dir = std::env::temp_dir().join(format!("nsrl-runlogs-{}", std::process::id()));
    let _ = std::fs::remove_dir_all(&dir);
    std::fs::create_dir_all(&dir).unwrap();
    let metrics = ["losses/a".to_string(), "losses/b".to_string()];
    let tb = dir.join(TB_DIR).join(TB_FILE);
    let mut logs = RunLogs::open(&dir, &metrics).unwrap();
    log_run(&mut logs, 6);
    drop(logs);
    let whole = read_scalars(&tb);
    // 6 episodes, 3 updates, 1 detection, in the order they were logged.
    assert_eq!(whole.len(), 10);
    assert_eq!(
        whole[0],
        (
            10,
            vec![
                ("charts/episodic_return".into(), 0.1f32),
                ("charts/episodic_length".into(), 10.0),
                ("ground_truth/stage".into(), 0.0),
            ]
        )
    );
    assert_eq!(
        whole[2],
        (
            20,
            vec![
                ("losses/a".into(), (1.0f64 / 3.0) as f32),
                ("losses/b".into(), -1.0)
            ]
        )
    );
    assert_eq!(
        whole[6],
        (
            40,
            vec![
                ("detect/change".into(), 4.0),
                ("detect/p_value".into(), 1e-7f32),
                ("detect/extent".into(), 0.5),
            ]
        )
    );

    // A rerun from the seed: the kept rows are written at opening (by
    // env step, which is the order they were logged in) and not again
    // when regenerated.
    let mut logs = RunLogs::open(&dir, &metrics).unwrap();
    log_run(&mut logs, 6);
    drop(logs);
    let rerun = read_scalars(&tb);
    assert_eq!(rerun, whole);

    // Killed after 3 episodes (the event file had them all), rerun.
    let cut = |name: &str, n: usize| {
        let p = dir.join(name);
        let t = std::fs::read_to_string(&p).unwrap();
        let keep: Vec<&str> = t.lines().take(n + 1).collect();
        std::fs::write(&p, keep.join("\n") + "\n").unwrap();
    };
    cut("episodes.csv", 3);
    cut("updates.csv", 1);
    cut("detections.csv", 0);
    let mut logs = RunLogs::open(&dir, &metrics).unwrap();
    assert_eq!(read_scalars(&tb).len(), 4);
    log_run(&mut logs, 6);
    drop(logs);
    assert_eq!(read_scalars(&tb), whole);

    // Continued from a checkpoint: kept rows skipped, new ones appended.
    let mut logs = RunLogs::open(&dir, &metrics).unwrap();
    logs.skip_kept();
    for i in 6..8 {
        logs.episode(&episode(i)).unwrap();
    }
    logs.flush().unwrap();
    drop(logs);
    let cont = read_scalars(&tb);
    assert_eq!(cont.len(), 12);
    assert_eq!(cont[..10], whole[..]);
    assert_eq!(cont[11].0, 80);

    // A kept row that is not a row of its file is refused, naming it.
    std::fs::write(
        dir.join("episodes.csv"),
        format!("{EPISODES_HEADER}\n0,10,0,0,x,10\n"),
    )
    .unwrap();
    let e = RunLogs::open(&dir, &metrics).err().unwrap().to_string();
    assert!(e.contains("episodes.csv line 2"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}

#[test]
fn replay_checks_kept_rows_and_drops_a_torn_line() {
    let dir = std::env::temp_dir().join(format!("nsrl-replay-{}", std::process::id()));
    std::fs::create_dir_all(&dir).unwrap();
    let p = dir.join("log.csv");
    std::fs::write(&p, "a,b\n1,2\n3,4\n5,").unwrap();
    let mut log = ReplayLog::open(&p, "a,b").unwrap();
    assert_eq!(log.kept(), ["1,2", "3,4"]);
    log.row("1,2").unwrap();
    let e = log.row("3,5").unwrap_err().to_string();
    assert!(
        e.contains("line 3") && e.contains("not reproducible"),
        "{e}"
    );
    let mut log = ReplayLog::open(&p, "a,b").unwrap();
    for r in ["1,2", "3,4", "5,6"] {
        log.row(r).unwrap();
    }
    log.flush().unwrap();
    assert_eq!(std::fs::read_to_string(&p).unwrap(), "a,b\n1,2\n3,4\n5,6\n");
    let e = ReplayLog::open(&p, "a,c").unwrap_err().to_string();
    assert!(e.contains("header"), "{e}");
    std::fs::remove_dir_all(&dir).unwrap();
}
