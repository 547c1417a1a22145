//! Network and PPO settings per skill: `paper` (the supplementary table's
//! inputs, recurrent cores and environment counts, for GPUs) and
//! `cpu-small` (the same structure at an eighth of the pixels per side…
//! quarter for PointNav, and narrower, for CPU runs and tests).

use crate::nets::{NetConfig, RnnKind};
use crate::ppo::PpoParams;

#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum Skill {
    PointNav,
    Explore,
    Reacher,
    E2e,
}

impl Skill {
    pub fn name(self) -> &'static str {
        match self {
            Skill::PointNav => "pointnav",
            Skill::Explore => "explore",
            Skill::Reacher => "reacher",
            Skill::E2e => "e2e",
        }
    }
}

impl std::str::FromStr for Skill {
    type Err = String;
    fn from_str(s: &str) -> Result<Skill, String> {
        Ok(match s {
            "pointnav" => Skill::PointNav,
            "explore" => Skill::Explore,
            "reacher" => Skill::Reacher,
            "e2e" => Skill::E2e,
            _ => {
                return Err(format!(
                    "unknown skill {s:?} (pointnav, explore, reacher, e2e)"
                ))
            }
        })
    }
}

/// What the skill's observation holds besides the image.
#[derive(Clone, Copy, Debug, PartialEq, Eq, serde::Serialize, serde::Deserialize)]
pub struct ImageInputs {
    pub rgb: bool,
    pub depth: bool,
    pub goal_mask: bool,
    /// An egocentric crop of the agent's own map after the camera planes
    /// (`mapcrop`; the `cpu-small-map` presets). Left out of the JSON when
    /// off, so the other presets' config bytes stay as they were.
    #[serde(default, skip_serializing_if = "std::ops::Not::not")]
    pub map: bool,
}

const RGBD: ImageInputs = ImageInputs {
    rgb: true,
    depth: true,
    goal_mask: false,
    map: false,
};
const DEPTH_AND_GOAL_MASK: ImageInputs = ImageInputs {
    rgb: false,
    depth: true,
    goal_mask: true,
    map: false,
};

#[derive(Clone, Debug, PartialEq, serde::Serialize, serde::Deserialize)]
pub struct Preset {
    pub name: String,
    pub skill: Skill,
    pub image: ImageInputs,
    pub net: NetConfig,
    pub ppo: PpoParams,
    /// Environments per worker.
    pub envs: usize,
}

pub const PRESETS: &[&str] = &["cpu-small", "cpu-small-depth", "cpu-small-map", "paper"];

impl Preset {
    /// What the network reads, in words (the results table's "inputs").
    pub fn inputs(&self) -> String {
        let mut planes = Vec::new();
        match (self.image.rgb, self.image.depth) {
            (true, true) => planes.push("RGBD"),
            (true, false) => planes.push("RGB"),
            (false, true) => planes.push("depth"),
            (false, false) => {}
        }
        if self.image.goal_mask {
            planes.push("goal mask");
        }
        if self.image.map {
            planes.push("own-map crop");
        }
        let vector = match self.skill {
            Skill::PointNav => "point goal",
            Skill::E2e => "GPS + compass, goal category",
            _ => "GPS + compass",
        };
        format!(
            "{} {} × {}; {vector}",
            planes.join(" + "),
            self.net.width,
            self.net.height
        )
    }
}

/// Vector inputs: PointNav the point goal (ρ, cos φ, sin φ); the others
/// GPS (2) and compass (cos, sin).
fn vector_inputs(skill: Skill) -> usize {
    match skill {
        Skill::PointNav => 3,
        _ => 4,
    }
}

/// Preset `name` for `skill`, or why there is none.
pub fn preset_for(name: &str, skill: Skill) -> Result<Preset, String> {
    preset(name, skill).ok_or_else(|| format!("unknown preset {name:?} ({})", PRESETS.join(", ")))
}

