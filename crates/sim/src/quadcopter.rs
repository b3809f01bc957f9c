//! [`Quadcopter`]: a Crazyflie-like quadcopter with a 12-D state (position, velocity,
//! roll/pitch/yaw, body rates), the report's simulated experiment.
//!
//! Newton–Euler rigid body, X-configuration with four first-order motors, linear drag. A
//! cascaded controller that does not know the payload tracks roll and pitch set-points (angle
//! P loop feeding a body-rate PI loop) and a yaw-rate set-point, while an altitude PID sets the
//! collective thrust so the vehicle stays at one height. An extra payload mass (0, 0.05,
//! 0.1 kg) hangs rigidly just below the centre, adding mass and roll/pitch inertia.
//!
//! Scaling: a real 27 g Crazyflie has about 0.6 N of thrust and cannot lift 0.1 kg. Here each
//! motor gives up to 0.75 N (`motor_max_thrust_n`, five times a Crazyflie motor), so the
//! heaviest configuration (0.127 kg, 1.25 N weight) keeps a thrust-to-weight ratio of 2.4.
//! Everything else (mass, arm, inertia) is the Crazyflie's.

use nalgebra::{Matrix3, Matrix4, Rotation3, Vector3, Vector4};

use crate::payload_drone::{ParamError, G_MPS2};
use crate::rk4::rk4_step;

/// Vehicle, payload and controller parameters.
#[derive(Debug, Clone, PartialEq)]
pub struct QuadcopterParams {
    /// Vehicle mass without payload (Crazyflie 2.x: 27 g).
    pub base_mass_kg: f64,
    /// Extra payload mass.
    pub payload_mass_kg: f64,
    /// How far below the centre of mass the payload sits.
    pub payload_offset_m: f64,
    /// Centre-to-motor distance.
    pub arm_length_m: f64,
    /// Diagonal inertia of the bare vehicle (x, y, z).
    pub inertia_kgm2: [f64; 3],
    /// Largest thrust of one motor (scaled, see the module doc).
    pub motor_max_thrust_n: f64,
    /// Time constant of a motor's thrust.
    pub motor_tau_s: f64,
    /// Yaw reaction torque per newton of thrust.
    pub yaw_torque_per_n_m: f64,
    /// Linear drag force per unit velocity.
    pub drag_ns_per_m: f64,
    /// Angle loop gain (rate set-point per radian of error).
    pub angle_gain_per_s: f64,
    /// Body-rate loop proportional gain.
    pub rate_kp_per_s: f64,
    /// Body-rate loop integral gain.
    pub rate_ki_per_s2: f64,
    /// Altitude loop gains (proportional, derivative, integral).
    pub altitude_gains: [f64; 3],
    /// Largest roll and pitch set-point.
    pub max_tilt_rad: f64,
    /// Largest yaw-rate set-point.
    pub max_yaw_rate_rad_s: f64,
}

impl Default for QuadcopterParams {
    fn default() -> Self {
        Self {
            base_mass_kg: 0.027,
            payload_mass_kg: 0.0,
            payload_offset_m: 0.02,
            arm_length_m: 0.046,
            inertia_kgm2: [1.4e-5, 1.4e-5, 2.17e-5],
            motor_max_thrust_n: 0.75,
            motor_tau_s: 0.03,
            yaw_torque_per_n_m: 0.006,
            drag_ns_per_m: 0.02,
            angle_gain_per_s: 8.0,
            rate_kp_per_s: 40.0,
            rate_ki_per_s2: 60.0,
            altitude_gains: [6.0, 4.0, 2.0],
            max_tilt_rad: 0.3,
            max_yaw_rate_rad_s: 1.0,
        }
    }
}

impl QuadcopterParams {
    /// Total mass.
    pub fn mass_kg(&self) -> f64 {
        self.base_mass_kg + self.payload_mass_kg
    }

    /// Inertia with the payload (a point mass `payload_offset_m` below the centre).
    pub fn inertia(&self) -> Vector3<f64> {
        let extra = self.payload_mass_kg * self.payload_offset_m.powi(2);
        Vector3::new(
            self.inertia_kgm2[0] + extra,
            self.inertia_kgm2[1] + extra,
            self.inertia_kgm2[2],
        )
    }

