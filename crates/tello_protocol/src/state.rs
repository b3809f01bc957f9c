//! [`TelloState`]: the drone's `key:value;` state packet.

use std::fmt;

/// One state packet, in the SDK's own units.
#[derive(Debug, Clone, Copy, PartialEq, Default)]
pub struct TelloState {
    /// Pitch, degrees.
    pub pitch_deg: i32,
    /// Roll, degrees.
    pub roll_deg: i32,
    /// Yaw, degrees.
    pub yaw_deg: i32,
    /// Speed along x, decimetres per second (`vgx`).
    pub vgx_dmps: i32,
    /// Speed along y, dm/s (`vgy`).
    pub vgy_dmps: i32,
    /// Speed along z, dm/s (`vgz`).
    pub vgz_dmps: i32,
    /// Lowest temperature, °C (`templ`).
    pub temp_low_c: i32,
    /// Highest temperature, °C (`temph`).
    pub temp_high_c: i32,
    /// Time-of-flight distance, cm (`tof`).
    pub tof_cm: i32,
    /// Height, cm (`h`).
    pub height_cm: i32,
    /// Battery, percent (`bat`).
    pub battery_pct: i32,
    /// Barometric altitude, m (`baro`).
    pub baro_m: f32,
    /// Motor-on time, s (`time`).
    pub time_s: i32,
    /// Acceleration x, 0.001 g (`agx`).
    pub agx_mg: f32,
    /// Acceleration y, 0.001 g (`agy`).
    pub agy_mg: f32,
    /// Acceleration z, 0.001 g (`agz`).
    pub agz_mg: f32,
}

/// A state packet that cannot be read.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
#[non_exhaustive]
pub enum StateError {
    /// Not UTF-8 text.
    #[error("state packet is not text")]
    NotText,
    /// A `key:value` pair without a colon.
    #[error("state packet field {0:?} has no ':'")]
    NoColon(String),
    /// A value that is not a number.
    #[error("state packet field {key}: {value:?} is not a number")]
    NotANumber {
        /// The key.
        key: String,
        /// The value.
        value: String,
    },
    /// A required key is absent.
    #[error("state packet has no {0:?} field")]
    Missing(&'static str),
}

const KEYS: [&str; 16] = [
    "pitch", "roll", "yaw", "vgx", "vgy", "vgz", "templ", "temph", "tof", "h", "bat", "baro",
    "time", "agx", "agy", "agz",
];

impl TelloState {
    /// Parses a state packet. Unknown keys (mission-pad fields of some firmware) are
    /// ignored; every key of the standard packet must be present.
    pub fn parse(datagram: &[u8]) -> Result<Self, StateError> {
        let text = std::str::from_utf8(datagram).map_err(|_| StateError::NotText)?;
        let mut values = [None::<f64>; 16];
        for field in text.trim().split(';').filter(|f| !f.trim().is_empty()) {
            let (key, value) = field
                .split_once(':')
                .ok_or_else(|| StateError::NoColon(field.chars().take(32).collect()))?;
            let Some(i) = KEYS.iter().position(|k| *k == key.trim()) else {
                continue;
            };
            let v: f64 = value
                .trim()
                .parse()
                .ok()
                .filter(|v: &f64| v.is_finite())
                .ok_or_else(|| StateError::NotANumber {
                    key: key.trim().to_owned(),
                    value: value.chars().take(32).collect(),
                })?;
            values[i] = Some(v);
        }
        let get = |i: usize| values[i].ok_or(StateError::Missing(KEYS[i]));
        let int =
            |i: usize| get(i).map(|v| v.round().clamp(i32::MIN as f64, i32::MAX as f64) as i32);
        // Finite as f64 is not enough: 1e39 becomes infinity as f32.
        let float = |i: usize| {
            get(i).and_then(|v| {
                Some(v as f32)
                    .filter(|f| f.is_finite())
                    .ok_or_else(|| StateError::NotANumber {
                        key: KEYS[i].to_owned(),
                        value: format!("{v:e} (out of range)"),
                    })
            })
        };
        Ok(Self {
            pitch_deg: int(0)?,
            roll_deg: int(1)?,
            yaw_deg: int(2)?,
            vgx_dmps: int(3)?,
            vgy_dmps: int(4)?,
            vgz_dmps: int(5)?,
            temp_low_c: int(6)?,
            temp_high_c: int(7)?,
            tof_cm: int(8)?,
            height_cm: int(9)?,
            battery_pct: int(10)?,
            baro_m: float(11)?,
            time_s: int(12)?,
            agx_mg: float(13)?,
            agy_mg: float(14)?,
            agz_mg: float(15)?,
        })
    }
}

impl fmt::Display for TelloState {
    /// The packet's wire text, in the firmware's key order.
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        write!(
            f,
            "pitch:{};roll:{};yaw:{};vgx:{};vgy:{};vgz:{};templ:{};temph:{};tof:{};h:{};bat:{};baro:{:.2};time:{};agx:{:.2};agy:{:.2};agz:{:.2};\r\n",
            self.pitch_deg,
            self.roll_deg,
            self.yaw_deg,
            self.vgx_dmps,
            self.vgy_dmps,
            self.vgz_dmps,
            self.temp_low_c,
            self.temp_high_c,
            self.tof_cm,
            self.height_cm,
            self.battery_pct,
            self.baro_m,
            self.time_s,
            self.agx_mg,
            self.agy_mg,
            self.agz_mg
        )
    }
}
