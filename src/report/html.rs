//! `report.html`: the whole report as one self-contained page (inline CSS and SVG, no
//! script, no network), rendered from a [`Report`] alone, so that `gyrofuse report DIR`
//! re-renders it from `report.json`.

use std::fmt::Write;

use super::accuracy::{sig, Figures};
use super::figures::{FigureData, Trace};
use super::plot::{self, SeriesStyle};
use super::Report;

const STYLE: &str = "body{font-family:system-ui,sans-serif;max-width:1000px;margin:2em auto;padding:0 1em;color:#222}\
h1{font-size:1.5em}h2{font-size:1.2em;margin-top:2em;border-bottom:1px solid #ddd}\
table{border-collapse:collapse;margin:.5em 0;font-size:.9em}td,th{border:1px solid #ccc;padding:.25em .6em;text-align:right}\
th{background:#f4f4f4}td:first-child,th:first-child{text-align:left}tr.primary td{font-weight:bold}\
.verdict{background:#eef6ee;border:1px solid #9c9;padding:.6em 1em}.note{color:#555;font-size:.9em}\
figure{margin:1.5em 0}figcaption{font-size:.9em;color:#444}.missing{color:#a00}";

/// HTML-escapes text.
fn esc(s: &str) -> String {
    s.replace('&', "&amp;").replace('<', "&lt;").replace('>', "&gt;").replace('"', "&quot;")
}

fn opt(v: Option<f64>) -> String {
    v.map_or("-".into(), sig)
}

/// One figure: the SVG, or a note saying why there is none.
fn figure(out: &mut String, id: &str, caption: &str, svg: Result<String, String>) {
    let _ = write!(out, "<figure id=\"{id}\">");
    match svg {
        Ok(s) => out.push_str(&s),
        Err(why) => {
            let _ = write!(out, "<p class=\"missing\" data-missing=\"true\">Not drawn: {}</p>", esc(&why));
        }
    }
    let _ = writeln!(out, "<figcaption>{}</figcaption></figure>", esc(caption));
}

fn series_fig(d: &FigureData, traces: &[Trace], style: &SeriesStyle, empty: &str) -> Result<String, String> {
    if traces.is_empty() {
        return Err(empty.into());
    }
    plot::time_series(&d.t_s, traces, style)
}

fn figures_row(out: &mut String, name: &str, f: &Figures, class: &str) {
    let _ = writeln!(
        out,
        "<tr class=\"{class}\"><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
        esc(name),
        sig(f.mean),
        sig(f.std),
        opt(f.arw_deg_sqrt_h),
        sig(f.bias_instability_deg_h)
    );
}

/// Fig. 9 on its own (for `gyrofuse allan --svg`).
pub fn allan_svg(entries: &[super::accuracy::AllanEntry]) -> Result<String, String> {
    plot::allan(entries)
}

/// The stem page of a three-axis recording: each body axis' summary (Table 3, the
/// verdict) and faults side by side, linking to the axis' own page (`axis=<a>/report.html`).
pub fn render_axes(name: &str, axes: &[(&str, &Report)]) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>gyrofuse report: {0}</title>\
         <style>{STYLE} body{{max-width:none}} .axes{{display:flex;gap:1em}} .axes>div{{flex:1;min-width:0}} \
         pre{{font-size:0.8em;overflow-x:auto}}</style></head><body><h1>gyrofuse report: {0}</h1>",
        esc(name)
    );
    if let Some((_, r)) = axes.first() {
        let _ = write!(
            o,
            "<p>A three-axis array of {} IMUs ({}), fused per body axis; method <b>{}</b>. The virtual IMU is \
             <code>imu.parquet</code>; each axis' outputs are in its folder.</p>",
            r.gyros.len(),
            esc(&r.gyros.join(", ")),
            esc(&r.method)
        );
        // what every axis says (the mountings, the corrections, the input's notes) is said
        // here once; an axis' own notes are on its page
        let common: Vec<&String> = r.notes.iter().filter(|n| axes.iter().all(|(_, a)| a.notes.contains(n))).collect();
        if !common.is_empty() {
            o.push_str("<h2>Notes</h2><ul>");
            for n in common {
                let _ = write!(o, "<li>{}</li>", esc(n));
            }
            o.push_str("</ul>");
        }
    }
    o.push_str("<div class=\"axes\">");
    for (axis, r) in axes {
        let _ = write!(
            o,
            "<div><h2>axis {0}</h2><p><a href=\"axis={0}/report.html\">the full report of axis {0}</a></p><pre>{1}</pre>",
            esc(axis),
            esc(&super::summary::summary(r))
        );
        if r.faults.is_empty() {
            o.push_str("<p>No faults.</p>");
        } else {
            o.push_str("<table><tr><th>IMU</th><th>kind</th><th>from</th><th>to</th><th>detail</th></tr>");
            for f in &r.faults {
                let _ = write!(
                    o,
                    "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                    esc(&f.gyro),
                    esc(&f.kind),
                    esc(&f.start),
                    esc(&f.end),
                    esc(&f.detail)
                );
            }
            o.push_str("</table>");
        }
        o.push_str("</div>");
    }
    o.push_str("</div></body></html>\n");
    o
}

