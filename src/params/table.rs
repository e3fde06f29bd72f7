//! The declarative parameter table: the single source of truth for every
//! control, observer, limit, failsafe, telemetry and model parameter.
//!
//! The order of [`CONTROL_PARAMS`] is the MAVLink parameter index. Never
//! reorder or reuse an entry: append new ones at the end of their block and
//! retire old ones in place (ground stations cache indices).

/// One parameter: name (≤ 16 chars, the MAVLink `param_id`), range, units and
/// a one-line description. Every value is carried as MAVLink REAL32.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct ParamSpec {
    pub name: &'static str,
    pub default: f32,
    pub min: f32,
    pub max: f32,
    pub units: &'static str,
    pub description: &'static str,
    /// The value must be integral (still sent as REAL32).
    pub integer: bool,
}

const fn real(
    name: &'static str,
    default: f32,
    min: f32,
    max: f32,
    units: &'static str,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        name,
        default,
        min,
        max,
        units,
        description,
        integer: false,
    }
}

/// As [`real`], for a value that must be a whole number.
const fn int(
    name: &'static str,
    default: f32,
    min: f32,
    max: f32,
    units: &'static str,
    description: &'static str,
) -> ParamSpec {
    ParamSpec {
        integer: true,
        ..real(name, default, min, max, units, description)
    }
}

