//! [`Kernel`]: which inner loop the inference forward pass runs, chosen at run time from the
//! CPU's features and overridable with `LF_KERNEL` so tests and benchmarks can pin each one.

use std::fmt;

/// The environment variable that pins a kernel (`auto`, `f32`, or one of [`Kernel::name`]).
pub const KERNEL_ENV: &str = "LF_KERNEL";

/// An inference kernel. Each computes the same network; the f32 kernels differ from each
/// other only in rounding (FMA, summation order within a dot product), the bf16 one by the
/// stated tolerance (its middle layers round weights and activations to bf16).
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum Kernel {
    /// AVX-512 with the hidden-to-hidden layers in bf16 (AVX512-BF16 dot products, f32
    /// accumulation); the first and the output layer stay f32 (the inputs' small changes and
    /// the predicted deltas need f32's precision).
    Avx512Bf16,
    /// AVX-512 (F, BW, VL) f32 micro-kernel (12 × 32 tiles), bias and activation fused into
    /// the store.
    Avx512,
    /// AVX2 + FMA f32 micro-kernel (6 × 16 tiles), bias and activation fused into the store.
    Avx2,
    /// matrixmultiply's sgemm on the unpacked weights and a scalar epilogue: any CPU.
    Portable,
}

/// A kernel that could not be used.
#[derive(Debug, Clone, PartialEq, Eq, thiserror::Error)]
pub enum KernelError {
    /// The name is none of the kernels.
    #[error("unknown kernel {given:?} (auto, f32, avx512-bf16, avx512, avx2, portable)")]
    Unknown {
        /// What was asked for.
        given: String,
    },
    /// The CPU lacks a feature the kernel needs.
    #[error("the {kernel} kernel needs {missing}, which this CPU lacks")]
    Unsupported {
        /// The kernel asked for.
        kernel: &'static str,
        /// The missing CPU feature.
        missing: &'static str,
    },
}

impl Kernel {
    /// Every kernel, fastest first.
    pub const ALL: [Kernel; 4] = [
        Kernel::Avx512Bf16,
        Kernel::Avx512,
        Kernel::Avx2,
        Kernel::Portable,
    ];

