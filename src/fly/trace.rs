//! What a flight records every control step for its criteria: one list of
//! [`Signal`]s, a [`Trace`] holding a column per kept signal, and the
//! [`TraceRecorder`] the lockstep loop fills. The criteria computed from a
//! trace are [`super::metrics`].

/// Every signal a trace can hold (SI units), in its one order.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Signal {
    Time,
    /// raw commands as the timeline (or the failsafe) gives them
    CmdAlpha,
    CmdBeta,
    CmdPs,
    /// prefiltered references the law tracks (law signals)
    RAlpha,
    RBeta,
    /// sensed values
    Alpha,
    Beta,
    /// stability-axis rates from the gyros
    Ps,
    Qs,
    Rs,
    Roll,
    Pitch,
    Airspeed,
    /// observer estimates (law signals)
    AlphaHat,
    BetaHat,
    QsHat,
    RsHat,
    /// u1..u3 after saturation
    U1,
    U2,
    U3,
    /// the vehicle's mode, as its MAVLink custom_mode
    Mode,
    /// the law the healthy sensors allow (0 NORMAL, 1 ALTERNATE, 2 DIRECT)
    Law,
    /// the plant's true α, β (not what the vanes say)
    AlphaTrue,
    BetaTrue,
    /// the sensor monitors' residuals (vane − synthesised α, β; pitch −
    /// pitch from the gyros)
    ResAlpha,
    ResBeta,
    ResGyro,
    /// the sensors the monitors have failed: bit `Sensor::index` set for
    /// each (docs/faults.md)
    Failed,
    /// the surface commands: deflections within the limits (rad)
    Elevator,
    Aileron,
    Rudder,
}

/// How many signals there are.
pub const SIGNALS: usize = Signal::ALL.len();

impl Signal {
    /// The one list of signals, in the order of a [`Trace`]'s columns.
    pub const ALL: [Signal; 32] = [
        Signal::Time,
        Signal::CmdAlpha,
        Signal::CmdBeta,
        Signal::CmdPs,
        Signal::RAlpha,
        Signal::RBeta,
        Signal::Alpha,
        Signal::Beta,
        Signal::Ps,
        Signal::Qs,
        Signal::Rs,
        Signal::Roll,
        Signal::Pitch,
        Signal::Airspeed,
        Signal::AlphaHat,
        Signal::BetaHat,
        Signal::QsHat,
        Signal::RsHat,
        Signal::U1,
        Signal::U2,
        Signal::U3,
        Signal::Mode,
        Signal::Law,
        Signal::AlphaTrue,
        Signal::BetaTrue,
        Signal::ResAlpha,
        Signal::ResBeta,
        Signal::ResGyro,
        Signal::Failed,
        Signal::Elevator,
        Signal::Aileron,
        Signal::Rudder,
    ];

    /// Its position in [`Signal::ALL`].
    #[inline]
    pub fn index(self) -> usize {
        self as usize
    }

    /// The law's signal this one reads, and the sign it is taken with
    /// (`None`: recorded from the sensors, commands or the vehicle). A law
    /// that does not publish the name leaves the column NaN.
    pub fn law_source(self) -> Option<(&'static str, f64)> {
        Some(match self {
            Signal::RAlpha => ("alpha_r_rad", 1.0),
            Signal::RBeta => ("beta_r_rad", 1.0),
            Signal::AlphaHat => ("alpha_yhat_rad", 1.0),
            Signal::BetaHat => ("beta_yhat_rad", 1.0),
            Signal::QsHat => ("qs_hat_radps", 1.0),
            Signal::RsHat => ("minus_rs_hat_radps", -1.0),
            _ => return None,
        })
    }
}

/// Which signals a trace keeps: a flight keeps only those its criteria
/// read ([`super::metrics::columns_of`]), so that a long run at 10 kHz does
/// not fill memory with signals nobody judges. The time is always kept.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub struct Columns {
    kept: [bool; SIGNALS],
}

impl Default for Columns {
    fn default() -> Self {
        Columns::NONE.with(Signal::Time)
    }
}

impl Columns {
    const NONE: Columns = Columns {
        kept: [false; SIGNALS],
    };
    pub const ALL: Columns = Columns {
        kept: [true; SIGNALS],
    };

    /// These columns and `s`.
    #[must_use]
    pub fn with(mut self, s: Signal) -> Columns {
        self.kept[s.index()] = true;
        self
    }

    pub fn contains(&self, s: Signal) -> bool {
        self.kept[s.index()]
    }

    /// The signals of both.
    #[must_use]
    pub fn union(mut self, o: Columns) -> Columns {
        for (a, b) in self.kept.iter_mut().zip(o.kept) {
            *a |= b;
        }
        self
    }
}

