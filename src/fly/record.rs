//! One row of `run.csv`: everything about one control step, SI units, the
//! unit in each column name. [`Record::COLUMNS`] and [`Record::values`] are
//! kept in step by a test.

use std::io::{self, Write};

use crate::control::ChannelTelemetry;

/// The controller's view of one channel (α or β), as it evaluated it: its
/// own telemetry ([`ChannelTelemetry`]); the channel's u is logged with u1–u3.
pub type ChannelRecord = ChannelTelemetry;

/// The CSV columns of one channel, in [`channel_values`] order.
const CHANNEL_COLUMNS: usize = 10;

/// r, ṙ, r̈, y, ŷ, η̂2, f, f', z1, z2.
fn channel_values(c: &ChannelRecord) -> [f64; CHANNEL_COLUMNS] {
    [
        c.r, c.r_dot, c.r_ddot, c.y, c.y_hat, c.rate_hat, c.f, c.f_prime, c.z1, c.z2,
    ]
}

/// One control step.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct Record {
    pub t_s: f64,
    /// 0 AERO (tracking setpoints), 1 FAILSAFE, 2 other
    pub mode: f64,
    /// 1 when the controller held its last good command
    pub held: f64,
    /// raw commands from the timeline (or the failsafe)
    pub cmd: [f64; 3],
    pub alpha: ChannelRecord,
    pub beta: ChannelRecord,
    /// p_s from the gyros, as the law used it
    pub ps: f64,
    /// truth: α, β, body rates, stability rates, attitude, airspeed, altitude
    pub alpha_true: f64,
    pub beta_true: f64,
    pub omega_body_true: [f64; 3],
    pub omega_stab_true: [f64; 3],
    pub roll_true: f64,
    pub pitch_true: f64,
    pub airspeed_true: f64,
    pub altitude_true: f64,
    /// sensed gyros, attitude, airspeed
    pub omega_body_meas: [f64; 3],
    pub roll_meas: f64,
    pub pitch_meas: f64,
    pub airspeed_meas: f64,
    /// u = ω̇_s after saturation
    pub u: [f64; 3],
    /// elevator, aileron, rudder commanded and actual (rad)
    pub surf_cmd: [f64; 3],
    pub surf_pos: [f64; 3],
    pub throttle: f64,
}

impl Record {
    pub const COLUMNS: &'static [&'static str] = &[
        "t_s",
        "mode",
        "held",
        "alpha_cmd_rad",
        "beta_cmd_rad",
        "ps_cmd_radps",
        "alpha_r_rad",
        "alpha_rdot_radps",
        "alpha_rddot_radps2",
        "alpha_y_rad",
        "alpha_yhat_rad",
        "qs_hat_radps",
        "alpha_f_radps",
        "alpha_fprime_1ps",
        "alpha_z1_rad",
        "alpha_z2_radps",
        "beta_r_rad",
        "beta_rdot_radps",
        "beta_rddot_radps2",
        "beta_y_rad",
        "beta_yhat_rad",
        "minus_rs_hat_radps",
        "beta_f_radps",
        "beta_fprime_1ps",
        "beta_z1_rad",
        "beta_z2_radps",
        "ps_radps",
        "alpha_true_rad",
        "beta_true_rad",
        "p_true_radps",
        "q_true_radps",
        "r_true_radps",
        "ps_true_radps",
        "qs_true_radps",
        "rs_true_radps",
        "roll_true_rad",
        "pitch_true_rad",
        "airspeed_true_mps",
        "altitude_true_m",
        "p_meas_radps",
        "q_meas_radps",
        "r_meas_radps",
        "roll_meas_rad",
        "pitch_meas_rad",
        "airspeed_meas_mps",
        "u1_radps2",
        "u2_radps2",
        "u3_radps2",
        "elevator_cmd_rad",
        "aileron_cmd_rad",
        "rudder_cmd_rad",
        "elevator_pos_rad",
        "aileron_pos_rad",
        "rudder_pos_rad",
        "throttle_norm",
    ];
    pub const N: usize = 55;

    pub fn values(&self) -> [f64; Self::N] {
        let mut v = [0.0; Self::N];
        let mut i = 0;
        let mut put = |x: &[f64]| {
            v[i..i + x.len()].copy_from_slice(x);
            i += x.len();
        };
        put(&[self.t_s, self.mode, self.held]);
        put(&self.cmd);
        put(&channel_values(&self.alpha));
        put(&channel_values(&self.beta));
        put(&[self.ps, self.alpha_true, self.beta_true]);
        put(&self.omega_body_true);
        put(&self.omega_stab_true);
        put(&[
            self.roll_true,
            self.pitch_true,
            self.airspeed_true,
            self.altitude_true,
        ]);
        put(&self.omega_body_meas);
        put(&[self.roll_meas, self.pitch_meas, self.airspeed_meas]);
        put(&self.u);
        put(&self.surf_cmd);
        put(&self.surf_pos);
        put(&[self.throttle]);
        debug_assert_eq!(i, Self::N);
        v
    }

    /// The CSV header line.
    ///
    /// # Errors
    /// From the writer.
    pub fn write_header(w: &mut impl Write) -> io::Result<()> {
        writeln!(w, "{}", Self::COLUMNS.join(","))
    }

    /// One CSV line. Floats print in Rust's shortest round-trip form, so the
    /// file reads back to the same bits.
    ///
    /// # Errors
    /// From the writer.
    pub fn write_csv(&self, w: &mut impl Write) -> io::Result<()> {
        let v = self.values();
        for (i, x) in v.iter().enumerate() {
            if i > 0 {
                w.write_all(b",")?;
            }
            write!(w, "{x}")?;
        }
        w.write_all(b"\n")
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn columns_and_values_line_up() {
        assert_eq!(Record::COLUMNS.len(), Record::N);
        let mut seen = std::collections::HashSet::new();
        for c in Record::COLUMNS {
            assert!(seen.insert(c), "{c} twice");
        }
        let r = Record {
            t_s: 1.5,
            throttle: 0.25,
            ..Record::default()
        };
        let mut out = Vec::new();
        Record::write_header(&mut out).expect("vec");
        r.write_csv(&mut out).expect("vec");
        let text = String::from_utf8(out).expect("utf8");
        let lines: Vec<&str> = text.lines().collect();
        assert_eq!(lines[1].split(',').count(), Record::N);
        assert!(lines[1].starts_with("1.5,"));
        assert!(lines[1].ends_with(",0.25"));
    }
}