    /// The kernel's name (as `LF_KERNEL` takes it).
    pub fn name(self) -> &'static str {
        match self {
            Kernel::Avx512Bf16 => "avx512-bf16",
            Kernel::Avx512 => "avx512",
            Kernel::Avx2 => "avx2",
            Kernel::Portable => "portable",
        }
    }

    /// Whether it computes in f32 throughout.
    pub fn is_f32(self) -> bool {
        self != Kernel::Avx512Bf16
    }

    /// The first CPU feature this kernel needs that this CPU lacks (`None`: it runs here).
    pub fn missing_feature(self) -> Option<&'static str> {
        #[cfg(target_arch = "x86_64")]
        {
            let needs: &[(&str, bool)] = match self {
                // The AVX-512 kernels run narrow output layers on the AVX2 tile.
                Kernel::Avx512Bf16 => &[
                    ("avx2", std::is_x86_feature_detected!("avx2")),
                    ("fma", std::is_x86_feature_detected!("fma")),
                    ("avx512f", std::is_x86_feature_detected!("avx512f")),
                    ("avx512bw", std::is_x86_feature_detected!("avx512bw")),
                    ("avx512vl", std::is_x86_feature_detected!("avx512vl")),
                    ("avx512bf16", std::is_x86_feature_detected!("avx512bf16")),
                ],
                Kernel::Avx512 => &[
                    ("avx2", std::is_x86_feature_detected!("avx2")),
                    ("fma", std::is_x86_feature_detected!("fma")),
                    ("avx512f", std::is_x86_feature_detected!("avx512f")),
                    ("avx512bw", std::is_x86_feature_detected!("avx512bw")),
                    ("avx512vl", std::is_x86_feature_detected!("avx512vl")),
                ],
                Kernel::Avx2 => &[
                    ("avx2", std::is_x86_feature_detected!("avx2")),
                    ("fma", std::is_x86_feature_detected!("fma")),
                ],
                Kernel::Portable => &[],
            };
            needs.iter().find(|(_, has)| !has).map(|(name, _)| *name)
        }
        #[cfg(not(target_arch = "x86_64"))]
        match self {
            Kernel::Portable => None,
            Kernel::Avx512Bf16 | Kernel::Avx512 => Some("avx512f"),
            Kernel::Avx2 => Some("avx2"),
        }
    }

    /// The fastest kernel this CPU runs: the bf16 one where the CPU has AVX512-BF16 (its
    /// plans agree with the f32 kernels' within the optimiser's own spread and the flights
    /// track as well: `tests/kernel_accuracy.rs`, results/kernel_flights.md), else the
    /// fastest f32 one.
    pub fn detect() -> Kernel {
        Kernel::ALL
            .into_iter()
            .find(|k| k.missing_feature().is_none())
            .unwrap_or(Kernel::Portable)
    }

    /// The fastest f32 kernel this CPU runs.
    pub fn detect_f32() -> Kernel {
        Kernel::ALL
            .into_iter()
            .filter(|k| k.is_f32())
            .find(|k| k.missing_feature().is_none())
            .unwrap_or(Kernel::Portable)
    }

    /// The kernel `setting` names (`None`, empty or `auto`: [`Kernel::detect`]; `f32`:
    /// [`Kernel::detect_f32`]).
    pub fn select(setting: Option<&str>) -> Result<Kernel, KernelError> {
        let given = setting.map(str::trim).unwrap_or("");
        if given.is_empty() || given == "auto" {
            return Ok(Kernel::detect());
        }
        if given == "f32" {
            return Ok(Kernel::detect_f32());
        }
        let kernel = Kernel::ALL
            .into_iter()
            .find(|k| k.name() == given)
            .ok_or_else(|| KernelError::Unknown {
                given: given.to_owned(),
            })?;
        match kernel.missing_feature() {
            Some(missing) => Err(KernelError::Unsupported {
                kernel: kernel.name(),
                missing,
            }),
            None => Ok(kernel),
        }
    }

    /// Every kernel this CPU runs, fastest first.
    pub fn available() -> Vec<Kernel> {
        Kernel::ALL
            .into_iter()
            .filter(|k| k.missing_feature().is_none())
            .collect()
    }

    /// The kernels a benchmark's `setting` names: `all` ([`Kernel::available`]) or the one
    /// [`Kernel::select`] gives.
    pub fn select_list(setting: &str) -> Result<Vec<Kernel>, KernelError> {
        match setting.trim() {
            "all" => Ok(Kernel::available()),
            one => Ok(vec![Kernel::select(Some(one))?]),
        }
    }

    /// `kernels: a, b (auto: …, f32: …)`: the line a benchmark prints first (scripts read
    /// its first name).
    pub fn report(kernels: &[Kernel]) -> String {
        let names: Vec<&str> = kernels.iter().map(|k| k.name()).collect();
        format!(
            "kernels: {} (auto: {}, f32: {})",
            names.join(", "),
            Kernel::detect(),
            Kernel::detect_f32()
        )
    }

    /// The kernel `LF_KERNEL` names (`Ok(None)` when it is unset).
    pub fn from_env() -> Result<Option<Kernel>, KernelError> {
        std::env::var(KERNEL_ENV)
            .ok()
            .map(|v| Kernel::select(Some(&v)))
            .transpose()
    }
}

impl fmt::Display for Kernel {
    fn fmt(&self, f: &mut fmt::Formatter<'_>) -> fmt::Result {
        f.write_str(self.name())
    }
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn names_round_trip_and_auto_detects() {
        for k in Kernel::ALL {
            match Kernel::select(Some(k.name())) {
                Ok(got) => assert_eq!(got, k),
                Err(KernelError::Unsupported { kernel, .. }) => assert_eq!(kernel, k.name()),
                Err(e) => panic!("{e}"),
            }
        }
        assert_eq!(Kernel::select(None), Ok(Kernel::detect()));
        assert_eq!(Kernel::select(Some(" auto ")), Ok(Kernel::detect()));
        assert_eq!(Kernel::select(Some("f32")), Ok(Kernel::detect_f32()));
        assert!(Kernel::detect_f32().is_f32());
        assert!(Kernel::ALL.contains(&Kernel::detect()));
        assert_eq!(Kernel::select(Some("portable")), Ok(Kernel::Portable));
        assert_eq!(Kernel::select_list("all"), Ok(Kernel::available()));
        assert_eq!(Kernel::select_list("portable"), Ok(vec![Kernel::Portable]));
        assert!(Kernel::available().contains(&Kernel::Portable));
    }

    #[test]
    fn an_unknown_name_is_an_error_that_names_it() {
        let e = Kernel::select(Some("avx1024")).unwrap_err();
        assert!(e.to_string().contains("\"avx1024\""), "{e}");
    }
}
