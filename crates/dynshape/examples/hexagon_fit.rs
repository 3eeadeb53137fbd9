//! Fit the geometry the paper leaves open in its Sec. III-C hexagon example.
//!
//! The paper (Fig. 2-4, Table I) gives the hand's links, the masses, mu, f_I and two results:
//! c = 2.0 with the contacts at (yc1, yc2) = (1.8 cm, 2.3 cm) and c = 1.3 at (1.5 cm, -1.0 cm). It
//! does not give the hexagon's size, the spacing of the two base joints, the object's position or
//! the elbow branch of each finger. This example scans them with the library API (the built-in
//! `hexagon` scenario plus `--set`-style overrides), scores every geometry against the two reported
//! condition numbers, and prints the best candidates and the sensitivity of c around the chosen one.
//!
//! Run: `cargo run --release -p dynshape --example hexagon_fit` (see docs/hexagon-geometry.md).
//! `-- base-spacing` runs only the last part: the fit curve followed along the base spacing from
//! the built-in hexagon's geometry, with the peg's planned optimum (Fig. 7) at each spacing (about
//! 3 s). The built-in's base spacing is chosen from that table; the rest of the output describes
//! the built-in geometry (its two c values, sensitivity, elbow branches).
//!
//! Scanned, for a regular hexagon with a vertex on top (the task point) and contacts on its two
//! vertical sides (x = -+a cos 30 deg in the shape frame):
//! - circumradius `a`: 4.7 to 6.0 cm (a/2 >= 2.3 cm keeps yc2 = 2.3 cm on the side);
//! - base half-spacing `b`: bases at (-+b, 0), 0 to 6 cm;
//! - object centre-of-mass height `y0`: 3 to 10 cm, object at (0, y0), not rotated;
//! - the elbow branch of each finger (4 combinations).
//!
//! Fit error: ((c1 - 2.0) / 2.0)^2 + ((c2 - 1.3) / 1.3)^2 (relative). Geometries where either grasp is
//! infeasible (unreachable, singular, not force closure, slipping) are skipped; a finger link that
//! passes through the hexagon is flagged.

use std::f64::consts::FRAC_PI_6;
use std::time::Instant;

use dynshape::analysis::{Analysis, analyze};
use dynshape::hand::kinematics::forward_kinematics;
use dynshape::planner::planar as planner;
use dynshape::scenario::{self, BuiltScenario};

/// The paper's two configurations: (yc1, yc2) in m and the reported c.
const CONFIGS: [(f64, f64, f64); 2] = [(0.018, 0.023, 2.0), (0.015, -0.010, 1.3)];
/// Fig. 3(b): the task point (top vertex) near y = 0.105 m.
const TASK_Y_HINT: f64 = 0.105;
const BRANCHES: [&str; 2] = ["negative", "positive"];
/// The four (left, right) elbow-branch pairs, as indices into `BRANCHES`.
const ELBOW_PAIRS: [[usize; 2]; 4] = [[0, 0], [0, 1], [1, 0], [1, 1]];

/// One geometry of the open parameters.
#[derive(Debug, Clone, Copy)]
struct Geometry {
    /// Circumradius, m.
    a: f64,
    /// Base half-spacing, m.
    b: f64,
    /// Centre-of-mass height, m.
    y0: f64,
    /// Elbow branch per finger: index into `BRANCHES`.
    elbows: [usize; 2],
}

impl Geometry {
    fn overrides(&self, yc1: f64, yc2: f64) -> Vec<String> {
        let xc = self.a * FRAC_PI_6.cos();
        vec![
            format!("object.shape.circumradius={}", self.a),
            format!("object.pose.position=[0.0, {}]", self.y0),
            format!("hand.fingers.0.base=[{}, 0.0]", -self.b),
            format!("hand.fingers.1.base=[{}, 0.0]", self.b),
            format!("hand.fingers.0.elbow=\"{}\"", BRANCHES[self.elbows[0]]),
            format!("hand.fingers.1.elbow=\"{}\"", BRANCHES[self.elbows[1]]),
            format!("grasp.contacts.0.point=[{}, {yc1}]", -xc),
            format!("grasp.contacts.1.point=[{xc}, {yc2}]"),
            format!("task.point=[0.0, {}]", self.a),
        ]
    }