/// The page.
pub fn render(r: &Report) -> String {
    let mut o = String::new();
    let _ = write!(
        o,
        "<!DOCTYPE html><html lang=\"en\"><head><meta charset=\"utf-8\"><title>gyrofuse report: {}</title><style>{STYLE}</style></head><body>",
        esc(&r.input.file_name)
    );
    let _ = writeln!(o, "<h1>gyrofuse report: {}</h1>", esc(&r.input.file_name));
    let _ = writeln!(
        o,
        "<p>{} gyros ({}), {} samples at {} Hz in {} segment(s); method <b>{}</b>; {} windows ({} fitted, {} fell back). \
         Input {} ({} bytes, {}); gyrofuse {}.</p>",
        r.gyros.len(),
        esc(&r.gyros.join(", ")),
        r.samples,
        r.model_rate_hz,
        r.segments.len(),
        esc(&r.method),
        r.windows,
        r.window_summary.fitted,
        r.window_summary.fallback_previous + r.window_summary.fallback_average,
        esc(&r.input.path),
        r.input.size_bytes,
        esc(&r.input.content_hash),
        esc(&r.gyrofuse_version)
    );
    if let Some(v) = &r.verdict {
        o.push_str("<div class=\"verdict\"><b>Verdict</b> (from the numbers of Table 3; smaller is better):<ul>");
        for s in &v.sentences {
            let _ = write!(o, "<li>{}</li>", esc(s));
        }
        o.push_str("</ul></div>");
    }
    table3(&mut o, r);
    table1(&mut o, r);
    table2(&mut o, r);
    figures(&mut o, r);
    faults(&mut o, r);
    methods(&mut o, r);
    conventions(&mut o, r);
    o.push_str("</body></html>\n");
    o
}

fn table3(o: &mut String, r: &Report) {
    o.push_str("<h2>Table 3: accuracy of the gyros and the fusion methods</h2>");
    let (Some(acc), Some(c)) = (&r.accuracy, &r.compared) else {
        let why = r.notes.iter().find(|n| n.starts_with("no accuracy figures"));
        let _ = write!(
            o,
            "<p class=\"note\">{}</p>",
            esc(why
                .map_or("No accuracy figures: the true rate is unknown (pipeline key report.truth).", |n| n.as_str()))
        );
        return;
    };
    let _ = write!(
        o,
        "<p class=\"note\">Errors against {} over the {} samples from {} to {} where every method \
         has its own model.</p>",
        esc(&super::summary::truth_words(c)),
        c.samples,
        esc(&c.start_time),
        esc(&c.end_time)
    );
    o.push_str(
        "<table><tr><th>series</th><th>mean (deg/s)</th><th>1σ (deg/s)</th><th>ARW (deg/√h)</th><th>bias instability (deg/h)</th></tr>",
    );
    for g in &r.gyros {
        if let Some(f) = acc.get(g) {
            figures_row(o, g, f, "");
        }
    }
    for m in &r.methods {
        if let Some(f) = &m.figures {
            let name = if m.primary { format!("{} (run's method)", m.method) } else { m.method.clone() };
            figures_row(o, &name, f, if m.primary { "primary" } else { "" });
        }
    }
    for m in &r.methods {
        if let Some(i) = &m.improvement {
            let f = &i.vs_gyros;
            let _ = write!(
                o,
                "<tr><td>IF of {}</td><td>{:.2}</td><td>{:.2}</td><td>{}</td><td>{:.2}</td></tr>",
                esc(&m.method),
                f.mean,
                f.std,
                f.arw_deg_sqrt_h.map_or("-".into(), |v| format!("{v:.2}")),
                f.bias_instability_deg_h
            );
        }
    }
    o.push_str("</table>");
}

