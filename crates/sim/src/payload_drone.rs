//! [`PayloadDrone`]: a Tello-like quadcopter with a payload hanging on a string.
//!
//! The drone is a point mass whose onboard velocity loop does not know about the payload: a
//! PI loop on the velocity error (time constant `tau_v_s`, integral time `integral_time_s`,
//! acceleration limits) sets the thrust vector, which reaches the body through a first-order
//! tilt lag. The payload is a point mass on a massless string (a spherical pendulum whose
//! pivot is the drone). While the string is taut its tension is solved from the constraint
//! `|p_L − p_Q| = L`, so it acts on both bodies: a heavier payload moves the drone too. A slack
//! string carries no tension; when it snaps taut again the relative radial velocity is
//! removed inelastically, conserving momentum. Linear drag against the (gusty) wind on both
//! bodies, and light swing damping on the payload's motion relative to the drone.
//!
//! Inputs the world sets between steps (held for the step): the wind, an external force on
//! the payload (the rotor downwash, [`crate::Downwash`]), a bias of the loop's velocity
//! estimate (optical-flow drift, [`crate::TelloLoopParams`]) and the share of the rated
//! thrust the battery still gives ([`crate::BatteryParams`]). A ground at z = 0 stops both
//! bodies: a drone that cannot hold its payload descends and sits on it.
//!
//! World frame: x right, y away from the camera, z up; SI units. Integration: fixed-step RK4
//! of the 18-dimensional state, followed by projection back onto the string length.

use nalgebra::Vector3;
use serde::{Deserialize, Serialize};

use crate::rk4::rk4_step;

/// Gravity.
pub const G_MPS2: f64 = 9.81;

/// Physical and controller parameters of the drone and payload.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct PayloadDroneParams {
    /// Drone mass.
    pub drone_mass_kg: f64,
    /// Payload mass (0 for no payload).
    pub payload_mass_kg: f64,
    /// String length (0 for no payload).
    pub string_length_m: f64,
    /// Velocity of a full (1.0) normalised command.
    pub command_scale_mps: f64,
    /// Time constant of the onboard velocity loop.
    pub tau_v_s: f64,
    /// Integral time of the velocity loop (removes the payload's steady pull).
    pub integral_time_s: f64,
    /// Horizontal acceleration limit of the velocity loop.
    pub accel_max_xy_mps2: f64,
    /// Vertical acceleration limit of the velocity loop.
    pub accel_max_z_mps2: f64,
    /// Lag of the thrust vector behind the loop's demand (tilting takes time); 0 for none.
    pub tilt_lag_s: f64,
    /// Linear drag of the drone, per unit mass.
    pub drone_drag_per_s: f64,
    /// Linear drag of the payload, per unit mass.
    pub payload_drag_per_s: f64,
    /// Damping of the payload's swing (velocity relative to the drone, across the string).
    pub swing_damping_per_s: f64,
    /// Whether the motors limit the thrust. Off (the ideal rig): the loop's vertical limit
    /// `accel_max_z_mps2` bounds its whole demand, integral included, which caps an 80 g
    /// drone's lift at ~1.03 N (~24 g of payload). On: that limit bounds the proportional
    /// part only, the integrator carries the payload's weight, and the motors saturate at
    /// `max_thrust_n` (times the battery's share).
    pub thrust_limited: bool,
    /// Largest thrust the motors give on a full battery, in newtons, when limited: 1.5 N
    /// (thrust-to-weight 1.9 for the 80 g Tello), chosen so that a 40 g payload, the
    /// heaviest the task family names, is carried on a charged battery and not on an empty
    /// one (users report Tellos struggling above ~40 g; not measured here).
    pub max_thrust_n: f64,
}

impl Default for PayloadDroneParams {
    fn default() -> Self {
        Self {
            drone_mass_kg: 0.080,
            payload_mass_kg: 0.020,
            string_length_m: 0.30,
            command_scale_mps: 0.6,
            tau_v_s: 0.3,
            integral_time_s: 1.5,
            accel_max_xy_mps2: 4.0,
            accel_max_z_mps2: 3.0,
            tilt_lag_s: 0.05,
            drone_drag_per_s: 0.3,
            payload_drag_per_s: 0.2,
            swing_damping_per_s: 0.15,
            thrust_limited: false,
            max_thrust_n: 1.5,
        }
    }
}

