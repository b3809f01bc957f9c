//! [`SimWorld`]: drone, payload, wind and camera advanced together, producing the messages
//! the camera tracker and the Tello link would publish.
//!
//! Two rigs ([`Rig`]): the ideal one (every effect off: commands reach the drone at once, a
//! 1 px tracker 2 frames late, an unlimited motor) and the realistic one, which adds the
//! command path over Wi-Fi ([`CommandPathParams`]), a webcam tracker's latency, blur and
//! outliers ([`TrackerNoiseParams::webcam`]), the Tello's own loop ([`TelloLoopParams`]),
//! the rotor downwash on the payload ([`DownwashParams`]), battery sag ([`BatteryParams`])
//! and a motor thrust limit. Each effect has its own parameters and can be switched off.

use nalgebra::Vector3;
use rand_chacha::ChaCha8Rng;
use rand_distr::{Distribution, StandardNormal};
use serde::{Deserialize, Serialize};
use std::collections::VecDeque;

use shared_types::{
    DroneTelemetry, FlightState, LinkState, PayloadObservation, SimGroundTruth, TrackState,
};

use crate::battery::BatteryParams;
use crate::camera::{Blob, Camera, CameraParams, TrackerModel, TrackerNoiseParams};
use crate::command_path::{CommandPath, CommandPathParams};
use crate::downwash::{Downwash, DownwashParams};
use crate::noise::{NoiseStreams, Stream};
use crate::payload_drone::{ParamError, PayloadDrone, PayloadDroneParams, G_MPS2};
use crate::tello_loop::{Drift, Heading, TelloLoopParams};

/// Which rig a mission flies: the starting point its `[sim_world.world]` keys override.
#[derive(Debug, Clone, Copy, PartialEq, Eq, Default, Deserialize, Serialize)]
#[serde(rename_all = "snake_case")]
pub enum Rig {
    /// Every effect off: the simulator as it was before the realistic rig.
    #[default]
    Ideal,
    /// The real Tello rig as far as it is known (each effect's source in its doc).
    Realistic,
}

impl Rig {
    /// The config name.
    pub fn name(self) -> &'static str {
        match self {
            Rig::Ideal => "ideal",
            Rig::Realistic => "realistic",
        }
    }
}

/// Everything that defines a simulated run.
#[derive(Debug, Clone, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields, default)]
pub struct SimWorldParams {
    /// Drone and payload.
    pub drone: PayloadDroneParams,
    /// The external camera.
    pub camera: CameraParams,
    /// The tracker's noise.
    pub tracker: TrackerNoiseParams,
    /// Integration step (≤ 5 ms).
    pub substep_s: f64,
    /// Where the drone starts, hovering.
    pub start_pos_m: [f64; 3],
    /// Standard deviation of the gust velocity (0: still air).
    pub wind_sigma_mps: f64,
    /// Correlation time of the gusts.
    pub wind_tau_s: f64,
    /// Frames a lost blob is held at its last position (track "held") before it is lost.
    pub hold_frames: u32,
    /// The latent label of this configuration (ground truth only, e.g. −1 / +1 for 18 / 30 cm).
    pub latent: Vec<f32>,
    /// Intervals `[start_s, end_s]` of world time (from the world's start, settling
    /// included) in which something hides the payload: the camera sees no blob.
    pub occlusions: Vec<[f64; 2]>,
    /// Times the camera is knocked out of place and put back (a bumped tripod): the
    /// payload can leave the image while the drone stays where it is.
    pub camera_knocks: Vec<CameraKnock>,
    /// The way of the commands to the drone's loop.
    pub command_path: CommandPathParams,
    /// The Tello's own loop: stick mapping, drift, per-flight variation.
    pub tello_loop: TelloLoopParams,
    /// The rotor wake on the payload.
    pub downwash: DownwashParams,
    /// The battery's sag.
    pub battery: BatteryParams,
}

/// `[[…world.camera_knocks]]`: the camera displaced over an interval of world time (as
/// `occlusions`). Ground truth keeps the undisturbed camera's view.
#[derive(Debug, Clone, Copy, PartialEq, Deserialize, Serialize)]
#[serde(deny_unknown_fields)]
pub struct CameraKnock {
    /// Start, in seconds of world time.
    pub from_s: f64,
    /// End, in seconds of world time.
    pub to_s: f64,
    /// How far the camera is moved (x right, y away from the scene, z up).
    pub offset_m: [f64; 3],
}

