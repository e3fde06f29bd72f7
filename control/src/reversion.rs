//! Which law the healthy sensors allow (docs/faults.md):
//!
//! ```text
//!            air data failed               attitude / inertial failed
//!   NORMAL ─────────────────► ALTERNATE ─────────────────────────► DIRECT
//!     ▲  └───────────────── air data and attitude failed ──────────► ▲
//!     └──────── reset (command) or healthy for FD_RECOVER_S ─────────┘
//! ```
//!
//! - NORMAL: the law on the vanes' α, β;
//! - ALTERNATE: the same law on α, β (and V_T, where the airspeed failed)
//!   synthesised from the attitude, the inertial velocity and the wind
//!   frozen at the fault;
//! - DIRECT: no usable air data — gyros and attitude only.
//!
//! A failed sensor stays failed (latched) until the operator resets the
//! monitors or, with FD_RECOVER_S > 0, until it has been healthy that long.
//! A failed gyro does not change the law: q is replaced by the observer's
//! q̂_s (the vehicle's business), so the gyro latch only reports.

use crate::monitor::{Fault, Sensor, Verdicts};

/// The laws the vehicle reverts between.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default)]
pub enum ActiveLaw {
    #[default]
    Normal = 0,
    Alternate = 1,
    Direct = 2,
}

impl ActiveLaw {
    pub fn name(self) -> &'static str {
        match self {
            ActiveLaw::Normal => "NORMAL",
            ActiveLaw::Alternate => "ALTERNATE",
            ActiveLaw::Direct => "DIRECT",
        }
    }

    /// The code HEARTBEAT, the controller-state message and run.csv carry.
    pub fn code(self) -> u8 {
        self as u8
    }
}

/// One latched sensor failure.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Latch {
    pub fault: Fault,
    /// when it was latched (s)
    pub since_s: f64,
    /// how long the monitors have found the sensor healthy since (s)
    pub healthy_s: f64,
}

/// What changed at one step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub enum Event {
    /// a sensor was failed
    Failed(Sensor, Fault),
    /// a failed sensor was trusted again after FD_RECOVER_S healthy
    Recovered(Sensor),
    /// the law changed
    Law { from: ActiveLaw, to: ActiveLaw },
}

/// The most events one step can raise: every sensor, and the law.
pub const MAX_EVENTS: usize = Sensor::ALL.len() + 1;

/// A step's events, in a fixed array (no allocation per step).
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Events {
    list: [Option<Event>; MAX_EVENTS],
    n: usize,
}

impl Events {
    fn push(&mut self, e: Event) {
        self.list[self.n] = Some(e);
        self.n += 1;
    }

    pub fn iter(&self) -> impl Iterator<Item = Event> + '_ {
        self.list[..self.n].iter().flatten().copied()
    }

    pub fn is_empty(&self) -> bool {
        self.n == 0
    }
}

/// The latches and the law they allow.
#[derive(Debug, Clone, PartialEq, Default)]
pub struct Reversion {
    latches: [Option<Latch>; Sensor::ALL.len()],
    law: ActiveLaw,
    /// FD_RECOVER_S: healthy this long unlatches a sensor (0: only a reset)
    recover_s: f64,
}

impl Reversion {
    pub fn new(recover_s: f64) -> Self {
        Self {
            recover_s,
            ..Self::default()
        }
    }

    pub fn set_recover_s(&mut self, recover_s: f64) {
        self.recover_s = recover_s;
    }

    pub fn law(&self) -> ActiveLaw {
        self.law
    }

    pub fn latch(&self, s: Sensor) -> Option<&Latch> {
        self.latches[s.index()].as_ref()
    }

    /// Whether `s` is trusted (not latched failed).
    pub fn trusted(&self, s: Sensor) -> bool {
        self.latches[s.index()].is_none()
    }

    /// Whether the air data (α, β, airspeed) is all trusted.
    pub fn air_data_trusted(&self) -> bool {
        [Sensor::AlphaVane, Sensor::BetaVane, Sensor::Airspeed]
            .iter()
            .all(|s| self.trusted(*s))
    }

    /// The operator's reset: every latch opens, the law follows this
    /// step's verdicts.
    pub fn reset(&mut self) {
        self.latches = [None; Sensor::ALL.len()];
    }

