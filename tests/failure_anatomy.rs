//! `examples/failure_anatomy.rs` as a user meets it: a bad argument or a missing policy is one
//! error line and exit code 2. (`cargo test` builds the examples beside the test binaries.)

mod common;

use common::assert_input_error;
use std::path::PathBuf;
use std::process::Command;

fn example() -> PathBuf {
    // target/<profile>/deps/<this test> → target/<profile>/examples/failure_anatomy
    let exe = std::env::current_exe().unwrap();
    let dir = exe.parent().and_then(|d| d.parent()).unwrap();
    let bin = dir.join("examples").join("failure_anatomy");
    assert!(bin.exists(), "{} not built", bin.display());
    bin
}

#[test]
fn bad_arguments_and_a_missing_policy_are_one_error_line_with_exit_code_2() {
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/approach2");
    for (args, must) in [
        (vec![shipped, "abc"], "EPISODES"),
        (vec![shipped, "0"], "EPISODES"),
        (vec![shipped, "10", "x"], "SEED"),
        (vec![shipped, "10", "1", "wind"], "`current`"),
        (vec!["/nonexistent/policy"], "POLICY"),
    ] {
        let o = Command::new(example()).args(&args).output().unwrap();
        assert_input_error(&o, &["failure_anatomy", must]);
    }
}

