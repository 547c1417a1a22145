//! Shared vocabulary: Habitat's 21 ObjectNav goal categories (HM3D/MP3D
//! ObjectNav-v1) with their mpcat40 indices.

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
