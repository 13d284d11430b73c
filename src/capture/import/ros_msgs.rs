//! The three ROS 2 messages an import reads, decoded from CDR:
//! `sensor_msgs/msg/Image`, `sensor_msgs/msg/CompressedImage` and
//! `sensor_msgs/msg/JointState`, and an image message's pixels as tagan
//! stores them.

use image::GrayImage;

use super::cdr::{CdrError, CdrReader};
use crate::capture::bayer::BayerPattern;

/// Schema name of a raw image.
pub const IMAGE: &str = "sensor_msgs/msg/Image";
/// Schema name of a compressed image.
pub const COMPRESSED_IMAGE: &str = "sensor_msgs/msg/CompressedImage";
/// Schema name of a joint state.
pub const JOINT_STATE: &str = "sensor_msgs/msg/JointState";

/// `builtin_interfaces/Time` of a `std_msgs/Header`, s; `None` when zero
/// (not stamped). A stamp no ROS 2 clock gives is refused, naming the
/// field: a negative `sec` (it is an `int32`: `u32::MAX` on the wire reads
/// as -1 s, a sentinel or unset value, and `rclcpp::Time` refuses negative
/// times), or `nanosec` of a second or more (not a valid `Time`: reading
/// it as seconds would guess what the writer meant).
fn header(r: &mut CdrReader) -> Result<Option<f64>, CdrError> {
    let sec = r.i32("header.stamp.sec")?;
    let nanosec = r.u32("header.stamp.nanosec")?;
    r.string("header.frame_id")?;
    if sec < 0 {
        return Err(CdrError {
            field: "header.stamp.sec".into(),
            message: format!(
                "{sec} s (bytes {:#010x}) is before 1970: no ROS 2 clock stamps that (an unset stamp?)",
                sec as u32
            ),
        });
    }
    if nanosec >= 1_000_000_000 {
        return Err(CdrError {
            field: "header.stamp.nanosec".into(),
            message: format!(
                "{nanosec} ns is not below one second (not a valid builtin_interfaces/Time)"
            ),
        });
    }
    Ok((sec != 0 || nanosec != 0).then(|| f64::from(sec) + f64::from(nanosec) * 1e-9))
}

/// A decoded `sensor_msgs/msg/Image`.
pub struct ImageMsg<'a> {
    /// Header stamp, s (`None` if zero).
    pub stamp_s: Option<f64>,
    /// Rows.
    pub height: u32,
    /// Columns.
    pub width: u32,
    /// `mono8`, `rgb8`, `bayer_rggb8`, ...
    pub encoding: String,
    /// Bytes per row.
    pub step: u32,
    /// The pixels.
    pub data: &'a [u8],
}

impl<'a> ImageMsg<'a> {
    /// Decodes the CDR message.
    pub fn decode(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        let stamp_s = header(&mut r)?;
        let height = r.u32("height")?;
        let width = r.u32("width")?;
        let encoding = r.string("encoding")?;
        r.u8("is_bigendian")?;
        let step = r.u32("step")?;
        let data = r.bytes("data")?;
        Ok(Self {
            stamp_s,
            height,
            width,
            encoding,
            step,
            data,
        })
    }
}

/// A decoded `sensor_msgs/msg/CompressedImage`.
pub struct CompressedImageMsg<'a> {
    /// Header stamp, s (`None` if zero).
    pub stamp_s: Option<f64>,
    /// `jpeg`, `png`, or image_transport's `bayer_rggb8; png compressed ...`.
    pub format: String,
    /// The file bytes.
    pub data: &'a [u8],
}

impl<'a> CompressedImageMsg<'a> {
    /// Decodes the CDR message.
    pub fn decode(data: &'a [u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        let stamp_s = header(&mut r)?;
        let format = r.string("format")?;
        let data = r.bytes("data")?;
        Ok(Self {
            stamp_s,
            format,
            data,
        })
    }
}

/// A decoded `sensor_msgs/msg/JointState` (velocity and effort unread).
pub struct JointStateMsg {
    /// Header stamp, s (`None` if zero).
    pub stamp_s: Option<f64>,
    /// Joint names.
    pub name: Vec<String>,
    /// Positions, one per name.
    pub position: Vec<f64>,
}

impl JointStateMsg {
    /// Decodes the CDR message.
    pub fn decode(data: &[u8]) -> Result<Self, CdrError> {
        let mut r = CdrReader::new(data)?;
        let stamp_s = header(&mut r)?;
        let name = r.strings("name")?;
        let position = r.f64s("position")?;
        Ok(Self {
            stamp_s,
            name,
            position,
        })
    }
}

/// An image as tagan stores it.
#[derive(Debug, Clone)]
pub enum Pixels {
    /// Grey, written as PNG.
    Gray(GrayImage),
    /// A raw Bayer mosaic, written as a one-channel PNG (demosaiced on load).
    Bayer(GrayImage, BayerPattern),
    /// An image file (PNG or JPEG), written as it is.
    Encoded {
        /// The file bytes.
        bytes: Vec<u8>,
        /// File extension, `png` or `jpg`.
        ext: &'static str,
        /// Its Bayer pattern, if it is a raw mosaic.
        bayer: Option<BayerPattern>,
    },
}

