//! A rig camera's live frames through GStreamer: the lab's source as a
//! pipeline fragment (`v4l2src device=/dev/video0`, `aravissrc
//! camera-name=...`, `multifilesrc location=... ! pngdec`), to which tagan
//! appends the conversion to 8-bit grey (or, for a Bayer camera, the raw
//! mosaic as it is: demosaiced later as the file loader does) and an
//! appsink that keeps only the newest frame when the consumer is slower.
//! Each frame's buffer time is mapped to the process's clock
//! ([`tagan_runtime::realtime::clock`], `CLOCK_MONOTONIC` unless set to
//! `CLOCK_REALTIME`) through one simultaneous reading of both clocks.

use gstreamer as gst;
use gstreamer::prelude::*;
use gstreamer_app as gst_app;

use tagan_runtime::realtime::clock;

/// What a camera delivers.
#[derive(Debug, Clone, Copy, PartialEq, Eq)]
pub enum PixelLayout {
    /// 8-bit grey (any colour source is converted).
    Gray8,
    /// An 8-bit raw Bayer mosaic (`video/x-bayer`) of this layout, kept
    /// raw; a source of another layout is refused.
    Bayer(crate::capture::bayer::BayerPattern),
}

/// A camera's source: the fragment and what its frames must be.
#[derive(Debug, Clone, PartialEq)]
pub struct SourceSpec {
    /// The rig camera's name (every error names it).
    pub camera: String,
    /// The GStreamer fragment up to the last element before the sink.
    pub fragment: String,
    /// Grey or raw Bayer.
    pub layout: PixelLayout,
    /// The rig's image size: a frame of another size is refused.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// Pace the frames by their timestamps (file sources: deliver at the
    /// stream's frame rate); a live camera paces itself.
    pub pace: bool,
}

/// One frame.
#[derive(Debug, Clone, PartialEq)]
pub struct Frame {
    /// Its buffer time on the process's clock (s).
    pub t_s: f64,
    /// Frames pulled from this source before it (those dropped for being
    /// stale are not counted).
    pub index: u64,
    /// Width.
    pub width: u32,
    /// Height.
    pub height: u32,
    /// The pixels, row by row (one byte each).
    pub data: Vec<u8>,
}

/// Why a source gave no frame.
#[derive(Debug, thiserror::Error)]
pub enum SourceError {
    /// GStreamer could not start.
    #[error("camera `{camera}`: GStreamer: {message}")]
    Init {
        /// The camera.
        camera: String,
        /// What GStreamer said.
        message: String,
    },
    /// The fragment does not parse (unknown element, bad property).
    #[error("camera `{camera}`: the pipeline `{fragment}` does not parse: {message}")]
    Parse {
        /// The camera.
        camera: String,
        /// The fragment.
        fragment: String,
        /// What GStreamer said.
        message: String,
    },
    /// An element failed (cannot open the device, no such camera).
    #[error("camera `{camera}`: element `{element}` failed: {message}")]
    Element {
        /// The camera.
        camera: String,
        /// The failing element's name.
        element: String,
        /// What it said.
        message: String,
    },
    /// A frame of the wrong size or format.
    #[error("camera `{camera}`: a frame of {got}, the rig says {want}")]
    Format {
        /// The camera.
        camera: String,
        /// What came.
        got: String,
        /// What the rig says.
        want: String,
    },
}

/// A running source.
pub struct LiveSource {
    spec: SourceSpec,
    pipeline: gst::Pipeline,
    sink: gst_app::AppSink,
    frames: u64,
    ended: bool,
}

const SINK: &str = "tagan_sink";

/// A layout as GStreamer names it (`GRAY8`, or the Bayer caps' format).
fn layout_name(l: PixelLayout) -> &'static str {
    match l {
        PixelLayout::Gray8 => "GRAY8",
        PixelLayout::Bayer(p) => p.name(),
    }
}

impl SourceSpec {
    /// The source of rig camera `cam` from a fragment: its size, and raw
    /// Bayer if the rig gives it a mosaic.
    pub fn for_camera(cam: &crate::rig::RigCamera, fragment: &str, pace: bool) -> SourceSpec {
        SourceSpec {
            camera: cam.name.clone(),
            fragment: fragment.trim().to_string(),
            layout: cam.bayer.map_or(PixelLayout::Gray8, PixelLayout::Bayer),
            width: cam.model.width,
            height: cam.model.height,
            pace,
        }
    }
}

impl LiveSource {
    /// Parses the fragment with tagan's tail, starts it playing; the first
    /// error an element posts is returned naming it.
    pub fn open(spec: &SourceSpec) -> Result<LiveSource, SourceError> {
        let camera = spec.camera.clone();
        gst::init().map_err(|e| SourceError::Init {
            camera: camera.clone(),
            message: e.to_string(),
        })?;
        let tail = match spec.layout {
            PixelLayout::Gray8 => "videoconvert ! video/x-raw,format=GRAY8",
            PixelLayout::Bayer(_) => "video/x-bayer",
        };
        let desc = format!(
            "{} ! {tail} ! appsink name={SINK} max-buffers=1 drop=true sync={}",
            spec.fragment, spec.pace
        );
        let parse_err = |message: String| SourceError::Parse {
            camera: camera.clone(),
            fragment: spec.fragment.clone(),
            message,
        };
        let element = gst::parse::launch(&desc).map_err(|e| parse_err(e.to_string()))?;
        let pipeline = element
            .downcast::<gst::Pipeline>()
            .map_err(|_| parse_err("not a pipeline".into()))?;
        let sink = pipeline
            .by_name(SINK)
            .and_then(|e| e.downcast::<gst_app::AppSink>().ok())
            .ok_or_else(|| parse_err("no appsink".into()))?;
        let mut s = LiveSource {
            spec: spec.clone(),
            pipeline,
            sink,
            frames: 0,
            ended: false,
        };
        if s.pipeline.set_state(gst::State::Playing).is_err() {
            return Err(s.bus_error().unwrap_or_else(|| SourceError::Element {
                camera,
                element: "pipeline".into(),
                message: "could not start playing".into(),
            }));
        }
        s.check_bus()?;
        Ok(s)
    }

