//! The fuzz suite: mutated configs, scenario files and `simulate` schedules (key deletions, type
//! swaps, over-long and short arrays, extreme and non-finite numbers, byte-order marks, huge
//! counts, torn text), generated from a fixed seed, through the real parsers and validators, and on
//! to a few steps of the environment where they validate. Each case must either be accepted or give
//! exactly one non-empty error line; none may panic, allocate more than [`ALLOC_BOUND`] at once, or
//! take longer than [`TIME_BOUND`].
//!
//! `SHOAL_FUZZ_CASES=N` sets the cases per input kind (default 3000, a few seconds in
//! `cargo test --release`); `SHOAL_FUZZ_SEED=S` another seed. Counts go to stdout
//! (`cargo test --release --test fuzz -- --nocapture`).

use std::alloc::{GlobalAlloc, Layout, System};
use std::cell::Cell;
use std::panic::{AssertUnwindSafe, catch_unwind};
use std::time::{Duration, Instant};

use rand::rngs::StdRng;
use rand::{Rng, SeedableRng};
use shoal::config::Config;
use shoal::sim::env::BatchedEnv;

/// The largest single allocation a case may make.
const ALLOC_BOUND: usize = 512 << 20;
/// The longest a case may take (a hang bound, not a speed goal).
const TIME_BOUND: Duration = Duration::from_secs(5);

thread_local! {
    static LARGEST: Cell<usize> = const { Cell::new(0) };
}

/// The system allocator, recording the largest request of each thread.
struct Recording;

unsafe impl GlobalAlloc for Recording {
    unsafe fn alloc(&self, layout: Layout) -> *mut u8 {
        let _ = LARGEST.try_with(|l| l.set(l.get().max(layout.size())));
        // Refuse (as an out-of-memory would) instead of letting a case touch gigabytes.
        if layout.size() > 4 * ALLOC_BOUND {
            return std::ptr::null_mut();
        }
        unsafe { System.alloc(layout) }
    }
    unsafe fn dealloc(&self, ptr: *mut u8, layout: Layout) {
        unsafe { System.dealloc(ptr, layout) }
    }
    unsafe fn realloc(&self, ptr: *mut u8, layout: Layout, new_size: usize) -> *mut u8 {
        let _ = LARGEST.try_with(|l| l.set(l.get().max(new_size)));
        if new_size > 4 * ALLOC_BOUND {
            return std::ptr::null_mut();
        }
        unsafe { System.realloc(ptr, layout, new_size) }
    }
}

#[global_allocator]
static ALLOC: Recording = Recording;

#[derive(Default, Debug)]
struct Tally {
    cases: usize,
    accepted: usize,
    clean_errors: usize,
    other: Vec<String>,
}

impl Tally {
    /// Runs one case: `f` returns Ok (accepted) or the error text.
    fn run(&mut self, input: &str, f: impl FnOnce() -> Result<(), String>) {
        self.cases += 1;
        LARGEST.with(|l| l.set(0));
        let t = Instant::now();
        let r = catch_unwind(AssertUnwindSafe(f));
        let took = t.elapsed();
        let largest = LARGEST.with(|l| l.get());
        let short: String = input.chars().take(400).collect();
        match r {
            Err(_) => self.other.push(format!("panic on: {short:?}")),
            Ok(_) if largest > ALLOC_BOUND => self
                .other
                .push(format!("allocated {largest} bytes at once on: {short:?}")),
            Ok(_) if took > TIME_BOUND => self.other.push(format!("took {took:?} on: {short:?}")),
            Ok(Ok(())) => self.accepted += 1,
            Ok(Err(e)) if !e.trim().is_empty() && !e.contains('\n') => {
                if std::env::var_os("SHOAL_FUZZ_SHOW").is_some() {
                    println!("  error: {e}");
                }
                self.clean_errors += 1
            }
            Ok(Err(e)) => self
                .other
                .push(format!("not one error line ({e:?}) on: {short:?}")),
        }
    }

    fn report(&self, kind: &str) {
        println!(
            "fuzz {kind}: {} cases, {} accepted, {} clean one-line errors, {} other",
            self.cases,
            self.accepted,
            self.clean_errors,
            self.other.len()
        );
        for o in self.other.iter().take(10) {
            println!("  {o}");
        }
        assert!(
            self.other.is_empty(),
            "{kind}: {} bad cases",
            self.other.len()
        );
        assert!(
            self.accepted > 0 && self.clean_errors > 0,
            "{kind}: the mutations must reach both outcomes"
        );
    }
}

fn cases() -> usize {
    std::env::var("SHOAL_FUZZ_CASES")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(3000)
}

