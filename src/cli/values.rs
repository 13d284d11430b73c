//! Values the commands' arguments share: the lens-model and hand-eye-start
//! choices (clap `ValueEnum`s mapped onto the library's types, with every
//! spelling the command line has accepted) and the count parser that
//! refuses zero.

use clap::ValueEnum;

use tagan::camera::LensModel;
use tagan::handeye::HandEyeMethod;

/// `--model`: the lens model to fit.
#[derive(Debug, Clone, Copy, PartialEq, Eq, ValueEnum)]
pub enum LensArg {
    // Pinhole with OpenCV's 5 Brown-Conrady coefficients.
    #[value(name = "brown5", aliases = ["brown-conrady", "brown"])]
    Brown5,
    // OpenCV's `cv::fisheye` equidistant model.
    #[value(name = "kannala-brandt", aliases = ["kb", "fisheye"])]
    KannalaBrandt,
}

impl From<LensArg> for LensModel {
    fn from(a: LensArg) -> Self {
        match a {
            LensArg::Brown5 => LensModel::BrownConrady,
            LensArg::KannalaBrandt => LensModel::KannalaBrandt,
        }
    }
}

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

#[cfg(test)]
mod tests {
    use super::*;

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
            assert_eq!(LensModel::from(LensArg::from_str(s, false).unwrap()), m);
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
        assert!(LensArg::from_str("pinhole", false).is_err());
    }

    #[test]
    fn counts_start_at_one() {
        assert_eq!(count("3"), Ok(3));
        assert!(count("0").is_err());
        assert!(count("-1").is_err());
        assert!(count("x").is_err());
    }
}
