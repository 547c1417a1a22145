//! Debug picture of a scene's navigability layers (not part of the tool).
fn main() {
    let path = std::env::args().nth(1).expect("glb");
    let (mesh, _) = ingest::read_mesh(&path).unwrap();
    let agent = landmarks::agent::Agent::default();
    let nav = landmarks::nav::build(&mesh, &agent, &Default::default()).unwrap();
    let l = &nav.levels[0];
    let mut img = image::RgbImage::new(nav.width as u32, nav.height as u32);
    let (mut nf, mut nr, mut nw, mut nn) = (0, 0, 0, 0);
    for i in 0..nav.width * nav.height {
        let c = if l.wall[i] {
            nw += 1;
            [0, 0, 0]
        } else if l.navigable[i] {
            nn += 1;
            [0, 160, 0]
        } else if !l.floor[i].is_nan() {
            nf += 1;
            [0, 0, 255]
        } else if l.room_space[i] {
            nr += 1;
            [255, 200, 0]
        } else {
            [255, 255, 255]
        };
        img.put_pixel(
            (i % nav.width) as u32,
            (i / nav.width) as u32,
            image::Rgb(c),
        );
    }
    println!(
        "levels {:?} wall {nw} nav {nn} floor-not-nav {nf} room-only {nr}",
        nav.levels.iter().map(|l| l.height).collect::<Vec<_>>()
    );
    img.save("/tmp/nav_debug.png").unwrap();
}