fn table1(o: &mut String, r: &Report) {
    o.push_str("<h2>Table 1: ARCH-LM test of every gyro</h2><table><tr><th>gyro</th><th>lags</th><th>LM statistic</th><th>p-value</th><th>observations</th></tr>");
    for a in &r.arch_lm {
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{:.3e}</td><td>{}</td></tr>",
            esc(&a.gyro),
            a.lags,
            sig(a.statistic),
            a.p_value,
            a.nobs
        );
    }
    o.push_str("</table>");
}

fn table2(o: &mut String, r: &Report) {
    o.push_str("<h2>Table 2: GARCH(1,1) and DCC estimates</h2>");
    let Some(w) = &r.first_window else {
        o.push_str("<p class=\"note\">No window could be fitted.</p>");
        return;
    };
    let _ = write!(
        o,
        "<p>First window (samples {}..{}); robust standard errors in parentheses.</p><table><tr><th>gyro</th><th>μ (deg/s)</th><th>ω ((deg/s)²)</th><th>α</th><th>β</th><th>log-likelihood</th><th>status</th></tr>",
        w.start, w.end
    );
    for g in &w.garch {
        let se = |v: Option<f64>| v.map_or(String::new(), |s| format!(" ({})", sig(s)));
        let s = g.se.as_ref();
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{}{}</td><td>{}{}</td><td>{}{}</td><td>{}{}</td><td>{}</td><td>{}</td></tr>",
            esc(&g.gyro),
            sig(g.params.mu),
            se(s.map(|s| s.mu)),
            sig(g.params.omega),
            se(s.map(|s| s.omega)),
            sig(g.params.alpha),
            se(s.map(|s| s.alpha)),
            sig(g.params.beta),
            se(s.map(|s| s.beta)),
            sig(g.loglik),
            esc(&g.status)
        );
    }
    o.push_str("</table>");
    if let Some(d) = &w.dcc {
        let _ = write!(
            o,
            "<p>DCC(1,1): a = {} ({}), b = {} ({}), correlation log-likelihood {}{}.</p>",
            sig(d.a),
            opt(d.se_a),
            sig(d.b),
            opt(d.se_b),
            sig(d.loglik),
            if d.b_identified { "" } else { "; b is not identified (a = 0)" }
        );
    }
    if let Some(e) = &w.engle_sheppard {
        let _ = write!(
            o,
            "<p>Engle-Sheppard test of constant correlation: χ² = {} with {} df ({} lag(s)), p = {:.3e}: {}.</p>",
            sig(e.statistic),
            e.df,
            e.lags,
            e.p_value,
            if e.p_value < 0.05 {
                "constant correlation rejected at 5 %"
            } else {
                "constant correlation not rejected at 5 %"
            }
        );
    }
    if let Some(we) = &r.window_estimates {
        o.push_str("<p>All fitted windows: median [5 %, 95 %].</p><table><tr><th>gyro</th><th>μ</th><th>ω</th><th>α</th><th>β</th><th>α+β</th><th>windows</th></tr>");
        let cell = |s: &super::distribution::Spread| format!("{} [{}, {}]", sig(s.median), sig(s.p05), sig(s.p95));
        for g in &we.garch {
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{}</td></tr>",
                esc(&g.gyro),
                cell(&g.mu),
                cell(&g.omega),
                cell(&g.alpha),
                cell(&g.beta),
                cell(&g.persistence),
                g.mu.windows
            );
        }
        if let (Some(a), Some(b)) = (&we.dcc_a, &we.dcc_b) {
            let _ = write!(
                o,
                "<tr><td>DCC</td><td colspan=\"2\">a {}</td><td colspan=\"3\">b {}</td><td>{}</td></tr>",
                cell(a),
                cell(b),
                a.windows
            );
        }
        o.push_str("</table>");
    }
}