/// `cpu-small-depth` and `cpu-small-map` are `cpu-small` without RGB (the
/// virtual buildings' flat colours are not a reconstruction's), the
/// second with the map crop. The crop's goal plane draws the point goal
/// (PointNav), the mapped goal cells (GoalReacher, E2E) or nothing
/// (Explore: the frontier is where free meets unknown); a map-reading E2E
/// also reads the goal mask its map's goal cells come from.
pub fn preset(name: &str, skill: Skill) -> Option<Preset> {
    let (paper, no_rgb, map) = match name {
        "paper" => (true, false, false),
        "cpu-small" => (false, false, false),
        "cpu-small-depth" => (false, true, false),
        "cpu-small-map" => (false, true, true),
        _ => return None,
    };
    // The supplementary table: input, recurrent core, environments.
    let (mut image, (w, h), rnn, layers, envs) = match skill {
        Skill::PointNav => (RGBD, (160, 120), RnnKind::Lstm, 2, 22),
        Skill::Explore => (RGBD, (320, 240), RnnKind::Gru, 2, 20),
        Skill::Reacher => (DEPTH_AND_GOAL_MASK, (128, 96), RnnKind::Lstm, 1, 28),
        // Not in the table: the E2E baseline as habitat's ObjectNav
        // baseline, RGBD with the goal category embedded.
        Skill::E2e => (RGBD, (160, 120), RnnKind::Lstm, 2, 22),
    };
    image.map = map;
    image.rgb &= !no_rgb;
    image.goal_mask |= map && skill == Skill::E2e;
    let channels = image.rgb as usize * 3
        + image.depth as usize
        + image.goal_mask as usize
        + if map { crate::mapcrop::MAP_CHANNELS } else { 0 };
    let (w, h, base, compress, visual, hidden, envs) = if paper {
        (w, h, 32, 32, 512, 512, envs)
    } else {
        let div = if skill == Skill::Explore { 8 } else { 4 };
        (w / div, h / div, 8, 16, 128, 128, 8)
    };
    Some(Preset {
        name: name.to_string(),
        skill,
        image,
        net: NetConfig {
            channels,
            width: w,
            height: h,
            base_channels: base,
            compress_channels: compress,
            visual_features: visual,
            vector_inputs: vector_inputs(skill),
            vector_features: 32,
            action_features: 32,
            categories: if skill == Skill::E2e {
                scene::vocab::OBJECTNAV_CATEGORIES.len()
            } else {
                0
            },
            category_features: 32,
            rnn,
            rnn_layers: layers,
            hidden,
            actions: 4,
            stop_bias: -5.0,
        },
        // The lr 2.5e-4 for the paper's runs (10⁵ updates); a
        // 30-minute CPU run has ~2,000 updates, and at 2.5e-4 AdamW moved
        // the weights too little to leave the first policy in 50 k steps.
        ppo: PpoParams {
            lr: if paper { 2.5e-4 } else { 1e-3 },
            ..PpoParams::default()
        },
        envs,
    })
}

#[cfg(test)]
mod tests {
    use super::*;
    use crate::tasks::TaskParams;

    #[test]
    fn a_map_reading_explore_covers_an_objectnav_episode() {
        let plain = preset_for("cpu-small", Skill::Explore).unwrap();
        let map = preset_for("cpu-small-map", Skill::Explore).unwrap();
        // Depth and the crop's three planes; no RGB (cpu-small-map).
        assert_eq!((map.net.channels, plain.net.channels), (4, 4));
        assert!(map.image.map && !map.image.rgb);
        let (p, m) = (TaskParams::for_preset(&plain), TaskParams::for_preset(&map));
        assert_eq!((p.explore_budget, p.agent_map), (120, false));
        assert_eq!((m.explore_budget, m.agent_map), (500, true));
        // The other map-reading skills keep their skill's task.
        let pointnav = preset_for("cpu-small-map", Skill::PointNav).unwrap();
        let t = TaskParams::for_preset(&pointnav);
        assert_eq!(t.explore_budget, 120);
        assert!(t.agent_map);
    }

    #[test]
    fn a_map_reading_e2e_reads_depth_the_goal_mask_and_the_crop() {
        let plain = preset_for("cpu-small", Skill::E2e).unwrap();
        let map = preset_for("cpu-small-map", Skill::E2e).unwrap();
        // RGBD for the paper's; depth, goal mask and three crop planes.
        assert_eq!((plain.net.channels, map.net.channels), (4, 5));
        assert!(map.image.goal_mask && map.image.map && !map.image.rgb);
        assert_eq!(map.net.categories, plain.net.categories);
        assert_eq!(
            map.inputs(),
            "depth + goal mask + own-map crop 40 × 30; GPS + compass, goal category"
        );
        // An ObjectNav episode's task, with the map kept and a tenth of
        // Explore's reward for the floor it uncovers before the goal.
        let t = TaskParams::for_preset(&map);
        assert_eq!(
            (t.max_steps, t.agent_map, t.coverage_reward),
            (500, true, 0.1)
        );
        assert_eq!(TaskParams::for_preset(&plain).coverage_reward, 0.0);
        assert_eq!(
            TaskParams::for_preset(&preset_for("cpu-small-map", Skill::Explore).unwrap())
                .coverage_reward,
            0.0
        );
        assert!(crate::tasks::has_teacher(Skill::E2e, true));
    }
}