    /// One step: latch this sample's faults, open the latches healthy for
    /// FD_RECOVER_S, choose the law. `synthesis_ok`: α, β and V_T can be
    /// synthesised at this sample (a wind estimate, a finite attitude and
    /// inertial velocity); without it failed air data is DIRECT's.
    pub fn step(&mut self, v: &Verdicts, synthesis_ok: bool, now_s: f64, dt_s: f64) -> Events {
        let mut events = Events::default();
        for s in Sensor::ALL {
            let slot = &mut self.latches[s.index()];
            match (v.of(s), slot.as_mut()) {
                (Some(fault), None) => {
                    *slot = Some(Latch {
                        fault,
                        since_s: now_s,
                        healthy_s: 0.0,
                    });
                    events.push(Event::Failed(s, fault));
                }
                (Some(_), Some(l)) => l.healthy_s = 0.0,
                (None, Some(l)) => {
                    l.healthy_s += dt_s;
                    if self.recover_s > 0.0 && l.healthy_s >= self.recover_s - 0.5 * dt_s {
                        *slot = None;
                        events.push(Event::Recovered(s));
                    }
                }
                (None, None) => {}
            }
        }
        let law = self.allowed(synthesis_ok);
        if law != self.law {
            events.push(Event::Law {
                from: self.law,
                to: law,
            });
            self.law = law;
        }
        events
    }

    /// The law the trusted sensors allow.
    fn allowed(&self, synthesis_ok: bool) -> ActiveLaw {
        if !self.trusted(Sensor::Attitude) || !(synthesis_ok || self.air_data_trusted()) {
            // no synthesis without the attitude (and the law's gravity
            // terms need it), nor without a wind estimate: DIRECT
            ActiveLaw::Direct
        } else if self.air_data_trusted() {
            ActiveLaw::Normal
        } else {
            ActiveLaw::Alternate
        }
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    fn with(faults: &[(Sensor, Fault)]) -> Verdicts {
        let mut v = Verdicts::default();
        for (s, f) in faults {
            v.faults[s.index()] = Some(*f);
        }
        v
    }

    const DT: f64 = 0.0025;

    /// A vane fault reverts to ALTERNATE once and stays there while the
    /// vane reads healthy again (latched); a reset returns to NORMAL.
    #[test]
    fn a_vane_fault_latches_alternate_until_reset() {
        let mut r = Reversion::new(0.0);
        assert!(r.step(&Verdicts::default(), true, 0.0, DT).is_empty());
        let e: Vec<_> = r
            .step(
                &with(&[(Sensor::AlphaVane, Fault::NonFinite)]),
                true,
                1.0,
                DT,
            )
            .iter()
            .collect();
        assert_eq!(
            e,
            vec![
                Event::Failed(Sensor::AlphaVane, Fault::NonFinite),
                Event::Law {
                    from: ActiveLaw::Normal,
                    to: ActiveLaw::Alternate
                }
            ]
        );
        for k in 0..4000 {
            assert!(r
                .step(&Verdicts::default(), true, 1.0 + k as f64 * DT, DT)
                .is_empty());
        }
        assert_eq!(r.law(), ActiveLaw::Alternate);
        r.reset();
        let e: Vec<_> = r
            .step(&Verdicts::default(), true, 20.0, DT)
            .iter()
            .collect();
        assert_eq!(
            e,
            vec![Event::Law {
                from: ActiveLaw::Alternate,
                to: ActiveLaw::Normal
            }]
        );
    }

    /// With FD_RECOVER_S set, a sensor healthy that long is trusted again;
    /// one that fails again within it restarts the count.
    #[test]
    fn a_sensor_healthy_for_the_recovery_time_is_trusted_again() {
        let recover = 1.0;
        let mut r = Reversion::new(recover);
        let bad = with(&[(Sensor::BetaVane, Fault::Residual)]);
        r.step(&bad, true, 0.0, DT);
        let steps = (recover / DT).round() as usize;
        for k in 1..steps / 2 {
            r.step(&Verdicts::default(), true, k as f64 * DT, DT);
        }
        r.step(&bad, true, 0.5, DT);
        let mut back = None;
        for k in 1..=2 * steps {
            let e = r.step(&Verdicts::default(), true, 0.5 + k as f64 * DT, DT);
            if e.iter().any(|e| e == Event::Recovered(Sensor::BetaVane)) {
                back = Some(k);
            }
        }
        assert_eq!(back, Some(steps), "recovered after {recover} s healthy");
        assert_eq!(r.law(), ActiveLaw::Normal);
    }

    /// Without the attitude there is no synthesis: DIRECT, whatever the
    /// vanes say; a gyro fault alone keeps the law.
    #[test]
    fn attitude_loss_is_direct_and_a_gyro_fault_keeps_the_law() {
        let mut r = Reversion::new(0.0);
        r.step(&with(&[(Sensor::Gyro, Fault::Residual)]), true, 0.0, DT);
        assert_eq!(r.law(), ActiveLaw::Normal);
        assert!(!r.trusted(Sensor::Gyro));
        r.step(
            &with(&[(Sensor::Attitude, Fault::NonFinite)]),
            true,
            1.0,
            DT,
        );
        assert_eq!(r.law(), ActiveLaw::Direct);
        // air data failed before any wind estimate: nothing to synthesise
        let mut r = Reversion::new(0.0);
        r.step(
            &with(&[(Sensor::AlphaVane, Fault::NonFinite)]),
            false,
            0.0,
            DT,
        );
        assert_eq!(r.law(), ActiveLaw::Direct);
    }
}