    /// The first error on the bus, naming its element.
    fn bus_error(&self) -> Option<SourceError> {
        let bus = self.pipeline.bus()?;
        let msg = bus.timed_pop_filtered(
            gst::ClockTime::from_mseconds(500),
            &[gst::MessageType::Error],
        )?;
        self.element_error(&msg)
    }

    /// An error message as the error naming its element.
    fn element_error(&self, msg: &gst::Message) -> Option<SourceError> {
        let gst::MessageView::Error(e) = msg.view() else {
            return None;
        };
        Some(SourceError::Element {
            camera: self.spec.camera.clone(),
            element: msg
                .src()
                .map(|s| s.name().to_string())
                .unwrap_or_else(|| "?".into()),
            message: e.error().to_string(),
        })
    }

    /// Errors and end of stream posted so far (not blocking).
    fn check_bus(&mut self) -> Result<(), SourceError> {
        let Some(bus) = self.pipeline.bus() else {
            return Ok(());
        };
        while let Some(msg) = bus.pop() {
            if let Some(e) = self.element_error(&msg) {
                return Err(e);
            }
            if let gst::MessageView::Eos(_) = msg.view() {
                self.ended = true;
            }
        }
        Ok(())
    }

    /// Whether the stream has ended (EOS: a file ran out, a camera was
    /// unplugged).
    pub fn ended(&self) -> bool {
        self.ended || self.sink.is_eos()
    }

    /// The newest frame, waiting up to `timeout_s`; `Ok(None)` when none
    /// came in time or the stream ended ([`LiveSource::ended`]).
    pub fn next_frame(&mut self, timeout_s: f64) -> Result<Option<Frame>, SourceError> {
        self.check_bus()?;
        if self.ended() {
            return Ok(None);
        }
        let timeout = gst::ClockTime::from_nseconds((timeout_s.max(0.0) * 1e9) as u64);
        let Some(sample) = self.sink.try_pull_sample(timeout) else {
            self.check_bus()?;
            return Ok(None);
        };
        let now = clock::now_s();
        let clock_now = self.pipeline.clock().map(|c| c.time());
        let (width, height, format) = self.caps_of(&sample)?;
        let buffer = sample
            .buffer()
            .ok_or_else(|| self.format_error("a sample without a buffer".into()))?;
        let map = buffer
            .map_readable()
            .map_err(|_| self.format_error("an unreadable buffer".into()))?;
        let want = (self.spec.width, self.spec.height);
        let right_layout = match self.spec.layout {
            PixelLayout::Gray8 => true,
            PixelLayout::Bayer(_) => format == layout_name(self.spec.layout),
        };
        if (width, height) != want || !right_layout || map.len() < (width * height) as usize {
            return Err(
                self.format_error(format!("{width}x{height} {format} ({} bytes)", map.len()))
            );
        }
        // Buffer time = base time + PTS on the pipeline's clock; mapped to
        // the process's clock by reading both now.
        let t_s = match (buffer.pts(), self.pipeline.base_time(), clock_now) {
            (Some(pts), Some(base), Some(c)) => {
                now - (c.nseconds() as f64 - (base.nseconds() + pts.nseconds()) as f64) * 1e-9
            }
            _ => now,
        };
        // Rows may be padded (stride): copy width bytes of each.
        let stride = map.len() / height as usize;
        let mut data = Vec::with_capacity((width * height) as usize);
        for row in 0..height as usize {
            data.extend_from_slice(&map[row * stride..row * stride + width as usize]);
        }
        let index = self.frames;
        self.frames += 1;
        Ok(Some(Frame {
            t_s,
            index,
            width,
            height,
            data,
        }))
    }

    fn caps_of(&self, sample: &gst::Sample) -> Result<(u32, u32, String), SourceError> {
        let caps = sample
            .caps()
            .and_then(|c| c.structure(0).map(|s| s.to_owned()))
            .ok_or_else(|| self.format_error("a frame without caps".into()))?;
        let get = |k: &str| caps.get::<i32>(k).ok().map(|v| v.max(0) as u32);
        let format = caps.get::<String>("format").unwrap_or_default();
        match (get("width"), get("height")) {
            (Some(w), Some(h)) => Ok((w, h, format)),
            _ => Err(self.format_error(format!("caps {caps}"))),
        }
    }

    fn format_error(&self, got: String) -> SourceError {
        SourceError::Format {
            camera: self.spec.camera.clone(),
            got,
            want: format!(
                "{}x{} {}",
                self.spec.width,
                self.spec.height,
                layout_name(self.spec.layout)
            ),
        }
    }

    /// The camera's name.
    pub fn camera(&self) -> &str {
        &self.spec.camera
    }

    /// Stops the pipeline (also on drop).
    pub fn stop(&mut self) {
        let _ = self.pipeline.set_state(gst::State::Null);
    }
}

impl Drop for LiveSource {
    fn drop(&mut self) {
        self.stop();
    }
}
