//! Values the commands' arguments share: the hand-eye-start choice (a clap
//! `ValueEnum` mapped onto the library's type, with every spelling the
//! command line has accepted; the lens model is `tagan::camera::LensModel`
//! itself, a `ValueEnum`) and the count parser that refuses zero.

use clap::ValueEnum;

use tagan::calibrate::handeye::HandEyeMethod;

/// `--hand-eye`: how the whole-rig solve starts each hand camera's mounting.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum HandEyeArg {
    // Park and Martin's closed form.
    #[value(name = "park", alias = "park-martin")]
    Park,
    // Tsai and Lenz's closed form.
    #[value(name = "tsai", alias = "tsai-lenz")]
    Tsai,
    // Daniilidis's dual quaternions.
    #[value(name = "daniilidis")]
    Daniilidis,
    // The rig's CAD mounting (no closed form).
    #[value(name = "nominal", alias = "cad")]
    Nominal,
}

impl From<HandEyeArg> for Option<HandEyeMethod> {
    fn from(a: HandEyeArg) -> Self {
        match a {
            HandEyeArg::Park => Some(HandEyeMethod::ParkMartin),
            HandEyeArg::Tsai => Some(HandEyeMethod::TsaiLenz),
            HandEyeArg::Daniilidis => Some(HandEyeMethod::Daniilidis),
            HandEyeArg::Nominal => None,
        }
    }
}

/// A count of at least one (`--trials`, `--frames`): clap reports 0 or a
/// non-number as a usage error (exit 2).
pub fn count(s: &str) -> Result<usize, String> {
    match s.parse::<usize>() {
        Ok(0) => Err("must be at least 1".into()),
        Ok(n) => Ok(n),
        Err(e) => Err(e.to_string()),
    }
}

/// A positive, finite number of pixels (`--max-rms`).
pub fn positive_px(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err("must be a positive number of pixels".into()),
        Err(e) => Err(e.to_string()),
    }
}

/// A positive, finite number of metres (`--range-m`).
pub fn positive_m(s: &str) -> Result<f64, String> {
    match s.parse::<f64>() {
        Ok(v) if v.is_finite() && v > 0.0 => Ok(v),
        Ok(_) => Err("must be a positive number of metres".into()),
        Err(e) => Err(e.to_string()),
    }
}

#[cfg(test)]
mod tests {
    use super::*;
    use tagan::camera::LensModel;

    #[test]
    fn every_old_spelling_parses() {
        for (s, m) in [
            ("brown5", LensModel::BrownConrady),
            ("brown-conrady", LensModel::BrownConrady),
            ("brown", LensModel::BrownConrady),
            ("kannala-brandt", LensModel::KannalaBrandt),
            ("kb", LensModel::KannalaBrandt),
            ("fisheye", LensModel::KannalaBrandt),
        ] {
            assert_eq!(<LensModel as ValueEnum>::from_str(s, false).unwrap(), m);
        }
        for (s, m) in [
            ("park", Some(HandEyeMethod::ParkMartin)),
            ("park-martin", Some(HandEyeMethod::ParkMartin)),
            ("tsai", Some(HandEyeMethod::TsaiLenz)),
            ("tsai-lenz", Some(HandEyeMethod::TsaiLenz)),
            ("daniilidis", Some(HandEyeMethod::Daniilidis)),
            ("nominal", None),
            ("cad", None),
        ] {
            let a = HandEyeArg::from_str(s, false).unwrap();
            assert_eq!(Option::<HandEyeMethod>::from(a), m);
        }
        assert!(<LensModel as ValueEnum>::from_str("pinhole", false).is_err());
    }

    #[test]
    fn counts_start_at_one() {
        assert_eq!(count("3"), Ok(3));
        assert!(count("0").is_err());
        assert!(count("-1").is_err());
        assert!(count("x").is_err());
        assert_eq!(positive_px("0.5"), Ok(0.5));
        for bad in ["0", "-1", "nan", "inf", "x"] {
            assert!(positive_px(bad).is_err(), "{bad}");
        }
    }
}