impl Default for SimWorldParams {
    fn default() -> Self {
        Self {
            drone: PayloadDroneParams::default(),
            camera: CameraParams::default(),
            tracker: TrackerNoiseParams::default(),
            substep_s: 0.002,
            start_pos_m: [0.0, 0.0, 1.2],
            wind_sigma_mps: 0.0,
            wind_tau_s: 2.0,
            hold_frames: 3,
            latent: vec![1.0],
            occlusions: Vec::new(),
            camera_knocks: Vec::new(),
            command_path: CommandPathParams::default(),
            tello_loop: TelloLoopParams::default(),
            downwash: DownwashParams::default(),
            battery: BatteryParams::default(),
        }
    }
}

impl SimWorldParams {
    /// The parameters of `rig`.
    pub fn for_rig(rig: Rig) -> Self {
        match rig {
            Rig::Ideal => Self::default(),
            Rig::Realistic => Self::realistic(),
        }
    }

    /// The realistic rig: the ideal one with every effect on at its documented value.
    ///
    /// - motors: limited, at `drone.max_thrust_n` (see there).
    /// - wind 0.1 m/s: chosen, indoor draughts and the drone's own recirculation.
    pub fn realistic() -> Self {
        let mut p = Self::default();
        p.drone.thrust_limited = true;
        p.tracker = TrackerNoiseParams::webcam();
        p.wind_sigma_mps = 0.1;
        p.command_path = CommandPathParams::tello_wifi();
        p.tello_loop = TelloLoopParams::tello();
        p.downwash = DownwashParams::tello();
        p.battery = BatteryParams::tello();
        p
    }
}

/// What went wrong building a world.
#[derive(Debug, Clone, PartialEq, thiserror::Error)]
#[non_exhaustive]
pub enum WorldError {
    /// A drone or payload parameter is out of range.
    #[error("drone: {0}")]
    Drone(#[from] ParamError),
    /// A world parameter is out of range.
    #[error("{0}")]
    World(String),
    /// The drone cannot lift what it carries.
    #[error(
        "the drone cannot lift a {payload_g:.0} g payload: {total_g:.0} g in all needs \
         {needed_n:.2} N, its motors give {available_n:.2} N now (at most {max_payload_g:.0} g)"
    )]
    Overloaded {
        /// The payload's mass, in g.
        payload_g: f64,
        /// Drone and payload, in g.
        total_g: f64,
        /// The thrust hovering needs, in N.
        needed_n: f64,
        /// The thrust the motors give at this charge, in N.
        available_n: f64,
        /// The heaviest payload they can hover with, in g.
        max_payload_g: f64,
    },
}

/// Refuses a drone whose motors cannot hover with what it carries now.
fn check_lift(drone: &PayloadDrone) -> Result<(), WorldError> {
    let Some(available_n) = drone.available_thrust_n() else {
        return Ok(());
    };
    let p = drone.params();
    let needed_n = p.total_mass_kg() * G_MPS2;
    if needed_n < available_n {
        return Ok(());
    }
    Err(WorldError::Overloaded {
        payload_g: p.payload_mass_kg * 1e3,
        total_g: p.total_mass_kg() * 1e3,
        needed_n,
        available_n,
        max_payload_g: (available_n / G_MPS2 - p.drone_mass_kg).max(0.0) * 1e3,
    })
}

/// The simulated world of one run.
#[derive(Debug, Clone)]
pub struct SimWorld {
    params: SimWorldParams,
    drone: PayloadDrone,
    camera: Camera,
    tracker: TrackerModel,
    wind_rng: ChaCha8Rng,
    wind_mps: Vector3<f64>,
    time_ns: u64,
    next_frame_ns: u64,
    frame_period_ns: u64,
    frame_seq: u64,
    last_blob: Option<Blob>,
    frames_since_seen: u32,
    last_obs: PayloadObservation,
    command: Vector3<f64>,
    command_path: CommandPath,
    drift: Drift,
    heading: Heading,
    downwash: Downwash,
    latency_rng: ChaCha8Rng,
    /// Tracker outputs waiting out the pipeline's latency: (release time, observation,
    /// the payload as seen at exposure).
    pending: VecDeque<(u64, PayloadObservation, Option<Vector3<f64>>)>,
    /// The battery's charge at take-off.
    start_charge: f64,
    /// Whether the sticks fly the command as it is (no rc rounding, no deadband).
    ideal_sticks: bool,
}

