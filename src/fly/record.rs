//! One row of `run.csv`: everything about one control step, SI units, the
//! unit in each column name. The law's signals sit between the commands and
//! the truth, under the names the law publishes, with the values it used.

use std::io::{self, Write};

use crate::control::MAX_SIGNALS;

/// One control step.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct Record {
    pub t_s: f64,
    /// the vehicle's mode, its MAVLink custom_mode (MANUAL 0, AERO 1,
    /// FAILSAFE 2, AUTO 3; the law in the second byte)
    pub mode: f64,
    /// the law the healthy sensors allow (0 NORMAL, 1 ALTERNATE, 2 DIRECT)
    pub active_law: f64,
    /// the sensors the monitors have failed: bit n for sensor n (0 α vane,
    /// 1 β vane, 2 airspeed, 3 gyro, 4 attitude)
    pub failed: f64,
    /// 1 when the controller held its last good command (the law's signals
    /// are then the last good step's)
    pub held: f64,
    /// raw commands from the timeline (or the failsafe)
    pub cmd: [f64; 3],
    /// the law's signals, in the order of its names (the first as many as
    /// it publishes)
    pub law: [f64; MAX_SIGNALS],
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
    /// elevator, aileron, rudder: commanded (what the vehicle sent the
    /// actuators, after a law change's slew) and actual (rad)
    pub surf_cmd: [f64; 3],
    pub surf_pos: [f64; 3],
    pub throttle: f64,
    /// the sensor monitors' residuals (NaN before the first step):
    /// α vane − α synthesised, β vane − β synthesised (rad), airspeed −
    /// airspeed synthesised (m/s), pitch − pitch from the gyros (rad), gyro
    /// q − observer q̂_s (rad/s)
    pub residuals: [f64; 5],
    /// the thresholds the α, β (rad) and airspeed (m/s) residuals are
    /// judged against, scheduled on the turbulence (NaN while not judged)
    pub limits: [f64; 3],
}

impl Default for Record {
    fn default() -> Self {
        Record {
            t_s: 0.0,
            mode: 0.0,
            active_law: 0.0,
            failed: 0.0,
            held: 0.0,
            cmd: [0.0; 3],
            law: [0.0; MAX_SIGNALS],
            alpha_true: 0.0,
            beta_true: 0.0,
            omega_body_true: [0.0; 3],
            omega_stab_true: [0.0; 3],
            roll_true: 0.0,
            pitch_true: 0.0,
            airspeed_true: 0.0,
            altitude_true: 0.0,
            omega_body_meas: [0.0; 3],
            roll_meas: 0.0,
            pitch_meas: 0.0,
            airspeed_meas: 0.0,
            u: [0.0; 3],
            surf_cmd: [0.0; 3],
            surf_pos: [0.0; 3],
            throttle: 0.0,
            residuals: [0.0; 5],
            limits: [0.0; 3],
        }
    }
}

impl Record {
    /// The columns before the law's signals.
    pub const HEAD: &'static [&'static str] = &[
        "t_s",
        "mode",
        "active_law",
        "failed_sensors",
        "held",
        "alpha_cmd_rad",
        "beta_cmd_rad",
        "ps_cmd_radps",
    ];
    /// The columns after the law's signals.
    pub const TAIL: &'static [&'static str] = &[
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
        "fd_alpha_res_rad",
        "fd_beta_res_rad",
        "fd_airspeed_res_mps",
        "fd_gyro_res_rad",
        "fd_gyro_obs_res_radps",
        "fd_alpha_lim_rad",
        "fd_beta_lim_rad",
        "fd_airspeed_lim_mps",
    ];

    /// Every column name for a law publishing `law`.
    pub fn columns<'a>(law: &[&'a str]) -> Vec<&'a str> {
        let mut c: Vec<&str> = Self::HEAD.to_vec();
        c.extend_from_slice(law);
        c.extend_from_slice(Self::TAIL);
        c
    }

    /// The values of the columns after the law's, in [`Self::TAIL`]'s order.
    fn tail(&self) -> [f64; 36] {
        let w = &self.omega_body_true;
        let s = &self.omega_stab_true;
        let m = &self.omega_body_meas;
        [
            self.alpha_true,
            self.beta_true,
            w[0],
            w[1],
            w[2],
            s[0],
            s[1],
            s[2],
            self.roll_true,
            self.pitch_true,
            self.airspeed_true,
            self.altitude_true,
            m[0],
            m[1],
            m[2],
            self.roll_meas,
            self.pitch_meas,
            self.airspeed_meas,
            self.u[0],
            self.u[1],
            self.u[2],
            self.surf_cmd[0],
            self.surf_cmd[1],
            self.surf_cmd[2],
            self.surf_pos[0],
            self.surf_pos[1],
            self.surf_pos[2],
            self.throttle,
            self.residuals[0],
            self.residuals[1],
            self.residuals[2],
            self.residuals[3],
            self.residuals[4],
            self.limits[0],
            self.limits[1],
            self.limits[2],
        ]
    }

    /// Every value, in [`Self::columns`]'s order, for a law of `n_law`
    /// signals.
    pub fn values(&self, n_law: usize) -> Vec<f64> {
        let head = [
            self.t_s,
            self.mode,
            self.active_law,
            self.failed,
            self.held,
            self.cmd[0],
            self.cmd[1],
            self.cmd[2],
        ];
        let mut v = head.to_vec();
        v.extend_from_slice(&self.law[..n_law]);
        v.extend_from_slice(&self.tail());
        v
    }

    /// The CSV header line.
    ///
    /// # Errors
    /// From the writer.
    pub fn write_header(w: &mut impl Write, law: &[&str]) -> io::Result<()> {
        writeln!(w, "{}", Self::columns(law).join(","))
    }

    /// One CSV line. Floats print in Rust's shortest round-trip form, so the
    /// file reads back to the same bits (a law's computation can be
    /// repeated from it exactly).
    ///
    /// # Errors
    /// From the writer.
    pub fn write_csv(&self, w: &mut impl Write, n_law: usize) -> io::Result<()> {
        for (i, x) in self.values(n_law).iter().enumerate() {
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
    fn columns_and_values_line_up_and_read_back_to_the_bit() {
        assert_eq!(Record::TAIL.len(), Record::default().tail().len());
        let law = ["a_rad", "b_radps"];
        let cols = Record::columns(&law);
        let mut seen = std::collections::HashSet::new();
        for c in &cols {
            assert!(seen.insert(c), "{c} twice");
        }
        let mut r = Record {
            t_s: 1.5,
            throttle: 0.25,
            limits: [0.0, 0.0, 0.125],
            ..Record::default()
        };
        r.law[1] = 0.1 + 0.2;
        let mut out = Vec::new();
        Record::write_header(&mut out, &law).expect("vec");
        r.write_csv(&mut out, law.len()).expect("vec");
        let text = String::from_utf8(out).expect("utf8");
        let lines: Vec<&str> = text.lines().collect();
        let fields: Vec<&str> = lines[1].split(',').collect();
        assert_eq!(fields.len(), cols.len());
        assert!(lines[1].starts_with("1.5,"));
        assert!(lines[1].ends_with(",0.125"));
        let at = cols.iter().position(|c| *c == "b_radps").expect("column");
        assert_eq!(fields[at].parse::<f64>().expect("number"), 0.1 + 0.2);
    }
}
