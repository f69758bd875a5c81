//! PNG plots for the studies (plotters, pure Rust, with the embedded DejaVu Sans font).

use crate::util::AnyResult;
use plotters::prelude::*;
use std::path::Path;

/// One curve: a label and (x, y) points.
pub struct Series {
    pub label: String,
    pub points: Vec<(f64, f64)>,
}

/// Every plot's size in pixels.
const WIDTH: u32 = 900;
const HEIGHT: u32 = 600;

/// Writes an 8-bit RGB image of `WIDTH` x `HEIGHT` as PNG, atomically (`write_atomic`), so
/// an interrupted run never leaves a half-written plot.
fn write_png(path: &Path, rgb: &[u8]) -> AnyResult<()> {
    let mut bytes = Vec::new();
    let mut encoder = png::Encoder::new(&mut bytes, WIDTH, HEIGHT);
    encoder.set_color(png::ColorType::Rgb);
    encoder.set_depth(png::BitDepth::Eight);
    // Per-row filter choice: plots are flat colour with thin lines, which it halves.
    encoder.set_adaptive_filter(png::AdaptiveFilterType::Adaptive);
    let mut writer = encoder.write_header()?;
    writer.write_image_data(rgb)?;
    writer.finish()?;
    fem::io::write_atomic(path, &bytes)?;
    Ok(())
}

fn register_font() {
    static ONCE: std::sync::Once = std::sync::Once::new();
    ONCE.call_once(|| {
        let _ = plotters::style::register_font(
            "sans-serif",
            FontStyle::Normal,
            include_bytes!("../assets/DejaVuSans.ttf"),
        );
    });
}

/// A log-log (or lin-log) line plot with markers, written to `path` (PNG, `WIDTH` x `HEIGHT`).
pub fn loglog(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    log_x: bool,
) -> AnyResult<()> {
    register_font();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite() && *y > 0.0 && (!log_x || *x > 0.0))
        .collect();
    if pts.is_empty() {
        return Err(format!("{}: nothing to plot", path.display()).into());
    }
    let (mut x0, mut x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut y0, mut y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    if log_x {
        x0 /= 1.5;
        x1 *= 1.5;
    } else {
        let pad = 0.05 * (x1 - x0).max(1e-12);
        x0 -= pad;
        x1 += pad;
    }
    y0 /= 2.0;
    y1 *= 2.0;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
        macro_rules! draw {
            ($chart:expr) => {{
                let mut chart = $chart;
                chart
                    .configure_mesh()
                    .x_desc(xlabel)
                    .y_desc(ylabel)
                    .x_label_formatter(&|v| format!("{:.2e}", v))
                    .y_label_formatter(&|v| format!("{:.0e}", v))
                    .draw()?;
                for (k, s) in series.iter().enumerate() {
                    let c = colors[k % colors.len()];
                    let p: Vec<(f64, f64)> = s
                        .points
                        .iter()
                        .copied()
                        .filter(|(x, y)| x.is_finite() && *y > 0.0 && (!log_x || *x > 0.0))
                        .collect();
                    chart
                        .draw_series(LineSeries::new(p.clone(), c.stroke_width(2)))?
                        .label(s.label.clone())
                        .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
                    chart.draw_series(p.iter().map(|&q| Circle::new(q, 4, c.filled())))?;
                }
                chart
                    .configure_series_labels()
                    .background_style(WHITE.mix(0.8))
                    .border_style(BLACK)
                    .draw()?;
            }};
        }
        if log_x {
            let mut b = ChartBuilder::on(&root);
            b.caption(title, ("sans-serif", 22))
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(70);
            draw!(b.build_cartesian_2d((x0..x1).log_scale(), (y0..y1).log_scale())?);
        } else {
            let mut b = ChartBuilder::on(&root);
            b.caption(title, ("sans-serif", 22))
                .margin(15)
                .x_label_area_size(45)
                .y_label_area_size(70);
            draw!(b.build_cartesian_2d(x0..x1, (y0..y1).log_scale())?);
        }
        root.present()?;
    }
    write_png(path, &rgb)
}

