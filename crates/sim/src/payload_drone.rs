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
//! World frame: x right, y away from the camera, z up; SI units. Integration: fixed-step RK4
//! of the 18-dimensional state, followed by projection back onto the string length.

use nalgebra::Vector3;
use serde::Deserialize;

use crate::rk4::rk4_step;

/// Gravity.
pub const G_MPS2: f64 = 9.81;

/// Physical and controller parameters of the drone and payload.
#[derive(Debug, Clone, PartialEq, Deserialize)]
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

/// The drone with its payload.
#[derive(Debug, Clone)]
pub struct PayloadDrone {
    params: PayloadDroneParams,
    mode: DroneMode,
    state: PayloadDroneState,
    /// Wind velocity (held between substeps).
    wind_mps: Vector3<f64>,
}

impl PayloadDrone {
    /// A drone hovering at `pos_m` with the payload hanging still below it.
    pub fn hovering(params: PayloadDroneParams, pos_m: Vector3<f64>) -> Result<Self, ParamError> {
        params.validate()?;
        let total = params.drone_mass_kg
            + if params.has_payload() {
                params.payload_mass_kg
            } else {
                0.0
            };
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
        let s = &self.state;
        let taut = (s.payload_pos_m - s.drone_pos_m).norm()
            >= self.params.string_length_m * (1.0 - SLACK_TOLERANCE);
        let x = self.state.to_array();
        let next = rk4_step(&x, dt_s, |x| self.derivative(x, &v_cmd, taut));
        self.state = PayloadDroneState::from_array(&next);
        self.project_onto_string();
    }

    fn derivative(&self, x: &[f64; N], v_cmd: &Vector3<f64>, taut: bool) -> [f64; N] {
        let s = PayloadDroneState::from_array(x);
        let p = &self.params;
        let (m_q, m_l) = (p.drone_mass_kg, p.payload_mass_kg);
        let g = Vector3::z() * G_MPS2;

        // Onboard velocity loop (payload-unaware PI with acceleration limits).
        let err = v_cmd - s.drone_vel_mps;
        let mut a_des = err / p.tau_v_s + s.vel_error_integral_m / (p.tau_v_s * p.integral_time_s);
        let xy = a_des.xy().norm();
        if xy > p.accel_max_xy_mps2 {
            let k = p.accel_max_xy_mps2 / xy;
            a_des.x *= k;
            a_des.y *= k;
        }
        a_des.z = a_des.z.clamp(-p.accel_max_z_mps2, p.accel_max_z_mps2);
        let thrust_demand = (a_des + g) * m_q;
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
        let saturated = xy > p.accel_max_xy_mps2 || a_des.z.abs() >= p.accel_max_z_mps2;
        let integral_rate = if saturated { Vector3::zeros() } else { err };

        // External forces (everything but the string).
        let f_q = thrust - g * m_q - (s.drone_vel_mps - self.wind_mps) * (p.drone_drag_per_s * m_q);
        let r = s.payload_pos_m - s.drone_pos_m;
        let dist = r.norm();
        let v_rel = s.payload_vel_mps - s.drone_vel_mps;
        let (a_q, a_l) = if p.has_payload() && dist > 1e-9 {
            let q = r / dist;
            let swing = v_rel - q * v_rel.dot(&q);
            let f_l = -g * m_l
                - (s.payload_vel_mps - self.wind_mps) * (p.payload_drag_per_s * m_l)
                - swing * (p.swing_damping_per_s * m_l);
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
            let a_l = (f_l - q * tension) / m_l;
            let a_q = match self.mode {
                DroneMode::Flying => (f_q + q * tension) / m_q,
                DroneMode::Fixed => Vector3::zeros(),
            };
            (a_q, a_l)
        } else {
            let a_q = match self.mode {
                DroneMode::Flying => f_q / m_q,
                DroneMode::Fixed => Vector3::zeros(),
            };
            // No payload: the "payload" rides with the drone.
            (a_q, a_q)
        };
        let drone_vel = match self.mode {
            DroneMode::Flying => s.drone_vel_mps,
            DroneMode::Fixed => Vector3::zeros(),
        };

        let mut dx = [0.0; N];
        for (i, v) in [
            drone_vel,
            a_q,
            s.payload_vel_mps,
            a_l,
            thrust_rate,
            integral_rate,
        ]
        .iter()
        .enumerate()
        {
            dx[3 * i..3 * i + 3].copy_from_slice(v.as_slice());
        }
        dx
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
