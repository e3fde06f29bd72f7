//! The parameter protocol against an in-process `sitl` on free ports
//! (DESIGN.md §4): list, read, set, refusals, persistence across a restart.

mod link_support;

use std::collections::BTreeMap;
use std::time::{Duration, Instant};

use backstep::link::dialect::{apm, char_array_str, Msg};
use backstep::params;
use link_support::*;

const WAIT: Duration = Duration::from_secs(10);

#[test]
fn list_returns_every_parameter_once_with_consistent_count_and_indices() {
    let dir = temp_dir("list");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let n = params::specs().len();
    let t0 = Instant::now();
    gcs.send(Msg::Std(apm::MavMessage::PARAM_REQUEST_LIST(
        apm::PARAM_REQUEST_LIST_DATA {
            target_system: 1,
            target_component: 1,
        },
    )));
    let mut seen: BTreeMap<u16, (String, u16, u32)> = BTreeMap::new();
    let mut last = t0;
    let _ = gcs.wait_for(WAIT, |r| {
        if let Msg::Std(apm::MavMessage::PARAM_VALUE(v)) = &r.msg {
            let e = seen.entry(v.param_index).or_insert((
                char_array_str(&v.param_id).unwrap_or_default(),
                v.param_count,
                0,
            ));
            e.2 += 1;
            assert_eq!(e.1, v.param_count);
            assert_eq!(v.param_type, apm::MavParamType::MAV_PARAM_TYPE_REAL32);
            last = Instant::now();
        }
        (seen.len() == n).then_some(())
    });
    let download = last - t0;
    println!(
        "full parameter download ({n} params) on loopback: {:.2} ms",
        download.as_secs_f64() * 1e3
    );
    assert_eq!(
        seen.len(),
        n,
        "indices seen: {:?}",
        seen.keys().collect::<Vec<_>>()
    );
    // No duplicates arrive after the list completes either.
    gcs.collect_for(Duration::from_millis(200), |r| {
        if let Msg::Std(apm::MavMessage::PARAM_VALUE(v)) = &r.msg {
            if let Some(e) = seen.get_mut(&v.param_index) {
                e.2 += 1;
            }
        }
    });
    for (i, (name, count, times)) in &seen {
        assert_eq!(usize::from(*count), n);
        assert_eq!(name, params::specs()[usize::from(*i)].name, "index {i}");
        assert_eq!(*times, 1, "{name} sent {times} times");
    }
    assert!(
        download < Duration::from_secs(1),
        "download took {download:?}"
    );
    drop(sitl);
}

#[test]
fn read_by_index_and_by_name_agree() {
    let dir = temp_dir("read");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &dir.join("p.parm"), Some(1.0), None);
    let i = params::index_of("OBS_EPS").expect("OBS_EPS in table");
    gcs.send(param_read_index(i as i16));
    let by_index = gcs
        .wait_for(WAIT, |r| match &r.msg {
            Msg::Std(apm::MavMessage::PARAM_VALUE(v)) if usize::from(v.param_index) == i => {
                Some((char_array_str(&v.param_id), v.param_value))
            }
            _ => None,
        })
        .expect("answer by index");
    assert_eq!(by_index.0.as_deref(), Some("OBS_EPS"));
    gcs.send(param_read_name("OBS_EPS"));
    let by_name = gcs
        .wait_for(WAIT, |r| param_value_of(r, "OBS_EPS"))
        .expect("answer by name");
    assert_eq!(by_name, by_index.1);
    assert_eq!(by_name, params::specs()[i].default);
    // An index past the end is an error, not a crash.
    gcs.send(param_read_index(i16::MAX));
    let err = gcs.wait_for(WAIT, |r| match &r.msg {
        Msg::Std(apm::MavMessage::PARAM_ERROR(e)) => Some(e.error),
        _ => None,
    });
    assert_eq!(
        err,
        Some(apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST)
    );
}