fn rng(salt: u64) -> StdRng {
    let seed = std::env::var("SHOAL_FUZZ_SEED")
        .ok()
        .and_then(|s| s.parse().ok())
        .unwrap_or(20261216u64);
    StdRng::seed_from_u64(seed ^ salt)
}

/// Numbers that break naive code.
const EXTREMES: [f64; 16] = [
    0.0,
    -0.0,
    -1.0,
    1.0,
    1e-30,
    -1e-30,
    3e38,
    -3e38,
    1e300,
    f64::NAN,
    f64::INFINITY,
    f64::NEG_INFINITY,
    1e9,
    4294967296.0,
    0.5,
    65536.0,
];
const BIG_INTS: [i64; 8] = [
    0,
    -1,
    1,
    1_000_000_000,
    i64::MAX,
    i64::MIN,
    16_777_217,
    4_294_967_296,
];

fn random_value(r: &mut StdRng, depth: u32) -> toml::Value {
    use toml::Value as V;
    match r.random_range(0..9) {
        0 => V::String(["", "paper", "left", "x", "\u{feff}", "nan"][r.random_range(0..6)].into()),
        1 => V::Boolean(r.random()),
        2 | 3 => V::Integer(BIG_INTS[r.random_range(0..BIG_INTS.len())]),
        4 | 5 => V::Float(EXTREMES[r.random_range(0..EXTREMES.len())]),
        6 if depth < 2 => V::Array(
            (0..r.random_range(0..5))
                .map(|_| random_value(r, depth + 1))
                .collect(),
        ),
        7 if depth < 2 => {
            let mut t = toml::Table::new();
            t.insert("speed".into(), random_value(r, depth + 1));
            V::Table(t)
        }
        _ => V::Float(r.random_range(-1e4..1e4)),
    }
}

/// Every path to a value in `t` (tables and arrays descended into).
fn paths(v: &toml::Value, prefix: &mut Vec<PathStep>, out: &mut Vec<Vec<PathStep>>) {
    out.push(prefix.clone());
    match v {
        toml::Value::Table(t) => {
            for (k, x) in t {
                prefix.push(PathStep::Key(k.clone()));
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        toml::Value::Array(a) => {
            for (i, x) in a.iter().enumerate() {
                prefix.push(PathStep::Index(i));
                paths(x, prefix, out);
                prefix.pop();
            }
        }
        _ => {}
    }
}

#[derive(Clone, Debug)]
enum PathStep {
    Key(String),
    Index(usize),
}

fn at<'a>(v: &'a mut toml::Value, path: &[PathStep]) -> &'a mut toml::Value {
    path.iter().fold(v, |v, s| match (s, v) {
        (PathStep::Key(k), toml::Value::Table(t)) => t.get_mut(k).expect("path"),
        (PathStep::Index(i), toml::Value::Array(a)) => &mut a[*i],
        _ => unreachable!("paths come from the value"),
    })
}

/// One structural mutation of `doc` at a random place.
fn mutate(doc: &mut toml::Value, r: &mut StdRng) {
    let mut all = Vec::new();
    paths(doc, &mut Vec::new(), &mut all);
    let path = all[r.random_range(0..all.len())].clone();
    let (parent_path, last) = match path.split_last() {
        Some((l, p)) => (p.to_vec(), Some(l.clone())),
        None => (Vec::new(), None),
    };
    match r.random_range(0..8) {
        // Delete the key (or array element).
        0 => {
            if let Some(last) = last {
                match (at(doc, &parent_path), last) {
                    (toml::Value::Table(t), PathStep::Key(k)) => {
                        t.remove(&k);
                    }
                    (toml::Value::Array(a), PathStep::Index(i)) => {
                        a.remove(i);
                    }
                    _ => {}
                }
            }
        }
        // Lengthen an array.
        1 => {
            if let toml::Value::Array(a) = at(doc, &path) {
                let extra = a.first().cloned().unwrap_or(toml::Value::Float(1.0));
                for _ in 0..r.random_range(1..4) {
                    a.push(extra.clone());
                }
            }
        }
        // Shorten an array.
        2 => {
            if let toml::Value::Array(a) = at(doc, &path) {
                a.pop();
            }
        }
        // An unknown key.
        3 => {
            if let toml::Value::Table(t) = at(doc, &parent_path) {
                t.insert("unknown_key".into(), random_value(r, 0));
            }
        }
        // A huge (or negative) count where a count goes.
        4 => {
            const COUNTS: [&str; 10] = [
                "envs",
                "episodes",
                "replay_size",
                "steps",
                "count",
                "max_steps",
                "batch_size",
                "eval_episodes",
                "hidden",
                "obstacle_slots",
            ];
            let counts: Vec<&Vec<PathStep>> = all
                .iter()
                .filter(
                    |p| matches!(p.last(), Some(PathStep::Key(k)) if COUNTS.contains(&k.as_str())),
                )
                .collect();
            if !counts.is_empty() {
                let p = counts[r.random_range(0..counts.len())].clone();
                let big = toml::Value::Integer(BIG_INTS[r.random_range(0..BIG_INTS.len())]);
                match at(doc, &p) {
                    toml::Value::Array(a) => a.iter_mut().for_each(|x| *x = big.clone()),
                    x => *x = big,
                }
            } else if let toml::Value::Table(t) = at(doc, &parent_path) {
                t.insert("episodes".into(), toml::Value::Integer(1_000_000_000));
            }
        }
        // Any other value: type swaps, extremes, non-finite numbers, tables and arrays.
        _ => {
            if !path.is_empty() {
                *at(doc, &path) = random_value(r, 0);
            }
        }
    }
}