/// Why an image message gives no pixels.
#[derive(Debug, Clone, PartialEq)]
pub enum PixelError {
    /// An encoding tagan does not read (fatal for the topic).
    Unsupported(String),
    /// This message is damaged (the image is dropped).
    Corrupt(String),
}

/// The Bayer pattern named by an encoding (`bayer_rggb8` and the like).
pub fn bayer_of(encoding: &str) -> Option<BayerPattern> {
    let pattern = encoding.split(';').next()?.trim().strip_prefix("bayer_")?;
    BayerPattern::ALL
        .into_iter()
        .find(|p| pattern.strip_suffix('8') == Some(p.name()))
}

impl ImageMsg<'_> {
    /// The pixels: `mono8` as is, `rgb8`/`bgr8`/`rgba8`/`bgra8` to grey
    /// (Rec. 709 luma, image's `to_luma8`), `bayer_*8` as the raw mosaic.
    /// 16-bit and float encodings are refused: a scale to 8 bits would be
    /// a guess about the sensor's bit depth.
    pub fn pixels(&self) -> Result<Pixels, PixelError> {
        let enc = self.encoding.as_str();
        let (channels, order): (usize, [usize; 3]) = match enc {
            "mono8" | "8UC1" => (1, [0; 3]),
            "rgb8" => (3, [0, 1, 2]),
            "bgr8" => (3, [2, 1, 0]),
            "rgba8" => (4, [0, 1, 2]),
            "bgra8" => (4, [2, 1, 0]),
            _ if bayer_of(enc).is_some() => (1, [0; 3]),
            _ => {
                return Err(PixelError::Unsupported(format!(
                    "image encoding `{enc}` is not read (mono8, rgb8, bgr8, rgba8, bgra8, bayer_rggb8/bggr8/gbrg8/grbg8 are)"
                )));
            }
        };
        let (w, h, step) = (
            self.width as usize,
            self.height as usize,
            self.step as usize,
        );
        if w == 0
            || h == 0
            || step < w * channels
            || self.data.len() < step * (h - 1) + w * channels
        {
            return Err(PixelError::Corrupt(format!(
                "{w}x{h} {enc} with step {step} needs more than the {} data bytes",
                self.data.len()
            )));
        }
        let mut grey = Vec::with_capacity(w * h);
        for row in self.data.chunks(step).take(h) {
            let row = &row[..w * channels];
            if channels == 1 {
                grey.extend_from_slice(row);
            } else {
                grey.extend(row.chunks_exact(channels).map(|p| {
                    let rgb = image::Rgb([p[order[0]], p[order[1]], p[order[2]]]);
                    image::Pixel::to_luma(&rgb).0[0]
                }));
            }
        }
        let img = GrayImage::from_raw(self.width, self.height, grey)
            .ok_or_else(|| PixelError::Corrupt("image size overflows".into()))?;
        Ok(match bayer_of(enc) {
            Some(p) => Pixels::Bayer(img, p),
            None => Pixels::Gray(img),
        })
    }
}

impl CompressedImageMsg<'_> {
    /// The file as it is, PNG or JPEG by its magic bytes; a Bayer pattern
    /// if the format names one (image_transport's `bayer_rggb8; png
    /// compressed bayer_rggb8`).
    pub fn pixels(&self) -> Result<Pixels, PixelError> {
        let ext = match self.data {
            [0x89, b'P', b'N', b'G', ..] => "png",
            [0xff, 0xd8, ..] => "jpg",
            _ => {
                let f = self.format.to_lowercase();
                if f.contains("png") || f.contains("jpeg") || f.contains("jpg") {
                    return Err(PixelError::Corrupt(format!(
                        "format `{}` but the data is not a PNG or JPEG file",
                        self.format
                    )));
                }
                return Err(PixelError::Unsupported(format!(
                    "compressed format `{}` is not read (png and jpeg are)",
                    self.format
                )));
            }
        };
        Ok(Pixels::Encoded {
            bytes: self.data.to_vec(),
            ext,
            bayer: bayer_of(&self.format),
        })
    }
}

#[cfg(test)]
mod tests {
    use super::*;

    #[test]
    fn bayer_names_and_colour_conversion() {
        assert_eq!(bayer_of("bayer_rggb8"), Some(BayerPattern::Rggb));
        assert_eq!(
            bayer_of("bayer_gbrg8; png compressed"),
            Some(BayerPattern::Gbrg)
        );
        assert_eq!(bayer_of("mono8"), None);
        assert_eq!(bayer_of("bayer_rggb16"), None);
        // 2x1 bgr8 with a padded step: grey levels survive r = g = b.
        let data = [10, 10, 10, 200, 200, 200, 0, 0];
        let msg = ImageMsg {
            stamp_s: None,
            height: 1,
            width: 2,
            encoding: "bgr8".into(),
            step: 8,
            data: &data,
        };
        let Ok(Pixels::Gray(g)) = msg.pixels() else {
            panic!("not grey")
        };
        assert_eq!(g.as_raw(), &vec![10, 200]);
        let short = ImageMsg { height: 2, ..msg };
        assert!(matches!(short.pixels(), Err(PixelError::Corrupt(_))));
        let float = ImageMsg {
            encoding: "32FC1".into(),
            ..short
        };
        assert!(matches!(float.pixels(), Err(PixelError::Unsupported(m)) if m.contains("32FC1")));
    }
}
