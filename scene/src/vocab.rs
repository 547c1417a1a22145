//! Shared vocabulary: Habitat's 21 ObjectNav goal categories (HM3D/MP3D
//! ObjectNav-v1) with their mpcat40 indices, and the room types:
//! Matterport3D's region labels (the `.house` files' one-letter codes),
//! spelled as words.

pub const OBJECTNAV_CATEGORIES: [(&str, u32); 21] = [
    ("chair", 3),
    ("table", 5),
    ("picture", 6),
    ("cabinet", 7),
    ("cushion", 8),
    ("sofa", 10),
    ("bed", 11),
    ("chest_of_drawers", 13),
    ("plant", 14),
    ("sink", 15),
    ("toilet", 18),
    ("stool", 19),
    ("towel", 20),
    ("tv_monitor", 22),
    ("shower", 23),
    ("bathtub", 25),
    ("counter", 26),
    ("fireplace", 27),
    ("gym_equipment", 33),
    ("seating", 34),
    ("clothes", 38),
];

/// Matterport3D's 42 mpcat40 classes, by index (`mpcat40.tsv`).
pub const MPCAT40: [&str; 42] = [
    "void",
    "wall",
    "floor",
    "chair",
    "door",
    "table",
    "picture",
    "cabinet",
    "cushion",
    "window",
    "sofa",
    "bed",
    "curtain",
    "chest_of_drawers",
    "plant",
    "sink",
    "stairs",
    "ceiling",
    "toilet",
    "stool",
    "towel",
    "mirror",
    "tv_monitor",
    "shower",
    "column",
    "bathtub",
    "counter",
    "fireplace",
    "lighting",
    "beam",
    "railing",
    "shelving",
    "blinds",
    "gym_equipment",
    "seating",
    "board_panel",
    "furniture",
    "appliances",
    "clothes",
    "objects",
    "misc",
    "unlabeled",
];

/// The mpcat40 classes an annotated object may be: all but the room's own
/// surfaces (wall, floor, ceiling) and the no-labels (void, unlabeled).
pub fn mpcat40_objects() -> impl Iterator<Item = &'static str> {
    MPCAT40
        .iter()
        .copied()
        .filter(|c| !matches!(*c, "void" | "wall" | "floor" | "ceiling" | "unlabeled"))
}

pub fn mpcat40_index(name: &str) -> Option<u32> {
    MPCAT40.iter().position(|c| *c == name).map(|i| i as u32)
}

/// The position of `name` among the 21 ObjectNav categories.
pub fn objectnav_index(name: &str) -> Option<usize> {
    OBJECTNAV_CATEGORIES.iter().position(|(c, _)| *c == name)
}

/// Matterport3D region codes (ASCII `.house` 1.1, `R` lines) and names.
pub const HOUSE_CODES: &[(char, &str)] = &[
    ('a', "bathroom"),
    ('b', "bedroom"),
    ('c', "closet"),
    ('d', "dining room"),
    ('e', "entryway"),
    ('f', "family room"),
    ('g', "garage"),
    ('h', "hallway"),
    ('i', "library"),
    ('j', "laundry room"),
    ('k', "kitchen"),
    ('l', "living room"),
    ('m', "meeting room"),
    ('n', "lounge"),
    ('o', "office"),
    ('p', "porch"),
    ('r', "rec room"),
    ('s', "stairs"),
    ('t', "toilet"),
    ('u', "utility room"),
    ('v', "tv room"),
    ('w', "workout room"),
    ('x', "outdoor"),
    ('y', "balcony"),
    ('z', "other room"),
    ('B', "bar"),
    ('C', "classroom"),
    ('D', "dining booth"),
    ('S', "spa"),
    ('Z', "junk"),
];

/// What a room is called before anyone or anything typed it.
pub const UNKNOWN: &str = "unknown";

/// The region name of a `.house` code (`-`: unlabeled → `unknown`).
pub fn house_code(c: char) -> Option<&'static str> {
    if c == '-' {
        return Some(UNKNOWN);
    }
    HOUSE_CODES.iter().find(|(k, _)| *k == c).map(|(_, n)| *n)
}

/// All room types a landmark may carry.
pub fn room_types() -> impl Iterator<Item = &'static str> {
    HOUSE_CODES.iter().map(|(_, n)| *n).chain([UNKNOWN])
}

/// The vocabulary's spelling of `name` (case, `_`/`-` for spaces, and the
/// long Matterport3D names such as "laundryroom/mudroom" accepted).
pub fn normalise(name: &str) -> Option<&'static str> {
    let n = name.trim().to_lowercase().replace(['_', '-'], " ");
    let first = n.split('/').next().unwrap_or("").trim().to_string();
    let squash = |s: &str| s.replace(' ', "");
    room_types()
        .find(|t| *t == n || *t == first || squash(t) == squash(&first))
        .or(match squash(&first).as_str() {
            "tv" => Some("tv room"),
            "foyer" | "lobby" => Some("entryway"),
            "bath" => Some("bathroom"),
            "hall" | "corridor" => Some("hallway"),
            "mudroom" => Some("laundry room"),
            "gym" | "exercise" => Some("workout room"),
            "game" | "rec" => Some("rec room"),
            "conferenceroom" => Some("meeting room"),
            "toolroom" => Some("utility room"),
            "terrace" | "deck" | "driveway" => Some("porch"),
            "sauna" => Some("spa"),
            "unlabeled" | "none" | "" => Some(UNKNOWN),
            _ => None,
        })
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn objectnav_indices_are_mpcat40s() {
        for (c, k) in OBJECTNAV_CATEGORIES {
            assert_eq!(mpcat40_index(c), Some(k), "{c}");
        }
        assert_eq!(mpcat40_objects().count(), 37);
    }

    #[test]
    fn names_and_codes() {
        assert_eq!(house_code('j'), Some("laundry room"));
        assert_eq!(house_code('S'), Some("spa"));
        assert_eq!(house_code('-'), Some(UNKNOWN));
        assert_eq!(house_code('q'), None);
        assert_eq!(normalise("LivingRoom"), Some("living room"));
        assert_eq!(normalise("laundryroom/mudroom"), Some("laundry room"));
        assert_eq!(normalise("dining_room"), Some("dining room"));
        assert_eq!(normalise("Bathroom"), Some("bathroom"));
        assert_eq!(normalise("spaceship"), None);
    }
}