/// A linear line plot of time series (no markers), written to `path` (PNG, `WIDTH` x `HEIGHT`);
/// `events` are marked by vertical dashes-free thin lines (latch times).
pub fn lines(
    path: &Path,
    title: &str,
    xlabel: &str,
    ylabel: &str,
    series: &[Series],
    events: &[f64],
) -> AnyResult<()> {
    register_font();
    let pts: Vec<(f64, f64)> = series
        .iter()
        .flat_map(|s| s.points.iter().copied())
        .filter(|(x, y)| x.is_finite() && y.is_finite())
        .collect();
    if pts.is_empty() {
        return Err(format!("{}: nothing to plot", path.display()).into());
    }
    let (x0, x1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.0), b.max(p.0)));
    let (mut y0, mut y1) = pts
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), p| (a.min(p.1), b.max(p.1)));
    let pad = 0.05 * (y1 - y0).max(1e-12 * y1.abs().max(1.0));
    y0 -= pad;
    y1 += pad;
    if let Some(dir) = path.parent() {
        std::fs::create_dir_all(dir)?;
    }
    let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        let colors = [BLUE, RED, GREEN, MAGENTA, CYAN, BLACK];
        let mut chart = ChartBuilder::on(&root)
            .caption(title, ("sans-serif", 22))
            .margin(15)
            .x_label_area_size(45)
            .y_label_area_size(80)
            .build_cartesian_2d(x0..x1.max(x0 + 1e-12), y0..y1)?;
        chart
            .configure_mesh()
            .x_desc(xlabel)
            .y_desc(ylabel)
            .y_label_formatter(&|v| format!("{:.3e}", v))
            .draw()?;
        for &t in events {
            chart.draw_series(LineSeries::new(vec![(t, y0), (t, y1)], BLACK.mix(0.25)))?;
        }
        for (k, s) in series.iter().enumerate() {
            let c = colors[k % colors.len()];
            let p: Vec<(f64, f64)> = s
                .points
                .iter()
                .copied()
                .filter(|(x, y)| x.is_finite() && y.is_finite())
                .collect();
            chart
                .draw_series(LineSeries::new(p, c.stroke_width(2)))?
                .label(s.label.clone())
                .legend(move |(x, y)| PathElement::new(vec![(x, y), (x + 20, y)], c));
        }
        chart
            .configure_series_labels()
            .background_style(WHITE.mix(0.8))
            .border_style(BLACK)
            .draw()?;
        root.present()?;
    }
    write_png(path, &rgb)
}

/// A shell mode shape seen from its normal: each element filled by the mean of `w` (the
/// normal displacement, one value per node) at its corners, blue (negative) through
/// white to red (positive), over the mesh's (x, y); one panel per entry of `shapes`
/// (title, w), side by side.
pub fn mode_shapes(
    path: &Path,
    nodes: &[[f64; 3]],
    elements: &[[usize; 4]],
    shapes: &[(String, Vec<f64>)],
) -> AnyResult<()> {
    register_font();
    if shapes.is_empty() || nodes.is_empty() {
        return Err(format!("{}: nothing to plot", path.display()).into());
    }
    let (mut x0, mut x1, mut y0, mut y1) = (f64::MAX, f64::MIN, f64::MAX, f64::MIN);
    for p in nodes {
        (x0, x1, y0, y1) = (x0.min(p[0]), x1.max(p[0]), y0.min(p[1]), y1.max(p[1]));
    }
    let mut rgb = vec![0u8; (WIDTH * HEIGHT * 3) as usize];
    {
        let root = BitMapBackend::with_buffer(&mut rgb, (WIDTH, HEIGHT)).into_drawing_area();
        root.fill(&WHITE)?;
        for (area, (title, w)) in root.split_evenly((1, shapes.len())).iter().zip(shapes) {
            let scale = w.iter().fold(0.0f64, |m, v| m.max(v.abs())).max(1e-300);
            let mut chart = ChartBuilder::on(area)
                .caption(title, ("sans-serif", 20))
                .margin(15)
                .x_label_area_size(35)
                .y_label_area_size(45)
                .build_cartesian_2d(x0..x1.max(x0 + 1e-12), y0..y1.max(y0 + 1e-12))?;
            chart.configure_mesh().disable_mesh().draw()?;
            chart.draw_series(elements.iter().map(|e| {
                let corners: Vec<usize> = if e[2] == e[3] {
                    e[..3].to_vec()
                } else {
                    e.to_vec()
                };
                let mean = corners.iter().map(|&n| w[n]).sum::<f64>() / corners.len() as f64;
                let pts: Vec<(f64, f64)> = corners
                    .iter()
                    .map(|&n| (nodes[n][0], nodes[n][1]))
                    .collect();
                Polygon::new(pts, diverging(mean / scale).filled())
            }))?;
        }
        root.present()?;
    }
    write_png(path, &rgb)
}

/// Blue (-1) through white (0) to red (+1).
fn diverging(s: f64) -> RGBColor {
    let s = s.clamp(-1.0, 1.0);
    let fade = |v: f64| (255.0 * (1.0 - v.abs())) as u8;
    if s >= 0.0 {
        RGBColor(255, fade(s), fade(s))
    } else {
        RGBColor(fade(s), fade(s), 255)
    }
}