    fn label(&self) -> String {
        format!(
            "a={:.2} cm b={:.2} cm y0={:.2} cm (task y={:.2} cm) elbows {}/{}",
            self.a * 100.0,
            self.b * 100.0,
            self.y0 * 100.0,
            (self.y0 + self.a) * 100.0,
            BRANCHES[self.elbows[0]],
            BRANCHES[self.elbows[1]]
        )
    }
}

/// One analysed configuration.
#[derive(Debug, Clone)]
struct Outcome {
    c: f64,
    max_vec: Vec<f64>,
    min_vec: Vec<f64>,
    /// A finger link crosses the hexagon's interior.
    collides: bool,
    /// Every elbow lies farther from the centre line than its fingertip (fingers bend inwards).
    elbows_out: bool,
}

/// The built-in hexagon scenario with the geometry and the contacts of `g`.
fn build(text: &str, g: &Geometry, yc1: f64, yc2: f64) -> Option<BuiltScenario> {
    let s = scenario::parse("built-in `hexagon`", text, &g.overrides(yc1, yc2)).ok()?;
    scenario::build(&s).ok()
}

/// Whether the open segment p-q enters the regular hexagon of circumradius a centred at (0, y0)
/// with a vertex on top, by more than `tol` (m).
fn segment_enters_hexagon(p: [f64; 2], q: [f64; 2], a: f64, y0: f64, tol: f64) -> bool {
    // Inradius and the outward normals of the six sides (a vertex on top: sides at 0, 60, ... deg).
    let r = a * FRAC_PI_6.cos();
    let inside = |x: f64, y: f64| {
        (0..6).all(|k| {
            let t = (k as f64) * std::f64::consts::FRAC_PI_3;
            x * t.cos() + (y - y0) * t.sin() < r - tol
        })
    };
    // Sample the segment, leaving out its ends (a fingertip touches the surface).
    (1..50).any(|i| {
        let s = i as f64 / 50.0;
        inside(p[0] + s * (q[0] - p[0]), p[1] + s * (q[1] - p[1]))
    })
}

fn evaluate_one(text: &str, g: &Geometry, yc1: f64, yc2: f64) -> Option<(Outcome, Analysis)> {
    let built = build(text, g, yc1, yc2)?;
    let an = analyze(&built.model, &built.pose, &built.analysis_options());
    if !an.feasible {
        return None;
    }
    let c = an.condition_number?;
    let angles = an.joint_angles.as_ref()?;
    let mut collides = false;
    let mut elbows_out = true;
    for (finger, q) in built.model.hand.fingers.iter().zip(angles) {
        let kin = forward_kinematics(finger, q);
        let mut pts: Vec<[f64; 2]> = kin.joint_origins.iter().map(|o| [o.x, o.y]).collect();
        pts.push([kin.tip.x, kin.tip.y]);
        for w in pts.windows(2) {
            collides |= segment_enters_hexagon(w[0], w[1], g.a, g.y0, 1e-4);
        }
        elbows_out &= kin.joint_origins[1].x.abs() > kin.tip.x.abs();
    }
    let out = Outcome {
        c,
        max_vec: an.max_singular_vector.clone(),
        min_vec: an.min_singular_vector.clone(),
        collides,
        elbows_out,
    };
    Some((out, an))
}

/// Both paper configurations for `g`, or `None` if either is infeasible.
fn evaluate(text: &str, g: &Geometry) -> Option<[Outcome; 2]> {
    let (o1, _) = evaluate_one(text, g, CONFIGS[0].0, CONFIGS[0].1)?;
    let (o2, _) = evaluate_one(text, g, CONFIGS[1].0, CONFIGS[1].1)?;
    Some([o1, o2])
}

fn fit_error(c1: f64, c2: f64) -> f64 {
    ((c1 - CONFIGS[0].2) / CONFIGS[0].2).powi(2) + ((c2 - CONFIGS[1].2) / CONFIGS[1].2).powi(2)
}

#[derive(Debug, Clone)]
struct Candidate {
    g: Geometry,
    out: [Outcome; 2],
    err: f64,
}

