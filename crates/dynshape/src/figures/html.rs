//! A self-contained interactive 3-D view of a [`SpatialScene`]: one HTML file
//! with the geometry embedded as JSON and inline JavaScript drawing it on a canvas (drag to rotate,
//! shift-drag or right-drag to pan, wheel to zoom, buttons for the figure's four views and to
//! re-centre). The camera turns and zooms about the object's centre ([`view_target`]), so the
//! object stays in the view however far it is from the middle of the hand. It needs no network access: no external
//! script, style sheet, font or image.
//!
//! The drawing follows the static figure ([`super::spatial_grasp_figure`]): back faces culled,
//! flat shading by the normal, solids (object, links, joints, fingertip spheres) in painter's
//! order, annotations (friction cones, contacts, singular vectors, precision axis) over them.
//! Coordinates are embedded in metres (hand frame) rounded to 0.1 µm, far below a pixel.

use std::path::{Path, PathBuf};

use serde_json::{Value, json};

use super::FigureError;
use super::spatial::SpatialScene;

/// The id of the `<script type="application/json">` element that holds the scene.
pub const SCENE_ELEMENT_ID: &str = "dynshape-scene";

/// A coordinate rounded to 0.1 µm (JSON stays compact; no visible change).
fn round(v: f64) -> f64 {
    (v * 1e7).round() / 1e7
}

fn point(p: &[f64; 3]) -> Value {
    json!([round(p[0]), round(p[1]), round(p[2])])
}

fn finite(p: &[f64; 3]) -> bool {
    p.iter().all(|v| v.is_finite())
}

/// The point the view turns and zooms about, hand frame, m: the centre of the object's bounding
/// box, or the contacts' centroid when there is no object surface; `None` when neither has a
/// finite point (the page then uses the scene's middle).
pub fn view_target(scene: &SpatialScene) -> Option<[f64; 3]> {
    let mut lo = [f64::INFINITY; 3];
    let mut hi = [f64::NEG_INFINITY; 3];
    let mut any = false;
    for p in scene.object_triangles.iter().filter(|t| t.iter().all(finite)).flatten() {
        any = true;
        for k in 0..3 {
            lo[k] = lo[k].min(p[k]);
            hi[k] = hi[k].max(p[k]);
        }
    }
    if any {
        return Some([0, 1, 2].map(|k| 0.5 * (lo[k] + hi[k])));
    }
    let pts: Vec<&[f64; 3]> = scene.contacts.iter().map(|c| &c.point).filter(|p| finite(p)).collect();
    if pts.is_empty() {
        return None;
    }
    let n = pts.len() as f64;
    Some([0, 1, 2].map(|k| pts.iter().map(|p| p[k]).sum::<f64>() / n))
}

/// The scene as the JSON the page reads: only finite values (a non-finite triangle or point is
/// left out, a non-finite scalar becomes 0 or null).
pub fn scene_json(scene: &SpatialScene) -> Value {
    let or0 = |v: f64| if v.is_finite() { v } else { 0.0 };
    let triangles: Vec<Value> = scene
        .object_triangles
        .iter()
        .filter(|t| t.iter().all(finite))
        .map(|t| Value::Array(t.iter().flat_map(|p| p.map(round)).map(Value::from).collect()))
        .collect();
    let fingers: Vec<Value> = scene
        .fingers
        .iter()
        .map(|f| {
            let points: Vec<Value> = f.points.iter().filter(|p| finite(p)).map(point).collect();
            json!({ "points": points, "tip_radius_m": or0(f.tip_radius_m).max(0.0) })
        })
        .collect();
    let contacts: Vec<Value> = scene
        .contacts
        .iter()
        .filter(|c| finite(&c.point) && finite(&c.inward_normal) && c.mu.is_finite())
        .map(|c| json!({ "point": point(&c.point), "inward_normal": c.inward_normal, "mu": c.mu }))
        .collect();
    let singular: Vec<Value> = scene
        .singular
        .iter()
        .filter(|s| finite(&s.direction))
        .map(|s| json!({ "direction": s.direction, "relative": or0(s.relative_value), "value": or0(s.value) }))
        .collect();
    json!({
        "title": scene.title,
        "condition_number": scene.condition_number.filter(|c| c.is_finite()),
        "units": "m, hand frame",
        "triangles": triangles,
        "fingers": fingers,
        "contacts": contacts,
        "cone_length_m": or0(scene.cone_length_m),
        "target": view_target(scene).map_or(Value::Null, |t| point(&t)),
        "task_point": if finite(&scene.task_point) { point(&scene.task_point) } else { Value::Null },
        "singular": singular,
        "precision_axes": scene.precision_axes.iter().filter(|a| finite(a)).collect::<Vec<_>>(),
        "arrow_length_m": or0(scene.arrow_length_m),
        "notes": scene.notes,
    })
}

