//! The template's program at its default size: on the reversed motor, the PD reference alone pushes
//! the wrong way, while MAC, planning through the adapted ENN, makes the pendulum do what the
//! reference does on the nominal one.

use mac_custom_backend::{RunConfig, run};

#[test]
fn mac_beats_the_reference_alone_on_the_reversed_motor() {
    // The program's own sizes: a few seconds with the optimised dependencies of `make test`.
    let cfg = RunConfig::default();
    let report = run(&cfg, |_| {}).expect("the program runs");
    let reference = report.total(0, "reference alone").expect("row");
    let mac = report.total(0, "MAC").expect("row");
    eprintln!("{:?}", report.rows);
    // The reference alone spins the pendulum the wrong way (about −1 200 at the default size);
    // MAC must at least halve that loss (about −80).
    assert!(
        mac > 0.5 * reference,
        "MAC {mac:.2} against the reference alone {reference:.2} on the reversed motor"
    );
}
