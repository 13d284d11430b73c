//! The report's HTML: the first screen (verdict counts, one table for the
//! rig, the rig in 3-D), the stereo closed loop, and a section per camera
//! opening with its verdict line. Every picture links to its SVG.

use std::fmt::Write as _;

use crate::bundle::BundleCamera;
use crate::validation::CameraValidation;

use super::ReportInput;
use super::figures::{Picture, readable_labels};
use super::plan::Section;
use super::verdict::{CameraVerdict, VerdictKind};

fn esc(s: &str) -> String {
    s.replace('&', "&amp;")
        .replace('<', "&lt;")
        .replace('>', "&gt;")
        .replace('"', "&quot;")
}

const STYLE: &str = "body{font-family:sans-serif;font-size:16px;margin:1.5em;color:#222}\
table{border-collapse:collapse;margin:0.5em 0}td,th{border:1px solid #ccc;padding:4px 8px;text-align:right}\
th{background:#eee}td.l{text-align:left}.cam{margin-top:2.5em;border-top:2px solid #888}\
img{max-width:100%;border:1px solid #ddd;margin:4px}.ok{color:#070}.warning{color:#b60}\
.unsolved{color:#c00;font-weight:bold}.noviews{color:#666}.verdict{font-size:18px;padding:6px 10px;border-left:6px solid}\
.verdict.ok{border-color:#070}.verdict.warning{border-color:#b60}.verdict.unsolved{border-color:#c00}\
.verdict.noviews{border-color:#999}.first{display:flex;flex-wrap:wrap;gap:1.5em;align-items:flex-start}";

/// The CSS class of a verdict's kind.
fn class(k: VerdictKind) -> &'static str {
    match k {
        VerdictKind::Ok => "ok",
        VerdictKind::Warning => "warning",
        VerdictKind::Unsolved => "unsolved",
        VerdictKind::NoViews => "noviews",
    }
}

