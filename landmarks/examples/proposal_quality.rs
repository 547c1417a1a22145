//! Object proposals against the truth objects of virtual buildings:
//! recall of objects whose plan footprint is ≥ 0.25 m² at plan IoU ≥ 0.3,
//! and precision (proposals matched to any truth object), per category.
//! Without arguments on the truth meshes of seeds 1–24; given pairs
//! `SCENE TRUTH` (a `scan2scene build` folder and its `virtualscan` truth
//! folder), on the reconstructions.
//!
//! `cargo run --release -p landmarks --example proposal_quality -- [SCENE TRUTH]...`

use landmarks::body::Body;
use landmarks::nav::{self, NavParams};
use landmarks::propose::{self, ProposalQuality, ProposeParams};
use std::path::Path;

const MIN_FOOTPRINT: f64 = 0.25;
const MIN_IOU: f64 = 0.3;

fn add(total: &mut ProposalQuality, q: &ProposalQuality) {
    total.proposals += q.proposals;
    total.truth_counted += q.truth_counted;
    total.recalled += q.recalled;
    total.matched_proposals += q.matched_proposals;
    for (c, (r, n)) in &q.by_category {
        let e = total.by_category.entry(c.clone()).or_default();
        e.0 += r;
        e.1 += n;
    }
}

fn line(name: &str, q: &ProposalQuality) {
    println!(
        "{name:>10}: {} proposals, recall {}/{} = {:.3}, precision {}/{} = {:.3}",
        q.proposals,
        q.recalled,
        q.truth_counted,
        q.recall(),
        q.matched_proposals,
        q.proposals,
        q.precision()
    );
}

/// Each truth object's best plan IoU and the proposal giving it.
fn debug(p: &[propose::Proposal], objects: &[scene::objects::SceneObject]) {
    for o in objects {
        let Some(h) = o.half_extents else { continue };
        let tp = propose::box_plan(o.center, h, &o.rotation());
        let best = p
            .iter()
            .map(|x| (propose::convex_iou(&x.plan(), &tp), x))
            .max_by(|a, b| a.0.total_cmp(&b.0));
        println!(
            "  {} {} area {:.2} at ({:.2}, {:.2}) h {:.2}: best {:?}",
            o.id,
            o.category,
            propose::polygon_area(&tp),
            o.center[0],
            o.center[2],
            2.0 * h[1],
            best.map(|(iou, x)| (
                format!("{iou:.2}"),
                x.center,
                x.half_extents,
                x.footprint_m2
            ))
        );
    }
}

fn main() {
    let args: Vec<String> = std::env::args().skip(1).collect();
    let mut total = ProposalQuality::default();
    let params = ProposeParams::default();
    if args.is_empty() {
        for seed in 1..=24u64 {
            let t = scans::truth_scene(seed, 6 + (seed as usize % 5));
            let objects = scene::objects::parse(t.objects.to_string().as_bytes()).unwrap();
            let grid = nav::build(&t.mesh, &Body::default(), &NavParams::default()).unwrap();
            let p = propose::propose(&t.mesh, &grid, &params);
            let q = propose::evaluate(&p, &objects, MIN_FOOTPRINT, MIN_IOU);
            // PROPOSAL_DEBUG=<seed> (or =<scene folder>) prints every truth
            // object's best match.
            if std::env::var("PROPOSAL_DEBUG").is_ok_and(|s| s == seed.to_string()) {
                debug(&p, &objects);
            }
            line(&format!("seed {seed}"), &q);
            add(&mut total, &q);
        }
    } else {
        for pair in args.chunks(2) {
            let [scene_dir, truth] = pair else {
                panic!("arguments come in pairs: SCENE TRUTH");
            };
            let inputs = landmarks::auto::read_inputs(Path::new(scene_dir), None).unwrap();
            let objects = scene::objects::read(&Path::new(truth).join("objects.json")).unwrap();
            let grid = nav::build(&inputs.mesh, &Body::default(), &NavParams::default()).unwrap();
            let p = propose::propose(&inputs.mesh, &grid, &params);
            let q = propose::evaluate(&p, &objects, MIN_FOOTPRINT, MIN_IOU);
            if std::env::var("PROPOSAL_DEBUG").is_ok_and(|s| s == *scene_dir) {
                debug(&p, &objects);
            }
            line(scene_dir, &q);
            add(&mut total, &q);
        }
    }
    line("all", &total);
    for (c, (r, n)) in &total.by_category {
        println!("  {c}: {r}/{n}");
    }
}