fn figures(o: &mut String, r: &Report) {
    o.push_str("<h2>Figures</h2>");
    let Some(d) = &r.figures else {
        o.push_str("<p class=\"missing\">No samples to draw.</p>");
        return;
    };
    let _ = write!(
        o,
        "<p class=\"note\">Time counts from {}. Lines are means of up to {} samples; shaded bands span their minimum \
         and maximum (extremes stay visible); red spans are faults.</p>",
        esc(&d.start_time),
        d.bucket_samples
    );
    let style = |title, y_label, bands, shades| SeriesStyle { title, y_label, bands, shades, bold: None };
    figure(
        o,
        "fig3",
        "Fig. 3: outputs of the gyros (calibrated, at the model rate).",
        series_fig(d, &d.outputs, &style("Fig. 3: gyro outputs", "rate (deg/s)", true, &[]), "no gyro output"),
    );
    figure(
        o,
        "fig4",
        "Fig. 4: temperatures of the gyros.",
        series_fig(
            d,
            &d.temperatures,
            &style("Fig. 4: temperatures", "temperature (deg C)", true, &[]),
            "the recording has no temperature channels",
        ),
    );
    figure(
        o,
        "fig5",
        &format!("Fig. 5: one-step-ahead conditional standard deviations sqrt(h_ii) of the {} model.", d.method),
        series_fig(
            d,
            &d.conditional_sd,
            &style("Fig. 5: conditional standard deviations", "sqrt(h) (deg/s)", true, &[]),
            "no rolling GARCH model was computed",
        ),
    );
    figure(
        o,
        "fig6",
        &format!("Fig. 6: one-step-ahead conditional correlations of every gyro pair ({} model).", d.method),
        series_fig(
            d,
            &d.conditional_corr,
            &style("Fig. 6: conditional correlations", "correlation", false, &[]),
            "no correlation model was computed",
        ),
    );
    figure(
        o,
        "fig7",
        &format!("Fig. 7: weights of the run's method ({}) over time.", r.method),
        series_fig(d, &d.weights, &style("Fig. 7: weights", "weight", true, &d.faults), "no weights"),
    );
    let fused_style = SeriesStyle {
        title: "Fig. 8: fused output against the inputs",
        y_label: "rate (deg/s)",
        bands: false,
        shades: &d.faults,
        bold: Some(d.outputs.len()),
    };
    let mut all: Vec<Trace> = d.outputs.clone();
    all.extend(d.fused.iter().cloned());
    figure(
        o,
        "fig8",
        &format!("Fig. 8: the virtual gyro ({}, bold) and the simple average against the gyros.", r.method),
        series_fig(d, &all, &fused_style, "no output"),
    );
    figure(
        o,
        "fig9",
        "Fig. 9: overlapping Allan deviation over the compared samples; dots: ARW readings at tau = 1 s, \
         triangles: minima (bias instability = minimum / 0.664); dashed: reference slopes -1/2, 0, +1/2.",
        if r.allan.is_empty() {
            Err("no Allan curves (no accuracy figures: see Table 3)".into())
        } else {
            plot::allan(&r.allan)
        },
    );
}

