//! The object-to-room statistic (`room_stats.json`, written by `roomstats`)
//! and room typing from the objects a room holds.
//!
//! Typing is naive Bayes. With presence counts (how many rooms of a type
//! hold the category at least once) it is Bernoulli: absent categories
//! count too, so an empty narrow room reads as a hallway rather than as the
//! commonest type. Without them, multinomial over the instance counts'
//! P(category | room type) with a flat prior.

use serde::{Deserialize, Serialize};

#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RoomStats {
    pub room_types: Vec<String>,
    pub categories: Vec<String>,
    /// Object instances per [room type][category].
    pub counts: Vec<Vec<f64>>,
    pub p_category_given_room: Vec<Vec<f64>>,
    pub p_room_given_category: Vec<Vec<f64>>,
    /// Rooms per type.
    #[serde(default)]
    pub rooms: Vec<f64>,
    /// Rooms of [type] holding [category] at least once.
    #[serde(default)]
    pub presence: Vec<Vec<f64>>,
    pub scenes: usize,
    /// Laplace smoothing used for the probabilities.
    #[serde(default = "default_alpha")]
    pub alpha: f64,
}

fn default_alpha() -> f64 {
    1.0
}

/// `room_stats.json` as `roomstats` writes it: the statistic (what
/// readers parse, [`RoomStats::parse`]; other keys are ignored there) and
/// what was kept apart. Written through a JSON value, so keys are sorted.
#[derive(Clone, Debug, Serialize, Deserialize, PartialEq)]
pub struct RoomStatsFile {
    /// Probabilities rounded to 6 decimals.
    #[serde(flatten)]
    pub stats: RoomStats,
    /// Rooms of [type] holding [category], as shares of the type's rooms.
    pub presence_share: Vec<Vec<f64>>,
    /// The categories' mpcat40 indices.
    pub mpcat40: Vec<u32>,
    /// Rooms typed `unknown`, and their instances per category.
    pub unknown_rooms: usize,
    pub unknown_counts: Vec<f64>,
    /// Instances of categories outside the statistic's, by name.
    pub other_categories: std::collections::BTreeMap<String, usize>,
    /// Rooms of room lists (BEHAVIOR-1K) whose type maps to no region, by
    /// their own type name.
    #[serde(default)]
    pub unmapped_room_types: std::collections::BTreeMap<String, usize>,
}

#[derive(Debug, thiserror::Error)]
#[error("room statistic: {0}")]
pub struct StatsError(pub String);