/// Text as HTML element content.
fn escape_html(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;")
}

/// The whole HTML document.
pub fn html_document(scene: &SpatialScene) -> String {
    // `</` cannot appear inside a script element; `<\/` is the same JSON string.
    let data = scene_json(scene).to_string().replace("</", "<\\/");
    let title = escape_html(&scene.title);
    let mut page = String::with_capacity(data.len() + PAGE_TEMPLATE.len() + 256);
    page.push_str(PAGE_TEMPLATE.replace("{{ID}}", SCENE_ELEMENT_ID).replace("{{TITLE}}", &title).as_str());
    // The template's marker comes after the (escaped) titles: the last occurrence.
    let marker = "{{DATA}}";
    match page.rfind(marker) {
        Some(at) => page.replace_range(at..at + marker.len(), &data),
        None => page.push_str(&data),
    }
    page
}

/// Writes the interactive view to `<dir>/<stem>.html`; returns its path.
///
/// # Errors
/// A bad stem, or the directory or file cannot be written.
pub fn html_view(scene: &SpatialScene, dir: &Path, stem: &str) -> Result<PathBuf, FigureError> {
    super::check_stem(stem)?;
    std::fs::create_dir_all(dir).map_err(|io| FigureError::CreateDir { dir: dir.to_path_buf(), io })?;
    let path = dir.join(format!("{stem}.html"));
    crate::output::write(&path, html_document(scene))
        .map_err(|e| FigureError::Write { path: path.clone(), reason: e.to_string() })?;
    Ok(path)
}