/// A parameter out of its physical range.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[error("{name} = {value}: {requirement}")]
pub struct ParamError {
    /// Parameter name.
    pub name: &'static str,
    /// Its value.
    pub value: f64,
    /// What it must be.
    pub requirement: &'static str,
}

impl PayloadDroneParams {
    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let check = |name, value: f64, ok: bool, requirement| {
            if ok && value.is_finite() {
                Ok(())
            } else {
                Err(ParamError {
                    name,
                    value,
                    requirement,
                })
            }
        };
        check(
            "drone_mass_kg",
            self.drone_mass_kg,
            self.drone_mass_kg > 0.0,
            "must be > 0",
        )?;
        check(
            "payload_mass_kg",
            self.payload_mass_kg,
            self.payload_mass_kg >= 0.0,
            "must be >= 0",
        )?;
        check(
            "string_length_m",
            self.string_length_m,
            self.string_length_m >= 0.0 && self.string_length_m <= 3.0,
            "must be in [0, 3]",
        )?;
        check(
            "command_scale_mps",
            self.command_scale_mps,
            self.command_scale_mps > 0.0,
            "must be > 0",
        )?;
        check("tau_v_s", self.tau_v_s, self.tau_v_s > 0.0, "must be > 0")?;
        check(
            "integral_time_s",
            self.integral_time_s,
            self.integral_time_s > 0.0,
            "must be > 0",
        )?;
        check(
            "accel_max_xy_mps2",
            self.accel_max_xy_mps2,
            self.accel_max_xy_mps2 > 0.0,
            "must be > 0",
        )?;
        check(
            "accel_max_z_mps2",
            self.accel_max_z_mps2,
            self.accel_max_z_mps2 > 0.0 && self.accel_max_z_mps2 < G_MPS2,
            "must be in (0, g)",
        )?;
        check(
            "tilt_lag_s",
            self.tilt_lag_s,
            self.tilt_lag_s >= 0.0,
            "must be >= 0",
        )?;
        check(
            "max_thrust_n",
            self.max_thrust_n,
            self.max_thrust_n > 0.0,
            "must be > 0 newtons",
        )?;
        for (name, v) in [
            ("drone_drag_per_s", self.drone_drag_per_s),
            ("payload_drag_per_s", self.payload_drag_per_s),
            ("swing_damping_per_s", self.swing_damping_per_s),
        ] {
            check(name, v, v >= 0.0, "must be >= 0")?;
        }
        Ok(())
    }

    /// Whether a payload hangs from the drone.
    pub fn has_payload(&self) -> bool {
        self.payload_mass_kg > 0.0 && self.string_length_m > 0.0
    }

    /// The mass the drone carries: its own and the payload's.
    pub fn total_mass_kg(&self) -> f64 {
        self.drone_mass_kg
            + if self.has_payload() {
                self.payload_mass_kg
            } else {
                0.0
            }
    }
}

/// How the drone moves.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum DroneMode {
    /// Flown by its velocity loop, pushed and pulled by the payload.
    Flying,
    /// Held in place (a fixed pivot), for pendulum checks.
    Fixed,
}

/// The full simulated state.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct PayloadDroneState {
    /// Drone position.
    pub drone_pos_m: Vector3<f64>,
    /// Drone velocity.
    pub drone_vel_mps: Vector3<f64>,
    /// Payload position.
    pub payload_pos_m: Vector3<f64>,
    /// Payload velocity.
    pub payload_vel_mps: Vector3<f64>,
    /// Thrust vector actually applied (lags the loop's demand).
    pub thrust_n: Vector3<f64>,
    /// Integral of the velocity error.
    pub vel_error_integral_m: Vector3<f64>,
}

const N: usize = 18;

/// Relative shortfall of the string length below which the string counts as slack.
const SLACK_TOLERANCE: f64 = 1e-4;

