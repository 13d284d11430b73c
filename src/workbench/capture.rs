//! Capture tab: calibration views from live camera streams
//! ([`crate::live::session`], feature `live`): a GStreamer source per rig
//! camera, started and stopped here; every camera's newest image with its
//! detected corners, ROS's four coverage bars, the coverage grid, the lens
//! calibrated from the views kept so far (fx's 1-sigma) and what to do
//! next; a camera whose stream fails turns red and says why. Built without
//! the feature, the tab says how to get it.

use eframe::egui;

use super::Workbench;

/// The Capture tab's state.
#[derive(Default)]
pub struct CaptureState {
    /// Per rig camera (by name): its source fragment (empty: not used).
    pub sources: Vec<(String, String)>,
    /// Where the kept views go.
    pub out_field: String,
    /// The running (or last) session.
    #[cfg(feature = "live")]
    pub run: Option<live::Run>,
    /// Why the last start failed.
    pub error: Option<String>,
    /// Manual capture requests ("Keep next view").
    pub keep_now: std::sync::Arc<std::sync::atomic::AtomicU64>,
}

/// Draws the tab.
pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
    #[cfg(not(feature = "live"))]
    {
        let _ = &wb.capture;
        ui.label(
            "Live cameras need the `live` feature (GStreamer): cargo build --release --features live",
        );
    }
    #[cfg(feature = "live")]
    live::ui(wb, ui);
}

#[cfg(feature = "live")]
pub mod live {
    //! The tab with live sources.

    use std::collections::HashMap;
    use std::path::PathBuf;
    use std::sync::atomic::{AtomicBool, Ordering};
    use std::sync::{Arc, Mutex};

    use eframe::egui;

    use super::{CaptureState, Workbench};
    use crate::live::keep::KeepOptions;
    use crate::live::session::{CameraStatus, CaptureOptions, run_capture};
    use crate::live::source::SourceSpec;
    use crate::rig::Rig;

    /// A session in its thread.
    pub struct Run {
        stop: Arc<AtomicBool>,
        status: Arc<Mutex<Vec<CameraStatus>>>,
        thread: Option<std::thread::JoinHandle<Result<(), String>>>,
        /// The last error of the session itself (not of one camera).
        pub error: Option<String>,
        textures: HashMap<String, egui::TextureHandle>,
    }

    impl Run {
        /// Whether it still runs.
        pub fn running(&self) -> bool {
            self.thread.as_ref().is_some_and(|t| !t.is_finished())
        }

        /// The cameras' state now.
        pub fn status(&self) -> Vec<CameraStatus> {
            self.status.lock().map(|s| s.clone()).unwrap_or_default()
        }

        fn stop(&mut self) {
            self.stop.store(true, Ordering::Relaxed);
        }

        fn reap(&mut self) {
            if !self.running()
                && let Some(t) = self.thread.take()
            {
                match t.join() {
                    Ok(Err(e)) => self.error = Some(e),
                    Err(_) => self.error = Some("the capture thread panicked".into()),
                    Ok(Ok(())) => {}
                }
            }
        }
    }

    impl CaptureState {
        /// Starts a session of the cameras with a source, into `out_field`.
        pub fn start(&mut self, rig: &Arc<Rig>) {
            self.error = None;
            let specs: Vec<SourceSpec> = self
                .sources
                .iter()
                .filter(|(_, f)| !f.trim().is_empty())
                .filter_map(|(name, f)| {
                    let c = rig.cameras.iter().find(|c| &c.name == name)?;
                    // File sources are paced at their frame rate.
                    Some(SourceSpec::for_camera(c, f, f.contains("multifilesrc")))
                })
                .collect();
            if specs.is_empty() {
                self.error = Some("give a source for at least one camera".into());
                return;
            }
            let out = PathBuf::from(self.out_field.trim());
            let opts = CaptureOptions {
                keep: KeepOptions::default(),
                detect: Default::default(),
                duration_s: None,
                max_views: None,
                joints_listen: None,
                keep_now: self.keep_now.clone(),
                nominal: rig
                    .cameras
                    .iter()
                    .map(|c| (c.name.clone(), c.model))
                    .collect(),
            };
            let stop = Arc::new(AtomicBool::new(false));
            let status = Arc::new(Mutex::new(Vec::new()));
            let (st, sp, rig) = (status.clone(), stop.clone(), rig.clone());
            let thread = std::thread::spawn(move || {
                let fin = run_capture(&rig, &specs, &out, &opts, &sp, |s| {
                    if let Ok(mut v) = st.lock() {
                        *v = s.to_vec();
                    }
                })
                .map_err(|e| e.to_string())?;
                if let Ok(mut v) = st.lock() {
                    *v = fin;
                }
                Ok(())
            });
            self.run = Some(Run {
                stop,
                status,
                thread: Some(thread),
                error: None,
                textures: HashMap::new(),
            });
        }
    }

    /// Draws the tab.
    pub fn ui(wb: &mut Workbench, ui: &mut egui::Ui) {
        let Some(rig) = wb.rig.clone() else {
            ui.label("load a rig first");
            return;
        };
        let cap = &mut wb.capture;
        for c in &rig.cameras {
            if !cap.sources.iter().any(|(n, _)| n == &c.name) {
                cap.sources.push((c.name.clone(), String::new()));
            }
        }
        if cap.out_field.is_empty() {
            cap.out_field = "views".into();
        }
        let running = cap.run.as_ref().is_some_and(Run::running);
        if let Some(r) = &mut cap.run {
            r.reap();
        }
        sources_form(cap, &rig, ui, running);
        if running {
            ui.ctx()
                .request_repaint_after(std::time::Duration::from_millis(100));
        }
        if let Some(e) = cap
            .error
            .clone()
            .or_else(|| cap.run.as_ref().and_then(|r| r.error.clone()))
        {
            ui.colored_label(egui::Color32::from_rgb(230, 60, 60), e);
        }
        if let Some(r) = &mut cap.run {
            egui::ScrollArea::vertical().show(ui, |ui| {
                for s in r.status() {
                    camera_row(ui, &s, &mut r.textures);
                    ui.separator();
                }
            });
        }
    }