/// The page: `{{TITLE}}`, `{{ID}}` and `{{DATA}}` are filled in by [`html_document`].
const PAGE_TEMPLATE: &str = r##"<!DOCTYPE html>
<html lang="en">
<head>
<meta charset="utf-8">
<title>{{TITLE}}</title>
<style>
body { margin: 0; font: 14px sans-serif; color: #1e1e1e; background: #fff; }
#bar { padding: 6px 10px; border-bottom: 1px solid #ddd; }
#bar button { margin-right: 4px; }
#info { position: absolute; right: 10px; top: 44px; background: rgba(255,255,255,0.85); padding: 6px 10px;
  border: 1px solid #ddd; white-space: pre; font: 13px monospace; }
canvas { display: block; cursor: grab; }
</style>
</head>
<body>
<div id="bar"><b>{{TITLE}}</b> &nbsp; drag: rotate, shift-drag or right-drag: pan, wheel: zoom about the object &nbsp;
<button data-v="front">front x-z</button><button data-v="side">side y-z</button>
<button data-v="top">top x-y</button><button data-v="oblique">oblique</button>
<button id="recentre">re-centre on the object</button></div>
<div id="info"></div>
<canvas id="view"></canvas>
<script id="{{ID}}" type="application/json">{{DATA}}</script>
<script>
"use strict";
const S = JSON.parse(document.getElementById("{{ID}}").textContent);
const cv = document.getElementById("view");
const ctx = cv.getContext("2d");
const sub = (a, b) => [a[0] - b[0], a[1] - b[1], a[2] - b[2]];
const add = (a, b) => [a[0] + b[0], a[1] + b[1], a[2] + b[2]];
const mul = (a, s) => [a[0] * s, a[1] * s, a[2] * s];
const dot = (a, b) => a[0] * b[0] + a[1] * b[1] + a[2] * b[2];
const cross = (a, b) => [a[1] * b[2] - a[2] * b[1], a[2] * b[0] - a[0] * b[2], a[0] * b[1] - a[1] * b[0]];
const unit = (a) => { const n = Math.hypot(a[0], a[1], a[2]); return n > 0 ? mul(a, 1 / n) : null; };
const tri = S.triangles.map((t) => [[t[0], t[1], t[2]], [t[3], t[4], t[5]], [t[6], t[7], t[8]]]);
const normals = tri.map((t) => unit(cross(sub(t[1], t[0]), sub(t[2], t[0]))) || [0, 0, 0]);
// Extent of the scene: centre and size, m.
const all = [];
tri.forEach((t) => all.push(...t));
S.fingers.forEach((f) => all.push(...f.points));
S.contacts.forEach((c) => all.push(c.point));
if (S.task_point) all.push(S.task_point);
let lo = [Infinity, Infinity, Infinity], hi = [-Infinity, -Infinity, -Infinity];
all.forEach((p) => { for (let k = 0; k < 3; k++) { lo[k] = Math.min(lo[k], p[k]); hi[k] = Math.max(hi[k], p[k]); } });
if (!all.length) { lo = [-0.1, -0.1, -0.1]; hi = [0.1, 0.1, 0.1]; }
const centre = mul(add(lo, hi), 0.5);
const size = Math.max(hi[0] - lo[0], hi[1] - lo[1], hi[2] - lo[2], 1e-3);
const VIEWS = { front: [-Math.PI / 2, 0], side: [0, 0], top: [-Math.PI / 2, Math.PI / 2], oblique: [-55 * Math.PI / 180, 25 * Math.PI / 180] };
let [yaw, pitch] = VIEWS.oblique;
let zoom = 1;
// The point the view turns and zooms about, m: the object's centre; panning moves it.
let target = S.target || centre;
const scale = () => zoom * Math.min(cv.width, cv.height) / (1.3 * size);
// The view basis: toward the viewer at azimuth yaw and elevation pitch, z up on screen.
function basis() {
  const p = Math.max(-1.5707, Math.min(1.5707, pitch));
  const t = [Math.cos(p) * Math.cos(yaw), Math.cos(p) * Math.sin(yaw), Math.sin(p)];
  const r = unit([-t[1], t[0], 0]) || [1, 0, 0];
  return { t: t, r: r, u: cross(t, r) };
}
function cone(c) {
  const a = unit(c.inward_normal); if (!a || !(S.cone_length_m > 0)) return null;
  const h = Math.atan(c.mu), L = S.cone_length_m;
  const e1 = unit(cross(a, Math.abs(a[0]) < 0.9 ? [1, 0, 0] : [0, 1, 0])), e2 = cross(a, e1);
  const at = (t) => add(c.point, mul(add(mul(a, Math.cos(h)), mul(add(mul(e1, Math.cos(t)), mul(e2, Math.sin(t))), Math.sin(h))), L));
  const rim = []; for (let k = 0; k <= 36; k++) rim.push(at(2 * Math.PI * k / 36));
  const gens = []; for (let k = 0; k < 6; k++) gens.push(at(2 * Math.PI * k / 6));
  return { rim: rim, gens: gens };
}
const cones = S.contacts.map(cone);
const SV = ["#005aaa", "#009673", "#cc328c"];
function draw() {
  const W = cv.width = window.innerWidth, H = cv.height = window.innerHeight - 40;
  const B = basis(), s = scale();
  const scr = (p) => { const d = sub(p, target); return [W / 2 + s * dot(B.r, d), H / 2 - s * dot(B.u, d)]; };
  const depth = (p) => dot(B.t, p);
  ctx.fillStyle = "#fff"; ctx.fillRect(0, 0, W, H);
  const items = [];
  const light = unit(add(add(B.t, mul(B.u, 0.6)), mul(B.r, -0.4)));
  tri.forEach((t, i) => {
    if (dot(normals[i], B.t) <= 0) return;
    const k = 0.5 + 0.5 * Math.max(0, dot(normals[i], light));
    items.push({ d: (depth(t[0]) + depth(t[1]) + depth(t[2])) / 3, f: () => {
      const a = scr(t[0]), b = scr(t[1]), c = scr(t[2]);
      ctx.fillStyle = ctx.strokeStyle = "rgb(" + Math.round(150 * k) + "," + Math.round(186 * k) + "," + Math.round(226 * k) + ")";
      ctx.lineWidth = 1; ctx.beginPath(); ctx.moveTo(a[0], a[1]); ctx.lineTo(b[0], b[1]); ctx.lineTo(c[0], c[1]);
      ctx.closePath(); ctx.fill(); ctx.stroke(); } });
  });
  S.fingers.forEach((f) => {
    const P = f.points;
    for (let i = 0; i + 1 < P.length; i++) {
      const a = P[i], b = P[i + 1];
      items.push({ d: (depth(a) + depth(b)) / 2, f: () => { const p = scr(a), q = scr(b);
        ctx.strokeStyle = "#464e5c"; ctx.lineWidth = 10; ctx.lineCap = "round";
        ctx.beginPath(); ctx.moveTo(p[0], p[1]); ctx.lineTo(q[0], q[1]); ctx.stroke(); } });
    }
    P.forEach((p, i) => {
      const last = i === P.length - 1, r = last ? f.tip_radius_m : 0;
      items.push({ d: depth(p) + r + 1e-6, f: () => { const q = scr(p), rp = last && r > 0 ? Math.max(2, r * s) : (last ? 5 : 7);
        ctx.beginPath(); ctx.arc(q[0], q[1], rp, 0, 2 * Math.PI);
        ctx.fillStyle = last ? (r > 0 ? "#e8e2d6" : "#1e1e1e") : (i === 0 ? "#464e5c" : "#fff"); ctx.fill();
        ctx.lineWidth = 2.5; ctx.strokeStyle = "#1e1e1e"; ctx.stroke(); } });
    });
  });
  items.sort((a, b) => a.d - b.d).forEach((it) => it.f());
  // Annotations over the solids.
  const line = (pts, color, w, dash) => { ctx.strokeStyle = color; ctx.lineWidth = w; ctx.setLineDash(dash || []);
    ctx.beginPath(); pts.forEach((p, i) => { const q = scr(p); if (i) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); });
    ctx.stroke(); ctx.setLineDash([]); };
  cones.forEach((c, i) => { if (!c) return; const apex = S.contacts[i].point;
    ctx.fillStyle = "rgba(230,159,0,0.22)"; ctx.beginPath();
    c.rim.forEach((p, k) => { const q = scr(p); if (k) ctx.lineTo(q[0], q[1]); else ctx.moveTo(q[0], q[1]); }); ctx.fill();
    line(c.rim, "#e69f00", 2); c.gens.forEach((g) => line([apex, g], "#e69f00", 2)); });
  S.contacts.forEach((c) => { const q = scr(c.point); ctx.fillStyle = "#d55e00"; ctx.beginPath();
    ctx.arc(q[0], q[1], 6, 0, 2 * Math.PI); ctx.fill(); });
  if (S.task_point) {
    const tp = S.task_point, L = S.arrow_length_m;
    S.precision_axes.forEach((pa) => { const a = unit(pa); if (a) line([add(tp, mul(a, 1.15 * L)), add(tp, mul(a, -1.15 * L))], "#8c5014", 3, [12, 8]); });
    const d = S.singular.length;
    S.singular.forEach((v, k) => {
      const dir = unit(v.direction); if (!dir) return;
      const end = add(tp, mul(dir, L * Math.max(0, Math.min(1, v.relative))));
      const color = k === 0 ? SV[0] : (k === d - 1 ? SV[2] : SV[1]);
      line([tp, end], color, k === 0 ? 5 : 3.5);
      const a = scr(tp), b = scr(end), n = Math.hypot(b[0] - a[0], b[1] - a[1]);
      if (n > 4) { const ux = (b[0] - a[0]) / n, uy = (b[1] - a[1]) / n, hd = 16;
        ctx.fillStyle = color; ctx.beginPath(); ctx.moveTo(b[0], b[1]);
        ctx.lineTo(b[0] - hd * ux - 0.45 * hd * uy, b[1] - hd * uy + 0.45 * hd * ux);
        ctx.lineTo(b[0] - hd * ux + 0.45 * hd * uy, b[1] - hd * uy - 0.45 * hd * ux); ctx.fill();
        ctx.font = "16px sans-serif"; ctx.fillText("\u03c3" + (k + 1), b[0] + 14 * ux - 5, b[1] + 14 * uy + 5); }
    });
    const q = scr(tp); ctx.fillStyle = "#1e1e1e"; ctx.beginPath(); ctx.arc(q[0], q[1], 5, 0, 2 * Math.PI); ctx.fill();
  }
  // Hand-frame triad, lower left.
  [[[1, 0, 0], "#c81e1e", "x"], [[0, 1, 0], "#008c46", "y"], [[0, 0, 1], "#005aaa", "z"]].forEach(([a, color, name]) => {
    const o = [60, H - 60], e = [o[0] + 40 * dot(B.r, a), o[1] - 40 * dot(B.u, a)];
    ctx.strokeStyle = color; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(o[0], o[1]); ctx.lineTo(e[0], e[1]); ctx.stroke();
    ctx.fillStyle = color; ctx.font = "16px sans-serif"; ctx.fillText(name, o[0] + 55 * dot(B.r, a) - 4, o[1] - 55 * dot(B.u, a) + 5);
  });
  // Scale bar: a round number of mm near 1/5 of the width.
  const target = W / 5 / s * 1000, mm = Math.pow(10, Math.floor(Math.log10(target)));
  const bar = [1, 2, 5, 10].map((k) => k * mm).filter((v) => v <= target).pop() || mm;
  ctx.strokeStyle = "#1e1e1e"; ctx.lineWidth = 3; ctx.beginPath(); ctx.moveTo(W - 40 - bar / 1000 * s, H - 30);
  ctx.lineTo(W - 40, H - 30); ctx.stroke(); ctx.fillStyle = "#1e1e1e"; ctx.font = "14px sans-serif";
  ctx.fillText(bar + " mm", W - 40 - bar / 1000 * s, H - 40);
}
const info = [];
if (S.condition_number !== null) info.push("c = " + S.condition_number.toFixed(3) + " (eq. 13)");
S.singular.forEach((v, k) => info.push("\u03c3" + (k + 1) + " = " + v.value.toExponential(4) + " (" + v.relative.toFixed(3) + " of \u03c31)"));
info.push(S.triangles.length + " object triangles, " + S.contacts.length + " contacts");
info.push("hand frame; cones: half-angle atan(mu)");
S.notes.forEach((n) => info.push(n));
document.getElementById("info").textContent = info.join("\n");
let drag = null;
cv.addEventListener("contextmenu", (e) => e.preventDefault());
cv.addEventListener("mousedown", (e) => { drag = { x: e.clientX, y: e.clientY, pan: e.shiftKey || e.button === 2 }; });
window.addEventListener("mouseup", () => { drag = null; });
window.addEventListener("mousemove", (e) => { if (!drag) return;
  const dx = e.clientX - drag.x, dy = e.clientY - drag.y;
  if (drag.pan) { const B = basis(), s = scale(); target = add(target, add(mul(B.r, -dx / s), mul(B.u, dy / s))); }
  else { yaw -= 0.01 * dx; pitch = Math.max(-1.5707, Math.min(1.5707, pitch + 0.01 * dy)); }
  drag.x = e.clientX; drag.y = e.clientY; draw(); });