impl PayloadDroneState {
    fn to_array(self) -> [f64; N] {
        let mut x = [0.0; N];
        for (i, v) in [
            self.drone_pos_m,
            self.drone_vel_mps,
            self.payload_pos_m,
            self.payload_vel_mps,
            self.thrust_n,
            self.vel_error_integral_m,
        ]
        .iter()
        .enumerate()
        {
            x[3 * i..3 * i + 3].copy_from_slice(v.as_slice());
        }
        x
    }

    fn from_array(x: &[f64; N]) -> Self {
        let v = |i: usize| Vector3::new(x[3 * i], x[3 * i + 1], x[3 * i + 2]);
        Self {
            drone_pos_m: v(0),
            drone_vel_mps: v(1),
            payload_pos_m: v(2),
            payload_vel_mps: v(3),
            thrust_n: v(4),
            vel_error_integral_m: v(5),
        }
    }
}

/// What [`PayloadDrone::forces`] finds at one state.
struct Forces {
    drone_accel_mps2: Vector3<f64>,
    payload_accel_mps2: Vector3<f64>,
    thrust_rate_n_per_s: Vector3<f64>,
    integral_rate_mps: Vector3<f64>,
    string_on_drone_n: Vector3<f64>,
}

/// The drone with its payload.
#[derive(Debug, Clone)]
pub struct PayloadDrone {
    params: PayloadDroneParams,
    mode: DroneMode,
    state: PayloadDroneState,
    /// Wind velocity (held between substeps).
    wind_mps: Vector3<f64>,
    /// External force on the payload (downwash), held between substeps.
    payload_force_n: Vector3<f64>,
    /// Error of the loop's velocity estimate (optical-flow drift): it regulates v + bias.
    velocity_bias_mps: Vector3<f64>,
    /// Share of `max_thrust_n` the battery gives now (1 on a full battery).
    thrust_share: f64,
}

impl PayloadDrone {
    /// A drone hovering at `pos_m` with the payload hanging still below it.
    pub fn hovering(params: PayloadDroneParams, pos_m: Vector3<f64>) -> Result<Self, ParamError> {
        params.validate()?;
        let total = params.total_mass_kg();
        let payload_pos = pos_m - Vector3::z() * params.string_length_m;
        // The integrator holds exactly what hovering with the payload needs.
        let integral_z = params.payload_mass_kg * G_MPS2 / params.drone_mass_kg
            * params.tau_v_s
            * params.integral_time_s;
        let state = PayloadDroneState {
            drone_pos_m: pos_m,
            drone_vel_mps: Vector3::zeros(),
            payload_pos_m: payload_pos,
            payload_vel_mps: Vector3::zeros(),
            thrust_n: Vector3::z() * total * G_MPS2,
            vel_error_integral_m: if params.has_payload() {
                Vector3::z() * integral_z
            } else {
                Vector3::zeros()
            },
        };
        Ok(Self {
            params,
            mode: DroneMode::Flying,
            state,
            wind_mps: Vector3::zeros(),
            payload_force_n: Vector3::zeros(),
            velocity_bias_mps: Vector3::zeros(),
            thrust_share: 1.0,
        })
    }

    /// Picks up (`string_length_m`, `payload_mass_kg` > 0) or drops off (either 0) the
    /// payload mid-flight. A picked-up payload starts hanging straight below the drone, moving
    /// with it; the drone's velocity loop is not told (its integrator catches up, as on the
    /// real drone).
    pub fn set_payload(
        &mut self,
        string_length_m: f64,
        payload_mass_kg: f64,
    ) -> Result<(), ParamError> {
        let mut params = self.params.clone();
        params.string_length_m = string_length_m;
        params.payload_mass_kg = payload_mass_kg;
        params.validate()?;
        self.params = params;
        let s = &mut self.state;
        s.payload_pos_m = s.drone_pos_m - Vector3::z() * self.params.string_length_m.max(0.0);
        s.payload_vel_mps = s.drone_vel_mps;
        Ok(())
    }

    /// Holds the drone still (a fixed pivot) or lets it fly.
    pub fn set_mode(&mut self, mode: DroneMode) {
        self.mode = mode;
        if mode == DroneMode::Fixed {
            self.state.drone_vel_mps = Vector3::zeros();
        }
    }