/// The messages of one tick.
#[derive(Debug, Clone, Copy, PartialEq)]
pub struct TickOutput {
    /// The latest camera observation.
    pub observation: PayloadObservation,
    /// The drone's state report.
    pub telemetry: DroneTelemetry,
    /// The truth.
    pub truth: SimGroundTruth,
}

/// Checks the settings a world cannot run with.
fn validate(params: &SimWorldParams) -> Result<(), WorldError> {
    if !(params.substep_s > 0.0 && params.substep_s <= 0.005) {
        return Err(WorldError::World(format!(
            "substep_s = {}: must be in (0, 0.005]",
            params.substep_s
        )));
    }
    if !(params.camera.fps > 0.0 && params.camera.fps <= 240.0) {
        return Err(WorldError::World(format!(
            "camera.fps = {}: must be in (0, 240]",
            params.camera.fps
        )));
    }
    if params.latent.len() > shared_types::MAX_LATENT_DIMS {
        return Err(WorldError::World(format!(
            "latent has {} dimensions; at most {}",
            params.latent.len(),
            shared_types::MAX_LATENT_DIMS
        )));
    }
    if !(params.wind_sigma_mps >= 0.0 && params.wind_tau_s > 0.0) {
        return Err(WorldError::World(
            "wind_sigma_mps must be >= 0 and wind_tau_s > 0".into(),
        ));
    }
    if let Some(o) = params
        .occlusions
        .iter()
        .find(|o| !(o[0].is_finite() && o[1].is_finite() && 0.0 <= o[0] && o[0] <= o[1]))
    {
        return Err(WorldError::World(format!(
            "occlusions: [{}, {}] is not an interval of seconds [start, end] with 0 <= start <= end",
            o[0], o[1]
        )));
    }
    if let Some(k) = params.camera_knocks.iter().find(|k| {
        !(k.from_s.is_finite()
            && k.to_s.is_finite()
            && 0.0 <= k.from_s
            && k.from_s <= k.to_s
            && k.offset_m.iter().all(|x| x.is_finite()))
    }) {
        return Err(WorldError::World(format!(
            "camera_knocks: from_s = {}, to_s = {}, offset_m = {:?}: needs \
             0 <= from_s <= to_s seconds and a finite offset",
            k.from_s, k.to_s, k.offset_m
        )));
    }
    for check in [
        params.command_path.validate(),
        params.tello_loop.validate(),
        params.downwash.validate(),
        params.battery.validate(),
        params.tracker.validate(),
    ] {
        check.map_err(WorldError::World)?;
    }
    Ok(())
}

impl SimWorld {
    /// A world at time 0 with the drone hovering at the start position.
    pub fn new(params: SimWorldParams, seed: u64) -> Result<Self, WorldError> {
        validate(&params)?;
        let noise = NoiseStreams::new(seed);
        let start = Vector3::from(params.start_pos_m);
        // This flight's draws: the loop's spread, then the battery's charge.
        let mut flight_rng = noise.rng(Stream::Flight);
        let flight_drone = params
            .tello_loop
            .draw_flight(&params.drone, &mut flight_rng);
        let [lo, hi] = params.battery.start_charge;
        let u: f64 = rand::Rng::random(&mut flight_rng);
        let start_charge = lo + (hi - lo) * u;
        let heading = Heading::new(
            &params.tello_loop,
            &mut flight_rng,
            noise.rng(Stream::Heading),
        );
        let mut drone = PayloadDrone::hovering(flight_drone, start)?;
        drone.set_thrust_share(
            params
                .battery
                .thrust_share(params.battery.charge(start_charge, 0.0)),
        );
        check_lift(&drone)?;
        let frame_period_ns = (1e9 / params.camera.fps).round() as u64;
        Ok(Self {
            camera: Camera::new(params.camera.clone()),
            tracker: TrackerModel::new(params.tracker.clone(), &noise),
            wind_rng: noise.rng(Stream::Wind),
            wind_mps: Vector3::zeros(),
            command_path: CommandPath::new(params.command_path.clone(), &noise),
            drift: Drift::new(&params.tello_loop, noise.rng(Stream::Drift)),
            heading,
            downwash: Downwash::new(
                params.downwash.clone(),
                params.camera.payload_radius_m,
                noise.rng(Stream::Downwash),
            ),
            latency_rng: noise.rng(Stream::CameraLatency),
            pending: VecDeque::new(),
            start_charge,
            ideal_sticks: !params.tello_loop.quantize_rc && params.tello_loop.deadband == 0.0,
            drone,
            time_ns: 0,
            next_frame_ns: 0,
            frame_period_ns,
            frame_seq: 0,
            last_blob: None,
            frames_since_seen: u32::MAX,
            last_obs: PayloadObservation::default(),
            command: Vector3::zeros(),
            params,
        })
    }