fn faults(o: &mut String, r: &Report) {
    o.push_str("<h2>Faults</h2>");
    health(o, r);
    if r.faults.is_empty() {
        o.push_str("<p>No faults found.</p>");
        return;
    }
    o.push_str("<table><tr><th>gyro</th><th>kind</th><th>start</th><th>end</th><th>score</th><th>detail</th></tr>");
    for f in &r.faults {
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{}</td><td>{}</td><td>{}</td><td>{:.2}</td><td style=\"text-align:left\">{}</td></tr>",
            esc(&f.gyro),
            esc(&f.kind),
            esc(&f.start),
            esc(&f.end),
            f.score,
            esc(&f.detail)
        );
    }
    o.push_str("</table>");
}

/// Each gyro's largest drift and burst statistics, in % of the alarm level.
fn health(o: &mut String, r: &Report) {
    let Some(h) = &r.health else { return };
    o.push_str(
        "<p>Health: each gyro's largest statistic of the drift, burst and peer-noise tests over the recording, in % \
         of the alarm level (100 %: a fault was raised; 80 % and more: near).</p>",
    );
    o.push_str(
        "<table><tr><th>gyro</th><th>bias_drift</th><th>noise_burst</th><th>excess_noise</th><th>status</th></tr>",
    );
    for g in h {
        let _ = write!(
            o,
            "<tr><td>{}</td><td>{:.0} %</td><td>{:.0} %</td><td>{:.0} %</td><td>{}</td></tr>",
            esc(&g.gyro),
            100.0 * g.bias_drift,
            100.0 * g.noise_burst,
            100.0 * g.excess_noise,
            esc(&g.status)
        );
    }
    o.push_str("</table>");
}

fn methods(o: &mut String, r: &Report) {
    o.push_str("<h2>Methods</h2><ul>");
    for m in &r.methods {
        let fb = if m.fallback_samples > 0 {
            format!(" ({} compared samples fell back)", m.fallback_samples)
        } else {
            String::new()
        };
        let _ = write!(o, "<li><b>{}</b>: {}{}</li>", esc(&m.method), esc(&m.description), esc(&fb));
    }
    o.push_str("</ul>");
    if let Some(b) = &r.baselines {
        if let Some(s) = b.span {
            let _ = write!(o, "<p>Calibration span of the baselines: samples {}..{}.</p>", s.start, s.end);
        }
        o.push_str("<table><tr><th>gyro</th><th>noise density N (deg/s/√Hz)</th><th>rate random walk K (deg/s/√s)</th><th>OLC weight</th><th>note</th></tr>");
        for (i, g) in b.gyros.iter().enumerate() {
            let w = b.olc_weights.as_ref().and_then(|w| w.get(i)).map_or("-".into(), |v| format!("{v:.4}"));
            let _ = write!(
                o,
                "<tr><td>{}</td><td>{}</td><td>{}{}</td><td>{w}</td><td>{}</td></tr>",
                esc(&g.gyro),
                sig(g.noise_density_dps_sqrt_hz),
                sig(g.rate_random_walk_dps_sqrt_s),
                if g.rate_random_walk_is_bound { " (upper bound)" } else { "" },
                esc(g.excluded.as_deref().unwrap_or(""))
            );
        }
        o.push_str("</table>");
    }
    if !r.notes.is_empty() {
        o.push_str("<h2>Notes</h2><ul>");
        for n in &r.notes {
            let _ = write!(o, "<li>{}</li>", esc(n));
        }
        o.push_str("</ul>");
    }
}

fn conventions(o: &mut String, r: &Report) {
    let c = &r.conventions;
    let _ = write!(
        o,
        "<h2>Conventions</h2><ul><li>{}</li><li>ARW: {}</li><li>Bias instability: {}</li><li>Rate random walk: {}</li><li>{}</li></ul>",
        esc(&c.allan),
        esc(&c.arw),
        esc(&c.bias_instability),
        esc(&c.rate_random_walk),
        esc(&c.improvement_factor)
    );
    o.push_str("<p class=\"note\">Units: ");
    let units: Vec<String> = c.units.iter().map(|(k, v)| format!("{} in {}", esc(k), esc(v))).collect();
    o.push_str(&units.join("; "));
    o.push_str(".</p>");
}
