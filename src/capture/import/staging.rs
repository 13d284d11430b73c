//! The output folder of an import, built as a hidden sibling and renamed
//! into place at the end: nothing half-written is ever at `--out`.

use std::path::{Path, PathBuf};

use super::ImportError;
use super::ros_msgs::Pixels;
use crate::capture::bayer::BayerPattern;
use crate::rig::RigCamera;

/// The folder being built; removed again unless [`Staging::commit`]ed.
pub struct Staging {
    /// The temporary folder.
    pub dir: PathBuf,
    out: PathBuf,
    written: usize,
    committed: bool,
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
        let dir = parent.join(format!(".{name}.import-{}", std::process::id()));
        let _ = std::fs::remove_dir_all(&dir);
        std::fs::create_dir_all(dir.join("images")).map_err(|e| io_err(&dir, e))?;
        Ok(Self {
            dir,
            out: out.to_path_buf(),
            written: 0,
            committed: false,
        })
    }

    /// Writes one image of `camera` as `images/<camera>/<n>.<ext>`, after
    /// checking that it decodes at the camera's resolution; returns its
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
                let size = image::load_from_memory(&bytes)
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
        if let Some(d) = path.parent() {
            std::fs::create_dir_all(d).map_err(|e| Err(io_err(d, e)))?;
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
    pub fn commit(mut self) -> Result<PathBuf, ImportError> {
        if self.out.exists() {
            std::fs::remove_dir(&self.out).map_err(|e| io_err(&self.out, e))?;
        }
        std::fs::rename(&self.dir, &self.out).map_err(|e| io_err(&self.out, e))?;
        self.committed = true;
        Ok(self.out.clone())
    }
}

impl Drop for Staging {
    fn drop(&mut self) {
        if !self.committed {
            let _ = std::fs::remove_dir_all(&self.dir);
        }
    }
}