    /// The parameters.
    pub fn params(&self) -> &SimWorldParams {
        &self.params
    }

    /// The drone and payload.
    pub fn drone(&self) -> &PayloadDrone {
        &self.drone
    }

    /// Mutable access to the drone (scenario set-up in tests).
    pub fn drone_mut(&mut self) -> &mut PayloadDrone {
        &mut self.drone
    }

    /// The camera.
    pub fn camera(&self) -> &Camera {
        &self.camera
    }

    /// Picks up or drops off the payload now (see [`PayloadDrone::set_payload`]); `latent` is
    /// the new task's label, reported as the truth from now on.
    pub fn set_payload(
        &mut self,
        string_length_m: f64,
        payload_mass_kg: f64,
        latent: Vec<f32>,
    ) -> Result<(), WorldError> {
        if latent.len() > shared_types::MAX_LATENT_DIMS {
            return Err(WorldError::World(format!(
                "latent has {} dimensions; at most {}",
                latent.len(),
                shared_types::MAX_LATENT_DIMS
            )));
        }
        let before = self.drone.clone();
        self.drone.set_payload(string_length_m, payload_mass_kg)?;
        if let Err(e) = check_lift(&self.drone) {
            self.drone = before;
            return Err(e);
        }
        self.params.drone.string_length_m = string_length_m;
        self.params.drone.payload_mass_kg = payload_mass_kg;
        self.params.latent = latent;
        Ok(())
    }

    /// The battery's charge now (0..1; 1 throughout on the ideal rig).
    pub fn battery_charge(&self) -> f64 {
        self.params
            .battery
            .charge(self.start_charge, self.time_ns as f64 * 1e-9)
    }

    /// Simulated time.
    pub fn time_ns(&self) -> u64 {
        self.time_ns
    }

    /// Advances `duration_s` with the normalised command (vx, vy, vz) held, calling
    /// `on_frame` for every camera frame taken on the way (at the camera's rate).
    pub fn advance(
        &mut self,
        command: Vector3<f64>,
        duration_s: f64,
        mut on_frame: impl FnMut(&PayloadObservation),
    ) {
        self.advance_with(command, duration_s, |o, _| on_frame(o));
    }

    /// One control tick of `period_s` whose `command` was decided on the observation of its
    /// start: the previous command flies on for the command path's `tick_latency_ms` (the
    /// planner's computation), then `command` for the rest. For the clocks that hand the
    /// world each tick's command at once (lockstep, data collection).
    pub fn advance_tick(
        &mut self,
        command: Vector3<f64>,
        period_s: f64,
        mut on_frame: impl FnMut(&PayloadObservation),
    ) {
        let latency_s = (self.params.command_path.tick_latency_ms * 1e-3).min(period_s);
        if latency_s > 0.0 {
            self.advance(self.command, latency_s, &mut on_frame);
            self.advance(command, period_s - latency_s, on_frame);
        } else {
            self.advance(command, period_s, on_frame);
        }
    }

    /// [`SimWorld::advance`], also giving each frame the payload's position at the frame
    /// time as the camera sees it (`None` while an occlusion hides it; moved while the
    /// camera is knocked), for rendering the camera's image.
    pub fn advance_with(
        &mut self,
        command: Vector3<f64>,
        duration_s: f64,
        mut on_frame: impl FnMut(&PayloadObservation, Option<&Vector3<f64>>),
    ) {
        self.command = command;
        self.command_path.command(command, self.time_ns);
        let end_ns = self.time_ns + (duration_s * 1e9).round() as u64;
        let sub_ns = (self.params.substep_s * 1e9).round() as u64;
        while self.time_ns < end_ns {
            if self.time_ns >= self.next_frame_ns {
                let (mut obs, payload) = self.take_frame();
                let release =
                    self.time_ns + self.params.tracker.draw_latency_ns(&mut self.latency_rng);
                // Outputs keep their order: a frame is never out before the one before it.
                let release = self.pending.back().map_or(release, |p| release.max(p.0));
                // Stamped when the tracker has it, as the real tracker stamps its frames.
                obs.frame_stamp_ns = release;
                obs.header.stamp_ns = release;
                self.pending.push_back((release, obs, payload));
                self.next_frame_ns += self.frame_period_ns;
            }
            while let Some((_, obs, payload)) = self
                .pending
                .front()
                .filter(|p| p.0 <= self.time_ns)
                .copied()
            {
                self.pending.pop_front();
                self.last_obs = obs;
                on_frame(&self.last_obs, payload.as_ref());
            }
            let dt_ns = sub_ns.min(end_ns - self.time_ns);
            let dt = dt_ns as f64 * 1e-9;
            self.update_wind(dt);
            self.update_effects(dt);
            let flown = self.command_path.flown_at(self.time_ns);
            let sticks = if self.ideal_sticks {
                flown
            } else {
                self.params.tello_loop.sticks(flown)
            };
            let sticks = self.heading.to_world(sticks);
            self.drone.step(sticks, dt);
            self.time_ns += dt_ns;
        }
    }

