//! Message sequences into the GCS router (parameters, commands, missions,
//! FTP, setpoints, SETUP_SIGNING), with the retry tick between: no panic,
//! and only the parameter writer changes the router's values.
#![no_main]

mod common;

use std::time::{Duration, Instant};

use backstep::link::gcs::router::Router;
use backstep::params::ParamSet;
use libfuzzer_sys::fuzz_target;

fuzz_target!(|data: &[u8]| {
    let mut router = Router::new(ParamSet::defaults());
    let t0 = Instant::now();
    for (i, r) in common::frames(data).into_iter().enumerate() {
        let now = t0 + Duration::from_millis(400 * i as u64);
        let _ = router.handle(r, now);
        let _ = router.tick(now);
    }
    assert_eq!(router.params(), ParamSet::defaults());
});