document.getElementById("recentre").addEventListener("click", () => { target = S.target || centre; zoom = 1; draw(); });
cv.addEventListener("wheel", (e) => { e.preventDefault(); zoom *= Math.exp(-0.0015 * e.deltaY); draw(); }, { passive: false });
document.querySelectorAll("#bar button[data-v]").forEach((b) => b.addEventListener("click", () => { [yaw, pitch] = VIEWS[b.dataset.v]; draw(); }));
window.addEventListener("resize", draw);
draw();
</script>
</body>
</html>
"##;

#[cfg(test)]
mod tests {
    use super::super::spatial::{ContactMark3, FingerDrawing, SingularArrow};
    use super::*;

    fn scene() -> SpatialScene {
        SpatialScene {
            title: "a </script> title & more".into(),
            condition_number: Some(2.5),
            fingers: vec![FingerDrawing {
                points: vec![[0.0, 0.0, 0.0], [0.0, 0.0, 0.05], [0.01, 0.0, 0.09]],
                tip_radius_m: 0.008,
            }],
            object_triangles: vec![
                [[0.0, 0.0, 0.1], [0.02, 0.0, 0.1], [0.0, 0.02, 0.1]],
                [[0.0, 0.0, 0.1], [f64::NAN, 0.0, 0.1], [0.0, 0.02, 0.1]],
                [[0.0, 0.0, 0.1], [0.0, 0.02, 0.1], [0.0, 0.0, 0.12]],
            ],
            contacts: vec![ContactMark3 { point: [0.01, 0.0, 0.1], inward_normal: [0.0, 0.0, 1.0], mu: 0.5 }],
            cone_length_m: 0.01,
            task_point: [0.0, 0.0, 0.12],
            singular: vec![
                SingularArrow { direction: [1.0, 0.0, 0.0], relative_value: 1.0, value: 3.0 },
                SingularArrow { direction: [0.0, 1.0, 0.0], relative_value: 0.5, value: 1.5 },
            ],
            precision_axes: vec![[0.0, 0.0, 1.0], [1.0, 0.0, 0.0]],
            arrow_length_m: 0.02,
            notes: vec![],
        }
    }