impl Candidate {
    fn new(g: Geometry, out: [Outcome; 2]) -> Self {
        let err = fit_error(out[0].c, out[1].c);
        Candidate { g, out, err }
    }
    /// Consistent with the figures: task point within 0.5 cm of y = 0.105 m, no link through the
    /// object, fingers bending inwards.
    fn hint_consistent(&self) -> bool {
        (self.g.y0 + self.g.a - TASK_Y_HINT).abs() <= 0.005 + 1e-9
            && self.out.iter().all(|o| !o.collides && o.elbows_out)
    }
    fn line(&self) -> String {
        format!(
            "err {:.5}  c1 {:.3}  c2 {:.3}  {}{}{}",
            self.err,
            self.out[0].c,
            self.out[1].c,
            self.g.label(),
            if self.out.iter().any(|o| o.collides) { "  [link through object]" } else { "" },
            if self.out.iter().all(|o| o.elbows_out) { "" } else { "  [elbow inside]" },
        )
    }
}

fn linspace(lo: f64, hi: f64, n: usize) -> Vec<f64> {
    (0..n).map(|i| lo + (hi - lo) * i as f64 / (n - 1) as f64).collect()
}

/// Evaluate `geoms` on all available cores.
fn scan(text: &str, geoms: &[Geometry]) -> Vec<Candidate> {
    let threads = std::thread::available_parallelism().map_or(1, |n| n.get()).min(8);
    let chunk = geoms.len().div_ceil(threads).max(1);
    std::thread::scope(|sc| {
        let handles: Vec<_> = geoms
            .chunks(chunk)
            .map(|part| {
                sc.spawn(move || {
                    part.iter().filter_map(|g| evaluate(text, g).map(|o| Candidate::new(*g, o))).collect::<Vec<_>>()
                })
            })
            .collect();
        handles.into_iter().flat_map(|h| h.join().expect("scan thread panicked")).collect()
    })
}

/// Coordinate pattern search on (a, b, y0) from `start`, elbows fixed, keeping only candidates
/// that satisfy `accept`; `tied` ties y0 to the task-point hint (y0 = 0.105 m - a).
fn refine(text: &str, start: &Candidate, tied: bool, accept: impl Fn(&Candidate) -> bool) -> Candidate {
    let mut best = start.clone();
    let mut step = 0.002;
    while step > 1e-5 {
        let mut improved = false;
        for dim in 0..3 {
            if tied && dim == 2 {
                continue;
            }
            for sign in [-1.0, 1.0] {
                let mut g = best.g;
                match dim {
                    0 => g.a += sign * step,
                    1 => g.b += sign * step,
                    _ => g.y0 += sign * step,
                }
                if tied {
                    g.y0 = TASK_Y_HINT - g.a;
                }
                if g.a < 0.0461 || g.b < 0.0 {
                    continue;
                }
                if let Some(out) = evaluate(text, &g) {
                    let cand = Candidate::new(g, out);
                    if cand.err < best.err && accept(&cand) {
                        best = cand;
                        improved = true;
                    }
                }
            }
        }
        if !improved {
            step /= 2.0;
        }
    }
    best
}

fn fmt_vec(v: &[f64]) -> String {
    format!("[{}]", v.iter().map(|x| format!("{x:+.4}")).collect::<Vec<_>>().join(", "))
}

/// The open parameters as the built-in hexagon sets them (elbows negative/positive).
fn builtin_geometry(text: &str) -> Option<Geometry> {
    let built = scenario::build(&scenario::parse("built-in `hexagon`", text, &[]).ok()?).ok()?;
    Some(Geometry {
        a: built.model.task.point.y,
        b: built.model.hand.fingers[1].base_position.x,
        y0: built.pose.position.y,
        elbows: [0, 1],
    })
}

/// `(a, y0)` with `c1 = 2.0` and `c2 = 1.3` exactly at base half-spacing `g.b`, by Newton's method
/// from `g` (central-difference Jacobian); `None` when it leaves the feasible set or does not
/// converge.
fn fit_at_spacing(text: &str, mut g: Geometry) -> Option<(Geometry, [Outcome; 2])> {
    let residual = |g: &Geometry| evaluate(text, g).map(|o| ([o[0].c - CONFIGS[0].2, o[1].c - CONFIGS[1].2], o));
    for _ in 0..30 {
        let (r, out) = residual(&g)?;
        if r[0].abs().max(r[1].abs()) < 1e-9 {
            return Some((g, out));
        }
        let h = 1e-5;
        let col = |da: f64, dy: f64| {
            let (p, _) = residual(&Geometry { a: g.a + da, y0: g.y0 + dy, ..g })?;
            let (m, _) = residual(&Geometry { a: g.a - da, y0: g.y0 - dy, ..g })?;
            Some([(p[0] - m[0]) / (2.0 * h), (p[1] - m[1]) / (2.0 * h)])
        };
        let (ja, jy) = (col(h, 0.0)?, col(0.0, h)?);
        let det = ja[0] * jy[1] - jy[0] * ja[1];
        if det.abs() < 1e-12 {
            return None;
        }
        // Newton step, limited to 5 mm.
        let da = (-(r[0] * jy[1] - jy[0] * r[1]) / det).clamp(-0.005, 0.005);
        let dy = (-(ja[0] * r[1] - r[0] * ja[1]) / det).clamp(-0.005, 0.005);
        g.a += da;
        g.y0 += dy;
        if g.a < 0.0461 {
            return None;
        }
    }
    None
}