    /// Checks every parameter's range.
    pub fn validate(&self) -> Result<(), ParamError> {
        let positive = [
            ("base_mass_kg", self.base_mass_kg),
            ("arm_length_m", self.arm_length_m),
            ("motor_max_thrust_n", self.motor_max_thrust_n),
            ("motor_tau_s", self.motor_tau_s),
            ("max_tilt_rad", self.max_tilt_rad),
            ("max_yaw_rate_rad_s", self.max_yaw_rate_rad_s),
        ];
        for (name, value) in positive {
            if !(value.is_finite() && value > 0.0) {
                return Err(ParamError {
                    name,
                    value,
                    requirement: "must be > 0",
                });
            }
        }
        if !(self.payload_mass_kg.is_finite() && self.payload_mass_kg >= 0.0) {
            return Err(ParamError {
                name: "payload_mass_kg",
                value: self.payload_mass_kg,
                requirement: "must be >= 0",
            });
        }
        let hover_margin = 4.0 * self.motor_max_thrust_n / (self.mass_kg() * G_MPS2);
        if hover_margin < 1.3 {
            return Err(ParamError {
                name: "motor_max_thrust_n",
                value: self.motor_max_thrust_n,
                requirement: "four motors must lift 1.3 times the total weight",
            });
        }
        Ok(())
    }
}

/// The 12-D physical state plus the motors' and controller's internal states.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct QuadcopterState {
    /// Position (x, y, z up).
    pub pos_m: Vector3<f64>,
    /// Velocity.
    pub vel_mps: Vector3<f64>,
    /// Roll, pitch, yaw (Z-Y-X Euler angles).
    pub euler_rad: Vector3<f64>,
    /// Body rates (p, q, r).
    pub rates_rad_s: Vector3<f64>,
    /// Each motor's thrust.
    pub motor_n: Vector4<f64>,
    /// Integrals of the body-rate errors.
    pub rate_integral: Vector3<f64>,
    /// Integral of the altitude error.
    pub altitude_integral: f64,
}

impl QuadcopterState {
    /// The 12 physical coordinates: position, velocity, roll/pitch/yaw, body rates.
    pub fn physical(&self) -> [f64; 12] {
        let mut x = [0.0; 12];
        for (i, v) in [self.pos_m, self.vel_mps, self.euler_rad, self.rates_rad_s]
            .iter()
            .enumerate()
        {
            x[3 * i..3 * i + 3].copy_from_slice(v.as_slice());
        }
        x
    }
}

const N: usize = 20;

fn pack(s: &QuadcopterState) -> [f64; N] {
    let mut x = [0.0; N];
    x[..12].copy_from_slice(&s.physical());
    x[12..16].copy_from_slice(s.motor_n.as_slice());
    x[16..19].copy_from_slice(s.rate_integral.as_slice());
    x[19] = s.altitude_integral;
    x
}

fn unpack(x: &[f64; N]) -> QuadcopterState {
    let v = |i: usize| Vector3::new(x[i], x[i + 1], x[i + 2]);
    QuadcopterState {
        pos_m: v(0),
        vel_mps: v(3),
        euler_rad: v(6),
        rates_rad_s: v(9),
        motor_n: Vector4::new(x[12], x[13], x[14], x[15]),
        rate_integral: v(16),
        altitude_integral: x[19],
    }
}

/// The vehicle.
#[derive(Debug, Clone)]
pub struct Quadcopter {
    params: QuadcopterParams,
    state: QuadcopterState,
    hold_height_m: f64,
    // Motor thrusts → (collective thrust, roll, pitch, yaw torque), and its inverse.
    mix: Matrix4<f64>,
    mix_inverse: Matrix4<f64>,
}

