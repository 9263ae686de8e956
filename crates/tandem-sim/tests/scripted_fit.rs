//! End-to-end sanity: a scripted controller fits the shoe in the simulated world.

use tandem_sim::scripted::{Phase, Scripted};
use tandem_sim::*;

#[test]
fn scripted_controller_fits_the_garment() {
    let profile = UserProfile {
        speed: Speed::Quick,
        informative: false,
    };
    let mut w = World::new(
        WorldConfig::default(),
        profile,
        UserParams::calm(),
        Faults::default(),
        1,
    )
    .unwrap();
    let mut s = Scripted::new(0.25);
    let mut max_force = 0.0f64;
    while w.time() < 40.0 && s.phase() != Phase::Done {
        let c = s.command(&w);
        let r = w.step(&c);
        max_force = max_force.max(r.contact_force);
    }
    eprintln!(
        "t = {:.2}, phase {:?}, place {:?}, fitted {}, ins {:?}, stats {:?}, max force {max_force}",
        w.time(),
        s.phase(),
        w.garment_place(),
        w.is_fitted(),
        w.insertion(),
        w.stats()
    );
    for e in w.events() {
        eprintln!("{e:?}");
    }
    assert_eq!(s.phase(), Phase::Done);
    assert!(w.is_fitted());
}