/// The base spacing the paper leaves open, followed along the curve of exact fits (c1 = 2.0,
/// c2 = 1.3), and what it does to the peg's planned optimum (Fig. 7).
fn base_spacing_study(text: &str) {
    let Some(start) = builtin_geometry(text) else {
        println!("the built-in hexagon does not build");
        return;
    };
    println!(
        "
base spacing along the fit curve (c1 = 2.0, c2 = 1.3 exactly; elbows negative/positive), and the"
    );
    println!("peg's best grasp (built-in `peg`, full Section V grid, collisions on) with the bases at -+b:");
    println!(
        "  b (cm)  a (cm)  y0 (cm)  task y (cm)  figure-consistent | peg: best c  angle  pose (x cm, y cm, phi rad) | best c at x = 0, phi = 0"
    );
    let peg_best = |b: f64, symmetric: bool| {
        let mut o = vec![format!("hand.fingers.0.base=[{}, 0.0]", -b), format!("hand.fingers.1.base=[{b}, 0.0]")];
        if symmetric {
            o.extend(["plan.x=[0.0, 0.0]".to_string(), "plan.phi=[0.0, 0.0]".to_string()]);
        }
        let loaded = scenario::load("peg", &o).ok()?;
        let built = scenario::build(&loaded.scenario).ok()?;
        let settings = dynshape::scenario::plan_settings(&loaded.scenario, &built.model).ok()?;
        let p = planner::plan(&built.model, &settings, &built.analysis_options(), dynshape::progress::SILENT).ok()?;
        p.best().map(|g| (g.grasp.condition_number, g.grasp.angle_deg, g.grasp.object_pose))
    };
    // Continuation outwards from the built-in geometry, both ways.
    // 0.5 mm steps, 12 each way.
    const STEP: f64 = 0.0005;
    const STEPS: usize = 12;
    let mut rows = Vec::new();
    for dir in [-1.0, 1.0] {
        let mut g = start;
        for k in 0..STEPS {
            let b = start.b + dir * STEP * k as f64;
            if b < 0.0 || (dir > 0.0 && k == 0) {
                continue;
            }
            let Some((fit, out)) = fit_at_spacing(text, Geometry { b, ..g }) else { break };
            g = fit;
            rows.push((fit, Candidate::new(fit, out)));
        }
    }
    rows.sort_by(|x, y| x.0.b.total_cmp(&y.0.b));
    for (g, cand) in rows {
        let consistent = if cand.hint_consistent() {
            "yes".to_string()
        } else if cand.out.iter().any(|o| o.collides) {
            "no: link through object".to_string()
        } else if cand.out.iter().all(|o| o.elbows_out) {
            format!("no: task y {:+.1} cm off", (g.y0 + g.a - TASK_Y_HINT) * 100.0)
        } else {
            "no: elbow inside".to_string()
        };
        let best = peg_best(g.b, false);
        let sym = peg_best(g.b, true);
        let show_best = best.map_or("none".to_string(), |(c, angle, p)| {
            format!("{c:.3}  {angle:5.2}  ({:+.0}, {:.0}, {:+.3})", p.x * 100.0, p.y * 100.0, p.phi)
        });
        let show_sym = sym.map_or("none".to_string(), |(c, _, p)| format!("{c:.3} (y {:.0} cm)", p.y * 100.0));
        println!(
            "  {:6.2}  {:6.3}  {:7.3}  {:11.2}  {consistent:<24} | {show_best} | {show_sym}",
            g.b * 100.0,
            g.a * 100.0,
            g.y0 * 100.0,
            (g.y0 + g.a) * 100.0
        );
    }
}

