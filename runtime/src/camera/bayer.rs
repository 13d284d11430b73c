//! Bayer colour-filter-array layouts (the controller's Bayer centroid and
//! the rig's camera descriptions need the layout; demosaicing lives in the
//! workbench, `tagan::capture::bayer`).

use serde::{Deserialize, Serialize};

/// A colour-filter-array layout, named by the top-left 2x2 block read row by
/// row (`Rggb` means `R G` on row 0 and `G B` on row 1).
#[derive(Debug, Clone, Copy, PartialEq, Eq, Hash, Serialize, Deserialize)]
#[serde(rename_all = "lowercase")]
pub enum BayerPattern {
    /// `R G / G B`.
    Rggb,
    /// `B G / G R`.
    Bggr,
    /// `G R / B G`.
    Grbg,
    /// `G B / R G`.
    Gbrg,
}

impl BayerPattern {
    /// All four layouts.
    pub const ALL: [BayerPattern; 4] = [
        BayerPattern::Rggb,
        BayerPattern::Bggr,
        BayerPattern::Grbg,
        BayerPattern::Gbrg,
    ];

    /// The layout's lower-case name (`rggb`: the rig file's, ROS's
    /// `bayer_rggb8` and GStreamer's Bayer caps format all spell it so).
    pub fn name(self) -> &'static str {
        match self {
            BayerPattern::Rggb => "rggb",
            BayerPattern::Bggr => "bggr",
            BayerPattern::Grbg => "grbg",
            BayerPattern::Gbrg => "gbrg",
        }
    }

    /// The channel of pixel `(x, y)`: 0 red, 1 green, 2 blue (an index into
    /// the renderer's channel gains, `tagan::synth::render::ImageFormation`).
    pub fn channel_at(self, x: u32, y: u32) -> usize {
        let block = match self {
            BayerPattern::Rggb => [[0, 1], [1, 2]],
            BayerPattern::Bggr => [[2, 1], [1, 0]],
            BayerPattern::Grbg => [[1, 0], [2, 1]],
            BayerPattern::Gbrg => [[1, 2], [0, 1]],
        };
        block[(y & 1) as usize][(x & 1) as usize]
    }
}

#[cfg(test)]
mod tests {
    use super::BayerPattern;

    /// The name is the serde (rig file) spelling of every layout.
    #[test]
    fn names_are_the_file_spelling() {
        for p in BayerPattern::ALL {
            assert_eq!(
                serde_json::to_string(&p).unwrap(),
                format!("\"{}\"", p.name())
            );
        }
    }
}