impl RoomStats {
    /// From typed rooms and the categories of the objects in each.
    pub fn from_rooms<'a>(
        room_types: &[String],
        categories: &[String],
        rooms: impl IntoIterator<Item = (&'a str, Vec<&'a str>)>,
        scenes: usize,
        alpha: f64,
    ) -> RoomStats {
        let (nt, nc) = (room_types.len(), categories.len());
        let mut counts = vec![vec![0.0; nc]; nt];
        let mut presence = vec![vec![0.0; nc]; nt];
        let mut per_type = vec![0.0; nt];
        for (t, cats) in rooms {
            let Some(ti) = room_types.iter().position(|x| x == t) else {
                continue;
            };
            per_type[ti] += 1.0;
            let mut seen = vec![false; nc];
            for c in cats {
                if let Some(ci) = categories.iter().position(|x| x == c) {
                    counts[ti][ci] += 1.0;
                    seen[ci] = true;
                }
            }
            for ci in 0..nc {
                if seen[ci] {
                    presence[ti][ci] += 1.0;
                }
            }
        }
        let p_category_given_room = counts
            .iter()
            .map(|row| {
                let total: f64 = row.iter().sum();
                row.iter()
                    .map(|&n| (n + alpha) / (total + alpha * nc as f64))
                    .collect()
            })
            .collect();
        let p_room_given_category = (0..nc)
            .map(|ci| {
                let total: f64 = (0..nt).map(|ti| counts[ti][ci]).sum();
                (0..nt)
                    .map(|ti| (counts[ti][ci] + alpha) / (total + alpha * nt as f64))
                    .collect()
            })
            .collect::<Vec<Vec<f64>>>();
        // Stored [room type][category] like the others.
        let p_room_given_category = (0..nt)
            .map(|ti| (0..nc).map(|ci| p_room_given_category[ci][ti]).collect())
            .collect();
        RoomStats {
            room_types: room_types.to_vec(),
            categories: categories.to_vec(),
            counts,
            p_category_given_room,
            p_room_given_category,
            rooms: per_type,
            presence,
            scenes,
            alpha,
        }
    }

    /// A `room_stats.json`, checked.
    pub fn parse(bytes: &[u8]) -> Result<RoomStats, StatsError> {
        let s: RoomStats = serde_json::from_slice(bytes)
            .map_err(|e| StatsError(format!("not a room statistic: {e}")))?;
        s.validate()?;
        Ok(s)
    }

    pub fn validate(&self) -> Result<(), StatsError> {
        let (nt, nc) = (self.room_types.len(), self.categories.len());
        if nt == 0 || nc == 0 {
            return Err(StatsError("no room types or no categories".into()));
        }
        for t in &self.room_types {
            if crate::vocab::normalise(t).is_none() {
                return Err(StatsError(format!("unknown room type `{t}`")));
            }
        }
        let shape = |name: &str, m: &Vec<Vec<f64>>| -> Result<(), StatsError> {
            if m.len() != nt || m.iter().any(|r| r.len() != nc) {
                return Err(StatsError(format!(
                    "`{name}` is not {nt} room types × {nc} categories"
                )));
            }
            if m.iter().flatten().any(|v| !v.is_finite() || *v < 0.0) {
                return Err(StatsError(format!(
                    "`{name}` holds a negative or non-finite value"
                )));
            }
            Ok(())
        };
        shape("counts", &self.counts)?;
        shape("p_category_given_room", &self.p_category_given_room)?;
        shape("p_room_given_category", &self.p_room_given_category)?;
        if !self.presence.is_empty() || !self.rooms.is_empty() {
            shape("presence", &self.presence)?;
            if self.rooms.len() != nt {
                return Err(StatsError(format!(
                    "`rooms` has {} entries for {nt} room types",
                    self.rooms.len()
                )));
            }
        }
        Ok(())
    }

    /// The share of rooms of `room_type` that hold `category` at least
    /// once, smoothed as typing smooths it; `None` without presence counts
    /// or for a type or category the statistic does not know, or a type
    /// it saw no room of (nothing to judge by).
    pub fn presence_share(&self, room_type: &str, category: &str) -> Option<f64> {
        let t = self.room_types.iter().position(|x| x == room_type)?;
        let c = self.categories.iter().position(|x| x == category)?;
        let counted = self.presence.get(t).is_some_and(|row| c < row.len());
        let seen = self.rooms.get(t).is_some_and(|&n| n > 0.0);
        (counted && seen).then(|| self.smoothed_presence(t, c))
    }

    /// (presence + α) / (rooms + 2α) of type index `t` and category index
    /// `c`: the Bernoulli typing's smoothing.
    fn smoothed_presence(&self, t: usize, c: usize) -> f64 {
        let a = self.alpha.max(1e-9);
        (self.presence[t][c] + a) / (self.rooms[t] + 2.0 * a)
    }

    /// How many of the statistic's rooms hold `category` at least once
    /// (0 for a category it does not know or without presence counts).
    pub fn rooms_holding(&self, category: &str) -> f64 {
        let Some(c) = self.categories.iter().position(|x| x == category) else {
            return 0.0;
        };
        self.presence.iter().filter_map(|row| row.get(c)).sum()
    }

    /// The most probable room type holding `categories`, with its posterior.
    pub fn classify(&self, categories: &[&str]) -> Option<(&str, f64)> {
        let nc = self.categories.len();
        let present: Vec<usize> = categories
            .iter()
            .filter_map(|c| self.categories.iter().position(|x| x == c))
            .collect();
        let a = self.alpha.max(1e-9);
        let total_rooms: f64 = self.rooms.iter().sum();
        let log_post: Vec<f64> = (0..self.room_types.len())
            .map(|t| {
                if !self.presence.is_empty() && total_rooms > 0.0 {
                    let n = self.rooms[t];
                    let prior = ((n + a) / (total_rooms + a * self.room_types.len() as f64)).ln();
                    let mut has = vec![false; nc];
                    for &c in &present {
                        has[c] = true;
                    }
                    prior
                        + (0..nc)
                            .map(|c| {
                                let p = self.smoothed_presence(t, c);
                                if has[c] {
                                    p.ln()
                                } else {
                                    (1.0 - p).ln()
                                }
                            })
                            .sum::<f64>()
                } else {
                    present
                        .iter()
                        .map(|&c| self.p_category_given_room[t][c].max(1e-12).ln())
                        .sum()
                }
            })
            .collect();
        let best = (0..log_post.len()).max_by(|&x, &y| log_post[x].total_cmp(&log_post[y]))?;
        let z: f64 = log_post.iter().map(|l| (l - log_post[best]).exp()).sum();
        Some((self.room_types[best].as_str(), 1.0 / z))
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn s(v: &[&str]) -> Vec<String> {
        v.iter().map(|x| x.to_string()).collect()
    }

    #[test]
    fn probabilities_by_hand_and_typing() {
        let types = s(&["bathroom", "hallway", "kitchen"]);
        let cats = s(&["toilet", "sink", "oven"]);
        let rooms = vec![
            ("bathroom", vec!["toilet", "sink"]),
            ("bathroom", vec!["toilet", "sink", "sink"]),
            ("bathroom", vec!["toilet"]),
            ("kitchen", vec!["sink", "oven"]),
            ("hallway", vec![]),
            ("hallway", vec![]),
        ];
        let st = RoomStats::from_rooms(&types, &cats, rooms, 1, 1.0);
        st.validate().unwrap();
        assert_eq!(st.counts[0], vec![3.0, 3.0, 0.0]);
        // P(sink | bathroom) = (3 + 1) / (6 + 3).
        assert!((st.p_category_given_room[0][1] - 4.0 / 9.0).abs() < 1e-12);
        // P(kitchen | oven) = (1 + 1) / (1 + 3).
        assert!((st.p_room_given_category[2][2] - 0.5).abs() < 1e-12);
        assert_eq!(st.presence[0][1], 2.0);
        assert_eq!(st.classify(&["toilet"]).unwrap().0, "bathroom");
        assert_eq!(st.classify(&["oven", "sink"]).unwrap().0, "kitchen");
        assert_eq!(st.classify(&[]).unwrap().0, "hallway");
        let (_, p) = st.classify(&["toilet", "sink"]).unwrap();
        assert!(p > 0.5 && p <= 1.0);
    }

    #[test]
    fn presence_share_by_hand() {
        let types = s(&["bathroom", "kitchen", "garage"]);
        let cats = s(&["toilet", "oven"]);
        let rooms = vec![
            ("bathroom", vec!["toilet"]),
            ("bathroom", vec!["toilet", "toilet"]),
            ("bathroom", vec![]),
            ("kitchen", vec!["oven"]),
        ];
        let st = RoomStats::from_rooms(&types, &cats, rooms, 1, 1.0);
        // Two of three bathrooms hold a toilet: (2 + 1) / (3 + 2).
        assert_eq!(st.presence_share("bathroom", "toilet"), Some(0.6));
        // No kitchen holds one: (0 + 1) / (1 + 2).
        assert_eq!(st.presence_share("kitchen", "toilet"), Some(1.0 / 3.0));
        // No garage seen, an unknown type or category: nothing to judge by.
        assert_eq!(st.presence_share("garage", "toilet"), None);
        assert_eq!(st.presence_share("attic", "toilet"), None);
        assert_eq!(st.presence_share("bathroom", "piano"), None);
        assert_eq!(st.rooms_holding("toilet"), 2.0);
        assert_eq!(st.rooms_holding("oven"), 1.0);
        assert_eq!(st.rooms_holding("piano"), 0.0);
    }

    #[test]
    fn validation_names_the_problem() {
        let mut st = RoomStats::from_rooms(
            &s(&["bedroom"]),
            &s(&["bed"]),
            vec![("bedroom", vec!["bed"])],
            1,
            1.0,
        );
        st.counts[0].push(1.0);
        assert!(st.validate().unwrap_err().to_string().contains("`counts`"));
        st.counts[0].pop();
        st.room_types[0] = "spaceship".into();
        assert!(st.validate().unwrap_err().to_string().contains("spaceship"));
    }
}