    /// The parameters.
    pub fn params(&self) -> &PayloadDroneParams {
        &self.params
    }

    /// The state.
    pub fn state(&self) -> &PayloadDroneState {
        &self.state
    }

    /// Replaces the state (tests, scenario set-up); the string length is re-imposed at the
    /// next step.
    pub fn set_state(&mut self, state: PayloadDroneState) {
        self.state = state;
    }

    /// Sets the wind velocity, held until changed.
    pub fn set_wind(&mut self, wind_mps: Vector3<f64>) {
        self.wind_mps = wind_mps;
    }

    /// Sets the external force on the payload (newtons), held until changed.
    pub fn set_payload_force(&mut self, force_n: Vector3<f64>) {
        self.payload_force_n = force_n;
    }

    /// Sets the error of the loop's velocity estimate, held until changed.
    pub fn set_velocity_bias(&mut self, bias_mps: Vector3<f64>) {
        self.velocity_bias_mps = bias_mps;
    }

    /// The onboard velocity estimate's bias, m/s.
    pub fn velocity_bias_mps(&self) -> Vector3<f64> {
        self.velocity_bias_mps
    }

    /// Sets the share of the rated thrust the battery gives (0..1], held until changed.
    pub fn set_thrust_share(&mut self, share: f64) {
        self.thrust_share = share;
    }

    /// The largest thrust the motors give now, if they are limited.
    pub fn available_thrust_n(&self) -> Option<f64> {
        self.params
            .thrust_limited
            .then_some(self.params.max_thrust_n * self.thrust_share)
    }

    /// The string's pull on the drone now (newtons; zero when slack or without payload).
    pub fn string_force_n(&self) -> Vector3<f64> {
        let x = self.state.to_array();
        let v_cmd = Vector3::zeros();
        self.forces(&x, &v_cmd, self.is_taut()).string_on_drone_n
    }

    /// The accelerometer's reading: every force on the drone but gravity, per unit mass
    /// (thrust, drag and the string's pull), m/s².
    pub fn specific_force_mps2(&self) -> Vector3<f64> {
        let s = &self.state;
        let p = &self.params;
        let drag = (s.drone_vel_mps - self.wind_mps) * (p.drone_drag_per_s * p.drone_mass_kg);
        if s.drone_pos_m.z <= 0.0 && s.drone_vel_mps.norm_squared() == 0.0 {
            // On the ground: the ground holds the drone up.
            return Vector3::z() * G_MPS2;
        }
        (s.thrust_n - drag + self.string_force_n()) / p.drone_mass_kg
    }

    fn is_taut(&self) -> bool {
        let s = &self.state;
        (s.payload_pos_m - s.drone_pos_m).norm()
            >= self.params.string_length_m * (1.0 - SLACK_TOLERANCE)
    }

    /// Kinetic plus potential energy of the payload (of the whole system when flying).
    pub fn energy_j(&self) -> f64 {
        let s = &self.state;
        let p = &self.params;
        let mut e = 0.5 * p.payload_mass_kg * s.payload_vel_mps.norm_squared()
            + p.payload_mass_kg * G_MPS2 * s.payload_pos_m.z;
        if self.mode == DroneMode::Flying {
            e += 0.5 * p.drone_mass_kg * s.drone_vel_mps.norm_squared()
                + p.drone_mass_kg * G_MPS2 * s.drone_pos_m.z;
        }
        e
    }

    /// Advances by `dt_s` with the normalised velocity command `command` (x, y, z in −1..1,
    /// clamped) held throughout.
    pub fn step(&mut self, command: Vector3<f64>, dt_s: f64) {
        let v_cmd = command.map(|c| c.clamp(-1.0, 1.0)) * self.params.command_scale_mps;
        // Taut or slack is decided once per step: RK4's inner stages sample slightly inside
        // the string's sphere, and switching the tension off there would dissipate energy.
        let taut = self.is_taut();
        let x = self.state.to_array();
        let next = rk4_step(&x, dt_s, |x| self.derivative(x, &v_cmd, taut));
        self.state = PayloadDroneState::from_array(&next);
        self.project_onto_string();
        self.stand_on_ground();
    }

