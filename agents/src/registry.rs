//! Every agent `hlpo eval --agent` knows, from one table.

use crate::agent::{Agent, AgentContext};
use crate::classical::{Oracle, Random};
use crate::controller::{Hlpo, Variant};

/// One agent `hlpo eval --agent` knows: the one table every list of agents
/// (the CLI's check and help, the pipeline's runs, in this order) is read
/// from.
pub struct AgentEntry {
    pub name: &'static str,
    pub about: &'static str,
    /// The trained policies (`--policy SKILL=RUN`) it needs; none: classical.
    pub policies: &'static [&'static str],
    build: fn(seed: u64, episode: &str, ctx: &AgentContext) -> Box<dyn Agent>,
}

fn hlpo_classical(variant: Variant, ctx: &AgentContext) -> Box<dyn Agent> {
    Box::new(Hlpo::new(
        variant,
        ctx.room_stats.clone(),
        ctx.params.clone(),
    ))
}

fn hlpo_trained(
    name: &str,
    variant: Variant,
    seed: u64,
    episode: &str,
    ctx: &AgentContext,
) -> Box<dyn Agent> {
    // Keyed by the skill the controller calls (`pointnav-map` plays
    // `pointnav`).
    let policies = policies_needed(name)
        .iter()
        .filter_map(|k| Some((policy_skill(k).to_string(), ctx.policies.get(*k)?.clone())))
        .collect();
    let mut h = Hlpo::new(variant, ctx.room_stats.clone(), ctx.params.clone());
    // Only its own skills trained: HLPO(Map)'s PointNav stays on the map
    // even when a PointNav run is given for the other agents.
    h.use_policies(name, policies, seed, episode);
    Box::new(h)
}

pub const REGISTRY: &[AgentEntry] = &[
    AgentEntry {
        name: "oracle",
        about: "privileged: follows the simulator's geodesic field",
        policies: &[],
        build: |_, _, _| Box::new(Oracle::default()),
    },
    AgentEntry {
        name: "random",
        about: "uniform random actions",
        policies: &[],
        build: |seed, episode, _| Box::new(Random::new(seed, episode)),
    },
    AgentEntry {
        name: "hlpo-map",
        about: "HLPO, PointNav on the given map",
        policies: &[],
        build: |_, _, ctx| hlpo_classical(Variant::Map, ctx),
    },
    AgentEntry {
        name: "hlpo-plan",
        about: "HLPO, classical skills on its own map",
        policies: &[],
        build: |_, _, ctx| hlpo_classical(Variant::Plan, ctx),
    },
    AgentEntry {
        name: "planning",
        about: "the Planning baseline (no landmarks)",
        policies: &[],
        build: |_, _, ctx| hlpo_classical(Variant::Planning, ctx),
    },
    AgentEntry {
        name: "hlpo",
        about: "HLPO with the trained skills",
        policies: &["pointnav", "explore", "reacher"],
        build: |seed, episode, ctx| hlpo_trained("hlpo", Variant::Plan, seed, episode, ctx),
    },
    AgentEntry {
        name: "hlpo-mapcrop",
        about: "HLPO with the trained skills, its PointNav and GoalReacher also reading a crop of its own map (a named variant, not the paper's inputs)",
        policies: &["pointnav-map", "explore", "reacher-map"],
        build: |seed, episode, ctx| hlpo_trained("hlpo-mapcrop", Variant::Plan, seed, episode, ctx),
    },
    AgentEntry {
        name: "hlpo-map-rl",
        about: "HLPO(Map) with trained Explore and GoalReacher",
        policies: &["explore", "reacher"],
        build: |seed, episode, ctx| hlpo_trained("hlpo-map-rl", Variant::Map, seed, episode, ctx),
    },
    AgentEntry {
        name: "hlpo-map-rl-mapcrop",
        about: "HLPO(Map) with trained Explore and the GoalReacher that also reads a crop of its own map (a named variant)",
        policies: &["explore", "reacher-map"],
        build: |seed, episode, ctx| {
            hlpo_trained("hlpo-map-rl-mapcrop", Variant::Map, seed, episode, ctx)
        },
    },
    AgentEntry {
        name: "2rl",
        about: "the 2RL baseline: trained Explore and GoalReacher",
        policies: &["explore", "reacher"],
        build: |seed, episode, ctx| hlpo_trained("2rl", Variant::Planning, seed, episode, ctx),
    },
    AgentEntry {
        name: "2rl-mapcrop",
        about: "the 2RL baseline with an Explore and a GoalReacher that also read a crop of their own map (a named variant, not the paper's inputs)",
        policies: &["explore-map", "reacher-map"],
        build: |seed, episode, ctx| hlpo_trained("2rl-mapcrop", Variant::Planning, seed, episode, ctx),
    },
    AgentEntry {
        name: "e2e-rl",
        about: "the end-to-end RL baseline",
        policies: &["e2e"],
        build: |seed, episode, ctx| ctx.policies["e2e"].clone().into_agent(seed, episode),
    },
    AgentEntry {
        name: "e2e-mapcrop",
        about: "the end-to-end RL baseline reading a crop of its own map and the goal mask (a named variant, not the paper's inputs)",
        policies: &["e2e-map"],
        build: |seed, episode, ctx| ctx.policies["e2e-map"].clone().into_agent(seed, episode),
    },
];