    /// The sources, the output folder, Start / Stop.
    fn sources_form(cap: &mut CaptureState, rig: &Arc<Rig>, ui: &mut egui::Ui, running: bool) {
        egui::CollapsingHeader::new("Sources (a GStreamer fragment per camera; empty: not used)")
            .default_open(!running)
            .show(ui, |ui| {
                egui::Grid::new("capture_sources")
                    .num_columns(2)
                    .show(ui, |ui| {
                        for (name, frag) in &mut cap.sources {
                            let l = ui.label(name.as_str());
                            ui.add_enabled(
                                !running,
                                egui::TextEdit::singleline(frag).desired_width(700.0),
                            )
                            .labelled_by(l.id);
                            ui.end_row();
                        }
                    });
            });
        ui.horizontal(|ui| {
            let l = ui.label("Views into");
            ui.add_enabled(!running, egui::TextEdit::singleline(&mut cap.out_field))
                .labelled_by(l.id);
            if running {
                if ui.button("Stop capture").clicked()
                    && let Some(r) = &mut cap.run
                {
                    r.stop();
                }
                if ui
                    .button("Keep next view")
                    .on_hover_text("every camera keeps its next view of the whole board")
                    .clicked()
                {
                    cap.keep_now.fetch_add(1, Ordering::Relaxed);
                }
            } else if ui.button("Start capture").clicked() {
                cap.start(rig);
            }
        });
    }

    /// One camera: its newest image with corners, and its coverage.
    fn camera_row(
        ui: &mut egui::Ui,
        s: &CameraStatus,
        textures: &mut HashMap<String, egui::TextureHandle>,
    ) {
        ui.horizontal(|ui| {
            if let Some(p) = &s.preview {
                let (w, h) = p.image.dimensions();
                let ci = egui::ColorImage::from_gray([w as usize, h as usize], p.image.as_raw());
                let tex = textures.entry(s.camera.clone()).or_insert_with(|| {
                    ui.ctx()
                        .load_texture(&s.camera, ci.clone(), egui::TextureOptions::NEAREST)
                });
                tex.set(ci, egui::TextureOptions::NEAREST);
                let scale = (480.0 / w as f32).min(2.0);
                let size = egui::vec2(w as f32 * scale, h as f32 * scale);
                let r = ui.image((tex.id(), size));
                let painter = ui.painter_at(r.rect);
                if let Some(c) = &p.corners {
                    for q in c {
                        let at = r.rect.min
                            + egui::vec2((q[0] as f32 + 0.5) * scale, (q[1] as f32 + 0.5) * scale);
                        painter.circle_stroke(
                            at,
                            3.0,
                            egui::Stroke::new(1.5, egui::Color32::from_rgb(60, 230, 90)),
                        );
                    }
                }
            }
            ui.vertical(|ui| {
                let head = format!("{}: {} views kept, {:.0} fps", s.camera, s.kept, s.fps);
                match (&s.error, s.ended) {
                    (Some(e), _) => {
                        ui.colored_label(
                            egui::Color32::from_rgb(230, 60, 60),
                            format!("{head} - failed: {e}"),
                        );
                    }
                    (None, true) => {
                        ui.colored_label(
                            egui::Color32::from_rgb(230, 60, 60),
                            format!("{head} - stream ended"),
                        );
                    }
                    _ => {
                        ui.label(head);
                    }
                }
                for (name, v) in ["X", "Y", "Size", "Skew"].iter().zip(s.bars) {
                    ui.add(
                        egui::ProgressBar::new(v as f32)
                            .desired_width(240.0)
                            .text(format!("{name} {:.0} %", v * 100.0)),
                    );
                }
                grid(ui, s);
                match (s.lens_sigma.get("fx"), s.lens_rms_px) {
                    (Some(sig), Some(rms)) => ui.label(format!(
                        "lens from the kept views: fx +-{sig:.3} px, RMS {rms:.3} px"
                    )),
                    _ => ui.label("lens: from 3 kept views"),
                };
                ui.label(format!("next: {}", s.advice));
            });
        });
    }

    /// The coverage grid: reached cells green.
    fn grid(ui: &mut egui::Ui, s: &CameraStatus) {
        let ((gx, gy), cells) = (&s.grid.0, &s.grid.1);
        if cells.len() != gx * gy || *gx == 0 {
            return;
        }
        let cell = 14.0;
        let (r, painter) = ui.allocate_painter(
            egui::vec2(*gx as f32 * cell, *gy as f32 * cell),
            egui::Sense::hover(),
        );
        for y in 0..*gy {
            for x in 0..*gx {
                let rect = egui::Rect::from_min_size(
                    r.rect.min + egui::vec2(x as f32 * cell, y as f32 * cell),
                    egui::vec2(cell - 1.0, cell - 1.0),
                );
                let on = cells[y * gx + x];
                let c = if on {
                    egui::Color32::from_rgb(60, 180, 90)
                } else {
                    egui::Color32::from_gray(60)
                };
                painter.rect_filled(rect, 1.0, c);
            }
        }
    }
}