    /// Neither body goes below z = 0: a body that reaches the ground stops there (no
    /// bounce, no sliding). A drone on the ground takes off again once its thrust exceeds
    /// its weight.
    fn stand_on_ground(&mut self) {
        let s = &mut self.state;
        if s.payload_pos_m.z < 0.0 {
            s.payload_pos_m.z = 0.0;
            s.payload_vel_mps = Vector3::zeros();
        }
        if s.drone_pos_m.z < 0.0 {
            s.drone_pos_m.z = 0.0;
            s.drone_vel_mps = Vector3::zeros();
            if !self.params.has_payload() {
                s.payload_pos_m = s.drone_pos_m;
                s.payload_vel_mps = s.drone_vel_mps;
            }
        }
    }

    fn derivative(&self, x: &[f64; N], v_cmd: &Vector3<f64>, taut: bool) -> [f64; N] {
        let s = PayloadDroneState::from_array(x);
        let f = self.forces(x, v_cmd, taut);
        let drone_vel = match self.mode {
            DroneMode::Flying => s.drone_vel_mps,
            DroneMode::Fixed => Vector3::zeros(),
        };
        let mut dx = [0.0; N];
        for (i, v) in [
            drone_vel,
            f.drone_accel_mps2,
            s.payload_vel_mps,
            f.payload_accel_mps2,
            f.thrust_rate_n_per_s,
            f.integral_rate_mps,
        ]
        .iter()
        .enumerate()
        {
            dx[3 * i..3 * i + 3].copy_from_slice(v.as_slice());
        }
        dx
    }

    /// The onboard velocity loop's thrust demand and whether it is saturated: a
    /// payload-unaware PI loop on the (biased) velocity estimate, with acceleration limits
    /// and, where the motors are limited, a thrust cap.
    fn thrust_demand(&self, s: &PayloadDroneState, v_cmd: &Vector3<f64>) -> (Vector3<f64>, bool) {
        let p = &self.params;
        let g = Vector3::z() * G_MPS2;
        let err = v_cmd - (s.drone_vel_mps + self.velocity_bias_mps);
        let mut a_p = err / p.tau_v_s;
        let integral = s.vel_error_integral_m / (p.tau_v_s * p.integral_time_s);
        let Some(max_thrust) = self.available_thrust_n() else {
            // The ideal rig: the loop's limits bound the whole demand.
            let mut a_des = a_p + integral;
            let xy = a_des.xy().norm();
            if xy > p.accel_max_xy_mps2 {
                let k = p.accel_max_xy_mps2 / xy;
                a_des.x *= k;
                a_des.y *= k;
            }
            a_des.z = a_des.z.clamp(-p.accel_max_z_mps2, p.accel_max_z_mps2);
            let saturated = xy > p.accel_max_xy_mps2 || a_des.z.abs() >= p.accel_max_z_mps2;
            return ((a_des + g) * p.drone_mass_kg, saturated);
        };
        let xy = a_p.xy().norm();
        if xy > p.accel_max_xy_mps2 {
            let k = p.accel_max_xy_mps2 / xy;
            a_p.x *= k;
            a_p.y *= k;
        }
        let z_limited = a_p.z.abs() >= p.accel_max_z_mps2;
        a_p.z = a_p.z.clamp(-p.accel_max_z_mps2, p.accel_max_z_mps2);
        let mut thrust = (a_p + integral + g) * p.drone_mass_kg;
        // Rotors only push up along the body axis.
        thrust.z = thrust.z.max(0.0);
        let norm = thrust.norm();
        let capped = norm > max_thrust;
        if capped {
            thrust *= max_thrust / norm;
        }
        (thrust, xy > p.accel_max_xy_mps2 || z_limited || capped)
    }