#[test]
fn bad_values_are_refused_with_param_error_and_the_value_unchanged() {
    let dir = temp_dir("refuse");
    let parm = dir.join("p.parm");
    let mut gcs = Gcs::bind();
    let _sitl = start_sitl(&mut gcs, &parm, Some(1.0), None);
    let old = params::specs()[params::index_of("BS_C_ALPHA").expect("in table")].default;
    for bad in [f32::NAN, f32::INFINITY, f32::NEG_INFINITY, 1e9, -5.0] {
        gcs.send(param_set("BS_C_ALPHA", bad));
        let mut value = None;
        let mut error = None;
        let mut text = None;
        let _ = gcs.wait_for(WAIT, |r| {
            match &r.msg {
                Msg::Std(apm::MavMessage::PARAM_VALUE(v)) => value = Some(v.param_value),
                Msg::Std(apm::MavMessage::PARAM_ERROR(e)) => error = Some(e.error),
                Msg::Std(apm::MavMessage::STATUSTEXT(s)) => {
                    let t = char_array_str(&s.text).unwrap_or_default();
                    if t.contains("refused") {
                        text = Some(t);
                    }
                }
                _ => {}
            }
            (value.is_some() && error.is_some() && text.is_some()).then_some(())
        });
        assert_eq!(value, Some(old), "PARAM_VALUE after {bad}");
        assert_eq!(
            error,
            Some(apm::MavParamError::MAV_PARAM_ERROR_VALUE_OUT_OF_RANGE),
            "{bad}"
        );
        assert!(text.is_some(), "STATUSTEXT after {bad}");
    }
    gcs.send(param_set("NO_SUCH_PARAM", 1.0));
    let err = gcs.wait_for(WAIT, |r| match &r.msg {
        Msg::Std(apm::MavMessage::PARAM_ERROR(e)) => Some(e.error),
        _ => None,
    });
    assert_eq!(
        err,
        Some(apm::MavParamError::MAV_PARAM_ERROR_DOES_NOT_EXIST)
    );
    gcs.send(param_read_name("BS_C_ALPHA"));
    assert_eq!(
        gcs.wait_for(WAIT, |r| param_value_of(r, "BS_C_ALPHA")),
        Some(old)
    );
    assert!(
        !parm.exists(),
        "a refused set must not write the parameter file"
    );
}

/// Mean of the controller-state α reference and measured α over `d`.
fn controller_alpha(gcs: &Gcs, d: Duration) -> Option<(f64, f64)> {
    let mut refs = Vec::new();
    let mut alphas = Vec::new();
    gcs.collect_for(d, |r| {
        if let Msg::Bs(backstep::link::dialect::backstep::MavMessage::BACKSTEP_CONTROLLER_STATE(
            s,
        )) = &r.msg
        {
            refs.push(f64::from(s.alpha_ref).to_degrees());
            alphas.push(f64::from(s.alpha).to_degrees());
        }
    });
    let n = refs.len();
    (n > 0).then(|| {
        (
            refs.iter().sum::<f64>() / n as f64,
            alphas.iter().sum::<f64>() / n as f64,
        )
    })
}

#[test]
fn a_valid_set_changes_the_loop_and_survives_a_restart() {
    let dir = temp_dir("persist");
    let parm = dir.join("p.parm");
    let mut gcs = Gcs::bind();
    let sitl = start_sitl(&mut gcs, &parm, Some(2.0), None);
    gcs.send(param_set("ALPHA_MAX", 6.0));
    assert_eq!(
        gcs.wait_for(WAIT, |r| param_value_of(r, "ALPHA_MAX")),
        Some(6.0)
    );
    // The file holds the value once PARAM_VALUE has been sent.
    let text = std::fs::read_to_string(&parm).expect("parameter file written");
    assert!(
        text.lines()
            .any(|l| l.starts_with("ALPHA_MAX") && l.contains('6')),
        "{text}"
    );

    // Command 10°: the loop clamps to the new 6° limit, says so, and flies it.
    let mut clamp_texts = 0;
    let deadline = Instant::now() + Duration::from_secs(3);
    while Instant::now() < deadline {
        gcs.send(setpoint(10.0, 0.0, 0.0));
        gcs.collect_for(Duration::from_millis(20), |r| {
            if let Msg::Std(apm::MavMessage::STATUSTEXT(s)) = &r.msg {
                if char_array_str(&s.text)
                    .unwrap_or_default()
                    .contains("clamped")
                {
                    clamp_texts += 1;
                }
            }
        });
    }
    let streaming = std::thread::scope(|scope| {
        let h = scope.spawn(|| controller_alpha(&gcs, Duration::from_millis(500)));
        let g2 = gcs.sock.try_clone().expect("clone");
        let frame = backstep::link::gcs::gcs_frame(&setpoint(10.0, 0.0, 0.0), 0);
        let end = Instant::now() + Duration::from_millis(500);
        while Instant::now() < end {
            let _ = g2.send_to(&frame, gcs.vehicle);
            std::thread::sleep(Duration::from_millis(20));
        }
        h.join().expect("join")
    });
    let (alpha_ref, alpha) = streaming.expect("controller state streamed");
    assert!(
        (alpha_ref - 6.0).abs() < 0.05,
        "reference {alpha_ref}° is not the 6° limit"
    );
    assert!(
        (alpha - 6.0).abs() < 0.5,
        "α {alpha}° does not follow the clamped 6°"
    );
    assert_eq!(clamp_texts, 1, "the clamp is reported once");
    sitl.stop().expect("clean stop");

    let mut gcs2 = Gcs::bind();
    let _sitl2 = start_sitl(&mut gcs2, &parm, Some(1.0), None);
    gcs2.send(param_read_name("ALPHA_MAX"));
    assert_eq!(
        gcs2.wait_for(WAIT, |r| param_value_of(r, "ALPHA_MAX")),
        Some(6.0)
    );
}