    /// The embedded JSON text of a page.
    fn embedded(page: &str) -> Value {
        let open = format!("<script id=\"{SCENE_ELEMENT_ID}\" type=\"application/json\">");
        let start = page.find(&open).expect("scene element") + open.len();
        let end = start + page[start..].find("</script>").expect("closed");
        serde_json::from_str(&page[start..end]).expect("the embedded scene is valid JSON")
    }

    #[test]
    fn the_page_is_self_contained_and_embeds_the_scene() {
        let dir = std::env::temp_dir().join(format!("dynshape-html-{}", std::process::id()));
        let path = html_view(&scene(), &dir, "view").unwrap();
        let page = std::fs::read_to_string(&path).unwrap();
        let _ = std::fs::remove_dir_all(&dir);
        assert!(page.starts_with("<!DOCTYPE html>") && page.trim_end().ends_with("</html>"));
        // No network: no URL, no external script, style sheet or image.
        for banned in ["http://", "https://", "src=", "href=", "@import", "url("] {
            assert!(!page.contains(banned), "the page contains {banned:?}");
        }
        // The title's markup is escaped in the page and kept (as `<\/`) in the JSON.
        assert!(page.contains("a &lt;/script&gt; title &amp; more"));
        let v = embedded(&page);
        assert_eq!(v["title"], "a </script> title & more");
        // The non-finite triangle is left out; every triangle has 9 coordinates.
        let tris = v["triangles"].as_array().unwrap();
        assert_eq!(tris.len(), 2);
        assert!(tris.iter().all(|t| t.as_array().unwrap().len() == 9));
        assert_eq!(tris[0][3].as_f64(), Some(0.02));
        assert_eq!(v["fingers"].as_array().unwrap().len(), 1);
        assert_eq!(v["fingers"][0]["points"].as_array().unwrap().len(), 3);
        assert_eq!(v["fingers"][0]["tip_radius_m"].as_f64(), Some(0.008));
        assert_eq!(v["contacts"].as_array().unwrap().len(), 1);
        assert_eq!(v["singular"].as_array().unwrap().len(), 2);
        assert_eq!(v["condition_number"].as_f64(), Some(2.5));
        assert_eq!(v["task_point"], json!([0.0, 0.0, 0.12]));
        assert_eq!(v["precision_axes"].as_array().unwrap().len(), 2);
    }