    /// The drone's nuisances for the next substep: drift, downwash, battery.
    fn update_effects(&mut self, dt: f64) {
        self.heading.step(dt);
        let bias = self.drift.step(dt);
        self.drone.set_velocity_bias(bias);
        let s = *self.drone.state();
        let f = self.downwash.force_n(
            dt,
            &s.thrust_n,
            &s.drone_pos_m,
            &s.payload_pos_m,
            &s.payload_vel_mps,
        );
        self.drone.set_payload_force(f);
        let share = self.params.battery.thrust_share(self.battery_charge());
        self.drone.set_thrust_share(share);
    }

    fn update_wind(&mut self, dt: f64) {
        let sigma = self.params.wind_sigma_mps;
        if sigma == 0.0 {
            return;
        }
        // Ornstein–Uhlenbeck gusts, horizontal.
        let tau = self.params.wind_tau_s;
        let k = (2.0 * dt / tau).sqrt() * sigma;
        for axis in 0..2 {
            let n: f64 = StandardNormal.sample(&mut self.wind_rng);
            self.wind_mps[axis] += -self.wind_mps[axis] * dt / tau + k * n;
        }
        self.drone.set_wind(self.wind_mps);
    }

    /// Where the camera sees the payload now: its position, less the camera's knock (a
    /// camera moved by d sees the world moved by −d).
    fn payload_as_seen(&self) -> Vector3<f64> {
        let t_s = self.time_ns as f64 * 1e-9;
        let knock: Vector3<f64> = self
            .params
            .camera_knocks
            .iter()
            .filter(|k| (k.from_s..k.to_s).contains(&t_s))
            .map(|k| Vector3::from(k.offset_m))
            .sum();
        self.drone.state().payload_pos_m - knock
    }

    /// Takes a camera frame; returns the tracker's output and the payload as the camera sees
    /// it (`None` while an occlusion hides it).
    fn take_frame(&mut self) -> (PayloadObservation, Option<Vector3<f64>>) {
        let seen_at = self.payload_as_seen();
        let truth = self.camera.project(&seen_at);
        let image_velocity = self
            .camera
            .image_velocity(&seen_at, &self.drone.state().payload_vel_mps)
            .unwrap_or((0.0, 0.0));
        let t_s = self.time_ns as f64 * 1e-9;
        let hidden = self
            .params
            .occlusions
            .iter()
            .any(|o| (o[0]..o[1]).contains(&t_s));
        // The tracker's noise streams advance either way, so an occlusion changes nothing else.
        let seen = self
            .tracker
            .frame(truth, image_velocity, &self.camera)
            .filter(|_| !hidden);
        let (blob, state) = match seen {
            Some(b) => {
                // Like the real tracker: stable once it has been seen consistently.
                let state = if self.frames_since_seen == 0 {
                    TrackState::Stable
                } else {
                    TrackState::Acquiring
                };
                self.last_blob = Some(b);
                self.frames_since_seen = 0;
                (Some(b), state)
            }
            None => {
                self.frames_since_seen = self.frames_since_seen.saturating_add(1);
                if self.frames_since_seen <= self.params.hold_frames {
                    (self.last_blob, TrackState::Held)
                } else {
                    (None, TrackState::None)
                }
            }
        };
        let mut obs = PayloadObservation {
            frame_seq: self.frame_seq,
            frame_stamp_ns: self.time_ns,
            track_state: state.to_wire(),
            ..Default::default()
        };
        if let Some(b) = blob.filter(|_| state != TrackState::None) {
            obs.u_px = b.u_px as f32;
            obs.v_px = b.v_px as f32;
            obs.area_px = b.area_px as f32;
        }
        obs.header.stamp_ns = self.time_ns;
        self.frame_seq += 1;
        (obs, (!hidden).then_some(seen_at))
    }

