//! The `dataset` metadata record: what makes a log a dataset to train on. Written by
//! `sim_world collect`, by the logger for a flight whose mission has a `[dataset]` section
//! (or `launch --label`), and by `train dataset label`; read by `train`.

/// Name of the metadata record.
pub const DATASET_METADATA: &str = "dataset";
/// Key: the task's latent label, numbers separated by commas ([`format_latent`]).
pub const LATENT_KEY: &str = "latent";
/// Key: the task's name (a string length, a payload).
pub const NAME_KEY: &str = "name";
/// Key: where it was flown, [`SOURCE_SIMULATOR`] or [`SOURCE_REAL`].
pub const SOURCE_KEY: &str = "source";
/// [`SOURCE_KEY`] of a simulated flight.
pub const SOURCE_SIMULATOR: &str = "simulator";
/// [`SOURCE_KEY`] of a flight on the rig.
pub const SOURCE_REAL: &str = "real";

/// A latent label from its text: numbers separated by commas (`1.0`, `-0.4,0.6`).
pub fn parse_latent(text: &str) -> Result<Vec<f32>, String> {
    text.split(',')
        .map(|s| {
            s.trim()
                .parse::<f32>()
                .ok()
                .filter(|x| x.is_finite())
                .ok_or_else(|| format!("{:?} in latent label {text:?} is not a number", s.trim()))
        })
        .collect()
}

/// A latent label as text ([`parse_latent`] reads it back).
pub fn format_latent(latent: &[f32]) -> String {
    let parts: Vec<String> = latent.iter().map(f32::to_string).collect();
    parts.join(",")
}

#[cfg(test)]
#[allow(clippy::unwrap_used)]
mod tests {
    use super::*;

    #[test]
    fn labels_read_back_and_bad_ones_name_the_culprit() {
        assert_eq!(parse_latent("-0.4, 0.6"), Ok(vec![-0.4, 0.6]));
        assert_eq!(
            parse_latent(&format_latent(&[1.0, -0.25])),
            Ok(vec![1.0, -0.25])
        );
        let e = parse_latent("1.0,x").unwrap_err();
        assert!(e.contains("\"x\""), "{e}");
        assert!(parse_latent("").is_err());
        assert!(parse_latent("NaN").is_err());
    }
}