/// The autopilot's own parameters, in MAVLink index order. The plant's SIM_*
/// options follow them (see [`super::specs`]).
///
/// Defaults are the gains tuned for the realistic `gam` plant at 400 Hz
/// (README, "Tuning"); `params/paper.parm` holds the seed's gains.
#[rustfmt::skip]
pub const CONTROL_PARAMS: &[ParamSpec] = &[
    // --- observer backstepping law (DESIGN.md §2)
    real("BS_C_ALPHA", 6.0, 0.1, 500.0, "1/s", "alpha backstepping gain c_alpha"),
    real("BS_C_BETA", 4.0, 0.1, 500.0, "1/s", "beta backstepping gain c_beta"),
    real("BS_C_PS", 4.0, 0.1, 500.0, "1/s", "stability-axis roll-rate gain c_ps"),
    real("BS_KAPPA", 0.1, 0.0, 10.0, "-", "nonlinear-damping weight kappa (seed: 1)"),
    // --- high-gain observer
    real("OBS_EPS", 0.05, 1.0e-4, 1.0, "s", "observer epsilon: poles at -sqrt(gamma)/eps"),
    real("OBS_GAMMA", 1.0, 0.01, 100.0, "-", "observer gamma: K02 = gamma/eps^2"),
    real("OBS_A1", 2.0, 0.1, 20.0, "-", "observer a1: K01 = a1/eps (2 = critically damped)"),
    // --- anti-peaking limits on u = d(omega_stab)/dt
    real("U_MAX_P", 10.0, 0.01, 1.0e5, "rad/s^2", "limit on |u1| (roll acceleration)"),
    real("U_MAX_Q", 5.0, 0.01, 1.0e5, "rad/s^2", "limit on |u2| (pitch acceleration)"),
    real("U_MAX_R", 2.0, 0.01, 1.0e5, "rad/s^2", "limit on |u3| (yaw acceleration)"),
    // --- reference prefilter
    real("REF_WN", 6.0, 0.1, 500.0, "rad/s", "reference prefilter natural frequency"),
    real("REF_ZETA", 0.9, 0.1, 5.0, "-", "reference prefilter damping ratio"),
    // --- envelope limits on setpoints (clamped and reported)
    real("ALPHA_MAX", 25.0, -10.0, 30.0, "deg", "largest alpha setpoint accepted"),
    real("ALPHA_MIN", -5.0, -10.0, 30.0, "deg", "smallest alpha setpoint accepted"),
    real("BETA_MAX", 10.0, 0.0, 30.0, "deg", "largest |beta| setpoint accepted"),
    real("PS_MAX", 180.0, 0.0, 720.0, "deg/s", "largest |p_s| setpoint accepted"),
    // --- loop and failsafes
    int("LOOP_HZ", 400.0, 50.0, 20000.0, "Hz", "control loop rate"),
    real("FS_SP_TIMEOUT", 0.5, 0.05, 60.0, "s", "setpoint-stream loss before FAILSAFE"),
    real("FS_SENS_TIMEOUT", 0.05, 0.005, 10.0, "s", "no fresh vane data this long: the vanes are failed"),
    // --- the controller's model of the airframe (mismatch studies)
    real("MDL_MASS_SCL", 1.0, 0.2, 5.0, "-", "scale on the model's mass"),
    real("MDL_CL_SCL", 1.0, 0.2, 5.0, "-", "scale on the model's lift curve C_L(alpha)"),
    real("MDL_CY_SCL", 1.0, 0.2, 5.0, "-", "scale on the model's side force C_Y(beta)"),
    real("MDL_INER_SCL", 1.0, 0.2, 5.0, "-", "scale on the model's inertia tensor"),
    real("MDL_CTRL_SCL", 1.0, 0.2, 5.0, "-", "scale on the model's control effectiveness"),
    // --- autothrottle (airspeed hold)
    real("THR_KP", 0.05, 0.0, 10.0, "1/(m/s)", "autothrottle proportional gain"),
    real("THR_KI", 0.01, 0.0, 10.0, "1/(m s)", "autothrottle integral gain"),
    // --- telemetry rates (0 = off)
    real("SR_SYS_STATUS", 1.0, 0.0, 50.0, "Hz", "SYS_STATUS rate"),
    real("SR_ATTITUDE", 20.0, 0.0, 200.0, "Hz", "ATTITUDE rate"),
    real("SR_AOA_SSA", 20.0, 0.0, 200.0, "Hz", "AOA_SSA rate"),
    real("SR_VFR_HUD", 4.0, 0.0, 50.0, "Hz", "VFR_HUD rate"),
    real("SR_GPI", 4.0, 0.0, 50.0, "Hz", "GLOBAL_POSITION_INT rate"),
    real("SR_ATT_TARGET", 10.0, 0.0, 200.0, "Hz", "ATTITUDE_TARGET rate"),
    real("SR_SERVO", 10.0, 0.0, 200.0, "Hz", "SERVO_OUTPUT_RAW rate"),
    real("SR_CTRL_STATE", 20.0, 0.0, 400.0, "Hz", "controller-state message rate"),
    // --- which control law flies (codes: backstep_control::laws::LAWS)
    int("CTRL_LAW", 0.0, 0.0, 255.0, "-", "control law code (0 observer-backstepping, 1 full-state-backstepping, 2 pid, 3 indi)"),
    // --- full-state backstepping (q_s, r_s from the gyros; docs/tuning.md)
    real("FSB_C_ALPHA", 6.0, 0.1, 500.0, "1/s", "full-state backstepping alpha gain c_alpha"),
    real("FSB_C_BETA", 5.0, 0.1, 500.0, "1/s", "full-state backstepping beta gain c_beta"),
    real("FSB_C_PS", 4.0, 0.1, 500.0, "1/s", "full-state backstepping roll-rate gain c_ps"),
    real("FSB_KAPPA", 0.1, 0.0, 10.0, "-", "full-state backstepping nonlinear-damping weight kappa"),
    real("FSB_KI", 10.0, 0.0, 1000.0, "1/s^2", "full-state backstepping integral gain k_i (alpha and beta)"),
    // --- gain-scheduled PID (docs/tuning.md)
    real("PID_KP_ALPHA", 35.0, 0.0, 1000.0, "1/s^2", "PID alpha proportional gain (u2 per rad of error)"),
    real("PID_KI_ALPHA", 10.0, 0.0, 1000.0, "1/s^3", "PID alpha integral gain"),
    real("PID_KD_Q", 11.0, 0.0, 100.0, "1/s", "PID pitch-rate damping on q_s"),
    real("PID_KP_BETA", 15.0, 0.0, 1000.0, "1/s^2", "PID beta proportional gain (-u3 per rad of error)"),
    real("PID_KI_BETA", 5.0, 0.0, 1000.0, "1/s^3", "PID beta integral gain"),
    real("PID_KD_R", 6.0, 0.0, 100.0, "1/s", "PID yaw-rate damping on r_s"),
    real("PID_KP_PS", 4.0, 0.0, 100.0, "1/s", "PID roll-rate proportional gain"),
    real("PID_KI_PS", 1.0, 0.0, 100.0, "1/s^2", "PID roll-rate integral gain"),
    real("PID_WO_TAU", 0.5, 0.0, 100.0, "s", "PID washout time constant of the q_s, r_s damping (0 = none)"),
    real("PID_FF", 1.0, 0.0, 1.0, "-", "PID reference feed-forward weight (0 = textbook PID)"),
    real("PID_QBAR_REF", 15700.0, 0.0, 1.0e6, "Pa", "PID schedule: dynamic pressure the gains are tuned at"),
    real("PID_SCHED_EXP", 0.0, 0.0, 2.0, "-", "PID extra schedule: u gains x (qbar_ref/qbar)^n (0: the allocation alone)"),
    // --- INDI (docs/tuning.md)
    real("INDI_KP_ALPHA", 20.0, 0.0, 1000.0, "1/s^2", "INDI outer-loop alpha proportional gain"),
    real("INDI_KD_ALPHA", 9.0, 0.0, 100.0, "1/s", "INDI outer-loop alpha rate gain"),
    real("INDI_KP_BETA", 15.0, 0.0, 1000.0, "1/s^2", "INDI outer-loop beta proportional gain"),
    real("INDI_KD_BETA", 8.0, 0.0, 100.0, "1/s", "INDI outer-loop beta rate gain"),
    real("INDI_KI", 20.0, 0.0, 1000.0, "1/s^3", "INDI outer-loop integral gain (alpha and beta)"),
    real("INDI_K_PS", 4.0, 0.0, 100.0, "1/s", "INDI roll-rate gain"),
    real("INDI_FILT_WN", 40.0, 1.0, 1000.0, "rad/s", "INDI gyro-derivative filter natural frequency (zeta 0.7)"),
    real("INDI_DELAY", 0.02, 0.0, 0.15, "s", "INDI model of the computer delay before the actuators"),
    real("INDI_G", 1.0, 0.0, 2.0, "-", "INDI increment gain (1 = full inversion)"),
    real("INDI_AERO_SYNC", 1.0, 0.0, 1.0, "-", "INDI weight of the model's moment change over the filter lag (0 = textbook)"),
    // --- disturbance estimate of the observer-backstepping law (docs/control-law.md)
    real("OBS_A3", 0.3, 0.0, 20.0, "-", "observer a3: disturbance estimate K03 = a3/eps^3 (0 = none; needs a1*gamma > a3)"),
    // --- model mismatch (with MDL_*_SCL above)
    real("MDL_CM_OFS", 0.0, -0.5, 0.5, "-", "offset added to the model's pitching-moment coefficient C_m(alpha)"),
    // --- DIRECT law: gyros and attitude only (docs/faults.md)
    real("DIR_K_P", 4.0, 0.0, 100.0, "1/s", "DIRECT roll-rate gain (p_s toward -K phi)"),
    real("DIR_K_Q", 6.0, 0.0, 100.0, "1/s", "DIRECT pitch-rate damping on q_s"),
    real("DIR_K_THETA", 12.0, 0.0, 1000.0, "1/s^2", "DIRECT pitch-attitude gain (theta toward the trim pitch)"),
    real("DIR_K_I", 4.0, 0.0, 1000.0, "1/s^3", "DIRECT pitch-attitude integral gain"),
    real("DIR_K_R", 3.0, 0.0, 100.0, "1/s", "DIRECT yaw-rate damping on r_s"),
    real("DIR_THETA_RATE", 3.0, 0.1, 100.0, "deg/s", "DIRECT pitch reference: from the pitch at entry toward the trim pitch at this rate"),
    // --- sensor monitors and reversion (docs/faults.md)
    real("FD_A_RES", 0.4, 0.01, 30.0, "deg", "alpha vane fault: |alpha vane - alpha synthesised| beyond this"),
    real("FD_A_PERSIST", 0.05, 0.0, 10.0, "s", "alpha vane fault: for this long"),
    real("FD_B_RES", 0.4, 0.01, 30.0, "deg", "beta vane fault: |beta vane - beta synthesised| beyond this"),
    real("FD_B_PERSIST", 0.05, 0.0, 10.0, "s", "beta vane fault: for this long"),
    real("FD_V_RES", 10.0, 0.1, 1000.0, "m/s", "airspeed fault: |airspeed - airspeed synthesised| beyond this"),
    real("FD_V_PERSIST", 0.2, 0.0, 10.0, "s", "airspeed fault: for this long"),
    real("FD_G_RES", 0.3, 0.01, 30.0, "deg", "gyro fault: |pitch - pitch propagated from the gyros| beyond this"),
    real("FD_G_PERSIST", 0.02, 0.0, 10.0, "s", "gyro fault: for this long"),
    real("FD_ATT_LAG", 0.0323, 0.0, 1.0, "s", "attitude sensor lag (first moment of the airframe's [sensors] attitude), led by the synthesis"),
    real("FD_GYRO_LAG", 0.0255, 0.0, 1.0, "s", "gyro lag (first moment of the airframe's [sensors] inertial)"),
    real("FD_VANE_LAG", 0.02, 0.0, 1.0, "s", "vane lag (first moment of the airframe's [sensors] air_data), given to the synthesis"),
    real("FD_VANE_MAX", 60.0, 1.0, 180.0, "deg", "largest |alpha|, |beta| a vane reads"),
    real("FD_GYRO_MAX", 400.0, 1.0, 2000.0, "deg/s", "largest |p|, |q|, |r| a gyro reads"),
    real("FD_RES_TAU", 0.05, 0.0, 10.0, "s", "time constant of the residual filters"),
    real("FD_G_WASHOUT", 2.0, 0.01, 100.0, "s", "washout of the gyro-propagated pitch toward the measured pitch"),
    real("FD_PITCH_GATE", 50.0, 10.0, 89.0, "deg", "beyond this |pitch| the residual checks pause (Euler singularity of the filtered attitude)"),
    real("FD_WIND_TAU", 60.0, 0.1, 1.0e4, "s", "time constant of the wind estimate (frozen at an air-data fault)"),
    real("FD_RECOVER_S", 0.0, 0.0, 1.0e4, "s", "a failed sensor healthy this long is trusted again (0: only a reset)"),
    real("FD_SLEW", 150.0, 1.0, 1.0e4, "deg/s", "surface rate limit across a law transition (bumpless)"),
    real("FD_SLEW_S", 0.5, 0.0, 10.0, "s", "how long after a law transition the surface rate limit applies"),
    // --- turbulence schedule of the air-data thresholds (docs/faults.md)
    real("FD_TURB_K", 30.0, 0.0, 1000.0, "-", "air-data thresholds at least this x the rms gust (high-frequency residual) the other air-data sensors show (0: fixed)"),
    real("FD_TURB_HP", 0.3, 0.01, 10.0, "s", "the residuals' part faster than a low-pass over this is the gusts' high-frequency part"),
    real("FD_TURB_TAU", 2.0, 0.01, 100.0, "s", "time constant of the gusts' mean square (not fed by a residual beyond its threshold)"),
];
