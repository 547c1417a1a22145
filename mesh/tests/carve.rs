//! Free-space carving on a virtual scan, against its truth: which records
//! hit people is known from `truth.json`.

use ingest::{ReadOptions, ScanFile};
use mesh::carve::{carve, CarveParams, SetupCloud};
use serde_json::Value;

#[test]
fn people_are_carved_and_the_building_is_not() {
    let d = tempfile::tempdir().unwrap();
    let cfg = scans::Config {
        seed: 21,
        rooms: 5,
        setups: Some(10),
        resolution_mm: 60.0,
        people: 3,
        ptx: false,
        truth_density: 10.0,
    };
    scans::run(&cfg, d.path(), &|_| {}, &|_| {}).unwrap();
    let truth: Value =
        serde_json::from_slice(&std::fs::read(d.path().join("truth/truth.json")).unwrap()).unwrap();
    let f = ScanFile::open(d.path().join("scans.e57"), &ReadOptions::default()).unwrap();
    // Per setup: points, whether each hit a person, scanner origin.
    type Labelled = (Vec<[f32; 3]>, Vec<bool>, [f64; 3]);
    let mut clouds: Vec<Labelled> = Vec::new();
    for (i, t) in truth["setups"].as_array().unwrap().iter().enumerate() {
        let rows = t["rows"].as_u64().unwrap();
        let runs: Vec<(u64, u64)> = t["people_runs"]
            .as_array()
            .unwrap()
            .iter()
            .map(|r| (r[0].as_u64().unwrap(), r[1].as_u64().unwrap()))
            .collect();
        let is_person = |rec: u64| runs.iter().any(|&(s, n)| rec >= s && rec < s + n);
        let (mut pts, mut person) = (Vec::new(), Vec::new());
        f.read_setup(i, i as u32, &ReadOptions::default(), &mut |c| {
            for (p, rc) in c.positions.iter().zip(&c.row_column) {
                pts.push(p.map(|v| v as f32));
                person.push(is_person(rc[1] as u64 * rows + rc[0] as u64));
            }
            Ok(())
        })
        .unwrap();
        clouds.push((pts, person, f.setups[i].pose.translation()));
    }
    let total_people: usize = clouds
        .iter()
        .map(|c| c.1.iter().filter(|&&p| p).count())
        .sum();
    assert!(
        total_people > 2000,
        "the scene has people in view: {total_people}"
    );
    let setups: Vec<SetupCloud> = clouds
        .iter()
        .map(|c| SetupCloud {
            origin: c.2,
            points: &c.0,
        })
        .collect();
    // Bins of 0.75°: twice the 6 mrad scan step.
    let carved = carve(
        &setups,
        &CarveParams {
            bin: 0.75f64.to_radians(),
            ..Default::default()
        },
    );
    let (mut people, mut people_seen, mut removed, mut removed_seen, mut statics, mut static_lost) =
        (0usize, 0, 0, 0, 0, 0);
    for ((c, k), o) in clouds.iter().zip(&carved.keep).zip(&carved.observed) {
        for ((&person, &kept), &seen) in c.1.iter().zip(k).zip(o) {
            if person {
                people += 1;
                people_seen += usize::from(seen);
                removed += usize::from(!kept);
                removed_seen += usize::from(!kept && seen);
            } else {
                statics += 1;
                static_lost += usize::from(!kept);
            }
        }
    }
    let share = |a: usize, b: usize| a as f64 / b.max(1) as f64;
    eprintln!(
        "people points {people}: removed {:.4}; of the {people_seen} another setup had in view, removed {:.4}; static lost {:.5} ({static_lost}/{statics})",
        share(removed, people),
        share(removed_seen, people_seen),
        share(static_lost, statics)
    );
    // What another scan contradicts goes; what only one setup saw cannot be judged.
    assert!(share(removed_seen, people_seen) >= 0.95);
    assert!(
        share(people_seen, people) > 0.7,
        "the setups overlap enough to judge most people points"
    );
    assert!(share(static_lost, statics) <= 0.01);
}