/// Text-level damage: a byte-order mark, a torn end, a stray character, a duplicated line.
fn damage(text: &str, r: &mut StdRng) -> String {
    let mut s = text.to_string();
    match r.random_range(0..6) {
        0 => s.insert(0, '\u{feff}'),
        1 => {
            let mut cut = r.random_range(0..=s.len());
            while !s.is_char_boundary(cut) {
                cut -= 1;
            }
            s.truncate(cut);
        }
        2 => {
            let mut at = r.random_range(0..=s.len());
            while !s.is_char_boundary(at) {
                at -= 1;
            }
            s.insert(
                at,
                ['[', ']', '=', '"', ',', '\n', '\0', 'é'][r.random_range(0..8)],
            );
        }
        3 => {
            let lines: Vec<&str> = s.lines().collect();
            if !lines.is_empty() {
                let i = r.random_range(0..lines.len());
                let mut out: Vec<&str> = lines.clone();
                out.insert(i, lines[i]);
                s = out.join("\n");
            }
        }
        _ => {}
    }
    s
}

fn seeds(dir: &str, ext: &str) -> Vec<String> {
    let root = std::path::Path::new(env!("CARGO_MANIFEST_DIR")).join(dir);
    let mut out: Vec<String> = std::fs::read_dir(root)
        .unwrap()
        .map(|e| e.unwrap().path())
        .filter(|p| p.extension().is_some_and(|e| e == ext))
        .map(|p| std::fs::read_to_string(p).unwrap())
        .collect();
    out.sort();
    out
}

fn mutated_toml(seed_texts: &[String], r: &mut StdRng) -> String {
    let text = &seed_texts[r.random_range(0..seed_texts.len())];
    let mut doc = toml::Value::Table(text.parse::<toml::Table>().expect("seed parses"));
    for _ in 0..r.random_range(1..4) {
        mutate(&mut doc, r);
    }
    let out = toml::to_string(&doc).unwrap_or_else(|_| text.clone());
    if r.random_range(0..4) == 0 {
        damage(&out, r)
    } else {
        out
    }
}

/// A few decisions of a small batch under an accepted configuration.
fn step_a_little(cfg: &Config) -> Result<(), String> {
    let mut cfg = cfg.clone();
    cfg.envs = cfg.envs.min(4);
    cfg.train.replay_size = cfg.train.replay_size.max(cfg.envs as u64 * 16);
    let mut env = BatchedEnv::new(&cfg, cfg.envs as usize, 1).map_err(|e| e.to_string())?;
    let a = vec![0.3f32; cfg.envs as usize * cfg.num_vehicles() * 2];
    for _ in 0..3 {
        env.step(&a);
    }
    Ok(())
}

#[test]
fn mutated_configs_validate_or_give_one_error_line() {
    let mut seed_texts = seeds("configs", "toml");
    seed_texts.push(shoal::config::EMBEDDED_DEFAULT.to_string());
    let mut r = rng(1);
    let mut tally = Tally::default();
    for _ in 0..cases() {
        let text = mutated_toml(&seed_texts, &mut r);
        tally.run(&text, || {
            let cfg = Config::from_toml(&text, "fuzz.toml").map_err(|e| e.to_string())?;
            let mut needs = shoal::train::budget::training_needs(&cfg);
            needs.push(shoal::sim::env::memory_need(
                &cfg,
                cfg.envs as usize,
                "envs",
            ));
            shoal::memory::check(&needs, Some(24e9), "fuzz.toml").map_err(|e| e.to_string())?;
            step_a_little(&cfg)
        });
    }
    tally.report("configs");
}