/// The whole page.
pub fn page(
    input: &ReportInput<'_>,
    sections: &[Section<'_>],
    rig: Option<&Picture>,
    html_sections: &[String],
) -> String {
    let mut h = String::new();
    let t = esc(input.title);
    let _ = write!(
        h,
        "<!doctype html><html><head><meta charset=\"utf-8\"><title>{t}</title><style>{STYLE}</style></head><body><h1>{t}</h1>"
    );
    h.push_str(&counts_line(sections));
    h.push_str("<div class=\"first\"><div>");
    h.push_str(&summary_table(sections));
    h.push_str(&stereo_table(input));
    h.push_str("</div>");
    if let Some(p) = rig {
        h.push_str(&img(p));
    }
    h.push_str("</div>");
    for s in html_sections {
        h.push_str(s);
    }
    h.push_str("</body></html>\n");
    h
}

/// "9 ok, 2 warning, 1 unsolved" for the whole rig.
fn counts_line(sections: &[Section<'_>]) -> String {
    let parts: Vec<String> = VerdictKind::ALL
        .iter()
        .filter_map(|&k| {
            let n = sections.iter().filter(|s| s.verdict.kind() == k).count();
            (n > 0).then(|| format!("{n} {}", k.word()))
        })
        .collect();
    format!(
        "<p class=\"verdict {}\">{} cameras: {}</p>",
        class(rig_kind(sections)),
        sections.len(),
        parts.join(", ")
    )
}

/// The rig's kind on the counts line: unsolved if any camera is, a
/// warning if any camera warns or has no views, else ok.
fn rig_kind(sections: &[Section<'_>]) -> VerdictKind {
    let has = |k: VerdictKind| sections.iter().any(|s| s.verdict.kind() == k);
    if has(VerdictKind::Unsolved) {
        VerdictKind::Unsolved
    } else if has(VerdictKind::Warning) || has(VerdictKind::NoViews) {
        VerdictKind::Warning
    } else {
        VerdictKind::Ok
    }
}

/// The rig table: camera, status, views, RMS, p95, worst view, closed
/// loop, sigma of the pose.
fn summary_table(sections: &[Section<'_>]) -> String {
    let mut h = String::from(
        "<table><tr><th>camera</th><th>status</th><th>views</th><th>RMS px</th><th>p95 px</th>\
         <th>worst view (RMS px)</th><th>closed loop median mm</th><th>pose sigma mm / deg</th></tr>",
    );
    for s in sections {
        let n = esc(s.name);
        let (views, rms, p95, worst, cl) = match s.validation {
            Some(v) => (
                v.stats.views.to_string(),
                format!("{:.3}", v.stats.rms_px),
                format!("{:.3}", v.stats.p95_px),
                worst_view(v),
                v.closed_loop
                    .map_or("-".into(), |d| format!("{:.2}", d.median_mm)),
            ),
            None => ("0".into(), "-".into(), "-".into(), "-".into(), "-".into()),
        };
        let sigma = s.bundle.and_then(|b| b.pose_std()).map_or("-".into(), |p| {
            format!(
                "{:.3} / {:.4}",
                p.translation_norm_mm(),
                p.rotation_norm_deg()
            )
        });
        let _ = write!(
            h,
            "<tr><td class=\"l\"><a href=\"#{n}\">{n}</a></td><td class=\"l {}\">{}</td><td>{views}</td><td>{rms}</td>\
             <td>{p95}</td><td class=\"l\">{worst}</td><td>{cl}</td><td>{sigma}</td></tr>",
            class(s.verdict.kind()),
            s.verdict.word()
        );
    }
    h.push_str(
        "</table><p style=\"font-size:14px\">pose sigma: root sum of squares of the 1-sigma of the camera's translation \
         and rotation in its parent frame (the bundle's covariance).</p>",
    );
    h
}

fn worst_view(v: &CameraValidation) -> String {
    let labels = readable_labels(
        &v.per_view
            .iter()
            .map(|p| p.view.clone())
            .collect::<Vec<_>>(),
    );
    v.per_view
        .iter()
        .zip(&labels)
        .max_by(|a, b| a.0.rms_px.total_cmp(&b.0.rms_px))
        .map_or("-".into(), |(p, l)| format!("{} ({:.3})", esc(l), p.rms_px))
}

fn stereo_table(input: &ReportInput<'_>) -> String {
    if input.validation.stereo_closed_loop.is_empty() {
        return String::new();
    }
    let mut h = String::from(
        "<h3>Stereo triangulation against the kinematics</h3><table><tr><th>pair</th><th>median mm</th>\
         <th>p95 mm</th><th>max mm</th><th>corners</th></tr>",
    );
    for (pair, d) in &input.validation.stereo_closed_loop {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{:.3}</td><td>{:.3}</td><td>{:.3}</td><td>{}</td></tr>",
            esc(pair),
            d.median_mm,
            d.p95_mm,
            d.max_mm,
            d.points
        );
    }
    h.push_str("</table>");
    h
}

fn img(p: &Picture) -> String {
    format!(
        "<a href=\"{svg}\"><img src=\"{png}\" alt=\"{alt}\" title=\"{alt} (click for the SVG)\"></a>",
        svg = esc(&p.svg),
        png = esc(&p.png),
        alt = esc(&p.alt)
    )
}

/// The verdict line at the top of a section.
fn verdict_line(s: &Section<'_>) -> String {
    let c = class(s.verdict.kind());
    let body = match &s.verdict {
        CameraVerdict::Ok => {
            "<b>ok</b>: residuals, coverage and uncertainty within the report's limits.".to_string()
        }
        CameraVerdict::Warning(reasons) => format!(
            "<b>warning</b>: {}",
            reasons
                .iter()
                .map(|r| esc(r))
                .collect::<Vec<_>>()
                .join("; ")
        ),
        CameraVerdict::Unsolved(why) => format!(
            "<b>unsolved</b>: the bundle holds this camera's nominal values, so its residuals measure the CAD model, \
             not a calibration. {}",
            esc(why)
        ),
        CameraVerdict::NoViews => {
            "<b>no views</b>: the capture set has no corner of this camera, so nothing here \
             validates it."
                .to_string()
        }
    };
    let extra = if s.validation.is_none() && matches!(s.verdict, CameraVerdict::Unsolved(_)) {
        " The capture set has no corner of it either."
    } else {
        ""
    };
    format!("<p class=\"verdict {c}\">{body}{extra}</p>")
}

/// The bundle's lens of a camera (model, intrinsics, distortion) and the
/// bow of the board it was fitted with, with its 1-sigma.
fn lens_line(b: &BundleCamera) -> String {
    let l = &b.lens;
    let d: Vec<String> = l.distortion.iter().map(|v| format!("{v:.5}")).collect();
    let mut h = format!(
        "<p>Lens {}: fx {:.2}, fy {:.2}, cx {:.2}, cy {:.2} px; distortion [{}].",
        esc(l.model.name()),
        l.fx,
        l.fy,
        l.cx,
        l.cy,
        d.join(", ")
    );
    if let Some(w) = &b.board_warp {
        let _ = write!(
            h,
            " Board bow (fitted with it): {:.3} &plusmn; {:.3} mm along the rows, {:.3} &plusmn; {:.3} mm along the columns.",
            w.sag_m[0] * 1e3,
            w.std_m[0] * 1e3,
            w.sag_m[1] * 1e3,
            w.std_m[1] * 1e3
        );
    }
    h.push_str("</p>");
    if let Some(c) = &b.lens_choice {
        h.push_str(&choice_table(c));
    }
    h
}

/// The lens model's held-out table: each candidate's median and overall
/// held-out RMS, and why the chosen one was.
fn choice_table(c: &crate::bundle::LensChoiceRecord) -> String {
    let fmt = |v: Option<f64>| v.map_or("failed".to_string(), |v| format!("{v:.4}"));
    let mut h = format!(
        "<h3>Lens model by held-out prediction ({} contiguous folds)</h3><table><tr><th>model</th><th>params</th><th>median px</th><th>all held-out px</th><th></th></tr>",
        c.folds
    );
    for m in &c.candidates {
        let _ = write!(
            h,
            "<tr><td class=\"l\">{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
            esc(m.model.name()),
            m.params,
            fmt(m.median_rms_px),
            fmt(m.rms_px),
            if m.model == c.chosen { "used" } else { "" }
        );
    }
    let _ = write!(h, "</table><p>{}</p>", esc(&c.why));
    h
}

/// One camera's section: its verdict line, numbers, lens, pictures and
/// worst corners.
pub fn camera_section(s: &Section<'_>, pictures: &[Picture]) -> String {
    let n = esc(s.name);
    let mut h = format!(
        "<div class=\"cam\" id=\"{n}\"><h2>{n}</h2>{}",
        verdict_line(s)
    );
    if let Some(v) = s.validation {
        let noise = s.noise_sigma_px.map_or(String::new(), |n| {
            format!(" Corner noise (the calibration's RMS / sqrt 2): {n:.3} px per axis.")
        });
        let _ = write!(
            h,
            "<p>RMS {:.3} px, p95 {:.3} px, max {:.3} px over {} corners in {} views.{noise}</p>",
            v.stats.rms_px, v.stats.p95_px, v.stats.max_px, v.stats.points, v.stats.views
        );
    }
    if let Some(b) = s.bundle {
        h.push_str(&lens_line(b));
    }
    for p in pictures {
        h.push_str(&img(p));
    }
    if let Some(v) = s.validation.filter(|v| !v.worst.is_empty()) {
        h.push_str("<h3>Worst corners</h3><table><tr><th>view</th><th>corner</th><th>px</th></tr>");
        for w in &v.worst {
            let _ = write!(
                h,
                "<tr><td class=\"l\">{}</td><td>{}</td><td>{:.3}</td></tr>",
                esc(&w.view),
                w.corner,
                w.residual_px
            );
        }
        h.push_str("</table>");
    }
    h.push_str("</div>");
    h
}

#[cfg(test)]
mod tests {
    use super::*;

    /// A section with only a name and a verdict.
    fn section(verdict: CameraVerdict) -> Section<'static> {
        Section {
            name: "cam",
            validation: None,
            bundle: None,
            noise_sigma_px: None,
            coverage: None,
            uncertainty: None,
            verdict,
        }
    }

    #[test]
    fn the_counts_line_counts_each_kind_in_order_and_takes_the_worst_class() {
        let sections = [
            section(CameraVerdict::NoViews),
            section(CameraVerdict::Ok),
            section(CameraVerdict::Warning(vec!["why".into()])),
            section(CameraVerdict::Ok),
        ];
        assert_eq!(
            counts_line(&sections),
            "<p class=\"verdict warning\">4 cameras: 2 ok, 1 warning, 1 no views</p>"
        );
        let all_ok = [section(CameraVerdict::Ok)];
        assert_eq!(
            counts_line(&all_ok),
            "<p class=\"verdict ok\">1 cameras: 1 ok</p>"
        );
        let one_unsolved = [
            section(CameraVerdict::Warning(Vec::new())),
            section(CameraVerdict::Unsolved("nominal".into())),
        ];
        assert_eq!(rig_kind(&one_unsolved), VerdictKind::Unsolved);
    }
}
