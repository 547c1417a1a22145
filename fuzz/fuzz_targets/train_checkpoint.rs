#![no_main]
//! Any bytes as a training checkpoint's `state.json` (and a run's
//! `config.json`): parsing and validation must return, never panic.
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let _ = serde_json::from_slice::<hlpo_rl::train::TrainConfig>(data);
    let skill = hlpo_rl::presets::Skill::Explore;
    let preset = hlpo_rl::presets::preset("cpu-small", skill).unwrap();
    let config = hlpo_rl::train::TrainConfig {
        task: hlpo_rl::tasks::TaskParams::for_skill(skill),
        preset,
        workers: 1,
        seed: 0,
        steps: 1,
        checkpoint_every: 1,
        window: 100,
        init_sha256: None,
    };
    let _ = hlpo_rl::train::Checkpoint::parse(data, &config, 2, 3);
});