#[test]
fn mutated_scenario_files_validate_or_give_one_error_line() {
    let seed_texts = seeds("scenarios", "toml");
    let base = Config::default();
    let mut r = rng(2);
    let mut tally = Tally::default();
    for _ in 0..cases() {
        let text = mutated_toml(&seed_texts, &mut r);
        tally.run(&text, || {
            let list =
                shoal::eval::scenario::parse(&text, "fuzz.toml").map_err(|e| e.to_string())?;
            // Pose and step the first few the way `trainer eval` does.
            for s in list.iter().take(3) {
                let cfg = s.config(&base, "fuzz.toml").map_err(|e| e.to_string())?;
                let episodes = s.episodes_or(2, &cfg).min(2);
                let mut env = BatchedEnv::new(&cfg, episodes, 1).map_err(|e| e.to_string())?;
                s.apply(&mut env);
                let a = vec![0.0f32; episodes * cfg.num_vehicles() * 2];
                env.step(&a);
            }
            Ok(())
        });
    }
    tally.report("scenario files");
}

#[test]
fn mutated_simulate_schedules_validate_or_give_one_error_line() {
    let plant = shoal::sim::simulate::plant_of(shoal::sim::vehicle::Preset::Paper);
    let rows = [
        "t_end,x_prop,rudder_deg",
        "10,3.64,0",
        "20,8,10",
        "30,13,-20",
        "40,3,20",
        "0.05,5,0",
        "3e38,5,0",
        "1e7,5,0",
        "nan,5,0",
        "50,14,0",
        "60,5,25",
        "70,5",
        "80,5,0,1",
        "",
        "# comment",
        "inf,5,0",
        "-5,5,0",
        "\u{feff}t_end,x_prop,rudder_deg",
    ];
    let dts = [
        0.1f32,
        0.01,
        0.05,
        1.0,
        0.5,
        0.1,
        1e-3,
        1e-7,
        1e-30,
        0.0,
        -0.1,
        2.0,
        f32::NAN,
    ];
    let mut r = rng(3);
    let mut tally = Tally::default();
    for _ in 0..cases() {
        // Half the schedules are well formed apart from the odd damaged row.
        let well_formed = r.random_range(0..2) == 0;
        let n = if well_formed { 0 } else { r.random_range(0..7) };
        let mut text: Vec<String> = (0..n)
            .map(|_| rows[r.random_range(0..rows.len())].to_string())
            .collect();
        if well_formed || r.random_range(0..3) == 0 {
            // Increasing times of random size.
            let mut t = 0.0f64;
            for _ in 0..r.random_range(1..5) {
                t += [0.01, 0.1, 1.0, 5.0, 20.0, 100.0, 1e5, 1e9][r.random_range(0..8)];
                let (thrust, rudder) = if well_formed {
                    (r.random_range(3.0..13.0), r.random_range(-20.0..20.0))
                } else {
                    (r.random_range(2.0..14.0), r.random_range(-25.0..25.0))
                };
                text.push(format!("{t},{thrust},{rudder}"));
            }
        }
        let text = if well_formed && r.random_range(0..2) == 0 {
            text.join("\n")
        } else {
            damage(&text.join("\n"), &mut r)
        };
        let dt = if well_formed {
            dts[r.random_range(0..6)]
        } else {
            dts[r.random_range(0..dts.len())]
        };
        let input = format!("dt {dt}: {text}");
        tally.run(&input, || {
            // The CLI's own bound on --dt, then the parser, then a bounded integration.
            if !(dt.is_finite()
                && (shoal::sim::simulate::MIN_DT..=shoal::sim::simulate::MAX_DT).contains(&dt))
            {
                return Err(format!(
                    "--dt: must be in [{}, {}] s (got {dt})",
                    shoal::sim::simulate::MIN_DT,
                    shoal::sim::simulate::MAX_DT
                ));
            }
            let sched = shoal::sim::simulate::parse_schedule(&text, "fuzz.csv", dt)
                .map_err(|e| e.to_string())?;
            let t_end = sched.last().unwrap().t_end as f64;
            let steps = (t_end / dt as f64).round();
            assert!(
                steps <= shoal::sim::simulate::MAX_STEPS as f64,
                "the step bound holds"
            );
            // Stream at most 20 000 rows into a sink (a real run streams to a file).
            let mut sink = Vec::new();
            let short: Vec<_> = sched
                .iter()
                .map(|s| shoal::sim::simulate::Segment {
                    t_end: s.t_end.min(2000.0 * dt),
                    ..*s
                })
                .collect();
            shoal::sim::simulate::write(
                &mut sink,
                &plant,
                &short,
                dt,
                (0.1, 1.0),
                "fuzz.csv",
                "sink",
            )
            .map_err(|e| e.to_string())
        });
    }
    tally.report("simulate schedules");
}
