//! The typed true state of the aircraft (what `Plant::truth()` returns).

use nalgebra::{UnitQuaternion, Vector3};

/// Actual surface positions (rad), after delay, limits and actuator lag.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct EffectorPositions {
    /// All four elevons together, + = trailing edge down.
    pub elevator_rad: f64,
    /// Differential elevons, + = left elevons down / right up.
    pub aileron_rad: f64,
    /// + = trailing edge left.
    pub rudder_rad: f64,
}

impl EffectorPositions {
    pub fn as_array(&self) -> [f64; 3] {
        [self.elevator_rad, self.aileron_rad, self.rudder_rad]
    }
}

/// True state. Flat earth, NED navigation frame, body axes x forward, y right, z down.
#[derive(Clone, Copy)]
pub struct AircraftState {
    /// c.g. position, NED (altitude = −down).
    pub position_ned_m: Vector3<f64>,
    /// Inertial (ground-relative) c.g. velocity in body axes.
    pub velocity_body_mps: Vector3<f64>,
    /// Attitude, rotation body → NED.
    pub attitude: UnitQuaternion<f64>,
    /// Body angular rate (p, q, r).
    pub omega_body_radps: Vector3<f64>,
    pub effectors: EffectorPositions,
    /// Engine thrust along body x (after the engine lag).
    pub thrust_n: f64,
    /// The (constant) wind the air-relative helpers subtract.
    pub wind_ned_mps: Vector3<f64>,
    /// Air data and Euler angles the plant computed for this state during its step, served
    /// by the accessors below instead of recomputing them (an atan2 or asin apiece) while
    /// the fields they depend on still hold the same bits.
    derived: Option<DerivedValues>,
}

/// Quantities derived from velocity, attitude and wind, with the bits of those fields.
#[derive(Debug, Clone, Copy, PartialEq)]
pub(crate) struct DerivedValues {
    key: [u64; 10],
    pub airspeed_mps: f64,
    pub alpha_rad: f64,
    pub beta_rad: f64,
    /// (roll φ, pitch θ, yaw ψ).
    pub euler_rad: (f64, f64, f64),
    pub velocity_ned_mps: Vector3<f64>,
}

/// Equality of the state itself (the cache of derived values is not part of it).
impl PartialEq for AircraftState {
    fn eq(&self, o: &AircraftState) -> bool {
        self.position_ned_m == o.position_ned_m
            && self.velocity_body_mps == o.velocity_body_mps
            && self.attitude == o.attitude
            && self.omega_body_radps == o.omega_body_radps
            && self.effectors == o.effectors
            && self.thrust_n == o.thrust_n
            && self.wind_ned_mps == o.wind_ned_mps
    }
}

impl std::fmt::Debug for AircraftState {
    fn fmt(&self, f: &mut std::fmt::Formatter<'_>) -> std::fmt::Result {
        f.debug_struct("AircraftState")
            .field("position_ned_m", &self.position_ned_m)
            .field("velocity_body_mps", &self.velocity_body_mps)
            .field("attitude", &self.attitude)
            .field("omega_body_radps", &self.omega_body_radps)
            .field("effectors", &self.effectors)
            .field("thrust_n", &self.thrust_n)
            .field("wind_ned_mps", &self.wind_ned_mps)
            .finish()
    }
}

impl AircraftState {
    /// A state from its fields (derived quantities computed on demand).
    pub fn new(
        position_ned_m: Vector3<f64>,
        velocity_body_mps: Vector3<f64>,
        attitude: UnitQuaternion<f64>,
        omega_body_radps: Vector3<f64>,
        effectors: EffectorPositions,
        thrust_n: f64,
        wind_ned_mps: Vector3<f64>,
    ) -> AircraftState {
        AircraftState {
            position_ned_m,
            velocity_body_mps,
            attitude,
            omega_body_radps,
            effectors,
            thrust_n,
            wind_ned_mps,
            derived: None,
        }
    }

    /// A state at the origin, at rest, level, in the wind `wind_ned_mps` (for the plant to
    /// fill in).
    pub(crate) fn at_rest(wind_ned_mps: Vector3<f64>) -> AircraftState {
        AircraftState::new(
            Vector3::zeros(),
            Vector3::zeros(),
            UnitQuaternion::identity(),
            Vector3::zeros(),
            EffectorPositions::default(),
            0.0,
            wind_ned_mps,
        )
    }

    /// Attaches the air data (V_T, α, β), Euler angles and NED velocity the plant computed
    /// for the current fields.
    #[inline]
    pub(crate) fn attach_derived(
        &mut self,
        (airspeed_mps, alpha_rad, beta_rad): (f64, f64, f64),
        euler_rad: (f64, f64, f64),
        velocity_ned_mps: Vector3<f64>,
    ) {
        self.derived = Some(DerivedValues {
            key: self.derived_key(),
            airspeed_mps,
            alpha_rad,
            beta_rad,
            euler_rad,
            velocity_ned_mps,
        });
    }

    /// [`AircraftState::attach_derived`] after the velocity alone has changed since the last
    /// attach (the attitude and wind, hence the Euler angles, are those it was made for):
    /// only the velocity's part of the key and the velocity's values are renewed. Attaches
    /// in full when nothing is attached.
    #[inline]
    pub(crate) fn reattach_derived_velocity(
        &mut self,
        (airspeed_mps, alpha_rad, beta_rad): (f64, f64, f64),
        euler_rad: (f64, f64, f64),
        velocity_ned_mps: Vector3<f64>,
    ) {
        let v = &self.velocity_body_mps;
        let velocity_key = [v.x.to_bits(), v.y.to_bits(), v.z.to_bits()];
        let Some(d) = &mut self.derived else {
            return self.attach_derived(
                (airspeed_mps, alpha_rad, beta_rad),
                euler_rad,
                velocity_ned_mps,
            );
        };
        d.key[..3].copy_from_slice(&velocity_key);
        debug_assert_eq!(d.euler_rad, euler_rad);
        d.airspeed_mps = airspeed_mps;
        d.alpha_rad = alpha_rad;
        d.beta_rad = beta_rad;
        d.velocity_ned_mps = velocity_ned_mps;
        debug_assert_eq!(self.derived.map(|d| d.key), Some(self.derived_key()));
    }