fn main() {
    let t0 = Instant::now();
    let text = scenario::builtin::get("hexagon").expect("the built-in hexagon scenario");
    if std::env::args().any(|a| a == "base-spacing") {
        base_spacing_study(text);
        println!(
            "
total {:.1} s",
            t0.elapsed().as_secs_f64()
        );
        return;
    }

    // 1. Coarse grid over every open parameter.
    let a_vals = linspace(0.047, 0.060, 14); // 1 mm steps
    let b_vals = linspace(0.0, 0.06, 25); // 2.5 mm steps
    let y_vals = linspace(0.03, 0.10, 29); // 2.5 mm steps
    let mut geoms = Vec::new();
    for e0 in 0..2 {
        for e1 in 0..2 {
            for &a in &a_vals {
                for &b in &b_vals {
                    for &y0 in &y_vals {
                        geoms.push(Geometry { a, b, y0, elbows: [e0, e1] });
                    }
                }
            }
            // The task-point hint exactly: y0 = 0.105 - a.
            for &a in &a_vals {
                for &b in &b_vals {
                    geoms.push(Geometry { a, b, y0: TASK_Y_HINT - a, elbows: [e0, e1] });
                }
            }
        }
    }
    let mut all = scan(text, &geoms);
    all.sort_by(|x, y| x.err.total_cmp(&y.err));
    println!(
        "scanned {} geometries (a 4.7-6.0 cm, b 0-6 cm, y0 3-10 cm and y0 = 10.5 cm - a, 4 elbow pairs): {} feasible at both configurations, {:.1} s",
        geoms.len(),
        all.len(),
        t0.elapsed().as_secs_f64()
    );

    println!("\nbest 10 over all feasible geometries:");
    for c in all.iter().take(10) {
        println!("  {}", c.line());
    }

    println!("\nbest per elbow pair (any geometry / figure-consistent geometry):");
    let mut hint_best = Vec::new();
    for [e0, e1] in ELBOW_PAIRS {
        let pair = |c: &&Candidate| c.g.elbows == [e0, e1];
        match all.iter().find(pair) {
            Some(c) => println!("  any:    {}", c.line()),
            None => println!("  any:    elbows {}/{}: none feasible", BRANCHES[e0], BRANCHES[e1]),
        }
        match all.iter().filter(pair).find(|c| c.hint_consistent()) {
            Some(c) => {
                println!("  figure: {}", c.line());
                hint_best.push(c.clone());
            }
            None => {
                println!("  figure: elbows {}/{}: none consistent with the figures", BRANCHES[e0], BRANCHES[e1])
            }
        }
        // Range of c over the feasible figure-consistent geometries of this pair.
        let (mut lo1, mut hi1, mut lo2, mut hi2) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
        for c in all.iter().filter(pair).filter(|c| c.hint_consistent()) {
            lo1 = lo1.min(c.out[0].c);
            hi1 = hi1.max(c.out[0].c);
            lo2 = lo2.min(c.out[1].c);
            hi2 = hi2.max(c.out[1].c);
        }
        if lo1 <= hi1 {
            println!("          figure-consistent range: c1 in [{lo1:.3}, {hi1:.3}], c2 in [{lo2:.3}, {hi2:.3}]");
        }
    }

    // 2. Refine: all free; within the figure hints (task point within 0.5 cm of 0.105 m, no link
    // through the object, fingers bending inwards); and on the hint exactly (y0 = 0.105 m - a).
    let free = refine(text, &all[0], false, |_| true);
    println!("\nrefined best, all parameters free:\n  {}", free.line());
    hint_best.sort_by(|x, y| x.err.total_cmp(&y.err));
    let Some(start) = hint_best.first() else {
        println!("no figure-consistent geometry is feasible");
        return;
    };
    let band = refine(text, start, false, Candidate::hint_consistent);
    println!("refined best consistent with the figures:\n  {}", band.line());
    let on_line = |c: &&Candidate| (c.g.y0 + c.g.a - TASK_Y_HINT).abs() < 1e-9 && c.hint_consistent();
    let Some(tied_start) = all.iter().find(on_line) else {
        println!("no figure-consistent geometry with y0 = 0.105 m - a is feasible");
        return;
    };
    let tied = refine(text, tied_start, true, Candidate::hint_consistent);
    println!("refined best with the task point at y = 0.105 m exactly:\n  {}", tied.line());
    // 3. The built-in hexagon's geometry in detail. It lies on the curve of exact fits, at the
    // base spacing chosen from the study at the end (the peg's optimum symmetric, as in Fig. 7).
    let Some(g) = builtin_geometry(text) else {
        println!("the built-in hexagon does not build");
        return;
    };
    let Some(out) = evaluate(text, &g) else {
        println!("the built-in geometry is infeasible");
        return;
    };
    let chosen = Candidate::new(g, out);
    println!("\nthe built-in geometry: {}\n  {}", g.label(), chosen.line());
    for (k, (yc1, yc2, paper)) in CONFIGS.iter().enumerate() {
        let (o, an) = evaluate_one(text, &g, *yc1, *yc2).expect("the chosen geometry is feasible");
        println!(
            "  (yc1, yc2) = ({:.1}, {:.1}) cm: c = {:.3} (paper {paper:.1}); max singular vector {}, min {}; sigma {}",
            yc1 * 100.0,
            yc2 * 100.0,
            o.c,
            fmt_vec(&o.max_vec),
            fmt_vec(&o.min_vec),
            fmt_vec(&an.singular_values),
        );
        let angles = an.joint_angles.unwrap_or_default();
        println!(
            "    joint angles (deg): {}",
            angles
                .iter()
                .map(|q| fmt_vec(&q.iter().map(|x| x.to_degrees()).collect::<Vec<_>>()))
                .collect::<Vec<_>>()
                .join(" ")
        );
        if k == 0 {
            println!(
                "    CLI: cargo run -q -p dynshape-cli -- analyze hexagon --set {}",
                g.overrides(*yc1, *yc2).join(" --set ")
            );
        }
    }

    // 4. Sensitivity of c around the chosen geometry: central differences, +-1 mm and +-10 %.
    println!("\nsensitivity at the built-in geometry (one parameter at a time, the others held):");
    println!(
        "  param    value   dc1/dp   dc2/dp   c1(-1mm) c1(+1mm) c2(-1mm) c2(+1mm)  c1(-10%) c1(+10%) c2(-10%) c2(+10%)"
    );
    println!("           (cm)   (1/cm)   (1/cm)");
    let base = [chosen.out[0].c, chosen.out[1].c];
    for (name, get) in [("a", 0usize), ("b", 1), ("y0", 2)] {
        let value = [g.a, g.b, g.y0][get];
        let with = |v: f64| {
            let mut h = g;
            match get {
                0 => h.a = v,
                1 => h.b = v,
                _ => h.y0 = v,
            }
            evaluate(text, &h).map(|o| [o[0].c, o[1].c])
        };
        let d = 1e-4;
        let deriv = match (with(value + d), with(value - d)) {
            (Some(p), Some(m)) => [(p[0] - m[0]) / (2.0 * d) / 100.0, (p[1] - m[1]) / (2.0 * d) / 100.0],
            _ => [f64::NAN; 2],
        };
        let show = |r: Option<[f64; 2]>, k: usize| r.map_or("infeas.".to_string(), |c| format!("{:.3}", c[k]));
        let (lo, hi) = (with(value - 0.001), with(value + 0.001));
        let (lo10, hi10) = (with(0.9 * value), with(1.1 * value));
        println!(
            "  {name:<6} {:6.2} {:+8.4} {:+8.4}   {:>8} {:>8} {:>8} {:>8}  {:>8} {:>8} {:>8} {:>8}",
            value * 100.0,
            deriv[0],
            deriv[1],
            show(lo, 0),
            show(hi, 0),
            show(lo, 1),
            show(hi, 1),
            show(lo10, 0),
            show(hi10, 0),
            show(lo10, 1),
            show(hi10, 1),
        );
    }
    println!("  (c1, c2) at the built-in geometry: ({:.3}, {:.3})", base[0], base[1]);
    println!("\nelbow branch effect at the built-in (a, b, y0):");
    for [e0, e1] in ELBOW_PAIRS {
        let h = Geometry { elbows: [e0, e1], ..g };
        match evaluate(text, &h) {
            Some(o) => println!(
                "  {:>8}/{:<8}: c1 {:.3}  c2 {:.3}{}",
                BRANCHES[e0],
                BRANCHES[e1],
                o[0].c,
                o[1].c,
                if o.iter().any(|x| x.collides) { "  [link through object]" } else { "" }
            ),
            None => println!("  {:>8}/{:<8}: infeasible", BRANCHES[e0], BRANCHES[e1]),
        }
    }
    base_spacing_study(text);
    println!("\ntotal {:.1} s", t0.elapsed().as_secs_f64());
}