/// The signals the criteria read, one entry per control step (SI); the
/// signals [`Columns`] does not keep are empty.
#[derive(Debug, Clone, PartialEq)]
pub struct Trace {
    pub columns: Columns,
    data: [Vec<f64>; SIGNALS],
}

impl Trace {
    /// Room for `n` samples of the signals `c` names.
    pub fn with_columns(n: usize, c: Columns) -> Self {
        Trace {
            columns: c,
            data: std::array::from_fn(|i| Vec::with_capacity(if c.kept[i] { n } else { 0 })),
        }
    }

    /// Room for `n` samples of every signal.
    pub fn with_capacity(n: usize) -> Self {
        Self::with_columns(n, Columns::ALL)
    }

    /// One signal's column (empty when not kept).
    #[inline]
    pub fn get(&self, s: Signal) -> &[f64] {
        &self.data[s.index()]
    }

    pub fn get_mut(&mut self, s: Signal) -> &mut Vec<f64> {
        &mut self.data[s.index()]
    }

    /// One sample of every signal (the kept ones are stored).
    pub fn push(&mut self, row: &[f64; SIGNALS]) {
        for (col, (v, kept)) in self.data.iter_mut().zip(row.iter().zip(self.columns.kept)) {
            if kept {
                col.push(*v);
            }
        }
    }

    /// `self` with only the columns `c` keeps.
    #[must_use]
    pub fn restricted(&self, c: Columns) -> Trace {
        Trace {
            columns: c,
            data: std::array::from_fn(|i| {
                if c.kept[i] {
                    self.data[i].clone()
                } else {
                    Vec::new()
                }
            }),
        }
    }

    pub fn len(&self) -> usize {
        self.get(Signal::Time).len()
    }

    pub fn is_empty(&self) -> bool {
        self.len() == 0
    }
}

/// What the lockstep loop records a [`Trace`] with: each control step's
/// signals as one whole row of a buffer sized for the flight and resident
/// ([`super::resident_vec`]), so that a step costs one capacity check and
/// one fixed-size store; [`TraceRecorder::finish`] keeps the columns the
/// criteria read.
#[derive(Debug, Clone)]
pub struct TraceRecorder {
    columns: Columns,
    rows: Vec<[f64; SIGNALS]>,
}

impl TraceRecorder {
    /// Room for `n` steps of the signals `columns` names.
    pub fn new(n: usize, columns: Columns) -> Self {
        TraceRecorder {
            columns,
            rows: super::resident_vec(n),
        }
    }

    /// Record one control step, its signals in [`Signal::ALL`]'s order.
    #[inline]
    pub fn push(&mut self, row: [f64; SIGNALS]) {
        self.rows.push(row);
    }

    /// Steps recorded.
    pub fn len(&self) -> usize {
        self.rows.len()
    }

    pub fn is_empty(&self) -> bool {
        self.rows.is_empty()
    }

    /// The recorded rows as a trace's columns: those [`Columns`] keeps.
    pub fn finish(self) -> Trace {
        let n = self.len();
        let mut trace = Trace::with_columns(0, self.columns);
        for s in Signal::ALL
            .into_iter()
            .filter(|s| self.columns.contains(*s))
        {
            let col = trace.get_mut(s);
            col.reserve_exact(n);
            col.extend(self.rows.iter().map(|row| row[s.index()]));
        }
        trace
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// The list is in the enum's order, so a signal's index is its place.
    #[test]
    fn the_list_is_the_enum_order() {
        for (i, s) in Signal::ALL.iter().enumerate() {
            assert_eq!(s.index(), i, "{s:?}");
        }
    }

    /// The recorder's rows, turned into columns, are the rows' values
    /// column by column: every kept signal in step order, the others empty.
    #[test]
    fn recorded_rows_become_the_kept_columns() {
        let some = Columns::default()
            .with(Signal::CmdAlpha)
            .with(Signal::Alpha)
            .with(Signal::Qs)
            .with(Signal::U2)
            .with(Signal::Mode);
        for columns in [Columns::default(), some, Columns::ALL] {
            const N: usize = 37;
            let mut rec = TraceRecorder::new(N, columns);
            for k in 0..N {
                rec.push(std::array::from_fn(|i| (k * 100 + i) as f64));
            }
            let tr = rec.finish();
            assert_eq!(tr.columns, columns);
            for s in Signal::ALL {
                let want: Vec<f64> = if columns.contains(s) {
                    (0..N).map(|k| (k * 100 + s.index()) as f64).collect()
                } else {
                    Vec::new()
                };
                assert_eq!(tr.get(s), &want[..], "{s:?} of {columns:?}");
            }
        }
    }
}