/// The registry's entry for `name`.
pub fn entry(name: &str) -> Option<&'static AgentEntry> {
    REGISTRY.iter().find(|e| e.name == name)
}

/// Every agent's name, comma-separated (for messages).
pub fn names() -> String {
    REGISTRY
        .iter()
        .map(|e| e.name)
        .collect::<Vec<_>>()
        .join(", ")
}

/// `--agent`'s help: every agent with what it is.
pub fn help() -> String {
    let list: Vec<String> = REGISTRY
        .iter()
        .map(|e| {
            if e.policies.is_empty() {
                format!("{} ({})", e.name, e.about)
            } else {
                format!(
                    "{} ({}; --policy {})",
                    e.name,
                    e.about,
                    e.policies.join(", ")
                )
            }
        })
        .collect();
    format!("Agent name(s), comma-separated: {}", list.join("; "))
}

/// The trained policies (`--policy SKILL=RUN`) an agent needs.
pub fn policies_needed(name: &str) -> &'static [&'static str] {
    entry(name).map_or(&[], |e| e.policies)
}

/// The skill a policy key plays: `pointnav-map`, `explore-map`,
/// `reacher-map` and `e2e-map` (skills that also read a crop of their own
/// map) are a `pointnav`, an `explore`, a `reacher` and an `e2e`; the other
/// keys are skill names.
pub fn policy_skill(key: &str) -> &str {
    key.strip_suffix("-map").unwrap_or(key)
}

/// Whether a policy key names a map-reading run (`cpu-small-map`).
pub fn policy_reads_map(key: &str) -> bool {
    key.ends_with("-map")
}

/// One trained skill a models folder may ship: policy key and preset (its
/// run folder is `PRESET/SKILL/`, SKILL the skill the key plays).
pub struct ShippedRun {
    pub key: &'static str,
    pub preset: &'static str,
}

impl ShippedRun {
    /// The skill the run trained (`policy_skill` of its key).
    pub fn skill(&self) -> &'static str {
        policy_skill(self.key)
    }

    /// The run folder inside the models folder.
    pub fn dir(&self) -> String {
        format!("{}/{}", self.preset, self.skill())
    }
}

/// Where each policy key's shipped run lives (`models/README.md`).
pub const SHIPPED: &[ShippedRun] = &[
    ShippedRun {
        key: "pointnav",
        preset: "cpu-small",
    },
    ShippedRun {
        key: "explore",
        preset: "cpu-small",
    },
    ShippedRun {
        key: "reacher",
        preset: "cpu-small",
    },
    ShippedRun {
        key: "pointnav-map",
        preset: "cpu-small-map",
    },
    ShippedRun {
        key: "explore-map",
        preset: "cpu-small-map",
    },
    ShippedRun {
        key: "reacher-map",
        preset: "cpu-small-map",
    },
    ShippedRun {
        key: "e2e-map",
        preset: "cpu-small-map",
    },
];

/// The entries of `SHIPPED` whose `config.json` and `model.bpk` the
/// models folder's `SHA256SUMS` lists (digests are checked at load); empty
/// when the folder has no manifest, an error naming a broken one.
pub fn shipped_runs(models: &std::path::Path) -> Result<Vec<&'static ShippedRun>, String> {
    // The manifest read once per preset, not once per run.
    let mut listed: std::collections::BTreeMap<&str, Vec<String>> = Default::default();
    let mut out = Vec::new();
    for r in SHIPPED {
        if !listed.contains_key(r.preset) {
            listed.insert(r.preset, scene::checksums::listed_runs(models, r.preset)?);
        }
        if listed[r.preset].iter().any(|s| s == r.skill()) {
            out.push(r);
        }
    }
    Ok(out)
}

/// Every policy key some agent needs, in the registry's order (each once).
pub fn policy_keys() -> Vec<&'static str> {
    let mut keys: Vec<&'static str> = Vec::new();
    for k in REGISTRY.iter().flat_map(|e| e.policies) {
        if !keys.contains(k) {
            keys.push(k);
        }
    }
    keys
}

/// A fresh agent for one episode; `None` for an unknown agent or one whose
/// policies `ctx` lacks.
pub fn make(name: &str, seed: u64, episode: &str, ctx: &AgentContext) -> Option<Box<dyn Agent>> {
    factory(name, ctx).map(|f| f(seed, episode))
}

/// The factory `eval::run` takes for agent `name`: `None` for an unknown
/// agent or one whose policies `ctx` lacks.
pub fn factory<'a>(
    name: &str,
    ctx: &'a AgentContext,
) -> Option<Box<crate::eval::AgentFactory<'a>>> {
    let e = entry(name)?;
    if !e.policies.iter().all(|k| ctx.policies.contains_key(*k)) {
        return None;
    }
    Some(Box::new(move |seed, episode| (e.build)(seed, episode, ctx)))
}
