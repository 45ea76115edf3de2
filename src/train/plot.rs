//! Loss curves as a PNG, drawn by hand (no plotting dependency): the training CSV's stage
//! losses on a log scale (left) and the validation E_a (right), one colour per stage.

/// Image size.
const W: usize = 900;
const H: usize = 360;

struct Canvas {
    px: Vec<u8>,
}

impl Canvas {
    fn new() -> Self {
        Self {
            px: vec![255; W * H * 3],
        }
    }
    fn dot(&mut self, x: i64, y: i64, c: [u8; 3]) {
        if x >= 0 && y >= 0 && (x as usize) < W && (y as usize) < H {
            let i = (y as usize * W + x as usize) * 3;
            self.px[i..i + 3].copy_from_slice(&c);
        }
    }
    fn line(&mut self, (x0, y0): (f64, f64), (x1, y1): (f64, f64), c: [u8; 3]) {
        let n = ((x1 - x0).abs().max((y1 - y0).abs()) as usize).max(1);
        for i in 0..=n {
            let t = i as f64 / n as f64;
            let (x, y) = (x0 + (x1 - x0) * t, y0 + (y1 - y0) * t);
            for d in [(0, 0), (1, 0), (0, 1)] {
                self.dot(x as i64 + d.0, y as i64 + d.1, c);
            }
        }
    }
}

const STAGE_COLOURS: [[u8; 3]; 3] = [[31, 119, 180], [255, 127, 14], [44, 160, 44]];

/// Renders the CSV written by `fcl-gpu train` (header `stage,epoch,...,loss_total,val_e_a_deg,...`).
pub fn loss_png(csv: &str) -> crate::Result<Vec<u8>> {
    let mut lines = csv.lines();
    let header: Vec<&str> = lines.next().unwrap_or("").split(',').collect();
    let col = |n: &str| {
        header
            .iter()
            .position(|h| *h == n)
            .ok_or_else(|| crate::Error::Format(format!("CSV has no '{n}' column")))
    };
    let (cs, cl, cv) = (col("stage")?, col("loss_total")?, col("val_e_a_deg")?);
    let rows: Vec<(usize, f64, f64)> = lines
        .filter(|l| !l.trim().is_empty())
        .map(|l| {
            let f: Vec<&str> = l.split(',').collect();
            let num = |i: usize| {
                f.get(i)
                    .and_then(|v| v.parse::<f64>().ok())
                    .unwrap_or(f64::NAN)
            };
            (num(cs) as usize, num(cl), num(cv))
        })
        .collect();
    if rows.is_empty() {
        return Err(crate::Error::Format("the CSV has no rows".into()));
    }
    let mut c = Canvas::new();
    let panels = [(40.0, 430.0), (490.0, 880.0)];
    let (top, bottom) = (20.0, H as f64 - 30.0);
    for &(l, r) in &panels {
        c.line((l, bottom), (r, bottom), [0, 0, 0]);
        c.line((l, top), (l, bottom), [0, 0, 0]);
    }
    let n = rows.len();
    let x_of = |i: usize, (l, r): (f64, f64)| l + (r - l) * i as f64 / (n.max(2) - 1) as f64;
    // Left: log10 of each stage's loss, over the range of all stages.
    let logs: Vec<f64> = rows.iter().map(|r| r.1.max(1e-12).log10()).collect();
    let (lo, hi) = logs
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    let y_of = |v: f64, lo: f64, hi: f64| bottom - (bottom - top) * (v - lo) / (hi - lo).max(1e-9);
    // Decade ticks.
    let mut d = lo.floor();
    while d <= hi.ceil() {
        let y = y_of(d, lo, hi);
        if (top..=bottom).contains(&y) {
            c.line((panels[0].0 - 6.0, y), (panels[0].0, y), [0, 0, 0]);
        }
        d += 1.0;
    }
    // Right: validation E_a.
    let vals: Vec<f64> = rows.iter().map(|r| r.2).filter(|v| v.is_finite()).collect();
    let (vlo, vhi) = vals
        .iter()
        .fold((f64::MAX, f64::MIN), |(a, b), &v| (a.min(v), b.max(v)));
    for i in 1..n {
        let colour = STAGE_COLOURS[(rows[i].0.clamp(1, 3)) - 1];
        if rows[i].0 == rows[i - 1].0 {
            c.line(
                (x_of(i - 1, panels[0]), y_of(logs[i - 1], lo, hi)),
                (x_of(i, panels[0]), y_of(logs[i], lo, hi)),
                colour,
            );
        }
        if rows[i].2.is_finite() && rows[i - 1].2.is_finite() {
            c.line(
                (x_of(i - 1, panels[1]), y_of(rows[i - 1].2, vlo, vhi)),
                (x_of(i, panels[1]), y_of(rows[i].2, vlo, vhi)),
                colour,
            );
        }
    }
    // Stage boundaries as ticks under both axes.
    for i in 1..n {
        if rows[i].0 != rows[i - 1].0 {
            for p in panels {
                let x = x_of(i, p);
                c.line((x, bottom), (x, bottom + 8.0), [0, 0, 0]);
            }
        }
    }
    let mut out = Vec::new();
    {
        let mut enc = png::Encoder::new(&mut out, W as u32, H as u32);
        enc.set_color(png::ColorType::Rgb);
        enc.set_depth(png::BitDepth::Eight);
        let mut w = enc
            .write_header()
            .map_err(|e| crate::Error::Format(format!("png: {e}")))?;
        w.write_image_data(&c.px)
            .map_err(|e| crate::Error::Format(format!("png: {e}")))?;
    }
    Ok(out)
}

#[cfg(test)]
mod tests {
    #[test]
    fn plots_a_csv() {
        let csv = "stage,epoch,lr,loss_mn,loss_cls,loss_normal,loss_total,val_e_a_deg,samples_per_s\n1,1,0.001,0.1,0,0,0.1,9,100\n1,2,0.001,0.05,0,0,0.05,8,100\n2,1,0.001,0,0.7,0,0.7,8,100\n3,1,0.001,0,0,0,0.01,6,100\n";
        let png = super::loss_png(csv).unwrap();
        assert_eq!(&png[1..4], b"PNG");
        assert!(super::loss_png("stage\n").is_err());
    }
}