    /// Accelerations and rates of the state at `x`.
    fn forces(&self, x: &[f64; N], v_cmd: &Vector3<f64>, taut: bool) -> Forces {
        let s = PayloadDroneState::from_array(x);
        let p = &self.params;
        let (m_q, m_l) = (p.drone_mass_kg, p.payload_mass_kg);
        let g = Vector3::z() * G_MPS2;

        let (thrust_demand, saturated) = self.thrust_demand(&s, v_cmd);
        let thrust_rate = if p.tilt_lag_s > 0.0 {
            (thrust_demand - s.thrust_n) / p.tilt_lag_s
        } else {
            Vector3::zeros()
        };
        let thrust = if p.tilt_lag_s > 0.0 {
            s.thrust_n
        } else {
            thrust_demand
        };
        // Anti-windup: the integrator stops growing while the demand is saturated.
        let err = v_cmd - (s.drone_vel_mps + self.velocity_bias_mps);
        let integral_rate = if saturated { Vector3::zeros() } else { err };

        // External forces (everything but the string).
        let f_q = thrust - g * m_q - (s.drone_vel_mps - self.wind_mps) * (p.drone_drag_per_s * m_q);
        let r = s.payload_pos_m - s.drone_pos_m;
        let dist = r.norm();
        let v_rel = s.payload_vel_mps - s.drone_vel_mps;
        let fixed = |a: Vector3<f64>| match self.mode {
            DroneMode::Flying => a,
            DroneMode::Fixed => Vector3::zeros(),
        };
        let mut out = Forces {
            drone_accel_mps2: fixed(f_q / m_q),
            // No payload: the "payload" rides with the drone.
            payload_accel_mps2: fixed(f_q / m_q),
            thrust_rate_n_per_s: thrust_rate,
            integral_rate_mps: integral_rate,
            string_on_drone_n: Vector3::zeros(),
        };
        if !(p.has_payload() && dist > 1e-9) {
            return out;
        }
        let q = r / dist;
        let swing = v_rel - q * v_rel.dot(&q);
        let f_l = -g * m_l
            - (s.payload_vel_mps - self.wind_mps) * (p.payload_drag_per_s * m_l)
            - swing * (p.swing_damping_per_s * m_l)
            + self.payload_force_n;
        // Tension from q·(a_L − a_Q) = −|v_rel|²/dist (the string length stays constant).
        let tension = if !taut {
            0.0
        } else {
            let t = match self.mode {
                DroneMode::Flying => {
                    let mu = m_q * m_l / (m_q + m_l);
                    mu * (v_rel.norm_squared() / dist + q.dot(&f_l) / m_l - q.dot(&f_q) / m_q)
                }
                DroneMode::Fixed => m_l * v_rel.norm_squared() / dist + q.dot(&f_l),
            };
            t.max(0.0) // a string can only pull
        };
        out.payload_accel_mps2 = (f_l - q * tension) / m_l;
        out.drone_accel_mps2 = fixed((f_q + q * tension) / m_q);
        out.string_on_drone_n = q * tension;
        out
    }

    /// Puts a taut string back at its exact length (integration drifts by ~1e-9 m a step) and
    /// removes a separating radial velocity (a slack string snapping taut is inelastic);
    /// conserves momentum.
    fn project_onto_string(&mut self) {
        let p = &self.params;
        let s = &mut self.state;
        if !p.has_payload() {
            s.payload_pos_m = s.drone_pos_m;
            s.payload_vel_mps = s.drone_vel_mps;
            return;
        }
        let r = s.payload_pos_m - s.drone_pos_m;
        let dist = r.norm();
        if dist < p.string_length_m * (1.0 - SLACK_TOLERANCE) || dist < 1e-12 {
            return; // slack
        }
        let q = r / dist;
        // Mass fractions that move each body (a fixed drone does not move).
        let (w_q, w_l) = match self.mode {
            DroneMode::Flying => {
                let m = p.drone_mass_kg + p.payload_mass_kg;
                (p.payload_mass_kg / m, p.drone_mass_kg / m)
            }
            DroneMode::Fixed => (0.0, 1.0),
        };
        let excess = dist - p.string_length_m;
        s.drone_pos_m += q * (excess * w_q);
        s.payload_pos_m -= q * (excess * w_l);
        let radial = (s.payload_vel_mps - s.drone_vel_mps).dot(&q);
        if radial > 0.0 {
            s.drone_vel_mps += q * (radial * w_q);
            s.payload_vel_mps -= q * (radial * w_l);
        }
    }
}
