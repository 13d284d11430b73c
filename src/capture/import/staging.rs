//! The output folder of an import, built as a hidden sibling
//! (`.NAME.import-PID`) and renamed into place at the end: nothing
//! half-written is ever at `--out`. The sibling is removed on an error, on
//! SIGINT / SIGTERM ([`crate::fsutil::Unfinished`]), and by the next import
//! of the same name when a killed run left it.

use std::path::{Path, PathBuf};

use super::ImportError;
use super::ros_msgs::Pixels;
use crate::capture::bayer::BayerPattern;
use crate::fsutil::Unfinished;
use crate::rig::RigCamera;

/// The folder being built; removed again unless [`Staging::commit`]ed.
pub struct Staging {
    /// The temporary folder.
    pub dir: PathBuf,
    /// Staging folders of killed imports of the same name, removed.
    pub stale: Vec<PathBuf>,
    tmp: Unfinished,
    out: PathBuf,
    written: usize,
}

fn io_err(path: &Path, source: std::io::Error) -> ImportError {
    ImportError::Io {
        path: path.to_path_buf(),
        source,
    }
}

impl Staging {
    /// A temporary sibling of `out`, refused when `out` exists and is not
    /// an empty folder.
    pub fn new(out: &Path) -> Result<Self, ImportError> {
        if out.exists() {
            let empty = std::fs::read_dir(out)
                .map_err(|e| io_err(out, e))?
                .next()
                .is_none();
            if !empty {
                return Err(ImportError::OutExists {
                    path: out.to_path_buf(),
                });
            }
        }
        let parent = match out.parent() {
            Some(p) if !p.as_os_str().is_empty() => p.to_path_buf(),
            _ => PathBuf::from("."),
        };
        std::fs::create_dir_all(&parent).map_err(|e| io_err(&parent, e))?;
        let name = out
            .file_name()
            .map(|n| n.to_string_lossy().into_owned())
            .unwrap_or_else(|| "import".into());
        let stale = crate::fsutil::remove_stale(&parent, &name, "import");
        let dir = parent.join(format!(".{name}.import-{}", std::process::id()));
        let tmp = Unfinished::create_dir(dir.clone()).map_err(|e| io_err(&dir, e))?;
        // Not `create_dir_all` here or below: once an interrupt removed the
        // folder, a write must fail rather than make it again.
        std::fs::create_dir(dir.join("images")).map_err(|e| io_err(&dir, e))?;
        Ok(Self {
            dir,
            stale,
            tmp,
            out: out.to_path_buf(),
            written: 0,
        })
    }

    /// Writes one image of `camera` as `images/<camera>/<n>.<ext>`, after
    /// checking that it decodes, strictly and whole
    /// ([`crate::capture::decode::decode_strict`]), at the camera's
    /// resolution; returns its
    /// path relative to the output folder and its Bayer pattern. `Err(Ok)`
    /// is a damaged image (dropped), `Err(Err)` a fatal error.
    pub fn put(
        &mut self,
        camera: &RigCamera,
        pixels: Pixels,
    ) -> Result<(String, Option<BayerPattern>), Result<String, ImportError>> {
        let (w, h) = (camera.model.width, camera.model.height);
        let (bytes, ext, bayer, size) = match pixels {
            Pixels::Gray(img) => (self.png(&img)?, "png", None, img.dimensions()),
            Pixels::Bayer(img, p) => (self.png(&img)?, "png", Some(p), img.dimensions()),
            Pixels::Encoded { bytes, ext, bayer } => {
                let size = crate::capture::decode::decode_strict(&bytes)
                    .map_err(|e| Ok(format!("{ext} does not decode: {e}")))
                    .map(|i| (i.width(), i.height()))?;
                (bytes, ext, bayer, size)
            }
        };
        if size != (w, h) {
            return Err(Err(ImportError::ImageSize {
                camera: camera.name.clone(),
                got: size,
                expected: (w, h),
            }));
        }
        let rel = format!("images/{}/{:06}.{ext}", camera.name, self.written);
        let path = self.dir.join(&rel);
        if let Some(d) = path.parent()
            && !d.is_dir()
        {
            std::fs::create_dir(d).map_err(|e| Err(io_err(d, e)))?;
        }
        std::fs::write(&path, bytes).map_err(|e| Err(io_err(&path, e)))?;
        self.written += 1;
        Ok((rel, bayer))
    }

    /// A grey image as PNG bytes.
    fn png(&self, img: &image::GrayImage) -> Result<Vec<u8>, Result<String, ImportError>> {
        let mut out = std::io::Cursor::new(Vec::new());
        img.write_to(&mut out, image::ImageFormat::Png)
            .map_err(|e| Err(io_err(&self.dir, std::io::Error::other(e))))?;
        Ok(out.into_inner())
    }

    /// Removes an image written earlier (a dropped or thinned frame's).
    pub fn remove(&self, rel: &str) -> Result<(), ImportError> {
        let path = self.dir.join(rel);
        std::fs::remove_file(&path).map_err(|e| io_err(&path, e))
    }

    /// Moves the finished folder to `out`.
    pub fn commit(self) -> Result<PathBuf, ImportError> {
        let out = self.out;
        self.tmp
            .commit(|dir| {
                if out.exists() {
                    std::fs::remove_dir(&out)?;
                }
                std::fs::rename(dir, &out)
            })
            .map_err(|e| io_err(&out, e))?;
        Ok(out)
    }
}