    /// The attached values without the check against the fields, for the plant's own truth:
    /// the plant replaces or clears them whenever it changes one of those fields.
    #[inline]
    pub(crate) fn attached_derived(&self) -> Option<&DerivedValues> {
        self.derived.as_ref()
    }

    /// Drops the attached values (after the plant edits a field they depend on).
    pub(crate) fn clear_derived(&mut self) {
        self.derived = None;
    }

    /// The bits of every field the derived quantities depend on.
    #[inline]
    fn derived_key(&self) -> [u64; 10] {
        let (v, q, w) = (
            &self.velocity_body_mps,
            self.attitude.quaternion(),
            &self.wind_ned_mps,
        );
        [
            v.x.to_bits(),
            v.y.to_bits(),
            v.z.to_bits(),
            q.w.to_bits(),
            q.i.to_bits(),
            q.j.to_bits(),
            q.k.to_bits(),
            w.x.to_bits(),
            w.y.to_bits(),
            w.z.to_bits(),
        ]
    }

    /// The cached values, if they still belong to the fields (a caller may have edited a copy).
    #[inline]
    fn derived(&self) -> Option<&DerivedValues> {
        let d = self.derived.as_ref()?;
        // One OR of XORs rather than ten compare-and-branch (or a memcmp call).
        let differs = self
            .derived_key()
            .iter()
            .zip(&d.key)
            .fold(0, |acc, (a, b)| acc | (a ^ b));
        (differs == 0).then_some(d)
    }

    /// Air-relative velocity in body axes (ground velocity minus wind).
    pub fn air_velocity_body_mps(&self) -> Vector3<f64> {
        self.velocity_body_mps - self.attitude.inverse_transform_vector(&self.wind_ned_mps)
    }
    /// True airspeed V_T.
    pub fn airspeed_mps(&self) -> f64 {
        match self.derived() {
            Some(d) => d.airspeed_mps,
            None => self.air_velocity_body_mps().norm(),
        }
    }
    /// α = atan2(w, u) of the air-relative velocity.
    pub fn alpha_rad(&self) -> f64 {
        if let Some(d) = self.derived() {
            return d.alpha_rad;
        }
        let v = self.air_velocity_body_mps();
        v.z.atan2(v.x)
    }
    /// β = asin(v / V_T) of the air-relative velocity.
    pub fn beta_rad(&self) -> f64 {
        if let Some(d) = self.derived() {
            return d.beta_rad;
        }
        let v = self.air_velocity_body_mps();
        let vt = v.norm();
        if vt > 0.0 {
            (v.y / vt).clamp(-1.0, 1.0).asin()
        } else {
            0.0
        }
    }
    pub fn altitude_m(&self) -> f64 {
        -self.position_ned_m.z
    }
    /// (roll φ, pitch θ, yaw ψ), ZYX Euler angles.
    pub fn euler_rad(&self) -> (f64, f64, f64) {
        match self.derived() {
            Some(d) => d.euler_rad,
            None => self.attitude.euler_angles(),
        }
    }
    pub fn velocity_ned_mps(&self) -> Vector3<f64> {
        match self.derived() {
            Some(d) => d.velocity_ned_mps,
            None => self.attitude.transform_vector(&self.velocity_body_mps),
        }
    }
    /// Stability-axis rates (p_s, q_s, r_s): p_s = p cos α + r sin α, r_s = −p sin α + r cos α.
    pub fn omega_stab_radps(&self) -> Vector3<f64> {
        let (s, c) = self.alpha_rad().sin_cos();
        let w = &self.omega_body_radps;
        Vector3::new(w.x * c + w.z * s, w.y, -w.x * s + w.z * c)
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    /// Renewing the velocity's part of the attached values against attaching them in
    /// full: the same key and values, so the checked accessors serve them.
    #[test]
    fn reattaching_after_a_velocity_change_is_a_full_attach() {
        let attitude = UnitQuaternion::from_euler_angles(0.1, 0.05, -0.2);
        let wind = Vector3::new(3.0, -2.0, 1.0);
        let mut t = AircraftState::at_rest(wind);
        t.attitude = attitude;
        t.velocity_body_mps = Vector3::new(170.0, 1.0, 8.0);
        let euler = attitude.euler_angles();
        t.attach_derived((170.2, 0.047, 0.006), euler, Vector3::new(169.0, 2.0, -3.0));
        t.velocity_body_mps = Vector3::new(171.0, -0.5, 9.0);
        let (air, v_ned) = ((171.3, 0.052, -0.003), Vector3::new(170.0, 1.0, -2.0));
        let mut full = t;
        full.attach_derived(air, euler, v_ned);
        t.reattach_derived_velocity(air, euler, v_ned);
        assert_eq!(t.derived, full.derived);
        assert_eq!((t.airspeed_mps(), t.alpha_rad(), t.beta_rad()), air);
        assert_eq!(t.velocity_ned_mps(), v_ned);
        // With nothing attached (a cleared truth), it attaches in full.
        let mut cleared = t;
        cleared.clear_derived();
        cleared.reattach_derived_velocity(air, euler, v_ned);
        assert_eq!(cleared.derived, full.derived);
    }
}