impl Quadcopter {
    /// A vehicle hovering at `pos_m`, holding that height.
    pub fn hovering(params: QuadcopterParams, pos_m: Vector3<f64>) -> Result<Self, ParamError> {
        params.validate()?;
        let a = params.arm_length_m / std::f64::consts::SQRT_2;
        let k = params.yaw_torque_per_n_m;
        // Motors at (±a, ±a), alternating spin: front-right, front-left, back-left, back-right.
        let mix = Matrix4::new(
            1.0, 1.0, 1.0, 1.0, //
            -a, a, a, -a, // roll torque: y-offset × thrust
            -a, -a, a, a, // pitch torque: −x-offset × thrust
            k, -k, k, -k, // yaw reaction torque
        );
        let mix_inverse = mix.try_inverse().ok_or(ParamError {
            name: "arm_length_m",
            value: params.arm_length_m,
            requirement: "gives a singular mixer",
        })?;
        let hover_each = params.mass_kg() * G_MPS2 / 4.0;
        let ki = params.altitude_gains[2];
        // The integrator starts where hovering with the payload needs it.
        let altitude_integral = if ki > 0.0 {
            params.payload_mass_kg / params.base_mass_kg * G_MPS2 / ki
        } else {
            0.0
        };
        Ok(Self {
            state: QuadcopterState {
                pos_m,
                vel_mps: Vector3::zeros(),
                euler_rad: Vector3::zeros(),
                rates_rad_s: Vector3::zeros(),
                motor_n: Vector4::repeat(hover_each),
                rate_integral: Vector3::zeros(),
                altitude_integral,
            },
            hold_height_m: pos_m.z,
            mix,
            mix_inverse,
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &QuadcopterParams {
        &self.params
    }

    /// The state.
    pub fn state(&self) -> &QuadcopterState {
        &self.state
    }

    /// Clamps an action (roll, pitch set-points in rad, yaw-rate set-point in rad/s).
    pub fn clamp_action(&self, action: [f64; 3]) -> [f64; 3] {
        let p = &self.params;
        let c = |v: f64, m: f64| if v.is_finite() { v.clamp(-m, m) } else { 0.0 };
        [
            c(action[0], p.max_tilt_rad),
            c(action[1], p.max_tilt_rad),
            c(action[2], p.max_yaw_rate_rad_s),
        ]
    }

    /// Advances `dt_s` with `action` held.
    pub fn step(&mut self, action: [f64; 3], dt_s: f64) {
        let action = self.clamp_action(action);
        let x = pack(&self.state);
        let next = rk4_step(&x, dt_s, |x| self.derivative(x, &action));
        self.state = unpack(&next);
        // Keep yaw in (−π, π] so the state stays bounded.
        let yaw = &mut self.state.euler_rad.z;
        *yaw = yaw.sin().atan2(yaw.cos());
    }

    fn derivative(&self, x: &[f64; N], action: &[f64; 3]) -> [f64; N] {
        let s = unpack(x);
        let p = &self.params;
        let (roll, pitch, yaw) = (s.euler_rad.x, s.euler_rad.y, s.euler_rad.z);
        let i_nominal = Vector3::from(p.inertia_kgm2);

        // Controller (payload-unaware: nominal mass and inertia).
        let angle_err = Vector3::new(action[0] - roll, action[1] - pitch, 0.0);
        let rate_sp = Vector3::new(
            p.angle_gain_per_s * angle_err.x,
            p.angle_gain_per_s * angle_err.y,
            action[2],
        );
        let rate_err = rate_sp - s.rates_rad_s;
        let torque_cmd = (rate_err * p.rate_kp_per_s + s.rate_integral * p.rate_ki_per_s2)
            .component_mul(&i_nominal);
        let [kp, kd, ki] = p.altitude_gains;
        let z_err = self.hold_height_m - s.pos_m.z;
        let tilt = (roll.cos() * pitch.cos()).max(0.5);
        let thrust_cmd = p.base_mass_kg
            * (G_MPS2 + kp * z_err - kd * s.vel_mps.z + ki * s.altitude_integral)
            / tilt;
        let motor_cmd = (self.mix_inverse
            * Vector4::new(thrust_cmd, torque_cmd.x, torque_cmd.y, torque_cmd.z))
        .map(|f| f.clamp(0.0, p.motor_max_thrust_n));
        let motor_rate = (motor_cmd - s.motor_n) / p.motor_tau_s;

        // Rigid body.
        let wrench = self.mix * s.motor_n;
        let thrust = wrench[0];
        let torque = Vector3::new(wrench[1], wrench[2], wrench[3]);
        let r = Rotation3::from_euler_angles(roll, pitch, yaw);
        let m = p.mass_kg();
        let acc = r * Vector3::z() * (thrust / m)
            - Vector3::z() * G_MPS2
            - s.vel_mps * (p.drag_ns_per_m / m);
        let inertia = p.inertia();
        let w = s.rates_rad_s;
        let iw = w.component_mul(&inertia);
        let ang_acc = (torque - w.cross(&iw)).component_div(&inertia);
        // Z-Y-X Euler angle rates from body rates.
        let (sr, cr) = roll.sin_cos();
        let (tp, cp) = (pitch.tan(), pitch.cos().max(1e-6));
        let e = Matrix3::new(
            1.0,
            sr * tp,
            cr * tp, //
            0.0,
            cr,
            -sr, //
            0.0,
            sr / cp,
            cr / cp,
        );
        let euler_rate = e * w;

        let mut dx = [0.0; N];
        dx[0..3].copy_from_slice(s.vel_mps.as_slice());
        dx[3..6].copy_from_slice(acc.as_slice());
        dx[6..9].copy_from_slice(euler_rate.as_slice());
        dx[9..12].copy_from_slice(ang_acc.as_slice());
        dx[12..16].copy_from_slice(motor_rate.as_slice());
        dx[16..19].copy_from_slice(rate_err.as_slice());
        dx[19] = z_err;
        dx
    }
}