    #[test]
    fn the_camera_turns_about_the_object_centre_and_pans() {
        let page = html_document(&scene());
        // The object's bounding box (the non-finite triangle left out) is [0, 0.02]^2 x [0.1, 0.12].
        let v = embedded(&page);
        let t: Vec<f64> = v["target"].as_array().unwrap().iter().map(|x| x.as_f64().unwrap()).collect();
        for (got, want) in t.iter().zip([0.01, 0.01, 0.11]) {
            assert!((got - want).abs() < 1e-7, "{t:?}");
        }
        // The scene's middle (with the finger from z = 0) is elsewhere: the target is not it.
        assert!((t[2] - 0.06).abs() > 0.04);
        // The script starts at the embedded target and projects about it.
        assert!(page.contains("let target = S.target || centre;"));
        assert!(page.contains("const scr = (p) => { const d = sub(p, target);"));
        assert!(!page.contains("sub(p, centre)"));
        // Panning moves the target; the on-screen hint says how.
        assert!(page.contains("target = add(target,"));
        assert!(page.contains("shift-drag or right-drag: pan"));
        // Without an object the contacts' centroid is the target; with neither, none.
        let mut no_object = scene();
        no_object.object_triangles.clear();
        no_object.contacts.push(ContactMark3 { point: [0.03, 0.02, 0.1], inward_normal: [1.0, 0.0, 0.0], mu: 0.5 });
        assert_eq!(view_target(&no_object), Some([0.02, 0.01, 0.1]));
        no_object.contacts.clear();
        assert_eq!(view_target(&no_object), None);
        assert_eq!(embedded(&html_document(&no_object))["target"], Value::Null);
    }

    #[test]
    fn a_bad_stem_is_an_error() {
        let e = html_view(&scene(), &std::env::temp_dir(), "a/b").unwrap_err();
        assert!(matches!(e, FigureError::InvalidInput { .. }), "{e}");
    }
}