#[test]
fn the_shipped_policy_lists_each_failed_episode_and_counts_them() {
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/approach2");
    let o = Command::new(example())
        .args([shipped, "64"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let rows = out.lines().skip(1).filter(|l| !l.starts_with('#')).count();
    let counted: u32 = out
        .lines()
        .filter_map(|l| l.strip_prefix("# "))
        .map(|l| l.rsplit(' ').next().unwrap().parse::<u32>().unwrap())
        .sum();
    assert!(out.starts_with("episode cause vehicle"), "{out}");
    assert_eq!(rows as u32, counted, "one row per counted failure: {out}");
}

#[test]
fn an_obstacle_collision_row_says_what_stood_around_it() {
    // 400 standard episodes of the shipped approach-2 policy hold a few obstacle collisions; every
    // row, whatever its cause, has the header's ten columns.
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/approach2");
    let o = Command::new(example())
        .args([shipped, "400"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let header: Vec<&str> = out.lines().next().unwrap().split(' ').collect();
    assert_eq!(header.len(), 10, "{out}");
    assert_eq!(&header[7..], ["in_range", "gap_m", "circle_r_m"]);
    let mut obstacle_rows = 0;
    for l in out.lines().skip(1).filter(|l| !l.starts_with('#')) {
        let f: Vec<&str> = l.split(' ').collect();
        assert_eq!(f.len(), 10, "{l}");
        if f[1] == "obstacle" {
            obstacle_rows += 1;
            // The obstacle it hit is within sonar range of the vehicle that hit it.
            let in_range: u32 = f[7].parse().unwrap();
            assert!(in_range >= 1, "{l}");
            let r: f32 = f[9].parse().unwrap();
            assert!(r > 0.0, "{l}");
        } else {
            assert_eq!(&f[7..], ["-", "-", "-"], "{l}");
        }
    }
    assert!(obstacle_rows > 0, "no obstacle collision to check: {out}");
}

#[test]
fn the_error_concentration_pools_as_trainer_eval_and_trims_below_it() {
    // The `##` lines' pooled RMS is `trainer eval`'s on the same episodes; the trimmed RMS drops the
    // worst episodes, so it cannot exceed the pooled one, and those carry at least their 5 %.
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/approach2");
    let o = Command::new(example())
        .args([shipped, "200"])
        .output()
        .unwrap();
    assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
    let out = String::from_utf8(o.stdout).unwrap();
    let e = Command::new(env!("CARGO_BIN_EXE_trainer"))
        .args(["eval", "--policy", shipped, "--episodes", "200", "--json"])
        .output()
        .unwrap();
    assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
    let eval: serde_json::Value = serde_json::from_slice(&e.stdout).unwrap();
    for (name, key) in [
        ("dist_rms_m", "formation_dist_rmse_m"),
        ("angle_rms_deg", "formation_angle_rmse_deg"),
    ] {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("## {name} ")))
            .unwrap_or_else(|| panic!("no {name} line: {out}"));
        let field = |k: &str| -> f64 {
            line.split(' ')
                .find_map(|f| f.strip_prefix(&format!("{k}=")))
                .unwrap_or_else(|| panic!("no {k} in {line}"))
                .parse()
                .unwrap()
        };
        let want = eval[key].as_f64().unwrap();
        assert!(
            (field("pooled") - want).abs() < 1e-3,
            "{line} against {want}"
        );
        assert!(field("trimmed5") <= field("pooled"), "{line}");
        assert!((0.05..=1.0).contains(&field("worst5_share")), "{line}");
        assert!(field("successful") > 0.0, "{line}");
    }
    // The split by the leader's turning covers the same samples: its two parts, weighted by their
    // shares, give back the pooled angle RMS.
    let field = |line: &str, k: &str| -> f64 {
        let line = out
            .lines()
            .find(|l| l.starts_with(&format!("## {line} ")))
            .unwrap_or_else(|| panic!("no {line} line: {out}"));
        line.split(' ')
            .find_map(|f| f.strip_prefix(&format!("{k}=")))
            .unwrap_or_else(|| panic!("no {k} in {line}"))
            .parse()
            .unwrap()
    };
    let share = field("angle_by_leader_turn", "steady_share");
    assert!(share > 0.0 && share < 1.0, "{out}");
    let steady = field("angle_by_leader_turn", "steady_rms_deg");
    let turning = field("angle_by_leader_turn", "turning_rms_deg");
    let pooled = (share * steady * steady + (1.0 - share) * turning * turning).sqrt();
    let want = eval["formation_angle_rmse_deg"].as_f64().unwrap();
    assert!(
        (pooled - want).abs() < 0.05,
        "{pooled} against {want}: {out}"
    );
    // So does the split by what the slots asked of the followers' speed, over the plant's
    // steady speed range; the shipped policy's leader turns harder than some slot can follow.
    let share = field("angle_by_slot_speed", "beyond_share");
    assert!(share > 0.0 && share < 1.0, "{out}");
    let reach = field("angle_by_slot_speed", "reachable_rms_deg");
    let beyond = field("angle_by_slot_speed", "beyond_rms_deg");
    let pooled = ((1.0 - share) * reach * reach + share * beyond * beyond).sqrt();
    assert!(
        (pooled - want).abs() < 0.05,
        "{pooled} against {want}: {out}"
    );
    assert!(
        field("angle_by_slot_speed", "slot_speed_p95") > 1.36,
        "{out}"
    );
    assert!(out.contains("v_range=1.36..2.83"), "{out}");
}

#[test]
fn with_baseline_the_classical_controller_flies_the_same_episodes() {
    // `--baseline` flies `trainer eval --baseline`'s episodes on the policy's config: the pooled
    // angle RMS is the one trainer reports for the baseline, not the policy's.
    let shipped = concat!(env!("CARGO_MANIFEST_DIR"), "/policies/approach2");
    let pooled = |args: &[&str]| -> f64 {
        let o = Command::new(example()).args(args).output().unwrap();
        assert!(o.status.success(), "{}", String::from_utf8_lossy(&o.stderr));
        let out = String::from_utf8(o.stdout).unwrap();
        out.lines()
            .find_map(|l| l.strip_prefix("## angle_rms_deg pooled="))
            .and_then(|l| l.split(' ').next())
            .unwrap_or_else(|| panic!("no angle line: {out}"))
            .parse()
            .unwrap()
    };
    let eval = |extra: &[&str]| -> f64 {
        let e = Command::new(env!("CARGO_BIN_EXE_trainer"))
            .args(["eval", "--episodes", "100", "--json"])
            .args(extra)
            .output()
            .unwrap();
        assert!(e.status.success(), "{}", String::from_utf8_lossy(&e.stderr));
        let v: serde_json::Value = serde_json::from_slice(&e.stdout).unwrap();
        v["formation_angle_rmse_deg"].as_f64().unwrap()
    };
    let base = pooled(&[shipped, "100", "20261212", "--baseline"]);
    let learned = pooled(&[shipped, "100"]);
    assert!(
        (base - eval(&["--baseline", "--approach", "2"])).abs() < 1e-3,
        "{base}"
    );
    assert!(
        (learned - eval(&["--policy", shipped])).abs() < 1e-3,
        "{learned}"
    );
    assert!(
        (base - learned).abs() > 0.1,
        "the same numbers: {base} {learned}"
    );
}