    /// The latest camera observation, for tick `step`.
    pub fn observation(&self, step: u64) -> PayloadObservation {
        let mut obs = self.last_obs;
        obs.header.step = step;
        obs.header.stamp_ns = self.time_ns;
        obs
    }

    /// The drone's state report, for tick `step`, as a Tello would give it.
    pub fn telemetry(&self, step: u64) -> DroneTelemetry {
        let s = self.drone.state();
        let f = s.thrust_n;
        // Attitude from the thrust direction (the body z axis points along the thrust).
        let roll = (f.x).atan2(f.z).to_degrees();
        let pitch = (f.y).atan2(f.z).to_degrees();
        let t = self.time_ns as f64 * 1e-9;
        // The accelerometer feels thrust, drag and the string's pull (not gravity).
        let a = self.drone.specific_force_mps2();
        let battery_pct = if self.params.battery.enabled {
            100.0 * self.battery_charge()
        } else {
            // About 12 minutes of flight on a full battery.
            (100.0 - t / 7.2).max(0.0)
        };
        let mut m = DroneTelemetry {
            roll_deg: roll as f32,
            pitch_deg: pitch as f32,
            vx_mps: s.drone_vel_mps.x as f32,
            vy_mps: s.drone_vel_mps.y as f32,
            vz_mps: s.drone_vel_mps.z as f32,
            ax_mps2: a.x as f32,
            ay_mps2: a.y as f32,
            az_mps2: (a.z - G_MPS2) as f32,
            height_m: s.drone_pos_m.z as f32,
            tof_m: s.drone_pos_m.z as f32,
            baro_m: s.drone_pos_m.z as f32,
            temp_c: 45.0,
            flight_time_s: t as f32,
            battery_pct: battery_pct as f32,
            state_packets: (t * 10.0) as u32,
            link_state: LinkState::Connected.to_wire(),
            flight_state: FlightState::Flying.to_wire(),
            ..Default::default()
        };
        m.header.step = step;
        m.header.stamp_ns = self.time_ns;
        m
    }

    /// The truth, for tick `step`.
    pub fn ground_truth(&self, step: u64) -> SimGroundTruth {
        let s = self.drone.state();
        let p = self.drone.params();
        let v3 = |v: &Vector3<f64>| [v.x as f32, v.y as f32, v.z as f32];
        let mut latent = [0.0f32; shared_types::MAX_LATENT_DIMS];
        latent[..self.params.latent.len()].copy_from_slice(&self.params.latent);
        let blob = self.camera.project(&s.payload_pos_m);
        let mut m = SimGroundTruth {
            drone_pos_m: v3(&s.drone_pos_m),
            drone_vel_mps: v3(&s.drone_vel_mps),
            payload_pos_m: v3(&s.payload_pos_m),
            payload_vel_mps: v3(&s.payload_vel_mps),
            string_length_m: if p.has_payload() {
                p.string_length_m as f32
            } else {
                0.0
            },
            payload_mass_kg: if p.has_payload() {
                p.payload_mass_kg as f32
            } else {
                0.0
            },
            latent,
            payload_u_px: blob.map_or(f32::NAN, |b| b.u_px as f32),
            payload_v_px: blob.map_or(f32::NAN, |b| b.v_px as f32),
            payload_area_px: blob.map_or(f32::NAN, |b| b.area_px as f32),
            command: [
                self.command.x as f32,
                self.command.y as f32,
                self.command.z as f32,
            ],
            wind_mps: v3(&self.wind_mps),
            velocity_bias_mps: v3(&self.drone.velocity_bias_mps()),
            latent_dims: self.params.latent.len() as u8,
            payload_attached: u8::from(p.has_payload()),
            ..Default::default()
        };
        m.header.step = step;
        m.header.stamp_ns = self.time_ns;
        m
    }

    /// The three messages of tick `step`.
    pub fn tick_output(&self, step: u64) -> TickOutput {
        TickOutput {
            observation: self.observation(step),
            telemetry: self.telemetry(step),
            truth: self.ground_truth(step),
        }
    }
}
